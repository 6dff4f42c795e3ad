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
import platform
import subprocess
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from cforce._version import __version__
from cforce.cli.kit import to_jsonable
from cforce.progress import Progress

#: The distributions whose versions a report records (pin is Pinocchio's wheel).
PROVENANCE_PACKAGES = ("pin", "coal", "casadi", "osqp", "numpy", "scipy", "matplotlib")


def _git_commit(folder: Path) -> str | None:
    """The checkout's commit (with ``+dirty`` if it has changes), ``None`` outside a checkout."""
    try:
        run = dict(cwd=folder, capture_output=True, text=True, timeout=10, check=True)
        commit = subprocess.run(["git", "rev-parse", "HEAD"], **run).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], **run)
    except (OSError, subprocess.SubprocessError):
        return None
    return commit + ("+dirty" if dirty.stdout.strip() else "") if commit else None


def provenance() -> dict[str, Any]:
    """What produced a report: package and dependency versions, Python, the git commit.

    ``package_version`` is the distribution's ``__version__``; ``versions``
    maps each of :data:`PROVENANCE_PACKAGES` to its installed version (``None``
    if absent); ``git_commit`` is the commit of the checkout the package runs
    from (``None`` for an installed wheel).
    """
    versions: dict[str, str | None] = {}
    for name in PROVENANCE_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "package_version": __version__,
        "git_commit": _git_commit(Path(__file__).resolve().parent),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "versions": versions,
    }


def provenance_lines(prov: dict[str, Any]) -> list[str]:
    """The report's provenance paragraph from :func:`provenance`'s dictionary."""
    deps = ", ".join(f"{k} {v or 'absent'}" for k, v in prov["versions"].items())
    commit = prov["git_commit"] or "not run from a git checkout"
    return [
        "## Provenance",
        "",
        f"safe-coexistence {prov['package_version']}, commit {commit}; Python {prov['python']} "
        f"on {prov['platform']}; {deps}.",
        "",
    ]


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


def render_report(sections: list[Section], quick: bool, prov: dict | None = None) -> str:
    """The Markdown text of ``report.md``: every section's text, figures and time, and the
    provenance (:func:`provenance`) when given."""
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
    if prov is not None:
        lines += provenance_lines(prov)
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
