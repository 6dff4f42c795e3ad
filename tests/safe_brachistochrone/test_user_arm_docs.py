"""The own-actuators example of the docs ("Your own robot") runs and prints what the page says."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from safe_brachistochrone.errors import ModelError
from safe_brachistochrone.hardware import load_arm_from_files

DOCS = Path(__file__).parents[2] / "docs"
PAGE = (DOCS / "robots.rst").read_text()


def _block(after: str, marker: str) -> str:
    """The indented block that follows the first line ending with ``marker`` after ``after``."""
    text = PAGE[PAGE.index(after) :]
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.rstrip().endswith(marker)) + 1
    body = []
    for line in lines[start:]:
        if line.strip() and not line.startswith("   "):
            break
        body.append(line)
    return textwrap.dedent("\n".join(body)).strip("\n")


def test_the_included_files_are_the_ones_the_example_loads() -> None:
    included = re.findall(r"\.\. literalinclude:: (\S+)", PAGE)
    assert included == ["user_arm/two_link.urdf", "user_arm/actuators.toml"]
    assert all((DOCS / path).is_file() for path in included)


def test_the_example_prints_what_the_page_shows(tmp_path) -> None:
    code = _block("Your own actuators", ".. code-block:: python")
    assert "load_arm_from_files" in code
    shown = _block("which prints", "::")
    res = subprocess.run(
        [sys.executable, "-c", code],
        cwd=DOCS,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "CFORCE_CACHE_DIR": str(tmp_path), "OMP_NUM_THREADS": "1"},
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.strip().splitlines() == shown.splitlines()


def test_a_joint_without_its_table_is_named(tmp_path) -> None:
    toml = (DOCS / "user_arm" / "actuators.toml").read_text()
    cut = tmp_path / "actuators.toml"
    cut.write_text(toml[: toml.index("[joints.elbow]")])
    with pytest.raises(ModelError, match=r"missing \['elbow'\]"):
        load_arm_from_files(DOCS / "user_arm" / "two_link.urdf", cut)
    bad = tmp_path / "bad.toml"
    bad.write_text(toml.replace("damping = 0.05                 #", "dampng = 0.05 #", 1))
    with pytest.raises(ModelError, match=r"joints.shoulder.*missing keys \['damping'\]"):
        load_arm_from_files(DOCS / "user_arm" / "two_link.urdf", bad)
