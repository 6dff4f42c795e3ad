"""The figure of one simulated point-to-point motion of the arm (``safe-brachistochrone
simulate --plot``): joint angles against the target, actuator torque and stiffness over time.

The figure is a :class:`matplotlib.figure.Figure` built without pyplot.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

if TYPE_CHECKING:
    from safe_brachistochrone.sim.trajectory import Trajectory


def trajectory_figure(traj: Trajectory, target: np.ndarray, joint_names: Sequence[str]) -> Figure:
    """``q`` (rad, the target dotted), torque (N m) and stiffness (N m/rad) of every joint."""
    fig = Figure(figsize=(8, 8))
    axes = fig.subplots(3, 1, sharex=True)
    for j, name in enumerate(joint_names):
        (line,) = axes[0].plot(traj.t, traj.q[:, j], label=name)
        axes[0].axhline(target[j], color=line.get_color(), linestyle=":", linewidth=1)
        axes[1].plot(traj.t, traj.tau[:, j], color=line.get_color())
        axes[2].plot(traj.t, traj.sigma[:, j], color=line.get_color())
    axes[0].set_ylabel("q (rad)")
    axes[0].legend(loc="best")
    axes[1].set_ylabel("actuator torque (N m)")
    axes[2].set_ylabel("stiffness (N m/rad)")
    axes[2].set_xlabel("t (s)")
    axes[0].set_title(f"point-to-point motion, {traj.joint_model} joints")
    fig.tight_layout()
    return fig


def plot_trajectory(
    traj: Trajectory, target: np.ndarray, joint_names: Sequence[str], path: str | Path
) -> Path:
    """Save :func:`trajectory_figure` to ``path``; return the path."""
    trajectory_figure(traj, target, joint_names).savefig(path, dpi=120)
    return Path(path)
