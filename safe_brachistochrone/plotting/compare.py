"""The figure of every stiffness law beside its own safe brachistochrone (Section IV):
stiffness, speed and injury ratio against time.

The figure is a :class:`matplotlib.figure.Figure` built without pyplot.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

if TYPE_CHECKING:
    from safe_brachistochrone.experiments.compare import Comparison


def comparison_figure(comparison: Comparison) -> Figure:
    """One row per law, each beside its own optimum: stiffness (N m/rad), speed (rad/s) and
    injury ratio ``sigma |qdot| / K`` against time (s).

    The law is solid (dashed: its run with the vision failed, in the same row), its own
    optimum black (the open-loop optimum through the same simulator), the ideal
    actuator's optimum over the whole range grey; each ``T*`` is named by its problem.
    Dotted verticals mark each run's settling time.
    """
    K = comparison.scenario.K_sigma
    names = [n for n in comparison.runs if not n.endswith("vision failed")]
    fig = Figure(figsize=(12, 2.4 * len(names) + 1.0))
    axes = fig.subplots(len(names), 3, sharex=True, squeeze=False)
    ideal = comparison.optima[comparison.ideal.label]
    for row, name in zip(axes, names, strict=True):
        own = comparison.own(name)
        _draw(row, ideal.run, K, "0.6", "-", f"T*({ideal.problem.label}) = {ideal.T:.3f} s")
        _draw(row, own.run, K, "k", "-", f"T*({own.problem.label}) = {own.T:.3f} s")
        run = comparison.runs[name]
        _draw(row, run, K, "C0", "-", f"{name}: T = {run.T:.3f} s, T/T* = {run.T_ratio:.2f}")
        failed = comparison.runs.get(f"{name} vision failed")
        if failed is not None:
            _draw(row, failed, K, "C3", "--", f"vision failed: T/T* = {failed.T_ratio:.2f}")
        row[0].set_ylabel(f"{name}\nstiffness (N m/rad)")
        row[1].set_ylabel("speed (rad/s)")
        row[2].set_ylabel("injury ratio")
        row[2].axhline(1.0, color="r", lw=0.8)
        row[1].legend(fontsize=6, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(
        "Each stiffness law beside its own optimum (same joint, bound, capacity, simulator, "
        f"clock: settling within {comparison.scenario.reach_tol} rad)"
    )
    fig.tight_layout()
    return fig


def _draw(row, run, K: float, colour: str, style: str, label: str) -> None:
    """One run on a row: stiffness, speed and injury ratio, its settling time dotted."""
    kw = dict(color=colour, ls=style, lw=1.2)
    row[0].plot(run.t, run.sigma, **kw)
    row[1].plot(run.t, run.qdot, label=label, **kw)
    row[2].plot(run.t, run.sigma * np.abs(run.qdot) / K, **kw)
    if np.isfinite(run.T):
        for ax in row:
            ax.axvline(run.T, color=colour, ls=":", lw=0.8)


def plot_comparison(comparison: Comparison, directory: str | Path) -> list[Path]:
    """Save :func:`comparison_figure` as ``compare_laws.png`` in ``directory`` (created if
    missing). Returns the paths written."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "compare_laws.png"
    comparison_figure(comparison).savefig(path, dpi=120)
    return [path]
