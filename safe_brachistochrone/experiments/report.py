"""The pieces of the reproduction report (``report.md``): a section, a Markdown table, the
whole text, and the running of the parts so that none is lost.
:mod:`safe_brachistochrone.experiments.reproduce` fills them.

:func:`run_parts` saves each finished part to ``parts/KEY.json`` in the output
folder as it finishes, records a part that raises with its error and goes on,
stops at a keyboard interrupt keeping the finished parts, and with
``resume=True`` reuses the saved parts of the same settings instead of running
them again.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cforce.cli.kit import to_jsonable
from cforce.progress import Progress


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


def save_section(path: Path, section: Section, quick: bool) -> None:
    """Write a finished part to ``path`` (JSON), tagged with the settings it ran with."""
    data = asdict(section) | {"figures": [str(p) for p in section.figures], "quick": quick}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(to_jsonable(data), allow_nan=False))


def load_section(path: Path, quick: bool) -> Section | None:
    """The part saved at ``path``, or ``None`` if there is none of these settings."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.pop("quick", None) != quick:
        return None
    try:
        section = Section(**data)
    except TypeError:
        return None
    section.figures = [Path(p) for p in section.figures]
    return section


@dataclass
class PartsOutcome:
    """The parts that finished (in order), the errors of those that raised, by key, and
    whether a keyboard interrupt stopped the run."""

    sections: list[Section]
    failures: dict[str, str]
    interrupted: bool


def run_parts(
    runners: dict[str, Callable[[], Section]],
    keys: list[str],
    out: Path,
    quick: bool,
    resume: bool = False,
    bar: Progress | None = None,
) -> PartsOutcome:
    """Run the parts ``keys`` of ``runners``; see the module's description of what is kept.

    ``bar`` (a :class:`cforce.progress.Progress` of ``len(keys)`` parts) is told when each
    part starts and when it ends, with its time."""
    outcome = PartsOutcome([], {}, False)
    for k, key in enumerate(keys, 1):
        saved = out / "parts" / f"{key}.json"
        section = load_section(saved, quick) if resume else None
        if section is not None and bar is not None:
            bar.update(what=f"{key} reused from {saved}")
        if section is None:
            if bar is not None:
                bar.note(f"reproduce: part {k}/{len(keys)}, {key}, started")
            start = time.perf_counter()
            try:
                section = runners[key]()
            except KeyboardInterrupt:
                outcome.interrupted = True
                break
            except Exception as exc:  # a failed part is reported; the others still run
                outcome.failures[key] = f"{type(exc).__name__}: {exc}"
                continue
            section.seconds = time.perf_counter() - start
            save_section(saved, section, quick)
            if bar is not None:
                bar.update(what=f"{key} done in {section.seconds:.1f} s")
        outcome.sections.append(section)
    return outcome
