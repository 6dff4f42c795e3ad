"""The figures of the simulated Table I: the paper's Fig. 9 (free steps) and Fig. 10 (clamped
collisions), Section VI-A.

Each figure is a :class:`matplotlib.figure.Figure` built without pyplot; :func:`plot_table1`
writes both to a folder.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from matplotlib.figure import Figure

if TYPE_CHECKING:
    from safe_brachistochrone.experiments.table_i import Table1Result


def free_motion_figure(result: Table1Result) -> Figure:
    """Base yaw (rad) against time (s) of every column's free step, with the reference."""
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    for name, col in result.columns.items():
        ax.plot(col.free.t, col.free.q[:, 0], label=f"{name} ({col.overshoot_pct:.1f} %)")
    ax.axhline(result.setup.q_ref[0], color="k", lw=0.8, ls="--", label="reference")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("base yaw (rad)")
    ax.set_title("Free motion step responses (cf. the paper's Fig. 9)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def clamped_collision_figure(result: Table1Result) -> Figure:
    """Contact force (N) and the pressing joint's stiffness (N m/rad) of every column against
    time after impact (s)."""
    fig = Figure(figsize=(7, 6))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    joint = result.setup.clamp_joint
    for name, col in result.columns.items():
        tr = col.clamped
        rel = tr.t - col.impact_time
        ax1.plot(
            rel,
            tr.contact_force[:, 0],
            label=f"{name}: {col.peak_force_N:.0f} N, {col.impulse_3s_Ns:.1f} N s",
        )
        ax2.plot(rel, tr.sigma[:, joint], label=name)
    ax1.set_ylabel("contact force (N)")
    ax1.set_title("Clamped collisions with the force sensor (cf. the paper's Fig. 10)")
    ax1.legend(fontsize=8, loc="upper right")
    ax2.set_ylabel("stiffness of the pressing joint (N m/rad)")
    ax2.set_xlabel("time after impact (s)")
    ax2.set_xlim(-0.15, result.setup.clamp_window)
    fig.tight_layout()
    return fig


def plot_table1(result: Table1Result, directory: str | Path) -> list[Path]:
    """Save Fig. 9 (``table1_free_motion.png``) and Fig. 10 (``table1_clamped_collision.png``)
    in ``directory`` (created if missing). Returns the paths written."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, figure in (
        ("table1_free_motion.png", free_motion_figure),
        ("table1_clamped_collision.png", clamped_collision_figure),
    ):
        paths.append(directory / name)
        figure(result).savefig(paths[-1], dpi=120)
    return paths
