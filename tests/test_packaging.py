"""The distribution's metadata: one version for both packages and both commands, the
licence its metadata names, and no citation of a document the project does not ship."""

from __future__ import annotations

import importlib.metadata
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import cforce
import safe_brachistochrone
from cforce.cli import main as cforce_main
from safe_brachistochrone.cli import main as brachistochrone_main

ROOT = Path(__file__).parents[1]
SKIP_DIRS = {".git", ".venv", "build", "dist", "_build", "auto_examples", "__pycache__"}


def test_both_packages_report_the_distributions_version():
    assert cforce.__version__ == importlib.metadata.version("safe-coexistence")
    assert safe_brachistochrone.__version__ == cforce.__version__
    assert re.fullmatch(r"\d+\.\d+\.\d+.*", cforce.__version__), cforce.__version__


@pytest.mark.parametrize(
    ("prog", "main"),
    [("cforce", cforce_main), ("safe-brachistochrone", brachistochrone_main)],
)
def test_version_option_prints_the_version(prog, main, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"{prog} {cforce.__version__}"


def test_version_option_of_the_module_entry_point():
    out = subprocess.run(
        [sys.executable, "-m", "safe_brachistochrone", "--version"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert out.strip() == f"safe-brachistochrone {cforce.__version__}"


def test_licence_file_is_the_one_the_metadata_names():
    text = (ROOT / "LICENSE").read_text()
    assert importlib.metadata.metadata("safe-coexistence")["License-Expression"] == "BSD-3-Clause"
    assert text.startswith("BSD 3-Clause License")
    assert "the safe-coexistence authors" in text
    assert "Neither the name of the copyright holder" in text  # the third clause


def _project_files():
    for folder, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in SKIP_DIRS and not d.endswith(".egg-info")]
        yield from (Path(folder) / f for f in files)


def test_no_file_cites_a_document_the_project_does_not_ship():
    # The project's facts are stated with their original sources in docs/sources.rst;
    # a citation of a working note outside the repository would point nowhere.
    pattern = re.compile("REFERENCE" + r"\.md")  # split, so this file does not match itself
    hits = []
    for path in _project_files():
        try:
            text = path.read_text()
        except (UnicodeDecodeError, OSError):
            continue
        hits += [
            f"{path.relative_to(ROOT)}:{n}"
            for n, line in enumerate(text.splitlines(), 1)
            if pattern.search(line)
        ]
    assert hits == []
