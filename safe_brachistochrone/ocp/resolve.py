"""The re-solve from the current state to rest at ``qf``, warm-started from a previous solution.

The grid (multiple shooting): the re-solve keeps the nodes of the previous solution
still ahead of the state's time ``t``, the first interval shortened when ``t`` falls
between nodes; the problem's remaining intervals get zero length and collapse onto
the initial state (:func:`remaining_grid`, :func:`inert_head`). By the principle of
optimality the rest of the previous optimum is then a KKT point of the re-solve, up
to the previous solve's tolerance and a different first interval, when the state lies
on it. The collocation layout (the arm) takes the rest of the previous decision
vector from a node of it (:func:`previous_rest`), else a uniform grid.

The guess: stiffness interpolated, the torque's integral over each new interval kept,
the states re-simulated from the current state by the transcription's own RK4, and
the multipliers moved onto the new grid (:mod:`~safe_brachistochrone.ocp.multipliers`).
From a state within ``ON_PATH`` of the previous solution a fast SQP path (at most 4
steps) runs first; otherwise, or if it does not converge, the SQP runs from the
interpolated guess with zero multipliers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from safe_brachistochrone.errors import InvalidInputError, SolverError
from safe_brachistochrone.ocp.discrete import DiscreteProblem, as_angles
from safe_brachistochrone.ocp.modes import Solver, SolverProfile, StartKind
from safe_brachistochrone.ocp.multipliers import carry_multipliers, shift_multipliers
from safe_brachistochrone.ocp.solution import JointState, Solution
from safe_brachistochrone.ocp.solve import run_solver


@dataclass(frozen=True)
class _Guess:
    """The starting point of a re-solve (physical ``z0``; ``z_interp`` the robust path's)."""

    z0: np.ndarray
    T_ref: float
    weights: np.ndarray | None = None
    collapsed: int = 0
    z_interp: np.ndarray | None = None
    lams: tuple = (None, None)
    params: np.ndarray | None = None
    carry: bool = False


def remaining_grid(problem: DiscreteProblem, warm: Solution, t0: float, uniform: bool = False):
    """Node times ``(t0, nodes of warm ahead of t0)`` (s) and the number of collapsed intervals.

    A node closer to ``t0`` than 1e-6 of an interval is ``t0`` itself. Uniform over
    ``[t0, warm.T]`` (at least 1 ms) with none collapsed when ``uniform``, when
    ``t0`` is outside ``warm``'s time span, or when more nodes are ahead than
    the problem has intervals.
    """
    t_old = np.asarray(warm.t, dtype=float)
    tol = 1e-6 * (t_old[-1] - t_old[0]) / max(warm.N, 1)
    if not uniform and t_old[0] - tol <= t0 < t_old[-1] - tol:
        ahead = t_old[t_old > t0 + tol]
        if 1 <= ahead.size <= problem.N:
            return np.concatenate([[t0], ahead]), problem.N - ahead.size
    return t0 + np.linspace(0.0, max(warm.T - t0, 1e-3), problem.N + 1), 0


def previous_rest(problem: DiscreteProblem, warm: Solution, times: np.ndarray, c: int):
    """The rest of ``warm``'s decision vector and parameters, when ``times`` are its nodes.

    On the remaining grid from a node of ``warm`` the active intervals keep their
    places in the decision vector (the head only grows), so the rest is a copy:
    ``(z (physical), params)``, the head filled with the first active node's
    values. ``None`` without a warm start or off a node.
    """
    nlp = problem.nlp(StartKind.STATE)
    N = problem.N
    if warm.warm is None:
        return None
    z, p = warm.warm.z, warm.warm.p
    if z.size != nlp.layout.size or p.size != nlp.nlp["p"].size1():
        return None
    ahead = times.size - 1
    tol = 1e-6 * warm.T / max(warm.N, 1)
    if warm.N < ahead or abs(times[0] - warm.t[warm.N - ahead]) > tol:
        return None
    lay = nlp.layout
    T, X, S, U = (np.array(a, dtype=float) for a in lay.split(z))
    extras = [np.array(e, dtype=float) for e in lay.extras(z)] if lay.collocation else []
    for block in (X, S, U, *extras):
        block[:, :c] = block[:, c : c + 1]
    if lay.collocation:
        extras[1][:, :c] = np.tile(X[:, c : c + 1], (lay.inner, 1))  # collapsed: at the node
    P = p[1 + N :].reshape(N + 1, -1).T.copy()
    P[:, :c] = P[:, c : c + 1]
    params = np.concatenate([p[:1], np.zeros(N), P.T.ravel()])
    return lay.join(T, X, S, U, *extras), params


def simulate_guess(problem: DiscreteProblem, x_init, U, S, dts) -> np.ndarray:
    """Node states of the controls ``U``, ``S`` from ``x_init`` by the transcription's RK4.

    ``dts`` are the ``N`` interval lengths, s (zero for collapsed intervals).
    """
    X_end = problem.guess_step()(x_init, U, S[:, :-1], S[:, 1:], np.asarray(dts)[None, :])[0]
    return np.concatenate([x_init[:, None], np.asarray(X_end)], axis=1)


def inert_head(problem: DiscreteProblem, c: int, z0, lbx, ubx):
    """Bounds that make the ``c`` collapsed intervals inert: ``(lbx, ubx, lbg, ubg)``.

    Their variables are fixed at their values in the scaled guess ``z0`` (the
    states at the initial state, the stiffness at the current one, the torques,
    which act for no time, at the first active one's), and so is the initial
    node. Their constraints are dropped (infinite bounds), except the injury
    bound at the first active node (RK4: the end of the last collapsed interval).
    """
    nlp = problem.nlp(StartKind.STATE)
    lay, N, m = nlp.layout, problem.N, problem.substeps
    index = np.arange(lay.size)
    _, ix, i_s, iu = lay.split(index)
    heads = [ix[:, : c + 1], i_s[:, :c], iu[:, :c]]
    if lay.collocation:
        heads += [e[:, :c] for e in lay.extras(index)]
    fixed = np.concatenate([h.T.ravel() for h in heads])
    lbx, ubx = lbx.copy(), ubx.copy()
    lbx[fixed] = ubx[fixed] = np.clip(z0[fixed], lbx[fixed], ubx[fixed])
    lbg, ubg = nlp.lbg.copy(), nlp.ubg.copy()
    injury = nlp.blocks("injury")
    rows = []
    for kind, a, b in nlp.g_kinds:
        if kind in ("rest", "sigma_rate"):  # the rate bound holds sigma at the state's
            continue
        if not lay.collocation and kind == "injury":
            n_c = injury[0][1] - injury[0][0]
            stop = b if (a, b) == injury[0] else a + (c * m - 1) * n_c
            rows.append(np.arange(a, stop))
            continue
        size = b - a
        per_node = size % (N + 1) == 0 and size % N != 0
        rows.append(np.arange(a, a + size // (N + 1 if per_node else N) * c))
    rows = np.concatenate(rows)
    lbg[rows], ubg[rows] = -np.inf, np.inf
    return lbx, ubx, lbg, ubg


IN_RANGE = 1e-9
"""Relative slack of the range checks of a re-solve's state: a stiffness or angle this
close outside its bound (a simulation's rounding) is moved onto the bound."""


def _within(name: str, value: np.ndarray, lower, upper, unit: str) -> np.ndarray:
    """``value`` clipped onto ``[lower, upper]``, refused (named) if further than :data:`IN_RANGE`
    outside."""
    lower, upper = np.broadcast_to(lower, value.shape), np.broadcast_to(upper, value.shape)
    slack = IN_RANGE * np.maximum(np.abs(lower), np.abs(upper))
    bad = (value < lower - slack) | (value > upper + slack)
    if bad.any():
        j = int(np.argmax(bad))
        raise InvalidInputError(
            f"from_state.{name}[{j}] = {value[j]:g} {unit} is outside the problem's range "
            f"[{lower[j]:g}, {upper[j]:g}] {unit}",
            name=name,
            value=float(value[j]),
        )
    return np.clip(value, lower, upper)


def _state_vectors(problem: DiscreteProblem, state: JointState):
    """``(x_init (4n), sigma_init (n))`` of ``state``, checked against the problem's joints:
    finite, the stiffness within ``[sigma_min, sigma_max]`` and the angles within the
    joint limits (when the plant has them)."""
    p, n = problem.plant, problem.plant.n
    q, qdot, theta, theta_dot = (
        as_angles(k, getattr(state, k), n) for k in ("q", "qdot", "theta", "theta_dot")
    )
    if p.q_lower is not None:
        q = _within("q", q, p.q_lower, p.q_upper, "rad")
    sigma = np.atleast_1d(np.asarray(state.sigma, dtype=float))
    if sigma.shape != (n,) or not np.all(np.isfinite(sigma)):
        raise InvalidInputError(
            f"sigma must be {n} finite stiffness(es) in N m/rad, got {state.sigma!r}",
            name="sigma",
            value=state.sigma,
        )
    sigma = _within("sigma", sigma, p.sigma_min, p.sigma_max, "N m/rad")
    return np.concatenate([q, qdot, theta, theta_dot]), sigma


def _torque_on(times: np.ndarray, warm: Solution, c: int) -> np.ndarray:
    """``warm``'s torque on the new intervals keeping its integral over each (a copy on the
    previous intervals), the collapsed head at the first active one's."""
    U_old = np.atleast_2d(warm.u)
    n = U_old.shape[0]
    cum = np.concatenate([np.zeros((n, 1)), np.cumsum(U_old * np.diff(warm.t), axis=1)], axis=1)
    cum_at = np.array([np.interp(times, warm.t, row) for row in cum])
    U_act = np.diff(cum_at, axis=1) / np.diff(times)
    return np.concatenate([np.repeat(U_act[:, :1], c, axis=1), U_act], axis=1)


def _grid(problem: DiscreteProblem, warm: Solution, t0: float):
    """``(times, c, exact)``: the remaining grid and, for collocation, the rest of ``warm``."""
    lay = problem.nlp(StartKind.STATE).layout
    times, c = remaining_grid(problem, warm, t0)
    exact = None
    if lay.collocation:
        # Hermite-Simpson needs the previous accelerations and midpoints: the rest
        # of the previous decision vector, from a node of it; else a uniform grid.
        exact = previous_rest(problem, warm, times, c)
        if exact is None:
            times, c = remaining_grid(problem, warm, t0, uniform=True)
    return times, c, exact


def _warm_guess(problem, x_init, sigma_init, warm: Solution, t0: float, solver: Solver) -> _Guess:
    """The re-solve's guess from ``warm`` on the remaining grid (module docstring)."""
    lay = problem.nlp(StartKind.STATE).layout
    times, c, exact = _grid(problem, warm, t0)
    T_rest = times[-1] - times[0]
    weights = np.concatenate([np.zeros(c), np.diff(times) / T_rest])

    def at_nodes(rows):  # values at the new nodes; the collapsed head at the first
        v = np.array([np.interp(times, warm.t, row) for row in np.atleast_2d(rows)])
        return np.concatenate([np.repeat(v[:, :1], c, axis=1), v], axis=1)

    X_i = np.concatenate([at_nodes(a) for a in (warm.q, warm.qdot, warm.theta, warm.theta_dot)])
    x_scale = problem.scales(problem.q0, problem.qf)[0]
    off_path = float(np.max(np.abs(x_init - X_i[:, c]) / x_scale))
    X_i[:, : c + 1] = x_init[:, None]
    S = at_nodes(warm.sigma)
    S[:, : c + 1] = sigma_init[:, None]
    U = _torque_on(times, warm, c)
    z_interp, params = None, None
    if exact is not None:
        z_prev, params = exact
        _, Xz, Sz, Uz = (np.array(a) for a in lay.split(z_prev))
        extras = [np.array(e) for e in lay.extras(z_prev)]
        Xz[:, : c + 1] = x_init[:, None]  # the head takes the current state
        Sz[:, : c + 1] = sigma_init[:, None]
        extras[1][:, :c] = np.tile(x_init[:, None], (lay.inner, 1))
        z0 = z_interp = lay.join(T_rest, Xz, Sz, Uz, *extras)
    elif lay.collocation:
        z0 = problem.join(lay, T_rest, X_i, S, U)
    else:
        z_interp = problem.join(lay, T_rest, X_i, S, U)
        # The states re-simulated from x_init by the transcription's own RK4: the
        # guess meets the dynamics exactly, and only the drift at the end (none
        # when the state lies on the previous solution) is left to correct.
        X = simulate_guess(problem, x_init, U, S, T_rest * weights)
        z0 = problem.join(lay, T_rest, X, S, U)
    T_ref = warm.warm.T_ref if warm.warm is not None else T_rest
    lams = shift_multipliers(problem, warm, times, c)
    carry = exact is not None and solver is Solver.SQPMETHOD and off_path <= problem.ON_PATH
    if solver is Solver.IPOPT:
        lams = (None, None)  # IPOPT's warm start takes the primal point only
    elif off_path > problem.ON_PATH and z_interp is not None:
        # Off the previous solution its multipliers belong to another problem: the
        # previous states with zero multipliers serve the SQP better.
        z0, lams = z_interp, (None, None)
    return _Guess(z0, T_ref, weights, c, z_interp, lams, params, carry)


def _checked_inputs(problem, from_state, warm_start, solver):
    """``(solver, state, x_init, sigma_init)``, or :class:`InvalidInputError` naming the fault."""
    solver = Solver.parse(solver)
    if warm_start is not None and not isinstance(warm_start, Solution):
        raise InvalidInputError(
            f"warm_start must be a Solution of this problem or None, got "
            f"{type(warm_start).__name__}"
        )
    state = (
        from_state if isinstance(from_state, JointState) else JointState.from_mapping(from_state)
    )
    x_init, sigma_init = _state_vectors(problem, state)
    if warm_start is not None and not math.isfinite(state.t):
        raise InvalidInputError(f"from_state.t must be a finite time in s, got {state.t!r}")
    return solver, state, x_init, sigma_init


def resolve(
    problem: DiscreteProblem,
    from_state: JointState | Mapping,
    warm_start: Solution | None = None,
    solver: Solver | str = Solver.SQPMETHOD,
    expand: bool = True,
) -> Solution:
    """Re-solve ``problem`` from ``from_state`` to rest at ``qf``, warm-started from ``warm_start``.

    See :meth:`safe_brachistochrone.ocp.problem.SafeBrachistochrone.resolve`.
    """
    solver, state, x_init, sigma_init = _checked_inputs(problem, from_state, warm_start, solver)
    n, N = problem.plant.n, problem.N
    nlp = problem.nlp(StartKind.STATE)
    if warm_start is None:
        z0 = problem.initial_guess(q0=x_init[:n])
        guess = _Guess(z0=z0, T_ref=z0[0])
    else:
        guess = _warm_guess(problem, x_init, sigma_init, warm_start, state.t, solver)
    params = guess.params
    if params is None:
        params = problem.params(guess.T_ref, x_init[:n], guess.weights)
    params[1 : 1 + N] = guess.weights if guess.weights is not None else 1.0 / N
    lbx, ubx = problem.bounds(StartKind.STATE, x_init, sigma_init)
    lbg, ubg = nlp.lbg, nlp.ubg
    z0 = guess.z0 / nlp.scale
    if guess.collapsed > 0:
        lbx, ubx, lbg, ubg = inert_head(problem, guess.collapsed, z0, lbx, ubx)
    z0 = np.clip(z0, lbx, ubx)
    lams = guess.lams
    if guess.carry:
        lams = carry_multipliers(problem, warm_start, z0, params, (lbx, ubx), (lbg, ubg), expand)
    if solver is Solver.IPOPT:
        profile = SolverProfile.IPOPT_WARM if warm_start is not None else SolverProfile.IPOPT
    else:
        profile = SolverProfile.SQP

    def run(how: SolverProfile, z: np.ndarray, lams) -> Solution:
        return run_solver(
            problem, StartKind.STATE, how, expand, z, (lbx, ubx), params, lams, (lbg, ubg)
        )

    elapsed_s = 0.0
    if profile is SolverProfile.SQP and lams[1] is not None:
        # Fast path, from a state within ON_PATH of the previous solution. Should it not
        # converge, the robust path runs from the interpolated guess with zero multipliers.
        fast = run(SolverProfile.SQP_FAST, z0, lams)
        if fast.status == "Solve_Succeeded":
            return replace(fast, warm_multipliers=True)
        z0, lams = np.clip(guess.z_interp / nlp.scale, lbx, ubx), (None, None)
        elapsed_s = fast.solve_time_s
    try:
        sol = run(profile, z0, lams)
    except SolverError as exc:
        if warm_start is None and profile is SolverProfile.SQP:
            raise SolverError(
                f"{exc}; the SQP diverged from the cold guess (measured from N / 10 at "
                "N = 60 and 200): re-solve cold with solver='ipopt', or pass warm_start"
            ) from None
        raise
    return replace(
        sol, solve_time_s=sol.solve_time_s + elapsed_s, warm_multipliers=lams[1] is not None
    )
