"""The pieces of the reproduction report (``report.md``): a section, a Markdown table, the
whole text. :mod:`safe_brachistochrone.experiments.reproduce` fills them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class Section:
    """One part of the report: its numbers, figures and Markdown text."""

    key: str
    title: str
    results: dict[str, Any] = field(default_factory=dict)
    figures: list[Path] = field(default_factory=list)
    text: list[str] = field(default_factory=list)
    seconds: float = 0.0


def markdown_table(header: list[str], rows: list[list[Any]]) -> list[str]:
    """A Markdown table: ``header`` and ``rows``; floats to 4 significant digits, ``-`` for
    None and non-finite values."""

    def fmt(v: Any) -> str:
        if isinstance(v, float | np.floating):
            return "-" if not np.isfinite(v) else f"{v:.4g}"
        return "-" if v is None else str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return lines


def replay_lines(files: dict[str, Any]) -> list[str]:
    """The report's lines on a 3-D replay, from what
    :func:`safe_brachistochrone.viewer.html.write_replay_files` wrote."""
    if not files["written"]:
        return [f"(No 3-D replay page: {files['reason']}.)", ""]
    page = files["html"]
    return [
        f"3-D replay of this run: [{page}]({page}) (opens offline in a browser; `{page}#t=1.5` "
        f"at 1.5 s; `safe-brachistochrone replay {files['npz']} --html FILE` writes it again), "
        f"{files['bytes'] / 1e6:.1f} MB written in {files['seconds']:.1f} s.",
        "",
    ]


def render_report(sections: list[Section], quick: bool) -> str:
    """The Markdown text of ``report.md``: every section's text, figures and time."""
    lines = [
        "# Reproduction of Schiavi, Flacco and Bicchi (ICRA 2009)",
        "",
        "Integration of active and passive compliance control for safe human-robot "
        "coexistence, reproduced in simulation by `safe-brachistochrone reproduce`"
        + (" (quick settings: smaller grids and horizons)." if quick else "."),
        "Numbers are in `results.json` beside this file.",
        "",
    ]
    for k, s in enumerate(sections, 1):
        lines += [f"## {k}. {s.title}", ""]
        lines += s.text
        lines.append("")
        for fig in s.figures:
            lines += [f"![{fig.stem}]({fig.name})", ""]
        lines += [f"_Computed in {s.seconds:.1f} s._", ""]
    return "\n".join(lines)
