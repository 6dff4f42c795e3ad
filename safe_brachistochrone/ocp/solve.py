"""One call of the NLP solver on the transcribed problem, and the cold solve from rest.

:func:`run_solver` runs a :class:`~.modes.SolverProfile` from a scaled guess, turns an
infeasibility report into :class:`InfeasibleProblem` naming the most violated
constraints, re-checks the result (:mod:`~safe_brachistochrone.ocp.recheck`) and keeps
the primal-dual point as a :class:`~.solution.WarmStart`. :func:`solve_cold` is the
solve from rest at ``q0`` to rest at ``qf`` from the straight-line guess.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from safe_brachistochrone.errors import InfeasibleProblem, SolverError
from safe_brachistochrone.ocp.discrete import DiscreteProblem
from safe_brachistochrone.ocp.modes import Solver, SolverProfile, StartKind
from safe_brachistochrone.ocp.recheck import CHECK_TOLERANCES, extract_solution
from safe_brachistochrone.ocp.solution import Solution, WarmStart
from safe_brachistochrone.ocp.transcription import NLP, collapsed_count


def _infeasible(problem: DiscreteProblem, profile, status, nlp: NLP, out, z) -> InfeasibleProblem:
    """The error for a solver's infeasibility report, naming the most violated constraints."""
    g = np.asarray(out["g"]).ravel()
    excess = np.maximum(g - nlp.ubg, nlp.lbg - g)
    worst = max(nlp.g_kinds, key=lambda kd: float(np.max(excess[kd[1] : kd[2]], initial=-np.inf)))
    T_last = float(z[0] * nlp.scale[0])
    at_cap = (
        f"T = {T_last:.4g} s sits at its bound T_max = {problem.T_max:g} s; "
        if T_last >= problem.T_max * (1 - 1e-6)
        else ""
    )
    size = float(np.max(excess[worst[1] : worst[2]]))
    return InfeasibleProblem(
        f"{profile.value} reports the problem infeasible ({status}): {at_cap}the most violated "
        f"constraints at its last iterate are the {worst[0]} ones ({size:.3g}, relative); "
        f"lower bound on T known before solving: {problem.T_lower:.4g} s ({problem._binding})"
    )


def run_solver(
    problem: DiscreteProblem,
    start: StartKind,
    profile: SolverProfile,
    expand: bool,
    z0: np.ndarray,
    x_bounds: tuple[np.ndarray, np.ndarray],
    p: np.ndarray,
    lams=None,
    g_bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> Solution:
    """Solve ``problem.nlp(start)`` from the scaled guess ``z0`` and return the re-checked motion.

    ``x_bounds`` are the scaled variable bounds, ``g_bounds`` the constraint bounds (the
    NLP's own when ``None``), ``p`` the parameter vector and ``lams`` optional initial
    multipliers ``(lam_x, lam_g)``. ``expand`` builds the solver on the SX graph.

    Raises:
        SolverError: CasADi raised (e.g. OSQP refusing a diverged SQP iterate).
        InfeasibleProblem: the solver reports the problem infeasible.
    """
    nlp = problem.nlp(start)
    solver = problem.solver_function(start, profile, expand)
    lbx, ubx = x_bounds
    lbg, ubg = (nlp.lbg, nlp.ubg) if g_bounds is None else g_bounds
    args = {"x0": z0, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg, "p": p}
    if lams is not None and lams[0] is not None:
        args["lam_x0"], args["lam_g0"] = lams
    t_start = time.perf_counter()
    try:
        out = solver(**args)
    except RuntimeError as exc:
        last = [line for line in str(exc).splitlines() if line.strip()][-1]
        raise SolverError(f"{profile.plugin} failed on this problem: {last}") from None
    elapsed_s = time.perf_counter() - t_start
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    z = np.asarray(out["x"]).ravel()
    if profile.solver is Solver.SQPMETHOD:
        # OSQP meets the simple bounds to its eps (1e-5) only: the iterate is put back
        # in its box (the re-check below measures what this does to the dynamics).
        z = np.clip(z, lbx, ubx)
    if status in ("Infeasible_Problem_Detected", "infeasible") or "nfeasib" in status:
        raise _infeasible(problem, profile, status, nlp, out, z)
    sol = extract_solution(problem.plant, nlp.layout, problem.fine_check(), z * nlp.scale, p)
    success = bool(stats.get("success", False)) and all(
        sol.violations[k] <= tol for k, tol in CHECK_TOLERANCES.items()
    )
    warm = WarmStart(
        start=start,
        z=z * nlp.scale,
        p=np.array(p, dtype=float),
        collapsed=collapsed_count(p[1 : 1 + problem.N]),
        lam_x=np.asarray(out["lam_x"]).ravel(),
        lam_g=np.asarray(out["lam_g"]).ravel(),
    )
    return replace(
        sol,
        success=success,
        status=status,
        iterations=int(stats.get("iter_count", -1)),
        solve_time_s=elapsed_s,
        solver=profile.plugin,
        warm=warm,
    )


def solve_cold(
    problem: DiscreteProblem,
    solver: Solver = Solver.IPOPT,
    expand: bool = True,
    guess: np.ndarray | None = None,
) -> Solution:
    """Solve from rest at ``q0`` to rest at ``qf``, from ``guess`` (physical decision
    vector) or the straight-line guess (:meth:`DiscreteProblem.initial_guess`).

    Raises:
        InfeasibleProblem: known before solving (the message names the binding
            bound) or reported by the solver.
    """
    problem.check_feasible()
    profile = SolverProfile.IPOPT if solver is Solver.IPOPT else SolverProfile.SQP
    nlp = problem.nlp(StartKind.REST)
    z0 = (problem.initial_guess() if guess is None else guess) / nlp.scale
    x_bounds = problem.bounds(StartKind.REST)
    T_ref = problem.guess_profile(problem.q0, problem.qf)[0]
    params = problem.params(T_ref, problem.q0)
    return run_solver(problem, StartKind.REST, profile, expand, z0, x_bounds, params)
