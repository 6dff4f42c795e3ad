"""The safety filter's quadratic program: its exact closed form and its OSQP set-up.

Per joint the filter's QP is ``min w_t (tau - tau_d)^2 + w_s (sigma - sigma_d)^2``
over ``|tau| <= c sigma`` and ``sigma_lo <= sigma <= sigma_up``
(:mod:`safe_brachistochrone.control.safety_filter`). :func:`closed_form_joint`
solves it exactly in a few float operations (the filter's production path),
:func:`closed_form_solution` exactly too by enumerating the active sets (its
check); the other functions build the sparse problem that OSQP, the filter's
reference path (:mod:`safe_brachistochrone.control.filter_osqp`), solves. OSQP
works on normalised variables ``x = (tau / (c sigma_hi), sigma / sigma_hi)``,
all of order one, so that its
default step size rho suits every arm. Rows, in blocks of ``n``:
``tau' - sigma' <= 0 | tau' + sigma' >= 0 | sigma' in range | a sigma' <= b``,
the injury row. For the linear rule ``a = |qdot| sigma_hi / K_sigma`` (the
measured speed over the speed at which 100 % becomes unsafe) and ``b = 1``;
for any other model ``a = 1`` and ``b = sigma_bound(|qdot|) / sigma_hi``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import osqp
import pinocchio as pin
import scipy.sparse as sp

from safe_brachistochrone.errors import InvalidInputError

SigmaBound = Callable[[np.ndarray], np.ndarray]
"""``sigma_bound(speed)``: the largest safe stiffness per joint (N m/rad) at ``|qdot|`` (rad/s)."""


def closed_form_joint(
    tau_d: float, sigma_d: float, lo: float, up: float, c: float, w_t: float, w_s: float
) -> tuple[float, float]:
    """The filter's QP of one joint solved in closed form: ``(tau, sigma)``, N m and N m/rad.

    ``min w_t (t - tau_d)^2 + w_s (s - sigma_d)^2`` over ``|t| <= c s``,
    ``lo <= s <= up`` (``0 < lo <= up``, ``c > 0``). Without the torque rows the
    minimiser is ``(tau_d, clip(sigma_d, lo, up))``; when that meets
    ``|tau_d| <= c s`` it is the answer, and the filter leaves the request as
    it is. Otherwise the row on the side of ``tau_d`` is active (the problem
    is convex: an inactive row at the optimum would make the unconstrained
    point optimal), so ``t = k s`` with ``k = c sign(tau_d)`` and ``s``
    minimises the one-dimensional convex quadratic
    ``w_t (k s - tau_d)^2 + w_s (s - sigma_d)^2`` on ``[lo, up]``: its
    stationary point ``(w_t c |tau_d| + w_s sigma_d) / (w_t c^2 + w_s)``
    clipped to the range. Plain floats, a few operations: the filter's
    production path (:func:`closed_form_solution` enumerates the active sets
    instead, as a check).
    """
    s = min(max(sigma_d, lo), up)
    if abs(tau_d) <= c * s:
        return tau_d, s
    s = (w_t * c * abs(tau_d) + w_s * sigma_d) / (w_t * c * c + w_s)
    s = min(max(s, lo), up)
    t = c * s
    return (t if tau_d > 0.0 else -t), s


def closed_form_solution(
    tau_desired: np.ndarray,
    sigma_desired: np.ndarray,
    sigma_lower: np.ndarray,
    sigma_upper: np.ndarray,
    capacity: np.ndarray,
    weight_tau: np.ndarray,
    weight_sigma: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact solution of the filter's QP, joint by joint, by enumerating active sets.

    The slow, obvious reference of :func:`closed_form_joint`.

    Per joint the QP is ``min w_t (t - t_d)^2 + w_s (s - s_d)^2`` over
    ``|t| <= c s``, ``s_lo <= s <= s_up`` with ``0 < s_lo <= s_up``. A strictly
    convex QP's minimiser solves the equality-constrained problem of its active
    set, so the cheapest feasible candidate among all active sets is the
    minimiser: none; ``s = s_lo``; ``s = s_up``; ``t = k s`` for ``k = +-c``
    (``s = (w_t k t_d + w_s s_d) / (w_t k^2 + w_s)``); and ``t = k s`` with
    ``s`` at a bound. Vectorised over joints; torques in N m, stiffnesses in
    N m/rad, ``c`` in rad, weights in 1/(N m)^2 and (rad/(N m))^2.
    """
    td, sd = np.asarray(tau_desired, float), np.asarray(sigma_desired, float)
    lo, up, c = (
        np.asarray(sigma_lower, float),
        np.asarray(sigma_upper, float),
        np.asarray(capacity, float),
    )
    wt, ws = np.asarray(weight_tau, float), np.asarray(weight_sigma, float)
    cands_t, cands_s = [td, td, td], [sd, lo, up]
    for k in (c, -c):
        s_free = (wt * k * td + ws * sd) / (wt * k * k + ws)
        cands_t += [k * s_free, k * lo, k * up]
        cands_s += [s_free, lo, up]
    T, S = np.array(cands_t), np.array(cands_s)
    scale = np.maximum(1.0, np.maximum(np.abs(td), c * up))
    tol = 1e-12 * scale
    feasible = (S >= lo - 1e-12 * up) & (S <= up + 1e-12 * up) & (np.abs(T) <= c * S + tol)
    cost = np.where(feasible, wt * (T - td) ** 2 + ws * (S - sd) ** 2, np.inf)
    best = np.argmin(cost, axis=0)
    cols = np.arange(td.shape[0])
    return T[best, cols], S[best, cols]


def constraint_matrix(n: int) -> tuple[sp.csc_matrix, np.ndarray]:
    """The ``(4 n, 2 n)`` constraint matrix (module docstring) and, per joint, the
    position in its ``data`` of the injury row's coefficient (column ``n + j``, row ``3 n + j``)."""
    rows, cols, vals = [], [], []
    for j in range(n):
        rows += [j, n + j, j, n + j, 2 * n + j, 3 * n + j]
        cols += [j, j, n + j, n + j, n + j, n + j]
        vals += [1.0, 1.0, -1.0, 1.0, 1.0, 1.0]
    A = sp.csc_matrix((vals, (rows, cols)), shape=(4 * n, 2 * n))
    A.sort_indices()
    injury_idx = np.array(
        [
            next(
                k for k in range(A.indptr[n + j], A.indptr[n + j + 1]) if A.indices[k] == 3 * n + j
            )
            for j in range(n)
        ]
    )
    return A, injury_idx


def initial_bounds(lo_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row bounds ``l, u``; the injury row at its unbounded 1. ``lo_n = sigma_lo / sigma_hi``."""
    n = lo_n.shape[0]
    inf = np.inf
    lower = np.r_[np.full(n, -inf), np.zeros(n), lo_n, np.full(n, -inf)]
    upper = np.r_[np.zeros(n), np.full(n, inf), np.ones(n), np.ones(n)]
    return lower, upper


def compiled_core(solver: osqp.OSQP):
    """The compiled solver inside ``solver``, or ``None`` where it lacks what the fast path uses.

    ``OSQP.solve()`` copies some twenty info fields into a Namespace on every
    call (about half of a step's time); the compiled solver it wraps gives
    status, iterations and ``x`` directly.
    """
    core = getattr(solver, "_solver", None)
    needed = ("solve", "info", "solution", "update_data_vec", "update_data_mat")
    return core if all(hasattr(core, a) for a in needed) else None


def positive_per_joint(value, name: str, n: int | None = None) -> np.ndarray:
    """``value`` as a 1-D array of positive finite numbers, a scalar broadcast to ``n`` joints."""
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if n is not None and arr.shape == (1,):
        arr = np.full(n, arr[0])
    if arr.ndim != 1 or (n is not None and arr.shape != (n,)):
        raise InvalidInputError(
            f"{name} must be a scalar or one value per joint ({n}), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InvalidInputError(f"{name} must be positive and finite, got {arr}")
    return arr


def tabulated_sigma_bound(arm, safety, lo: float, hi: float, samples: int) -> SigmaBound:
    """Per joint, the speed limit ``v_max(sigma)`` of ``safety`` inverted on a table.

    ``safety.for_joint`` of the joint's VSA model (the link inertia being the
    arm's at ``q = 0``) is sampled at ``samples`` stiffnesses geometrically
    spaced on ``[lo, hi]`` times ``sigma_max``; ``sigma_bound(v)`` is the largest
    table entry whose ``v_max`` is at least ``v`` (conservative: never above the
    model's bound), and 0 where none is.
    """
    inertia = np.diag(pin.crba(arm.model, arm.model.createData(), np.zeros(arm.nq)))
    tables = []
    for j, act in enumerate(arm.actuators):
        joint = act.to_vsa_joint(link_inertia=float(inertia[j]))
        grid = np.geomspace(lo * act.sigma_max, hi * act.sigma_max, samples)
        v = np.asarray(safety.for_joint(joint).v_max(grid), dtype=float)
        if np.any(np.diff(v) > 1e-12 * v[:-1]):
            raise InvalidInputError(
                f"{type(safety).__name__}: v_max(sigma) must not grow with sigma (joint {j})"
            )
        tables.append((grid, v))

    def sigma_bound(speed: np.ndarray) -> np.ndarray:
        out = np.empty(len(tables))
        for j, (grid, v) in enumerate(tables):
            ok = np.nonzero(v >= speed[j])[0]
            out[j] = grid[ok[-1]] if ok.size else 0.0
        return out

    return sigma_bound


TARGET_RANGE = 1e6
"""Torque targets beyond this many times a joint's largest torque ``c sigma_hi``, and
stiffness targets beyond this many times ``sigma_hi``, are clipped there by
:func:`clip_targets`."""


def target_caps(capacity, sigma_lo, sigma_hi, K_sigma) -> tuple[list, list, list | None]:
    """Per joint, the torque (N m), stiffness (N m/rad) and speed (rad/s) caps of
    :func:`clip_targets`; no speed cap (``None``) for an injury model other than linear."""
    speed = None if K_sigma is None else (2.0 * K_sigma / sigma_lo).tolist()
    return (TARGET_RANGE * capacity * sigma_hi).tolist(), (TARGET_RANGE * sigma_hi).tolist(), speed


def clip_targets(tc, fr, sd, qd, caps) -> tuple[list[float], list[float], list[float]]:
    """The targets ``tau_C + F_R`` and ``sigma_law``, and the speeds ``|qdot|``, clipped to
    where they change the answer (lists of floats per joint; ``caps`` from :func:`target_caps`).

    A torque target beyond :data:`TARGET_RANGE` times the largest torque ``c
    sigma_hi`` (a stiffness target beyond ``TARGET_RANGE sigma_hi``) asks for the
    most the joint has: it is clipped there, so the QP's data stay far from
    overflow (a target of 1e160 N m squared is inf). Under the linear rule a speed
    above ``K / sigma_lo`` already forces the softest stiffness; it is clipped to
    twice that, which leaves the answer unchanged.
    """
    t_cap, s_cap, v_cap = caps
    tau_d, sigma_d, speed = [], [], []
    for j in range(len(tc)):
        tau_d.append(min(max(tc[j] + fr[j], -t_cap[j]), t_cap[j]))
        sigma_d.append(min(max(sd[j], -s_cap[j]), s_cap[j]))
        v = abs(qd[j])
        speed.append(v if v_cap is None else min(v, v_cap[j]))
    return tau_d, sigma_d, speed
