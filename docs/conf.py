"""Sphinx configuration: API reference from docstrings, and a gallery of executed examples."""

from __future__ import annotations

import os
import re
import shutil
import sys
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

# The gallery's scraper is pickled with the configuration: it must be importable.
sys.path.insert(0, str(Path(__file__).parent))
from gallery_scraper import SavedFigureScraper  # noqa: E402
from sphinx.ext import autosummary  # noqa: E402

# autosummary never deletes the page of a module that was renamed or removed,
# and a stale page warns ("document isn't included in any toctree"): start
# every build from freshly generated API pages.
shutil.rmtree(Path(__file__).parent / "gen_modules", ignore_errors=True)


def _remove_stale_gallery_pages(docs: Path) -> None:
    """Delete what sphinx-gallery wrote for an example that no longer exists.

    sphinx-gallery keeps every page it once generated in ``auto_examples``;
    the page of a removed or renamed example then warns ("document isn't
    included in any toctree").
    """
    gallery = docs / "auto_examples"
    current = {p.stem for p in (docs / "examples").glob("plot_*.py")}
    stale = {p.stem for p in gallery.glob("plot_*.rst")} - current
    for stem in stale:
        figure = re.compile(rf"^sphx_glr_{re.escape(stem)}_(\d+|thumb)\.")
        for path in gallery.rglob("*"):
            if path.is_file() and (path.name.startswith(stem + ".") or figure.match(path.name)):
                path.unlink()


_remove_stale_gallery_pages(Path(__file__).parent)

project = "safe-coexistence"
author = "The safe-coexistence developers"
copyright = "2026, the safe-coexistence developers"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "sphinx_gallery.gen_gallery",
]

autosummary_generate = True
templates_path = ["_templates"]  # the module page leaves cli and benchmarks out


def _whole_first_paragraph(doc, settings) -> str:
    """A summary for autosummary's tables: the docstring's whole first paragraph.

    autosummary's own takes the first sentence, which it finds at the first
    period followed by a space: "(paper, Sec. VI-B/C)" would end at "Sec.".
    """
    stanza: list[str] = []
    for line in doc:
        if line.strip():
            stanza.append(line.strip())
        elif stanza:
            break
    return " ".join(stanza)


autosummary.extract_summary = _whole_first_paragraph
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
autodoc_typehints = "description"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
nitpicky = False

sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "image_scrapers": (SavedFigureScraper(),),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
}

exclude_patterns = ["_build", "examples/*", "gen_modules/*.__main__.rst", "auto_examples/*.ipynb", "auto_examples/*.py", "auto_examples/*.zip"]
html_theme = "alabaster"

# A few short names stand in more than one room (``Method`` of the 2-D
# simulator and of the closed loop, the errors that safe_brachistochrone.errors
# re-exports from cforce.errors); a docstring's bare "Raises: ModelError" or a
# field typed ``Method`` is then ambiguous to Sphinx's resolver, which picks one
# and warns. Silence only that ambiguity.
suppress_warnings = ["ref.python"]


def _skip_namedtuple_fields(app, what, name, obj, skip, options):
    """Leave out a NamedTuple's generated field properties ("Alias for field number N").

    The class docstring's ``Attributes:`` section already describes each
    field; autodoc documenting the property too gives a duplicate object
    description.
    """
    doc = getattr(obj, "__doc__", None) or ""
    if what == "class" and doc.startswith("Alias for field number"):
        return True
    return None


def setup(app):
    app.connect("autodoc-skip-member", _skip_namedtuple_fields)
