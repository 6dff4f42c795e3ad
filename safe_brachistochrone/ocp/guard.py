"""The last resort of the variable-stiffness guard: a converged solve that failed its re-check
on a bound by a hair, re-solved with that bound tightened.

IPOPT meets an inequality to its own tolerance, and the re-check
(:data:`~.recheck.CHECK_TOLERANCES`, ``bounds``: 1e-6 of the bound) is stricter than that
for a row whose budget is small: the stiffness-rate row ``|sigma_{k+1} - sigma_k| <=
sigma_rate_max dt_k`` scaled by ``sigma_max`` has a budget of ``sigma_rate_max dt_k /
sigma_max``, a few 1e-3 on a short interval, so an absolute excess of 1e-8 (the solver's
tolerance) is a relative one of a few 1e-6. Two seeded variable-stiffness problems with a
rate bound failed so, at 2.2e-6 and 1.2e-6 of the budget, both with the dynamics and the
injury bound well inside their tolerances. :func:`tightened_resolve` re-solves such a
solve from its own motion with the rows of the stiffness-rate and torque-capacity bounds
moved inside by :data:`BOUND_MARGIN` of their budget.
"""

from __future__ import annotations

import numpy as np

from safe_brachistochrone.errors import InfeasibleProblem
from safe_brachistochrone.ocp.modes import StartKind
from safe_brachistochrone.ocp.recheck import CHECK_TOLERANCES
from safe_brachistochrone.ocp.solution import Solution

BOUND_MARGIN = 1e-4
"""Relative margin of a tightened re-solve: the rate and capacity rows are asked to stay
``BOUND_MARGIN`` of their budget inside it, 100 times the re-check's ``bounds`` tolerance
(so the solver's own tolerance does not undo it) and far below 1 % of ``T``."""

NEAR_MISS = 100.0
"""A bound excess up to this many times its tolerance is a near miss worth a tightened
re-solve; a larger one is a different failure, returned as it is."""


def near_miss(sol: Solution) -> bool:
    """``sol`` converged, passed the dynamics and injury re-checks and failed the bounds by
    at most :data:`NEAR_MISS` times their tolerance."""
    v, tol = sol.violations, CHECK_TOLERANCES
    return (
        sol.status == "Solve_Succeeded"
        and not sol.success
        and v["dynamics"] <= tol["dynamics"]
        and v["injury"] <= tol["injury"]
        and tol["bounds"] < v["bounds"] <= NEAR_MISS * tol["bounds"]
    )


def tightened_g_bounds(problem, sol: Solution, params: np.ndarray):
    """``(lbg, ubg)`` of the transcription (without the lifted rows) with each
    stiffness-rate row's upper bound at ``-BOUND_MARGIN`` times its budget at ``sol.T``
    (``sigma_rate_max T w_k / sigma_max``) and each torque-capacity row's at
    ``-BOUND_MARGIN`` times ``c sigma_min / torque_scale`` (its smallest budget)."""
    nlp, plant, N = problem.nlp(StartKind.REST), problem.plant, problem.N
    n_g = nlp.lbg.size - nlp.lifted
    lbg, ubg = nlp.lbg[:n_g].copy(), nlp.ubg[:n_g].copy()
    if plant.sigma_rate_max is not None:
        dt = sol.T * np.asarray(params[1 : 1 + N], float)
        budget = np.asarray(plant.sigma_rate_max, float)[:, None] * dt[None, :]
        budget = (budget / np.asarray(plant.sigma_max, float)[:, None]).T.ravel()  # vec: columns
        for a, b in nlp.blocks("sigma_rate"):
            ubg[a:b] = -BOUND_MARGIN * budget
    if plant.capacity is not None:
        smallest = np.asarray(plant.capacity, float) * np.asarray(plant.sigma_min, float)
        budget = np.tile(smallest / np.asarray(plant.torque_scale, float), N)
        for a, b in nlp.blocks("torque"):
            ubg[a:b] = np.minimum(ubg[a:b], -BOUND_MARGIN * budget[: b - a])
    return lbg, ubg


def tightened_resolve(problem, run, profile, expand, bounds, params, failed: list[Solution]):
    """The first success, fastest first, of the near misses among ``failed`` (:func:`near_miss`)
    re-solved from their own motions with :func:`tightened_g_bounds`; ``run`` is
    :func:`~.solve.run_solver`. Returns ``(solution or None, what was tried)``."""
    scale = problem.nlp(StartKind.REST).scale
    tried = []
    for sol in sorted((s for s in failed if near_miss(s)), key=lambda s: s.T):
        g_bounds = tightened_g_bounds(problem, sol, params)
        z = sol.warm.z / scale
        try:
            new = run(problem, StartKind.REST, profile, expand, z, bounds, params, None, g_bounds)
        except InfeasibleProblem as exc:
            tried.append(f"from {sol.T:.6g} s: {exc}")
            continue
        tried.append(f"from {sol.T:.6g} s: {new.T:.6g} s, {'passed' if new.success else 'failed'}")
        if new.success:
            break
    else:
        new = None
    how = (
        f"; re-solved with the rate and capacity bounds {100 * BOUND_MARGIN:g} % inside "
        f"after a near miss on them ({'; '.join(tried)})"
        if tried
        else ""
    )
    return new, how


def only_the_bound(failed: list[Solution]) -> str:
    """Why the certified optimum at ``sigma_min`` is no success (its T only bounds the optimum)."""
    reasons = "; ".join(c.failure or c.status for c in failed)
    return (
        f"no variable-stiffness solve passed its re-check ({reasons}): the motion returned is "
        "the certified optimum at fixed sigma_min, feasible, its T only an upper bound"
    )
