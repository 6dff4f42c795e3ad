"""Figures of a closed-loop run, after the paper's Fig. 11 and Fig. 12.

* :func:`plot_cspace` (Fig. 11): the configuration trajectory in the 3-D
  C-space, the C-obstacle cells seen at the moment of closest approach, and
  the repulsive C-force along the way (dashed arrows).
* :func:`plot_workspace` (Fig. 12): superimposed frames of the arm and the
  person's arm in the workspace, top and side views, the hand moving in and
  the arm reaching its target around it.
* :func:`plot_timeline`: distance, force, stiffness and perception health against time.

Each ``*_figure`` function builds a :class:`matplotlib.figure.Figure` (no
pyplot, no global backend); each ``plot_*`` saves it as a PNG and returns its path.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
import pinocchio as pin
from matplotlib.figure import Figure

from safe_brachistochrone.hardware.arm import load_arm

#: ISO/TS 15066 transient contact limit for the hand, N (2 x 140 N), drawn on the force axes.
HAND_LIMIT_N = 280.0
#: The shipped arm's joint names, for the legends of a three-joint run.
JOINT_LABELS = ("yaw", "shoulder", "elbow")


def _save(fig: Figure, path) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path


def joint_labels(n: int) -> tuple[str, ...]:
    """Legend names of ``n`` joints: the shipped arm's three, else ``q1`` to ``qn``."""
    return JOINT_LABELS if n == len(JOINT_LABELS) else tuple(f"q{j + 1}" for j in range(n))


def cspace_figure(result, arrows: int = 25) -> Figure:
    """Fig. 11: the C-space trajectory, the C-obstacle at closest approach and the C-forces."""
    fig = Figure(figsize=(10, 6.5))
    ax = fig.add_subplot(projection="3d")
    k_close = int(np.argmin(result.distance)) if result.distance.size else 0
    t_close = float(result.t[k_close]) if result.t.size else 0.0
    occ = result.occupied_at(t_close)
    q = result.q
    if occ is not None and occ.any():
        grid = result.grid
        centres = grid.lower + (np.argwhere(occ) + 0.5) * grid.cell_size
        near = np.linalg.norm(centres - q[k_close], axis=1)
        cells = ax.scatter(
            *centres.T, s=6, c=near, cmap="autumn", alpha=0.35,
            label=f"C-obstacle at t = {t_close:.2f} s",
        )  # fmt: skip
        fig.colorbar(cells, ax=ax, shrink=0.55, pad=0.02, location="left").set_label(
            "C-obstacle cell: distance from q at closest approach (rad)"
        )
    path = ax.scatter(*q[:: max(1, q.shape[0] // 600)].T, c=result.t[:: max(1, q.shape[0] // 600)],
                      cmap="viridis", s=3)  # fmt: skip
    fig.colorbar(path, ax=ax, shrink=0.55, pad=0.08).set_label("trajectory: time t (s)")
    ax.plot(*q.T, "k-", lw=0.6, alpha=0.5, label="configuration trajectory")
    ax.scatter(*q[0], c="tab:blue", s=40, marker="o", label="start")
    ax.scatter(*result.q_target, c="tab:green", s=60, marker="*", label="target")
    ax.scatter(*q[k_close], c="tab:orange", s=30, marker="x", label="closest approach")
    F = result.F_R
    active = np.flatnonzero(np.linalg.norm(F, axis=1) > 1e-9)
    if active.size:
        pick = active[:: max(1, active.size // arrows)]
        scale = 0.3 / max(float(np.max(np.linalg.norm(F[pick], axis=1))), 1e-9)
        U = F[pick] * scale
        ax.quiver(
            *q[pick].T,
            *U.T,
            color="tab:purple",
            linestyle="dashed",
            lw=0.8,
            label="C-force F_R (scaled)",
        )
    ax.set_xlabel("q1 base yaw (rad)")
    ax.set_ylabel("q2 shoulder (rad)")
    ax.set_zlabel("q3 elbow (rad)")
    ax.set_title(f"{result.method} C-force, {result.law} law: {result.outcome}")
    fig.legend(*ax.get_legend_handles_labels(), fontsize=7, loc="lower center", ncols=3)
    return fig


def plot_cspace(result, path, arrows: int = 25) -> Path:
    """Save :func:`cspace_figure` of ``result`` as a PNG at ``path``; return the path."""
    return _save(cspace_figure(result, arrows), path)


def _arm_points(arm, q: np.ndarray) -> np.ndarray:
    """Base, shoulder, elbow and tool positions (m) of ``arm`` at ``q`` (rad)."""
    model, data = arm.model, arm.model.createData()
    pin.framesForwardKinematics(model, data, q)
    tool = data.oMf[model.getFrameId("tool")].translation
    return np.array(
        [data.oMi[1].translation, data.oMi[2].translation, data.oMi[3].translation, tool]
    )


def workspace_figure(result, frames: int = 8) -> Figure:
    """Fig. 12: superimposed frames of the arm and the person, top view and side view."""
    arm = load_arm()
    human = result.intrusion.human()
    times = np.linspace(0.0, float(result.t[-1]), frames)
    fig = Figure(figsize=(11, 5))
    axes = fig.subplots(1, 2)
    cmap = matplotlib.colormaps["viridis"]
    tool = np.array(
        [_arm_points(arm, q)[-1] for q in result.q[:: max(1, result.q.shape[0] // 400)]]
    )
    for ax, (i, j, label) in zip(
        axes, ((0, 1, "top view (x, y)"), (0, 2, "side view (x, z)")), strict=True
    ):
        for n, t in enumerate(times):
            k = min(int(np.searchsorted(result.t, t)), result.t.size - 1)
            colour = cmap(n / max(frames - 1, 1))
            pts = _arm_points(arm, result.q[k])
            ax.plot(pts[:, i], pts[:, j], "-o", color=colour, lw=3, ms=3, alpha=0.8)
            person = human.points(t)
            ax.plot(person[:, i], person[:, j], "--", color=colour, lw=2, alpha=0.8)
            ax.plot(person[-1, i], person[-1, j], "s", color=colour, ms=5)
        ax.plot(tool[:, i], tool[:, j], "k:", lw=1, label="arm tool path")
        ax.set_title(label)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)" if j == 1 else "z (m)")
    axes[0].plot([], [], "-", color="grey", lw=3, label="arm (solid)")
    axes[0].plot([], [], "--", color="grey", lw=2, label="person's arm, hand square (dashed)")
    axes[0].legend(fontsize=7)
    fig.suptitle(
        f"hand at {result.intrusion.speed:.2f} m/s; {result.outcome}, min distance "
        f"{1000 * result.min_distance:.0f} mm; frames at "
        f"{', '.join(f'{t:.1f}' for t in times)} s (dark to light)",
        fontsize=9,
    )
    fig.tight_layout()
    return fig


def plot_workspace(result, path, frames: int = 8) -> Path:
    """Save :func:`workspace_figure` of ``result`` as a PNG at ``path``; return the path."""
    return _save(workspace_figure(result, frames), path)


def timeline_figure(result) -> Figure:
    """True distance, contact force, ``|F_R|``, stiffness and the perception alarm against time."""
    fig = Figure(figsize=(9, 8))
    axes = fig.subplots(4, 1, sharex=True)
    t = result.t
    axes[0].plot(t, 1000 * result.distance, "k-")
    axes[0].axhline(0, color="r", lw=0.8)
    axes[0].set_ylabel("true distance (mm)")
    axes[1].plot(t, result.contact_force.max(axis=1), "r-")
    axes[1].axhline(HAND_LIMIT_N, color="r", ls="--", lw=0.8, label="ISO/TS 15066 hand (280 N)")
    axes[1].set_ylabel("contact force (N)")
    axes[2].plot(t, np.linalg.norm(result.F_R, axis=1), "tab:purple")
    axes[2].set_ylabel("|F_R| (N m)")
    for j, name in enumerate(joint_labels(result.sigma.shape[1])):
        axes[3].plot(t, result.sigma[:, j], label=name)
    axes[3].set_ylabel("stiffness (N m/rad)")
    intrusion = result.intrusion
    fb = np.asarray(result.fallback, dtype=bool)
    for ax in axes:
        ax.axvspan(
            max(intrusion.t_arrive, 0.0), min(intrusion.t_leave, float(t[-1])), color="tab:blue",
            alpha=0.1, label="person's hand holding at its target",
        )  # fmt: skip
        if fb.any():
            ax.fill_between(
                t, 0, 1, where=fb, transform=ax.get_xaxis_transform(), color="orange", alpha=0.25,
                label="fallback acting",
            )  # fmt: skip
    acted = (
        f"fallback acting {float(np.mean(fb)) * 100:.0f} % of the run"
        if fb.any()
        else ("no fallback in this run")
    )
    axes[0].legend(fontsize=7, loc="lower left", bbox_to_anchor=(0.0, 1.02), ncols=2)
    axes[1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[3].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[-1].set_xlabel(f"t (s); shaded blue: the hand holding; orange: {acted}")
    fig.tight_layout()
    return fig


def plot_timeline(result, path) -> Path:
    """Save :func:`timeline_figure` of ``result`` as a PNG at ``path``; return the path."""
    return _save(timeline_figure(result), path)
