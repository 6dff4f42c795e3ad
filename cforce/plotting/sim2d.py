"""Figures of the 2-D C-space simulator (as the paper's Figs. 7 and 8) and of the speed sweep.

Each figure is a :class:`matplotlib.figure.Figure` built without pyplot and written to a
file; nothing is shown.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from cforce.sim2d.simulation import SimResult
from cforce.sim2d.sweep import SweepResult

_STYLES = {"static": "-", "cog": (0, (5, 1, 1, 1)), "md": "-.", "pd": "--"}
_COLOURS = {"static": "C0", "cog": "C2", "md": "C1", "pd": "C3"}


def _ellipse_xy(center, axes, angle, n: int = 120) -> np.ndarray:
    """``n`` points (rad) on the ellipse of semi-axes ``axes`` turned by ``angle`` (rad)."""
    s = np.linspace(0.0, 2.0 * np.pi, n)
    local = np.stack([axes[0] * np.cos(s), axes[1] * np.sin(s)], axis=1)
    c, sn = np.cos(angle), np.sin(angle)
    return local @ np.array([[c, sn], [-sn, c]]) + center


def _draw_obstacle(ax: Axes, first: SimResult) -> None:
    """The ellipse at every frame (dashed grey; once when static) and at the run's end."""
    ob = first.scenario.obstacle
    for x, y, a in first.frame_poses if ob.moving else first.frame_poses[:1]:
        xy = _ellipse_xy([x, y], ob.axes, a)
        ax.plot(xy[:, 0], xy[:, 1], color="0.55", lw=0.7, ls="--")
    c, a = ob.pose(float(first.t[-1]))
    xy = _ellipse_xy(c, ob.axes, a)
    ax.fill(xy[:, 0], xy[:, 1], color="0.85", zorder=0)
    ax.plot(xy[:, 0], xy[:, 1], color="0.3", lw=1.2)


def _draw_run(ax: Axes, axf: Axes, r: SimResult, arrows: int) -> None:
    """One run's path, its end, ``arrows`` C-force arrows along it, and ``|F_R|`` over time."""
    style = _STYLES.get(r.method, "-")
    colour = _COLOURS.get(r.method, None)
    end = "collided" if r.collided else ("reached" if r.reached else "time limit")
    ax.plot(r.q[:, 0], r.q[:, 1], ls=style, color=colour, lw=1.6, label=f"{r.method} ({end})")
    if r.collided:
        ax.plot(*r.q[-1], "x", color=colour, ms=9, mew=2)
    idx = np.linspace(0, len(r.t) - 1, min(arrows, len(r.t))).astype(int)
    F = r.force[idx]
    big = np.linalg.norm(F, axis=1) > 0
    if np.any(big):
        scale = 0.3 / max(float(np.max(np.linalg.norm(F, axis=1))), 1e-12)
        for (x, y), (fx, fy) in zip(r.q[idx][big], F[big] * scale, strict=True):
            ax.annotate(
                "",
                (x + fx, y + fy),
                (x, y),
                arrowprops={"arrowstyle": "->", "color": colour, "ls": "--", "lw": 0.8},
            )
    axf.plot(r.t, np.linalg.norm(r.force, axis=1), ls=style, color=colour, label=r.method)


def _decorate(ax: Axes, axf: Axes, first: SimResult) -> None:
    """Start, target, limits, labels, titles and legends of the runs' figure."""
    sc = first.scenario
    ax.plot(*sc.start, "ko", ms=6)
    ax.annotate("start", sc.start, textcoords="offset points", xytext=(5, -12))
    ax.plot(*sc.target, "k*", ms=10)
    ax.annotate("target", sc.target, textcoords="offset points", xytext=(5, 5))
    ax.set_xlim(sc.grid.lower[0], sc.grid.upper[0])
    ax.set_ylim(sc.grid.lower[1], sc.grid.upper[1])
    ax.set_aspect("equal")
    ax.set_xlabel("q1 (rad)")
    ax.set_ylabel("q2 (rad)")
    ax.set_title(
        f"scenario {sc.name}: obstacle at each update (dashed), Delta t = {sc.delta_t:g} s"
    )
    ax.legend(loc="lower right", fontsize=8)
    axf.set_xlabel("t (s)")
    axf.set_ylabel("|F_R| (rad/s^2)")
    axf.set_title("repulsive C-force")
    axf.legend(fontsize=8)


def runs_figure(results: Sequence[SimResult], arrows: int = 25) -> Figure:
    """The figure of one scenario's runs: C-space paths beside ``|F_R|`` (rad/s^2) over time.

    Left: the C-space with each run's path (line style per method, as the
    paper's Fig. 8), the ellipse at every frame update (thin dashed grey), at
    the end of the first run (solid), start and target, and ``arrows``
    C-force arrows along each path. Right: ``|F_R|`` over time per run.
    """
    fig = Figure(figsize=(12, 5.2))
    ax, axf = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.15, 1]})
    _draw_obstacle(ax, results[0])
    for r in results:
        _draw_run(ax, axf, r, arrows)
    _decorate(ax, axf, results[0])
    fig.tight_layout()
    return fig


def plot_runs(results: Sequence[SimResult], path: str | Path, arrows: int = 25) -> Path:
    """Save :func:`runs_figure` of ``results`` to ``path`` (PNG, PDF, SVG by its suffix)."""
    path = Path(path)
    runs_figure(results, arrows).savefig(path, dpi=110)
    return path


def sweep_figure(sweep: SweepResult) -> Figure:
    """Collision map of the speed sweep: collided/avoided per (Delta t, speed), the threshold."""
    fig = Figure(figsize=(6.5, 5.4))
    ax = fig.add_subplot()
    DT, V = np.meshgrid(sweep.delta_ts, sweep.speeds, indexing="ij")
    hit = sweep.collided
    ax.scatter(DT[~hit], V[~hit], marker="o", facecolors="none", edgecolors="C2", label="avoided")
    ax.scatter(DT[hit], V[hit], marker="x", color="C3", label="collided")
    ok = np.isfinite(sweep.threshold)
    ax.plot(
        sweep.delta_ts[ok], sweep.threshold[ok], "k-", lw=1.4, label="threshold (slowest collision)"
    )
    if np.isfinite(sweep.fit_clearance):
        dts = np.linspace(sweep.delta_ts.min(), sweep.delta_ts.max(), 100)
        ax.plot(
            dts,
            sweep.fit_clearance / (dts + sweep.fit_lag),
            "k:",
            lw=1,
            label=f"fit v = {sweep.fit_clearance:.3f} rad / (Delta t + {sweep.fit_lag:.3f} s)",
        )
    ax.set_xlabel("Delta t (s)")
    ax.set_ylabel("obstacle speed (rad/s)")
    ax.set_ylim(0, sweep.speeds.max() * 1.05)
    ax.set_title(f"{sweep.method} C-force, scenario {sweep.scenario}")
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    fig.tight_layout()
    return fig


def plot_sweep(sweep: SweepResult, path: str | Path) -> Path:
    """Save :func:`sweep_figure` of ``sweep`` to ``path``."""
    path = Path(path)
    sweep_figure(sweep).savefig(path, dpi=110)
    return path
