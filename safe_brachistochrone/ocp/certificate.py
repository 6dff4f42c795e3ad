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

What it proves: no motion exists at any of the grid's times (a time whose LP no method
decides is replaced by one slightly later, :data:`UNDECIDED_SHIFTS`). A feasible island of
``T`` narrower than the grid's spacing, lying between two grid times, could in principle
be missed; the spacing is stated in :attr:`~.solution.Solution.guard`.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from safe_brachistochrone.errors import InfeasibleProblem, SolverError
from safe_brachistochrone.ocp.modes import StartKind
from safe_brachistochrone.ocp.recheck import CHECK_TOLERANCES, describe_failure, extract_solution
from safe_brachistochrone.ocp.solution import Solution, WarmStart
from safe_brachistochrone.ocp.transcription import collapsed_count

GRID_SPACING = 0.0025
"""Relative spacing of the certificate's grid: consecutive times differ by the factor
``1 + GRID_SPACING`` (0.25 %, below the 0.3 % width of the feasible island of the issue's
joint at ``N = 50``, and half the certificate's margin)."""

GRID_POINTS_MAX = 120
"""At most this many grid times: when ``(1 - margin) T / T_lower`` is larger than
``(1 + GRID_SPACING) ** (GRID_POINTS_MAX - 1)`` the spacing widens (and the guard says by
how much), so that the certificate's cost stays bounded."""

BISECT_TOL = 1e-6
"""Relative width to which the bisection between an infeasible and a feasible grid time
narrows (about 11 LPs from the grid's spacing): the LP motion returned is then within
1e-6 of the fastest time of its island, as close as two IPOPT runs to one optimum
(``tests/safe_brachistochrone/test_certificate_lp.py``, ``SAME_T``)."""

UNDECIDED_STEP = 0.1 * GRID_SPACING
"""How much later (relative) an undecided LP is asked again (:data:`UNDECIDED_SHIFTS`)."""


def grid_times(T_lower: float, T_top: float) -> np.ndarray:
    """The geometric grid ``T_lower (1 + s) ** k`` (s), ``k = 0, 1, ...``, up to ``T_top``,
    and ``T_top`` itself; ``s = GRID_SPACING``, widened to keep at most
    ``GRID_POINTS_MAX`` times. Anchored at ``T_lower``, so the grids of two rounds share
    their times (and the LP's answers). Empty when ``T_top <= T_lower``."""
    if not T_top > T_lower > 0:
        return np.zeros(0)
    ratio = max(math.log1p(GRID_SPACING), math.log(T_top / T_lower) / (GRID_POINTS_MAX - 1))
    steps = math.floor(math.log(T_top / T_lower) / ratio * (1 + 1e-12))
    grid = T_lower * np.exp(ratio * np.arange(steps + 1))
    return grid if grid[-1] >= T_top * (1 - 1e-12) else np.append(grid, T_top)


def spacing(grid: np.ndarray) -> float:
    """The largest relative spacing of the grid (``GRID_SPACING`` or wider)."""
    return float(np.max(grid[1:] / grid[:-1]) - 1) if grid.size > 1 else 0.0


UNDECIDED_SHIFTS = 3
"""An LP that no method decides (HiGHS's status 4, met on the issue's joint at ``N = 50``
at ``omega h = 0.9995 * 2 pi``, where the rotor-link mode is nearly invisible at the
nodes) is asked again :data:`UNDECIDED_STEP` later, up to this many times."""


def fastest_on_grid(lp, grid: np.ndarray, known: dict):
    """The fastest grid time with a motion, bisected down toward the infeasible grid time
    below it (to :data:`BISECT_TOL`): ``(T, scaled motion)``, or ``None`` when no grid time
    has one. ``lp(T)`` is the motion of final time ``T`` or ``None``, or raises
    :class:`~safe_brachistochrone.errors.SolverError` undecided; an undecided time is
    replaced by one slightly later (:data:`UNDECIDED_SHIFTS`). ``known`` caches the
    answers ``T -> (time asked, motion or None)``: grid times proven infeasible in an
    earlier round are not asked again.

    Raises:
        SolverError: a time and its shifts all undecided.
    """

    def ask(T):
        if T not in known:
            for shift in range(UNDECIDED_SHIFTS + 1):
                at = T * (1 + UNDECIDED_STEP * shift)
                try:
                    known[T] = (at, lp(at))
                    break
                except SolverError:
                    if shift == UNDECIDED_SHIFTS:
                        raise
        return known[T]

    for i, T in enumerate(grid):
        hi, z = ask(float(T))
        if z is None:
            continue
        lo = ask(float(grid[i - 1]))[0] if i > 0 else None
        while lo is not None and hi - lo > BISECT_TOL * hi:
            at, z_mid = ask(0.5 * (lo + hi))
            if z_mid is None:
                lo = at
            elif at < hi:
                hi, z = at, z_mid
            else:  # a shifted time at or past hi: nothing is known between lo and hi
                break
        return hi, z
    return None


def lp_solution(problem, z: np.ndarray, params: np.ndarray) -> Solution:
    """The LP's motion (scaled decision vector ``z``) as a :class:`~.solution.Solution`,
    re-checked like a solve (:func:`~.recheck.extract_solution`); a success when every
    re-check is within :data:`~.recheck.CHECK_TOLERANCES`. Its warm start has zero
    multipliers (no solver ran)."""
    nlp = problem.nlp(StartKind.REST)
    z_phys = np.asarray(z, float) * nlp.scale
    sol = extract_solution(problem.plant, nlp.layout, problem.fine_check(), z_phys, params)
    success = all(sol.violations[k] <= tol for k, tol in CHECK_TOLERANCES.items())
    n_g = nlp.lbg.size - nlp.lifted
    warm = WarmStart(
        start=StartKind.REST,
        z=z_phys,
        p=np.array(params, dtype=float),
        collapsed=collapsed_count(params[1 : 1 + problem.N]),
        lam_x=np.zeros(z_phys.size),
        lam_g=np.zeros(n_g),
    )
    return replace(
        sol,
        success=success,
        status="LP_motion",
        iterations=0,
        solver="highs (LP at fixed T)",
        failure="" if success else describe_failure(sol.violations, "LP_motion", True),
        warm=warm,
    )


def resolve_from(problem, run, profile, expand, found, bounds, params) -> Solution:
    """The motion of the LP at ``found = (T, scaled z)`` when it passes its re-check
    (:func:`lp_solution`; the bisection left ``T`` within :data:`BISECT_TOL` of an
    infeasible time below, so a free ``T`` could gain no more than that), else the NLP
    (``run`` is :func:`~.solve.run_solver`) re-solved from it with ``T`` held, else with
    ``T`` free. ``bounds = (free, held)``: the scaled variable bounds. (On the narrow
    feasible island of the issue's joint at ``N = 50``, IPOPT needed 2761 iterations, 32 s,
    with ``T`` held, and reported it infeasible after 60 s with ``T`` free.)"""
    sol = lp_solution(problem, found[1], params)
    for x_bounds in (bounds[1], bounds[0]):
        if sol.success:
            return sol
        try:
            sol = run(problem, StartKind.REST, profile, expand, found[1], x_bounds, params)
        except InfeasibleProblem:
            continue
    return sol


def previous_round(lp, grid: np.ndarray, known: dict):
    """The previous certificate (``reference_path``), kept as the reference: the LP at the
    grid's top only, ``(1 - margin) T``; when it has a motion, bisection between
    ``T_lower`` (``grid[0]``) and the top to 2 %: ``(T, scaled motion)`` or ``None``.
    ``known`` is unused (the signature of :func:`fastest_on_grid`)."""
    if grid.size == 0 or (z := lp(float(grid[-1]))) is None:
        return None
    lo, hi = float(grid[0]), float(grid[-1])
    while hi - lo > 0.02 * hi:
        mid = 0.5 * (lo + hi)
        z_mid = lp(mid)
        if z_mid is None:
            lo = mid
        else:
            hi, z = mid, z_mid
    return hi, z


def certified_how(grid: np.ndarray, margin: float, T_lower: float, previous=False) -> str:
    """What the grid certificate checked, for :attr:`~.solution.Solution.guard`
    (``previous``: what :func:`previous_round` checked)."""
    if previous:
        return f"certified: no motion at this stiffness is {100 * margin:g} % faster (LP)"
    if grid.size == 0:
        return (
            f"certified: within {100 * margin:g} % of the proven lower bound "
            f"T_lower = {T_lower:.6g} s"
        )
    return (
        f"certified: no motion at this stiffness at any of {grid.size} times from "
        f"{grid[0]:.6g} to {grid[-1]:.6g} s (LP; T_lower to {100 * margin:g} % below T; geometric, "
        f"spacing {100 * spacing(grid):.3g} %: a feasible island narrower than that could be "
        "missed)"
    )
