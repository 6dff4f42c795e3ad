"""The result of a safe-brachistochrone solve: trajectories, solver report, re-checked errors."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

import numpy as np


@dataclass
class Solution:
    """An optimal (or failed) safe-brachistochrone motion, SI units.

    Arrays have one row per joint for multi-joint problems (shape ``(n, N+1)``
    for node values, ``(n, N)`` for the piecewise-constant ``u``) and are
    1-D for one joint.

    Attributes:
        T: final time, s.
        t: node times, s (``N + 1``): ``k T / N`` for a solve from rest; a re-solve
            keeps the nodes of the previous solution still ahead, from 0.
        q, qdot: link angle (rad) and speed (rad/s) at the nodes.
        theta, theta_dot: rotor angle (rad) and speed (rad/s) at the nodes.
        sigma: joint stiffness at the nodes, N m/rad (linear in between).
        u: rotor torque on each interval, N m (piecewise constant).
        success: the solver reported convergence and the re-check passed its tolerances.
        status: the solver's return status.
        iterations: solver iterations.
        solve_time_s: wall time of the solver call, s.
        max_violation: the largest entry of ``violations``.
        violations: re-checked after the solve: ``dynamics`` (largest state defect
            between each node and a fine RK4 re-integration of its interval, in
            the state's units), ``bounds`` (torque, stiffness and stiffness-rate
            bounds, N m or N m/rad) and ``injury`` (excess of the speed over the
            fitted injury bound at nodes and on the fine re-integration, rad/s or
            m/s; for the linear rule in N m/s).
        solver: ``"ipopt"`` or ``"sqpmethod"``.
    """

    T: float
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    sigma: np.ndarray
    u: np.ndarray
    success: bool
    status: str
    iterations: int
    solve_time_s: float
    max_violation: float
    violations: dict[str, float] = field(default_factory=dict)
    solver: str = "ipopt"
    solver_data: dict | None = field(default=None, repr=False, compare=False)

    @property
    def N(self) -> int:
        """Number of intervals."""
        return len(self.t) - 1

    def state_at(self, k: int) -> dict:
        """The state at node ``k`` (``t``, ``q``, ``qdot``, ``theta``, ``theta_dot``, ``sigma``),
        as :meth:`SafeBrachistochrone.resolve` takes it."""
        out = {"t": float(self.t[k])}
        for key in ("q", "qdot", "theta", "theta_dot", "sigma"):
            out[key] = np.atleast_2d(getattr(self, key))[:, k].copy()
        return out

    def to_dict(self) -> dict:
        """A JSON-ready dictionary (arrays as lists; solver internals left out)."""
        out = {}
        for key, value in asdict(self).items():
            if key == "solver_data":
                continue
            out[key] = value.tolist() if isinstance(value, np.ndarray) else value
        return out

    def to_json(self, **kwargs) -> str:
        """The solution as a JSON document (non-finite numbers become ``null``)."""
        from cforce.cli.kit import to_jsonable

        return json.dumps(to_jsonable(self.to_dict()), allow_nan=False, **kwargs)

    def plot(self, path: str) -> None:
        """Save speed, stiffness and torque against time to ``path`` (matplotlib, Agg)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        qdot, sigma, u = (np.atleast_2d(a) for a in (self.qdot, self.sigma, self.u))
        fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
        for j in range(qdot.shape[0]):
            label = f"joint {j}" if qdot.shape[0] > 1 else None
            axes[0].plot(self.t, qdot[j], label=label)
            axes[1].plot(self.t, sigma[j], label=label)
            axes[2].step(self.t[:-1], u[j], where="post", label=label)
        axes[0].set_ylabel("link speed (rad/s)")
        axes[1].set_ylabel("stiffness (N m/rad)")
        axes[2].set_ylabel("rotor torque (N m)")
        axes[2].set_xlabel("time (s)")
        axes[0].set_title(f"safe brachistochrone: T = {self.T:.4f} s ({self.status})")
        if qdot.shape[0] > 1:
            axes[0].legend()
        fig.tight_layout()
        fig.savefig(path)
        plt.close(fig)
