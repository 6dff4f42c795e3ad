"""Every code cross-reference of the paper-to-code pages names an object that exists.

Sphinx does not warn about an unresolved ``:func:`` or ``:class:`` unless it
runs nitpicky, and the API moves as modules are split. This test finds such a
stale reference without building the docs: it imports each target's module
and looks up the rest of the dotted name; a class or function must be named
in the module that defines it, where the API pages document it (not where it
is re-exported). Dataclass fields count as attributes of their class (the API
pages document them from the docstring).
"""

import dataclasses
import importlib
import re
from pathlib import Path

import pytest

DOCS = Path(__file__).parents[1] / "docs"
PAGES = sorted([DOCS / "paper.rst", *DOCS.glob("section*.rst")])
ROLE = re.compile(r":(?:py:)?(func|class|meth|attr|mod|data|exc|obj):`~?([A-Za-z_][\w.]*)`")


def references():
    for page in PAGES:
        for line_no, line in enumerate(page.read_text().splitlines(), 1):
            for role, target in ROLE.findall(line):
                yield pytest.param(role, target, id=f"{page.name}:{line_no}:{target}")


def resolve(target: str) -> object:
    """The object a dotted name refers to: the longest importable module, then attributes."""
    parts = target.split(".")
    for split in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:split]))
        except ImportError:
            continue
        module = obj.__name__
        for k, name in enumerate(parts[split:], start=split):
            if hasattr(obj, name):
                obj = getattr(obj, name)
                home = getattr(obj, "__module__", module) if k == split else module
                if (isinstance(obj, type) or callable(obj)) and home != module:
                    # the API pages document a class or function only in the module defining it
                    raise AttributeError(f"{target}: defined in {home}, not in {module}")
            elif dataclasses.is_dataclass(obj) and name in {
                f.name for f in dataclasses.fields(obj)
            }:
                if k != len(parts) - 1:
                    raise AttributeError(f"{target}: cannot look inside the field {name!r}")
                return None
            else:
                raise AttributeError(f"{'.'.join(parts[:k])} has no {name!r}")
        return obj
    raise ImportError(f"no module of {target!r} imports")


def test_pages_exist():
    assert len(PAGES) >= 6, [p.name for p in PAGES]


@pytest.mark.parametrize("role,target", list(references()))
def test_reference_resolves(role, target):
    obj = resolve(target)
    if role == "mod":
        assert type(obj).__name__ == "module", f"{target} is not a module"
    if role in ("class", "exc"):
        assert isinstance(obj, type), f"{target} is not a class"
    if role == "func":
        assert callable(obj) and not isinstance(obj, type), f"{target} is not a function"
