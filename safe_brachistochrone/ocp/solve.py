"""One call of the NLP solver on the transcribed problem, and the cold solve from rest.

:func:`run_solver` runs a :class:`~.modes.SolverProfile` from a scaled guess, turns an
infeasibility report into :class:`InfeasibleProblem` naming the most violated
constraints, re-checks the result (:mod:`~safe_brachistochrone.ocp.recheck`) and keeps
the primal-dual point as a :class:`~.solution.WarmStart`. :func:`solve_cold` is the
solve from rest at ``q0`` to rest at ``qf`` from the straight-line guess.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from functools import partial

import numpy as np
from scipy import sparse

from safe_brachistochrone.errors import InfeasibleProblem, SolverError
from safe_brachistochrone.ocp.certificate import (
    certified_how,
    fastest_on_grid,
    grid_times,
    previous_round,
    resolve_from,
)
from safe_brachistochrone.ocp.discrete import DiscreteProblem
from safe_brachistochrone.ocp.feasibility import feasible_point
from safe_brachistochrone.ocp.guard import only_the_bound, tightened_resolve
from safe_brachistochrone.ocp.modes import Solver, SolverProfile, StartKind
from safe_brachistochrone.ocp.recheck import CHECK_TOLERANCES, describe_failure, extract_solution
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
    lbg, ubg = (nlp.lbg, nlp.ubg) if g_bounds is None else (nlp.lift_g(b) for b in g_bounds)
    lift = nlp.lift
    args = {"x0": lift(z0), "lbx": lift(lbx, -np.inf), "ubx": lift(ubx, np.inf)}
    args |= {"lbg": lbg, "ubg": ubg, "p": p}
    if lams is not None and lams[0] is not None:
        zeros = np.zeros(nlp.lifted)
        args["lam_x0"] = np.concatenate([np.asarray(lams[0], float).ravel(), zeros])
        args["lam_g0"] = nlp.lift_g(np.asarray(lams[1], float).ravel())
    t_start = time.perf_counter()
    try:
        out = solver(**args)
    except RuntimeError as exc:
        last = [line for line in str(exc).splitlines() if line.strip()][-1]
        raise SolverError(f"{profile.plugin} failed on this problem: {last}") from None
    elapsed_s = time.perf_counter() - t_start
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    n_z, n_g = nlp.layout.size, nlp.lbg.size - nlp.lifted  # the lifted copies cut off
    z = np.asarray(out["x"]).ravel()[:n_z]
    if profile.solver is Solver.SQPMETHOD:
        # OSQP meets the simple bounds to its eps (1e-5) only: the iterate is put back
        # in its box (the re-check below measures what this does to the dynamics).
        z = np.clip(z, lbx, ubx)
    if status in ("Infeasible_Problem_Detected", "infeasible") or "nfeasib" in status:
        raise _infeasible(problem, profile, status, nlp, out, z)
    sol = extract_solution(problem.plant, nlp.layout, problem.fine_check(), z * nlp.scale, p)
    converged = bool(stats.get("success", False))
    success = converged and all(sol.violations[k] <= tol for k, tol in CHECK_TOLERANCES.items())
    warm = WarmStart(
        start=start,
        z=z * nlp.scale,
        p=np.array(p, dtype=float),
        collapsed=collapsed_count(p[1 : 1 + problem.N]),
        lam_x=np.asarray(out["lam_x"]).ravel()[:n_z],
        lam_g=np.asarray(out["lam_g"]).ravel()[:n_g],
    )
    return replace(
        sol,
        success=success,
        status=status,
        iterations=int(stats.get("iter_count", -1)),
        solve_time_s=elapsed_s,
        solver=profile.plugin,
        failure="" if success else describe_failure(sol.violations, status, converged),
        warm=warm,
    )


SEGMENT_ROUNDS = 2
"""Re-solves on a finer collocation mesh after a converged solve fails its re-check."""


def _finer_segments(segments: int, violations: dict) -> int:
    """The segments per interval that bring the re-checked errors to half their
    tolerances: Hermite-Simpson's state error falls as ``h^4``, the injury excess between
    the enforced points as ``h^2``; at least one more, at most four times as many."""
    factor = max(
        (2 * violations["dynamics"] / CHECK_TOLERANCES["dynamics"]) ** 0.25,
        (2 * violations["injury"] / CHECK_TOLERANCES["injury"]) ** 0.5,
    )
    return min(4 * segments, max(segments + 1, math.ceil(segments * factor)))


SLOWER_STARTS = (1.5, 2.0)
"""Time scalings of the straight-line guess the collocation's cold solve restarts from when
IPOPT reports the problem locally infeasible or its restoration phase fails: IPOPT's
infeasibility is local (a stationary point of the constraint violation, not a proof), and
was seen on a seeded motion of the arm whose solve from a slower guess succeeded."""

RETRY_STATUSES = ("Restoration_Failed", "Error_In_Step_Computation")
"""IPOPT's statuses, besides an infeasibility report, after which a slower start is tried."""


def _attempt(problem, profile, expand, z0, bounds, params, label) -> tuple[Solution | None, str]:
    """One solve from ``z0`` (scaled): ``(solution, "")``, or ``(None or the failed
    solution, what went wrong)`` when IPOPT reports infeasibility or a retry status."""
    try:
        sol = run_solver(problem, StartKind.REST, profile, expand, z0, bounds, params)
    except InfeasibleProblem as exc:
        return None, f"from {label}: {exc}"
    if sol.status in RETRY_STATUSES:
        return sol, f"from {label}: ipopt stopped with {sol.status}"
    return sol, ""


def _first_solve(problem: DiscreteProblem, profile, expand, z0, bounds, params) -> Solution:
    """The solve from ``z0`` (scaled) and, when IPOPT reports the problem locally
    infeasible or fails its restoration, from the guess time-scaled by each of
    :data:`SLOWER_STARTS`; the solution records the starts that failed in its ``guard``.

    Raises:
        InfeasibleProblem: every start was reported infeasible (the message names each).
    """
    scale = problem.nlp(StartKind.REST).scale
    tried: list[str] = []
    last = None
    starts = [(None, "the guess")] + [(f, f"the guess slowed to T x {f:g}") for f in SLOWER_STARTS]
    for factor, label in starts:
        z = z0 if factor is None else problem.initial_guess(slowdown=factor) / scale
        sol, why = _attempt(problem, profile, expand, z, bounds, params, label)
        if not why:
            return replace(
                sol, guard=f"started from {label} after: {'; '.join(tried)}" if tried else ""
            )
        tried.append(why)
        last = sol if sol is not None else last
    if last is not None:
        return replace(last, guard=f"every start failed: {'; '.join(tried)}")
    raise InfeasibleProblem(f"{len(tried)} starts were reported infeasible: {'; '.join(tried)}")


PRIMAL = SolverProfile.IPOPT_PRIMAL
"""The profile of a re-solve on a finer mesh, from the coarser solve's motion."""


def _solve_collocation(problem: DiscreteProblem, profile, expand, z0, bounds, params) -> Solution:
    """The collocation's cold solve (:func:`_first_solve`), its mesh refined while a
    converged solve fails the re-check on the dynamics or the injury bound, each re-solve
    from the coarser solve's motion (:meth:`~.discrete.DiscreteProblem.remesh`) with a
    small initial barrier (:attr:`~.modes.SolverProfile.IPOPT_PRIMAL`)."""
    t_start = time.perf_counter()
    sol = _first_solve(problem, profile, expand, z0, bounds, params)
    guard = sol.guard
    iterations = sol.iterations
    for _ in range(SEGMENT_ROUNDS):
        converged = sol.status == "Solve_Succeeded"
        within = all(sol.violations[k] <= CHECK_TOLERANCES[k] for k in ("dynamics", "injury"))
        if sol.success or not converged or within:
            break
        coarse, coarser = problem.nlp(StartKind.REST).layout, problem.segments
        problem.set_segments(_finer_segments(coarser, sol.violations))
        z_fine = problem.remesh(coarse, sol.warm.z) / problem.nlp(StartKind.REST).scale
        bounds = problem.bounds(StartKind.REST)
        try:
            sol = run_solver(problem, StartKind.REST, PRIMAL, expand, z_fine, bounds, params)
        except InfeasibleProblem as exc:  # keep the coarser solve, which failed its re-check
            sol = replace(sol, failure=f"{sol.failure}; on {problem.segments} segments: {exc}")
            problem.set_segments(coarser)  # the mesh of the solution returned
            break
        iterations += sol.iterations
    return replace(
        sol, iterations=iterations, solve_time_s=time.perf_counter() - t_start, guard=guard
    )


CERTIFICATE_MARGIN = 0.005
"""The relative margin of the fixed-stiffness certificate: the solve is accepted as the
global optimum of its discretisation when no motion of ``(1 - margin) T`` exists."""


def _fixed(problem: DiscreteProblem, bounds, sigma=None, T=None):
    """``bounds`` (scaled ``(lbx, ubx)``) with the stiffness held at ``sigma`` (N m/rad, per
    joint) and/or the final time at ``T`` (s)."""
    nlp = problem.nlp(StartKind.REST)
    lbx, ubx = bounds[0].copy(), bounds[1].copy()
    _, _, i_s, _ = nlp.layout.split(np.arange(nlp.layout.size))
    if sigma is not None:
        value = np.repeat(np.asarray(sigma, float)[:, None], i_s.shape[1], axis=1)
        lbx[i_s] = ubx[i_s] = value / nlp.scale[i_s]
    if T is not None:
        lbx[0] = ubx[0] = T / nlp.scale[0]
    return lbx, ubx


def _timescaled(problem: DiscreteProblem, z: np.ndarray, T: float) -> np.ndarray:
    """The physical decision vector ``z`` with its final time set to ``T`` (s)."""
    z = z.copy()
    z[0] = T
    return z


def lp_motion(problem, profile, expand, z, T, bounds, params):
    """A motion of final time ``T`` (s) at the stiffness held by ``bounds``, or ``None`` when
    none exists: the scaled decision vector.

    At fixed stiffness and fixed ``T`` every constraint of the transcription is linear in
    the states and torques (the flow, the rest conditions, ``qdot / v_max(sigma)``,
    ``u - c sigma``), so ``g(z) = g(z_0) + J (z - z_0)`` exactly with the solver's own
    constraint Jacobian ``J``, and the question is a linear program, which HiGHS decides
    globally (:func:`~.feasibility.feasible_point`). ``z`` is a physical decision vector
    to linearise at.

    Raises:
        SolverError: no LP method decided.
    """
    nlp = problem.nlp(StartKind.REST)
    lbx, ubx = _fixed(problem, bounds, T=T)
    z0 = np.clip(_timescaled(problem, z, T) / nlp.scale, lbx, ubx)
    jac = problem.solver_function(StartKind.REST, profile, expand).get_function("nlp_jac_g")
    out = jac(x=nlp.lift(z0), p=params)  # the copies of T at T, then left out with T
    n_z, n_g = z0.size, nlp.lbg.size - nlp.lifted
    g0 = np.asarray(out["g"]).ravel()[:n_g]
    J = out["jac_g_x"].sparse().tocsr()[:n_g, :n_z]
    lbg, ubg = nlp.lbg[:n_g], nlp.ubg[:n_g]
    lo, hi = lbg - g0 + J @ z0, ubg - g0 + J @ z0
    eq = lbg == ubg
    up, down = ~eq & np.isfinite(hi), ~eq & np.isfinite(lo)
    A_ub = sparse.vstack([J[up], -J[down]]).tocsc()
    b_ub = np.concatenate([hi[up], -lo[down]])
    box = np.column_stack([lbx, ubx])
    return feasible_point(A_ub, b_ub, J[eq], lo[eq], box, reference=problem.reference_path)


def _solve_fixed_stiffness(problem, profile, expand, z0, bounds, params, sigma=None):
    """Minimum time at one stiffness, certified global for its discretisation up to the
    grid's spacing (:mod:`~.certificate`).

    After the NLP solve, the linear program :func:`lp_motion` is asked for a motion at
    each time of a geometric grid from ``problem.T_lower`` to ``(1 - CERTIFICATE_MARGIN)
    T`` (:func:`~.certificate.grid_times`). If none has one the solve is certified.
    Otherwise it was a local minimum: the fastest feasible grid time is bisected down
    toward the infeasible one below it, that motion is re-checked (and the NLP re-solved
    from it when it fails, :func:`~.certificate.resolve_from`), and the
    certificate is asked again (up to three rounds; grid times proven infeasible are not
    asked twice); on ``problem.reference_path`` the previous certificate
    (:func:`~.certificate.previous_round`). Returns ``(solution, guard)``.
    """
    if sigma is not None:
        bounds = _fixed(problem, bounds, sigma=sigma)
        z0 = np.clip(z0, bounds[0], bounds[1])
    sol = run_solver(problem, StartKind.REST, profile, expand, z0, bounds, params)
    margin, local, known = CERTIFICATE_MARGIN, [], {}
    for _ in range(3):
        if not sol.success:
            return sol, "no certificate: the solve failed"
        lp = partial(lp_motion, problem, profile, expand, sol.warm.z, bounds=bounds, params=params)
        previous = problem.reference_path  # the previous certificate, kept as the reference
        grid = grid_times(problem.T_lower, (1 - margin) * sol.T)
        found = (previous_round if previous else fastest_on_grid)(lp, grid, known)
        if found is None:
            how = (
                f" after local minima at {', '.join(f'{t:.6g}' for t in local)} s" if local else ""
            )
            return sol, certified_how(grid, margin, problem.T_lower, previous) + how
        local.append(sol.T)
        held = _fixed(problem, bounds, T=found[0])
        if previous:  # the NLP re-solved from the bisection's motion, T free
            sol = run_solver(problem, StartKind.REST, profile, expand, found[1], bounds, params)
        else:
            sol = resolve_from(problem, run_solver, profile, expand, found, (bounds, held), params)
    failure = (
        f"local minima at {', '.join(f'{t:.6g}' for t in local)} s: the linear program finds "
        "faster motions, which three re-solves did not certify"
    )
    return replace(sol, success=False, failure=failure), "not certified"


def at_rest(problem: DiscreteProblem) -> Solution:
    """The solution of a motion that is no motion (``q0 == qf``): ``T = 0`` exactly, one
    interval of zero length, at rest at ``sigma_max`` with the spring holding gravity."""
    p = problem.plant
    q = problem.q0
    hold = np.zeros(p.n) if p.gravity is None else np.asarray(p.gravity(q), float).ravel()
    theta = q + hold / p.sigma_max
    two = lambda v: np.repeat(np.asarray(v, float)[:, None], 2, axis=1)  # noqa: E731
    squeeze = (lambda a: a[0]) if p.n == 1 else (lambda a: a)
    zero = np.zeros((p.n, 2))
    return Solution(
        T=0.0,
        t=np.zeros(2),
        q=squeeze(two(q)),
        qdot=squeeze(zero),
        theta=squeeze(two(theta)),
        theta_dot=squeeze(zero),
        sigma=squeeze(two(p.sigma_max)),
        u=squeeze(hold[:, None]),
        success=True,
        status="at_target",
        iterations=0,
        solve_time_s=0.0,
        max_violation=0.0,
        violations={"dynamics": 0.0, "bounds": 0.0, "injury": 0.0},
        solver="none",
        guard="q0 == qf: no motion, T = 0",
    )


def _solve_variable_stiffness(problem, profile, expand, z0, bounds, params):
    """The faster success of the solve from ``z0``, the certified optimum at ``sigma_min``
    (a motion of the variable-stiffness problem too) and the solve started from it; the
    last is skipped when the first succeeded no slower than the certified optimum (unless
    ``problem.plain_guard``); when neither passes its re-check, the near misses on a
    bound re-solved with it tightened (:func:`~.guard.tightened_resolve`). Returns
    ``(solution, guard)``."""
    free = run_solver(problem, StartKind.REST, profile, expand, z0, bounds, params)
    soft, soft_how = _solve_fixed_stiffness(
        problem, profile, expand, z0, bounds, params, sigma=problem.plant.sigma_min
    )
    candidates, third = [free], ""
    beaten = free.success and soft.success and free.T <= soft.T
    if soft.success and (problem.plain_guard or not beaten):
        z_soft = soft.warm.z / problem.nlp(StartKind.REST).scale
        candidates += [run_solver(problem, StartKind.REST, profile, expand, z_soft, bounds, params)]
        third = f"; from that optimum: {candidates[-1].T:.6g} s"
    elif beaten:
        third = "; no solve from it: the first is no slower"
    how = (
        f"best of the solve from the guess ({free.T:.6g} s) and from the optimum at "
        f"sigma_min ({soft.T:.6g} s, {soft_how}{third})"
    )
    ok = [c for c in candidates if c.success]
    if not ok:  # a near miss on a bound is re-solved with the bound tightened
        tight, tried = tightened_resolve(
            problem, run_solver, profile, expand, bounds, params, candidates
        )
        ok, how = [tight] if tight is not None else [], how + tried
    if ok:
        best = min(ok, key=lambda c: c.T)
        return (soft if soft.success and soft.T < best.T else best), how
    if soft.success:  # a motion of the problem, but only an upper bound on its optimum
        return replace(soft, success=False, failure=only_the_bound(candidates)), how
    return free, how


def solve_cold(
    problem: DiscreteProblem,
    solver: Solver = Solver.IPOPT,
    expand: bool = True,
    guess: np.ndarray | None = None,
    guard: bool = True,
) -> Solution:
    """Solve from rest at ``q0`` to rest at ``qf``, from ``guess`` (physical decision
    vector) or the straight-line guess (:meth:`DiscreteProblem.initial_guess`), guarded
    (unless ``guard`` is false: one solve from the guess) against local minima of the one
    joint's problem:

    - at fixed stiffness (``sigma_min == sigma_max``) the transcription is linear in the
      states and torques once ``T`` is fixed, so the solve is certified global (up to
      :data:`CERTIFICATE_MARGIN` and the spacing of :mod:`~.certificate`'s grid) by
      proving every grid time from ``T_lower`` to ``(1 - margin) T`` infeasible, and
      re-solved from the fastest feasible one when one is not;
    - with variable stiffness, the solve from the guess is compared with the certified
      optimum at ``sigma_min`` (a variable-stiffness motion can be no slower than a
      fixed-stiffness one) and, unless it succeeded no slower than that optimum, with a
      solve started from it; the fastest success is returned, never slower than the
      certified optimum at ``sigma_min`` when that succeeded; when neither solve passes
      its re-check but one missed the rate or capacity bound by a hair, it is re-solved
      with those bounds tightened (:mod:`~safe_brachistochrone.ocp.guard`).

    The arm's collocation is solved from the guess, and its mesh refined (more
    Hermite-Simpson segments per interval, up to :data:`SEGMENT_ROUNDS` times, each
    re-solve from the coarser nodes) while a converged solve fails the re-check on the
    dynamics or the injury bound; the problem keeps the finer mesh. ``q0 == qf``
    returns :func:`at_rest` (``T = 0``).

    Raises:
        InfeasibleProblem: known before solving (the message names the binding
            bound) or reported by the solver.
    """
    problem.check_feasible()
    if np.array_equal(problem.q0, problem.qf):
        return at_rest(problem)
    profile = SolverProfile.IPOPT if solver is Solver.IPOPT else SolverProfile.SQP
    nlp = problem.nlp(StartKind.REST)
    z0 = (problem.initial_guess() if guess is None else guess) / nlp.scale
    bounds = problem.bounds(StartKind.REST)
    T_ref = problem.guess_profile(problem.q0, problem.qf)[0]
    params = problem.params(T_ref, problem.q0)
    plant = problem.plant
    t_start = time.perf_counter()
    if problem.nlp(StartKind.REST).layout.collocation and profile is SolverProfile.IPOPT:
        return _solve_collocation(problem, profile, expand, z0, bounds, params)
    if not guard or plant.gravity is not None or plant.n != 1 or profile is not SolverProfile.IPOPT:
        return run_solver(problem, StartKind.REST, profile, expand, z0, bounds, params)
    if np.all(plant.sigma_min == plant.sigma_max):
        sol, how = _solve_fixed_stiffness(problem, profile, expand, z0, bounds, params)
    else:
        sol, how = _solve_variable_stiffness(problem, profile, expand, z0, bounds, params)
    return replace(sol, guard=how, solve_time_s=time.perf_counter() - t_start)
