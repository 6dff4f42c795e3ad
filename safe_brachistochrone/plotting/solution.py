"""The figure of a safe-brachistochrone solution: link speed, stiffness and torque against time.

:func:`solution_figure` takes a :class:`safe_brachistochrone.ocp.Solution` (any object
with its ``t``, ``qdot``, ``sigma``, ``u``, ``T`` and ``status``) and builds a
:class:`matplotlib.figure.Figure`; :func:`plot_solution` saves it to a file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np
from matplotlib.figure import Figure


class _Motion(Protocol):
    T: float
    t: np.ndarray
    qdot: np.ndarray
    sigma: np.ndarray
    u: np.ndarray
    status: str


def solution_figure(sol: _Motion) -> Figure:
    """Speed (rad/s), stiffness (N m/rad) and torque (N m) of ``sol`` against time (s).

    One line per joint (labelled for several joints); the torque is drawn piecewise
    constant.
    """
    qdot, sigma, u = (np.atleast_2d(a) for a in (sol.qdot, sol.sigma, sol.u))
    fig = Figure(figsize=(7, 7))
    axes = fig.subplots(3, 1, sharex=True)
    for j in range(qdot.shape[0]):
        label = f"joint {j}" if qdot.shape[0] > 1 else None
        axes[0].plot(sol.t, qdot[j], label=label)
        axes[1].plot(sol.t, sigma[j], label=label)
        axes[2].step(sol.t[:-1], u[j], where="post", label=label)
    axes[0].set_ylabel("link speed (rad/s)")
    axes[1].set_ylabel("stiffness (N m/rad)")
    axes[2].set_ylabel("rotor torque (N m)")
    axes[2].set_xlabel("time (s)")
    axes[0].set_title(f"safe brachistochrone: T = {sol.T:.4f} s ({sol.status})")
    if qdot.shape[0] > 1:
        axes[0].legend()
    fig.tight_layout()
    return fig


def plot_solution(sol: _Motion, path: str | Path) -> Path:
    """Save :func:`solution_figure` of ``sol`` to ``path``; return the path."""
    solution_figure(sol).savefig(path)
    return Path(path)
