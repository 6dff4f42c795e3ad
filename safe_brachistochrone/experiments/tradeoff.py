"""The safety-performance trade-off: optimal time ``T*`` against the injury bound.

Each point is an independent safe-brachistochrone solve, so the sweep runs
through any :class:`concurrent.futures.Executor` (a process pool by default;
``dask.distributed.Client(...).get_executor()`` works the same). The work
items are picklable: a top-level function and frozen dataclasses. The curve is drawn by
:func:`safe_brachistochrone.plotting.tradeoff.plot_tradeoff`.
"""

from __future__ import annotations

import concurrent.futures
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from cforce.progress import track
from safe_brachistochrone.errors import InfeasibleProblem, InvalidInputError
from safe_brachistochrone.hardware.vsa import VSAJoint
from safe_brachistochrone.injury.safety import Safety
from safe_brachistochrone.ocp.problem import SafeBrachistochrone

# Kept importable from here only for ``safe_brachistochrone/__init__.py`` (which imports it
# from this module): the figure lives in safe_brachistochrone.plotting.tradeoff.


@dataclass(frozen=True)
class TradeoffPoint:
    """One point of the curve: the bound's value, the optimal time and the solve report."""

    bound: float
    T: float
    success: bool
    status: str
    solve_time_s: float
    max_violation: float
    sigma_peak_speed: float
    """Stiffness at the speed peak, N m/rad (nan when infeasible)."""


@dataclass(frozen=True)
class _Task:
    joint: VSAJoint
    safety: Safety
    bound: float
    q0: float
    qf: float
    N: int


def _solve_point(task: _Task) -> TradeoffPoint:
    """Solve one point of the curve; an infeasible bound gives ``T = inf``."""
    try:
        sol = SafeBrachistochrone(task.joint, task.safety, task.q0, task.qf, task.N).solve()
    except InfeasibleProblem as exc:
        return TradeoffPoint(
            task.bound, math.inf, False, f"infeasible: {exc}", 0.0, math.nan, math.nan
        )
    peak = int(np.argmax(np.abs(sol.qdot)))
    return TradeoffPoint(
        task.bound,
        sol.T,
        sol.success,
        sol.status,
        sol.solve_time_s,
        sol.max_violation,
        float(sol.sigma[peak]),
    )


def tradeoff_curve(
    joint: VSAJoint,
    safety_factory: Callable[[float], Safety],
    bounds: Sequence[float],
    executor: concurrent.futures.Executor | None = None,
    q0: float = 0.0,
    qf: float = 1.0,
    N: int = 60,
    progress: bool = False,
) -> list[TradeoffPoint]:
    """``T*`` for each injury bound value (e.g. ``K`` of the linear rule, ``HIC_max``), in order.

    ``safety_factory(bound)`` builds the :class:`Safety`; it is called here, so it
    may be a lambda: only its results (dataclasses) travel to the workers. With
    ``executor=None`` a :class:`~concurrent.futures.ProcessPoolExecutor` is
    created and shut down; a given executor is left running. ``progress``
    reports the solved bounds on standard error (:mod:`cforce.progress`).
    """
    values = [float(b) for b in bounds]
    if not values or not all(math.isfinite(b) and b > 0 for b in values):
        raise InvalidInputError(
            f"bounds must be a non-empty list of positive numbers, got {bounds!r}"
        )
    tasks = [_Task(joint, safety_factory(b), b, float(q0), float(qf), int(N)) for b in values]
    if executor is None:
        with concurrent.futures.ProcessPoolExecutor() as pool:
            return _collect(pool, tasks, progress)
    return _collect(executor, tasks, progress)


def _collect(executor: concurrent.futures.Executor, tasks: list, progress: bool) -> list:
    """The solved points of ``tasks``, in order, reported as they come in."""
    return list(track(executor.map(_solve_point, tasks), "trade-off", "bound",
                      enabled=progress, total=len(tasks)))  # fmt: skip
