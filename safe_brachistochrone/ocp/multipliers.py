"""The multipliers of a previous solution, moved onto a re-solve's grid.

On the remaining grid of a multiple-shooting re-solve (:func:`shift_multipliers`),
the continuity constraints' multipliers are the costates at the interval ends
(independent of the step), so they are interpolated in time; those of pointwise
constraints (the injury bound at the RK4 substeps, the stiffness and torque bounds)
approximate a multiplier density times the spacing of the points, so they are
interpolated and scaled by the ratio of the steps. On the previous grid both are
copies. For the collocation layout from a node of the previous solution the
multipliers keep their places (:func:`carry_multipliers`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from safe_brachistochrone.ocp.discrete import DiscreteProblem
from safe_brachistochrone.ocp.modes import SolverProfile, StartKind
from safe_brachistochrone.ocp.solution import Solution


def _interp_rows(rows, t_from, t_to) -> np.ndarray:
    return np.array([np.interp(t_to, t_from, r) for r in rows])


def _substep_points(t: np.ndarray, m: int) -> np.ndarray:
    """The times of the ``m`` RK4 substep ends of each interval of the node times ``t``."""
    sub = np.arange(1, m + 1) / m
    return (t[:-1, None] + sub[None, :] * np.diff(t)[:, None]).ravel()


def _shift_injury(problem, warm: Solution, times, c, ratio, lam_g) -> None:
    """Move the injury bound's multipliers into ``lam_g`` (the bound at the first active
    node: the node-0 block without a collapsed head, else the last substep of the last
    collapsed interval)."""
    N, m = problem.N, problem.substeps
    old_nlp, new_nlp = problem.nlp(warm.warm.start), problem.nlp(StartKind.STATE)
    lg_old, c_old, t_old = warm.warm.lam_g, warm.warm.collapsed, np.asarray(warm.t)
    inj_o, inj_n = old_nlp.blocks("injury"), new_nlp.blocks("injury")
    n_c = inj_o[0][1] - inj_o[0][0]
    (a_o, b_o), (a_n, b_n) = inj_o[1], inj_n[1]
    subs = lg_old[a_o:b_o].reshape(N * m, n_c).T
    first = lg_old[inj_o[0][0] : inj_o[0][1]] if c_old == 0 else subs[:, c_old * m - 1]
    vals = np.concatenate([np.reshape(first, (n_c, 1)), subs[:, c_old * m :]], axis=1)
    t_pts_old = np.concatenate([t_old[:1], _substep_points(t_old, m)])
    moved = _interp_rows(vals, t_pts_old, _substep_points(times, m)) * np.repeat(ratio, m)
    at_t0 = _interp_rows(vals, t_pts_old, times[:1])[:, 0]
    new_subs = np.concatenate([np.zeros((n_c, c * m)), moved], axis=1)
    if c == 0:
        lam_g[inj_n[0][0] : inj_n[0][1]] = at_t0
    else:
        new_subs[:, c * m - 1] = at_t0
    lam_g[a_n:b_n] = new_subs.T.ravel()


def _shift_bounds(problem, warm: Solution, times, c, ratio, costate0) -> np.ndarray:
    """``lam_x`` on the new grid: the initial node's bound takes minus the costate at ``t0``,
    the final node's is copied, the stiffness and torque bounds' are interpolated and scaled."""
    n, N = problem.plant.n, problem.N
    lay = problem.nlp(StartKind.STATE).layout
    t_old, c_old = np.asarray(warm.t), warm.warm.collapsed
    _, X_o, S_o, U_o = lay.split(warm.warm.lam_x)
    X_new = np.zeros((4 * n, N + 1))
    X_new[:, c] = -costate0[:, 0]
    X_new[:, N] = X_o[:, N]
    mid_old = 0.5 * (t_old[:-1] + t_old[1:])
    mid_new = 0.5 * (times[:-1] + times[1:])
    S_new = _interp_rows(S_o[:, c_old:], t_old, times) * np.append(ratio, ratio[-1])
    U_new = _interp_rows(U_o[:, c_old:], mid_old, mid_new) * ratio

    def head(values, rows):  # zeros (rows, c) before the values of the active part
        return np.concatenate([np.zeros((rows, c)), values], axis=1)

    return lay.join(0.0, X_new, head(S_new, n), head(U_new, n))


def shift_multipliers(problem: DiscreteProblem, warm: Solution, times: np.ndarray, c: int):
    """Multipliers ``(lam_x, lam_g)`` of ``warm`` on the re-solve's grid: nodes ``times`` (s),
    ``c`` collapsed intervals (module docstring). The bound fixing the first active node
    (the initial state) takes the negative of the costate at ``t0``, which keeps the
    stationarity there as it was at that node of ``warm``; the collapsed head is inert.
    Other blocks start at zero. ``(None, None)`` for the collocation layout, without a
    warm start, or when ``warm`` does not fit the problem's grid.
    """
    lay = problem.nlp(StartKind.STATE).layout
    data = warm.warm
    if lay.collocation or data is None or warm.N > problem.N:
        return None, None
    n, N = problem.plant.n, problem.N
    old_nlp, new_nlp = problem.nlp(data.start), problem.nlp(StartKind.STATE)
    c_old = int(data.collapsed)
    if N - c_old != warm.N:
        return None, None
    lg_old = data.lam_g
    t_old = np.asarray(warm.t)
    dt_old, dt_new = np.diff(t_old), np.diff(times)
    j_of = np.clip(np.searchsorted(t_old, times[:-1], side="right") - 1, 0, warm.N - 1)
    ratio = dt_new / dt_old[j_of]
    lam_g = np.zeros(new_nlp.lbg.size)
    (a_o, b_o), (a_n, b_n) = old_nlp.blocks("dynamics")[0], new_nlp.blocks("dynamics")[0]
    dyn = lg_old[a_o:b_o].reshape(N, 4 * n).T[:, c_old:]
    costate0 = _interp_rows(dyn, t_old[1:], times[:1])
    dyn_new = np.concatenate(
        [np.zeros((4 * n, c)), _interp_rows(dyn, t_old[1:], times[1:])], axis=1
    )
    lam_g[a_n:b_n] = dyn_new.T.ravel()
    _shift_injury(problem, warm, times, c, ratio, lam_g)
    (a_o, b_o), (a_n, b_n) = old_nlp.blocks("rest")[-1], new_nlp.blocks("rest")[-1]
    lam_g[a_n:b_n] = lg_old[a_o:b_o]
    lam_x = _shift_bounds(problem, warm, times, c, ratio, costate0)
    return lam_x, lam_g


def carry_multipliers(
    problem: DiscreteProblem, warm: Solution, z0, params, x_bounds, g_bounds, expand=True
):
    """``warm``'s multipliers on the same places, for the rest of it (collocation, from a node).

    Constraint multipliers are copied (the 'rest' block from the last one), zero on
    the dropped rows (both bounds infinite); those of fixed variables are their
    exact values at the scaled ``z0``, ``-(grad f + J' lam_g)``, from one Jacobian
    evaluation under ``params``.
    """
    data = warm.warm
    old_nlp, new_nlp = problem.nlp(data.start), problem.nlp(StartKind.STATE)
    lam_g = np.zeros(new_nlp.lbg.size)
    old_blocks = [b for b in old_nlp.g_kinds if b[0] != "rest"]
    new_blocks = [b for b in new_nlp.g_kinds if b[0] != "rest"]
    pairs = list(zip(old_blocks, new_blocks, strict=True))
    pairs.append((("rest", *old_nlp.blocks("rest")[-1]), ("rest", *new_nlp.blocks("rest")[-1])))
    for (_, a_o, b_o), (_, a_n, b_n) in pairs:
        lam_g[a_n:b_n] = data.lam_g[a_o:b_o]
    lbg, ubg = g_bounds
    lam_g[~np.isfinite(lbg) & ~np.isfinite(ubg)] = 0.0
    lam_x = np.array(data.lam_x, dtype=float)
    solver = problem.solver_function(StartKind.STATE, SolverProfile.SQP_FAST, expand)
    _, grad_f, _, jac_g = solver.get_function("nlp_jac_fg")(z0, params)
    residual = np.asarray(grad_f).ravel() + np.asarray(ca.mtimes(jac_g.T, lam_g)).ravel()
    fixed = x_bounds[0] == x_bounds[1]
    lam_x[fixed] = -residual[fixed]
    return lam_x, lam_g
