"""The sphinx-gallery scraper of the documentation's examples (imported by ``conf.py``)."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

from sphinx_gallery.scrapers import figure_rst


class SavedFigureScraper:
    """Show in the gallery the PNG files an example writes in its working directory.

    Every example saves its figures with ``savefig`` (``tests/test_examples.py``
    requires it), several of them through library functions that close the
    figure afterwards, which matplotlib's scraper would never see. This
    scraper instead collects, after each code block, the PNG files written in
    the example's directory since the last look (sphinx-gallery runs an
    example there), and copies them into the gallery.
    """

    def __init__(self) -> None:
        self.started = time.time()
        self.seen: dict[str, float] = {}

    # Stable identity, so that Sphinx does not see a changed configuration and
    # rebuild everything on every run.
    def __repr__(self) -> str:
        return "SavedFigureScraper"

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self)

    def __hash__(self) -> int:
        return hash(type(self).__name__)

    def __call__(self, block, block_vars, gallery_conf):
        folder = Path(block_vars["src_file"]).parent
        images = []
        for png in sorted(folder.glob("*.png"), key=lambda p: p.stat().st_mtime):
            mtime = png.stat().st_mtime
            if mtime >= self.started and mtime > self.seen.get(str(png), 0.0):
                self.seen[str(png)] = mtime
                target = next(block_vars["image_path_iterator"])
                shutil.copyfile(png, target)
                images.append(target)
        return figure_rst(images, gallery_conf["src_dir"])
