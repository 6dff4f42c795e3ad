"""The fixed-stiffness certificate on a grid of times below the solve.

At fixed stiffness and fixed ``T`` the transcription is linear, and whether a motion of
final time ``T`` exists is a linear program (:func:`~.solve.lp_motion`). The set of
feasible ``T`` need not be an interval: on the issue's joint at ``N = 50``
(``VSAJoint(0.05, 0.05, 10.0, 200.0, 200.0)``, ``LinearSafety(K_sigma=60.0)``, 0 to 1 rad)
the LP finds motions at 3.719-3.73 s and at 3.77 s, none at 3.74-3.7625 s, and IPOPT
stopped at 3.76252 s; "no motion at ``(1 - margin) T``" alone certified it. So the
certificate asks the LP at every time of a geometric grid from the problem's proven
lower bound ``T_lower`` up to ``(1 - margin) T`` (:func:`grid_times`), and at the
fastest feasible grid time bisects down to the infeasible grid time below
(:func:`fastest_on_grid`).

What it proves: no motion exists at any of the grid's times. A feasible island of
``T`` narrower than the grid's spacing, lying between two grid times, could in principle
be missed; the spacing is stated in :attr:`~.solution.Solution.guard`.
"""

from __future__ import annotations

import math

import numpy as np

GRID_SPACING = 0.0025
"""Relative spacing of the certificate's grid: consecutive times differ by the factor
``1 + GRID_SPACING`` (0.25 %, below the 0.3 % width of the feasible island of the issue's
joint at ``N = 50``, and half the certificate's margin)."""

GRID_POINTS_MAX = 120
"""At most this many grid times: when ``(1 - margin) T / T_lower`` is larger than
``(1 + GRID_SPACING) ** (GRID_POINTS_MAX - 1)`` the spacing widens (and the guard says by
how much), so that the certificate's cost stays bounded."""

BISECT_TOL = 0.2 * GRID_SPACING
"""Relative width to which the bisection between an infeasible and a feasible grid time
narrows before the NLP is re-solved from the feasible motion (0.05 %)."""


def grid_times(T_lower: float, T_top: float) -> np.ndarray:
    """The geometric grid from ``T_lower`` to ``T_top`` (s), both included, with the
    spacing ``GRID_SPACING`` (widened to keep at most ``GRID_POINTS_MAX`` times); empty
    when ``T_top <= T_lower``."""
    if not T_top > T_lower > 0:
        return np.zeros(0)
    steps = math.ceil(math.log(T_top / T_lower) / math.log1p(GRID_SPACING))
    return np.geomspace(T_lower, T_top, min(max(steps, 1), GRID_POINTS_MAX - 1) + 1)


def spacing(grid: np.ndarray) -> float:
    """The relative spacing of a geometric grid (``GRID_SPACING`` or wider)."""
    return float(grid[1] / grid[0] - 1) if grid.size > 1 else 0.0


def fastest_on_grid(lp, grid: np.ndarray, known: dict):
    """The fastest grid time with a motion, bisected down toward the infeasible grid time
    below it (to :data:`BISECT_TOL`): ``(T, scaled motion)``, or ``None`` when no grid time
    has one. ``lp(T)`` is the motion of final time ``T`` or ``None``; ``known`` caches its
    answers (grid times proven infeasible in an earlier round are not asked again)."""

    def ask(T):
        if T not in known:
            known[T] = lp(T)
        return known[T]

    for i, T in enumerate(grid):
        z = ask(float(T))
        if z is None:
            continue
        lo, hi = float(grid[i - 1]) if i > 0 else None, float(T)
        while lo is not None and hi - lo > BISECT_TOL * hi:
            mid = 0.5 * (lo + hi)
            z_mid = ask(mid)
            if z_mid is None:
                lo = mid
            else:
                hi, z = mid, z_mid
        return hi, z
    return None


def certified_how(grid: np.ndarray, margin: float, T_lower: float) -> str:
    """What the grid certificate checked, for :attr:`~.solution.Solution.guard`."""
    if grid.size == 0:
        return (
            f"certified: within {100 * margin:g} % of the proven lower bound "
            f"T_lower = {T_lower:.6g} s"
        )
    return (
        f"certified (LP): no motion at this stiffness at any of {grid.size} times from "
        f"{grid[0]:.6g} to {grid[-1]:.6g} s (T_lower to {100 * margin:g} % below T; geometric, "
        f"spacing {100 * spacing(grid):.3g} %: a feasible island narrower than that could be "
        "missed)"
    )
