"""The figure of every stiffness law against the safe brachistochrone (Section IV): stiffness,
speed and injury ratio on normalised time.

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
    """Stiffness (N m/rad), speed (rad/s) and ``sigma |qdot| / K`` of the optimum and each law.

    Time is normalised by each motion's own duration (``t / T``); the runs with the
    vision failed are dashed.
    """
    K = comparison.scenario.K_sigma
    sol = comparison.optimum
    fig = Figure(figsize=(7, 8))
    axes = fig.subplots(3, 1, sharex=True)
    s_opt = comparison.t_opt / comparison.T_opt
    axes[0].plot(
        s_opt, comparison.sigma_opt, "k", lw=2, label=f"optimum (T* = {comparison.T_opt:.3f} s)"
    )
    axes[1].plot(s_opt, np.asarray(sol.qdot), "k", lw=2)
    axes[2].plot(s_opt, comparison.sigma_opt * np.abs(np.asarray(sol.qdot)) / K, "k", lw=2)
    for name, run in comparison.runs.items():
        T = run.T if np.isfinite(run.T) else run.t[-1]
        keep = run.t <= T
        s = run.t[keep] / T
        style = "--" if "failed" in name else "-"
        axes[0].plot(s, run.sigma[keep], style, label=f"{name} (T/T* = {run.T_ratio:.2f})")
        axes[1].plot(s, run.qdot[keep], style)
        axes[2].plot(s, run.sigma[keep] * np.abs(run.qdot[keep]) / K, style)
    axes[2].axhline(1.0, color="r", lw=0.8)
    axes[0].set_ylabel("stiffness (N m/rad)")
    axes[1].set_ylabel("speed (rad/s)")
    axes[2].set_ylabel("injury ratio sigma|qdot|/K")
    axes[2].set_xlabel("normalised time t / T")
    axes[0].set_title(
        "Stiffness laws against the safe brachistochrone (one joint, linear injury bound)"
    )
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_comparison(comparison: Comparison, directory: str | Path) -> list[Path]:
    """Save :func:`comparison_figure` as ``compare_laws.png`` in ``directory`` (created if
    missing). Returns the paths written."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "compare_laws.png"
    comparison_figure(comparison).savefig(path, dpi=120)
    return [path]
