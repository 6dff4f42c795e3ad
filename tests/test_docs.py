"""The documentation builds without warnings (examples are executed by test_examples.py)."""

import re
import subprocess
import sys

import pytest

pytest.importorskip("sphinx")
pytest.importorskip("sphinx_gallery")


def test_docs_build_without_warnings(tmp_path, pytestconfig):
    docs = pytestconfig.rootpath / "docs"
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "sphinx",
            "-b",
            "html",
            "-W",
            "--keep-going",
            "-q",
            "-D",
            "plot_gallery=0",
            "-d",
            str(tmp_path / "doctrees"),
            str(docs),
            str(tmp_path / "html"),
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr[-5000:]
    # The API reference is the public API: no command-line or benchmark module has a page.
    api = sorted(p.stem for p in (tmp_path / "html" / "gen_modules").glob("*.html"))
    assert "cforce.cobstacle" in api and "safe_brachistochrone.viewer" in api
    internal = [m for m in api if {"cli", "benchmarks", "__main__"} & set(m.split("."))]
    assert internal == []
    # Whole summaries: autosummary's first sentence would end at "Sec.".
    page = (tmp_path / "html" / "gen_modules" / "safe_brachistochrone.closed_loop.html").read_text()
    assert "(paper, Sec. VI-B/C)" in page
    # Sphinx is not nitpicky here: an unresolved :func: or :class: renders as
    # plain code without a link. On the paper-to-code pages every one must link.
    html = tmp_path / "html"
    pages = [html / "paper.html", *sorted(html.glob("section*.html"))]
    assert len(pages) >= 6
    for page in pages:
        text = page.read_text()
        total = text.count('<code class="xref py')
        linked = len(re.findall(r'<a class="reference internal"[^>]*><code class="xref py', text))
        unlinked = re.findall(r'(?<!">)<code class="xref py[^>]*><span class="pre">([^<]*)', text)
        assert linked == total, f"{page.name}: unresolved references {unlinked}"
