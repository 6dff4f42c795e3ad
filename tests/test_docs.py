"""The documentation builds without warnings (examples are executed by test_examples.py)."""

import subprocess
import sys

import pytest

pytest.importorskip("sphinx")
pytest.importorskip("sphinx_gallery")


def test_docs_build_without_warnings(tmp_path, pytestconfig):
    docs = pytestconfig.rootpath / "docs"
    res = subprocess.run(
        [
            sys.executable, "-m", "sphinx", "-b", "html", "-W", "--keep-going", "-q",
            "-D", "plot_gallery=0",
            "-d", str(tmp_path / "doctrees"),
            str(docs), str(tmp_path / "html"),
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr[-5000:]
