"""Where a C-force starts to fail: obstacle speed swept against ``Delta t`` (paper, Section V-2).

"The C-Obstacle can be avoided if its velocity is less than a threshold that
depends on the Delta t value." :func:`speed_threshold_sweep` runs a moving
scenario over a grid of obstacle speeds and frame periods, the obstacle
keeping its line of motion and its pose at ``t_ref`` (so every run meets the
point at the same place and time), and records which runs collide. The
threshold for one ``Delta t`` is the slowest swept speed that collides.

Between two frames the obstacle moves ``v Delta t`` unseen; if the static
C-force keeps the point at a clearance ``c`` and the point itself needs a time
``tau`` to respond, a collision needs roughly ``v (Delta t + tau) > c``, so the
threshold falls like ``v* = c / (Delta t + tau)``.
:attr:`SweepResult.fit_clearance` and :attr:`SweepResult.fit_lag` are the
least-squares ``c`` and ``tau`` of that law (a straight line in ``1 / v*``
against ``Delta t``). When the point's force or speed budget, not the frame
rate, is what fails, ``tau`` comes out large against the swept ``Delta t``.

The shipped ``sweep`` scenario (``models/scenes/sim2d/sweep.toml``) is the
``moving`` one with a stiffer static gain and a more mobile point, where the
frame rate is what sets the threshold.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.errors import InvalidInputError
from cforce.forces.method import Method
from cforce.progress import track
from cforce.sim2d.scenario import Scenario, load_scenario
from cforce.sim2d.simulation import simulate


@dataclass(frozen=True)
class SweepResult:
    """Collisions over obstacle speed and frame period.

    Attributes:
        scenario: scenario name.
        method: the C-force swept.
        speeds: obstacle speeds (rad/s), ``(n_v,)``, increasing.
        delta_ts: frame periods (s), ``(n_dt,)``, increasing.
        collided: ``(n_dt, n_v)``: whether the run collided.
        reached: ``(n_dt, n_v)``: whether the run reached the target.
        min_clearance: ``(n_dt, n_v)``: least signed clearance (rad).
        threshold: ``(n_dt,)``: slowest colliding speed (rad/s), NaN if none.
        fit_clearance: ``c`` (rad) of the fit ``threshold = c / (Delta t + tau)``.
        fit_lag: ``tau`` (s) of that fit (NaN with fewer than two thresholds).
    """

    scenario: str
    method: str
    speeds: NDArray[np.float64]
    delta_ts: NDArray[np.float64]
    collided: NDArray[np.bool_]
    reached: NDArray[np.bool_]
    min_clearance: NDArray[np.float64]
    threshold: NDArray[np.float64]
    fit_clearance: float
    fit_lag: float

    def to_dict(self) -> dict:
        """JSON-ready figures."""
        return {
            "scenario": self.scenario,
            "method": self.method,
            "speeds": self.speeds,
            "delta_ts": self.delta_ts,
            "collided": self.collided,
            "threshold": self.threshold,
            "fit_clearance": self.fit_clearance,
            "fit_lag": self.fit_lag,
        }


def speed_threshold_sweep(
    scenario: Scenario | str | Path = "sweep",
    speeds: ArrayLike | None = None,
    delta_ts: ArrayLike | None = None,
    method: Method | str = Method.STATIC,
    progress: bool = False,
) -> SweepResult:
    """Run ``scenario`` for every (``Delta t``, obstacle speed) pair with C-force ``method``.

    Args:
        scenario: a moving scenario (name, path or :class:`Scenario`).
        speeds: obstacle speeds (rad/s); default 0.1 to 2.4 in steps of 0.1.
        delta_ts: frame periods (s); default 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5
            (each at least the control period ``dt``).
        method: the C-force (static, cog, md, pd); another name raises InvalidInputError.
        progress: show a progress bar on standard error.
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    method = Method.parse(method)
    default_v = np.round(np.arange(1, 25) * 0.1, 10)
    default_dt = [0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5]
    v = np.sort(np.asarray(default_v if speeds is None else speeds, dtype=float).reshape(-1))
    dts = np.sort(np.asarray(default_dt if delta_ts is None else delta_ts, dtype=float).reshape(-1))
    if v.size == 0 or dts.size == 0 or np.any(v <= 0) or np.any(dts <= 0):
        raise InvalidInputError(
            f"speeds and delta_ts must be non-empty and positive, got {v}, {dts}"
        )
    shape = (dts.size, v.size)
    collided = np.zeros(shape, dtype=bool)
    reached = np.zeros(shape, dtype=bool)
    clearance = np.zeros(shape)
    pairs = [(i, j) for i in range(dts.size) for j in range(v.size)]
    if progress:
        pairs = track(pairs, f"sweep {method.value}", "run")
    for i, j in pairs:
        run = simulate(sc.with_obstacle_speed(v[j]).replace(delta_t=float(dts[i])), method)
        collided[i, j], reached[i, j], clearance[i, j] = (
            run.collided,
            run.reached,
            run.min_clearance,
        )
    threshold = np.array([v[row][0] if row.any() else np.nan for row in collided])
    c, tau = fit_threshold(dts, threshold)
    return SweepResult(
        sc.name, method.value, v, dts, collided, reached, clearance, threshold, c, tau
    )


def fit_threshold(
    delta_ts: NDArray[np.float64], threshold: NDArray[np.float64]
) -> tuple[float, float]:
    """Least-squares ``(c, tau)`` of ``1 / v* = (Delta t + tau) / c`` over the finite thresholds."""
    ok = np.isfinite(threshold)
    if np.count_nonzero(ok) < 2 or np.ptp(delta_ts[ok]) == 0:
        return float("nan"), float("nan")
    slope, intercept = np.polyfit(delta_ts[ok], 1.0 / threshold[ok], 1)
    if slope <= 0:  # the threshold does not fall with Delta t: no such law
        return float("nan"), float("nan")
    return float(1.0 / slope), float(intercept / slope)
