"""The house rules, read from the code: no import circle, short modules and functions,
imports at the top, cforce independent of safe_brachistochrone, no global matplotlib state.

Every import counts, including those inside functions and under ``TYPE_CHECKING``:
that is how circles hide.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("cforce", "safe_brachistochrone")
MAX_MODULE_LINES = 450  # a module longer than this is a sign to split it
MAX_FUNCTION_LINES = 60  # code lines of a function body, docstring, blanks and comments excluded
# Imports that may stay inside a function: optional dependencies, installed by an extra.
LAZY_ALLOWED = frozenset({"distributed", "meshcat", "umsgpack"})


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            mods[name] = path
    return mods


MODULES = _modules()
TREES = {name: ast.parse(path.read_text(), filename=str(path)) for name, path in MODULES.items()}


def _absolute(module: str, node: ast.ImportFrom) -> str:
    """The absolute module named by ``from ... import`` inside ``module``."""
    if not node.level:
        return node.module or ""
    is_package = MODULES[module].name == "__init__.py"
    base = module.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str) -> list[tuple[str, ast.stmt]]:
    """``(imported module, statement)`` for every import in ``module``, resolved to our modules
    where they are ours (``from pkg import submodule`` names the submodule)."""
    out = []
    for node in ast.walk(TREES[module]):
        if isinstance(node, ast.Import):
            out += [(alias.name, node) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(module, node)
            for alias in node.names:
                candidate = f"{base}.{alias.name}"
                out.append((candidate if candidate in MODULES else base, node))
    return out


def _with_parents(target: str, importer: str) -> set[str]:
    """``target`` and the packages Python initialises before it: importing ``a.b.c`` runs
    ``a/__init__`` and ``a/b/__init__`` first, unless the importer is inside them already."""
    parts = target.split(".")
    out = {target}
    for i in range(1, len(parts)):
        parent = ".".join(parts[:i])
        if parent in MODULES and not importer.startswith(parent + "."):
            out.add(parent)
    return out


def _graph() -> dict[str, set[str]]:
    return {
        m: {u for t, _ in _imports(m) if t in MODULES for u in _with_parents(t, m) if u != m}
        for m in MODULES
    }


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, comps, counter = {}, {}, [], set(), [], [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return comps


def test_no_import_circle():
    assert _cycles(_graph()) == []


def test_the_cycle_finder_finds_a_circle():
    """The check above can fail: a made-up circle is found."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_cforce_never_imports_safe_brachistochrone():
    bad = [
        f"{m}: {t}"
        for m in MODULES
        if m.split(".")[0] == "cforce"
        for t, _ in _imports(m)
        if t.split(".")[0] == "safe_brachistochrone"
    ]
    assert bad == []


def test_imports_at_the_top_of_modules():
    """An import inside a function is allowed only for an optional dependency."""
    bad = []
    for m, tree in TREES.items():
        for fn in ast.walk(tree):
            if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            for node in ast.walk(fn):
                if isinstance(node, ast.Import | ast.ImportFrom):
                    names = (
                        [a.name for a in node.names]
                        if isinstance(node, ast.Import)
                        else [_absolute(m, node)]
                    )
                    if not all(n.split(".")[0] in LAZY_ALLOWED for n in names):
                        bad.append(f"{MODULES[m].relative_to(ROOT)}:{node.lineno} {names}")
    assert bad == []


def test_modules_are_short():
    long = {
        str(p.relative_to(ROOT)): n
        for p in MODULES.values()
        if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES
    }
    assert long == {}


def _code_lines(lines: list[str], fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    body = fn.body
    doc = isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
    if doc and len(body) == 1:
        return 0
    first = body[1] if doc else body[0]
    span = lines[first.lineno - 1 : fn.end_lineno]
    return sum(1 for line in span if line.strip() and not line.strip().startswith("#"))


def test_functions_are_short():
    long = {}
    for m, tree in TREES.items():
        lines = MODULES[m].read_text().splitlines()
        for fn in ast.walk(tree):
            if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
                n = _code_lines(lines, fn)
                if n > MAX_FUNCTION_LINES:
                    long[f"{MODULES[m].relative_to(ROOT)}:{fn.lineno} {fn.name}"] = n
    assert long == {}


def test_no_global_matplotlib_state():
    """Figures are ``matplotlib.figure.Figure`` objects: a notebook keeps its backend.

    No module imports ``matplotlib.pyplot`` (global figure state) or calls
    ``matplotlib.use`` (the global backend).
    """
    bad = []
    for m, tree in TREES.items():
        bad += [f"{m}: import pyplot" for t, _ in _imports(m) if t.startswith("matplotlib.pyplot")]
        bad += [
            f"{m}:{node.lineno} matplotlib.use"
            for node in ast.walk(tree)
            if isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "use"
            and isinstance(node.func.value, ast.Name)
            and node.func.value.id in {"matplotlib", "mpl"}
        ]
    assert bad == []
