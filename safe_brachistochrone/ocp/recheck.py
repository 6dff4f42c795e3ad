"""The re-check of a solved safe brachistochrone, independent of the solver's own tolerances.

After each solve the node states are compared with a 16 times finer RK4
re-integration of every interval, the injury ratios are evaluated at every fine
substep, and the torque, stiffness and rate bounds are measured, each relative to
its scale (:func:`extract_solution`). A converged solve counts as a success only
within :data:`CHECK_TOLERANCES`. :func:`simulate` re-simulates the controls with an
adaptive integrator (DOP853).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from safe_brachistochrone.errors import SolverError
from safe_brachistochrone.ocp.plant import Plant
from safe_brachistochrone.ocp.solution import Solution
from safe_brachistochrone.ocp.transcription import Layout, collapsed_count

CHECK_TOLERANCES = {"dynamics": 1e-3, "bounds": 1e-6, "injury": 1e-2}
"""Largest relative re-checked violations for which a converged solve counts as a success.

``dynamics``: node states against a 16 times finer RK4 re-integration, relative to
the state scales. ``bounds``: torque, stiffness and rate bounds (the solver's
tolerance). ``injury``: relative excess of the speed over the bound between the points
where it is enforced (the RK4 substeps or collocation midpoints), an O(dt^2) effect.
"""


def _rk4_substep(plant: Plant) -> ca.Function:
    """One RK4 step over the fraction ``[a, b]`` of an interval of ``dt`` s, ``sigma`` linear
    from ``s0`` to ``s1`` over the interval: ``(x, u, s0, s1, dt, a, b) -> x_next``."""
    n = plant.n
    x, u = ca.SX.sym("x", 4 * n), ca.SX.sym("u", n)
    s0, s1 = ca.SX.sym("s0", n), ca.SX.sym("s1", n)
    dt, a, b = ca.SX.sym("dt"), ca.SX.sym("a"), ca.SX.sym("b")
    h = dt * (b - a)
    sa, sm, sb = s0 + a * (s1 - s0), s0 + 0.5 * (a + b) * (s1 - s0), s0 + b * (s1 - s0)
    k1 = plant.ode(x, u, sa)
    k2 = plant.ode(x + 0.5 * h * k1, u, sm)
    k3 = plant.ode(x + 0.5 * h * k2, u, sm)
    k4 = plant.ode(x + h * k3, u, sb)
    return ca.Function(
        "rk4_sub", [x, u, s0, s1, dt, a, b], [x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)]
    )


def fine_check_function(plant: Plant, N: int, substeps: int, x_scale: np.ndarray) -> ca.Function:
    """``(X, U, S, dt (1, N), P) -> (dynamics, injury excess, excess below the lower bound)``.

    The node states against a 16 times finer RK4 re-integration of the plant's ODE on
    each interval (largest error relative to the state scales ``x_scale``; independent
    of the transcription's own integrator, which may be an exact flow), and the injury
    ratios at every fine substep and node (largest ``r - 1`` and ``safety_lower - r``).
    The fine steps are a loop (``mapaccum``), not an unrolled graph, so the check builds
    in milliseconds; it is evaluated in one call (only three numbers leave CasADi).
    """
    n = plant.n
    m = 16 * substeps
    n_p = plant.safety.size1_in(2)
    fracs = np.arange(m + 1) / m
    acc = _rk4_substep(plant).mapaccum("fine_acc", m)
    x0, u = ca.MX.sym("x0", 4 * n), ca.MX.sym("u", n)
    s0, s1, h = ca.MX.sym("s0", n), ca.MX.sym("s1", n), ca.MX.sym("h")
    interval = ca.Function(
        "fine_interval",
        [x0, u, s0, s1, h],
        [
            acc(
                x0,
                ca.repmat(u, 1, m),
                ca.repmat(s0, 1, m),
                ca.repmat(s1, 1, m),
                ca.repmat(h, 1, m),
                ca.DM(fracs[:-1]).T,
                ca.DM(fracs[1:]).T,
            )
        ],
    )
    X = ca.MX.sym("X", 4 * n, N + 1)
    U = ca.MX.sym("U", n, N)
    S = ca.MX.sym("S", n, N + 1)
    dt = ca.MX.sym("dt", 1, N)
    P = ca.MX.sym("P", n_p, N + 1)
    samples = interval.map(N, "serial")(X[:, :-1], U, S[:, :-1], S[:, 1:], dt)
    X_end = samples[:, m - 1 :: m]
    dyn = ca.mmax(ca.fabs(X_end - X[:, 1:]) / ca.repmat(ca.DM(x_scale), 1, N))
    frac = ca.DM(np.tile(fracs[1:], N)).T
    k_of = np.repeat(np.arange(N), m)
    S_fine = S[:, k_of] + ca.repmat(frac, n, 1) * (S[:, k_of + 1] - S[:, k_of])
    r = plant.safety.map(N + 1 + N * m, "serial")(
        ca.horzcat(X, samples), ca.horzcat(S, S_fine), ca.horzcat(P, P[:, k_of])
    )
    lower = plant.safety_lower if np.isfinite(plant.safety_lower) else -1e300
    return ca.Function("fine_check", [X, U, S, dt, P], [dyn, ca.mmax(r) - 1.0, lower - ca.mmin(r)])


def _bound_violations(plant: Plant, S: np.ndarray, U: np.ndarray, dt: np.ndarray) -> dict:
    """The largest relative excess over the stiffness, torque and stiffness-rate bounds (>= 0)."""
    stiffness = max(
        np.max((plant.sigma_min[:, None] - S) / plant.sigma_min[:, None]),
        np.max((S - plant.sigma_max[:, None]) / plant.sigma_max[:, None]),
    )
    torque = 0.0
    if plant.torque_max is not None:
        torque = np.max(np.abs(U) / plant.torque_max[:, None] - 1)
    if plant.capacity is not None:
        lim = plant.capacity[:, None] * np.minimum(S[:, :-1], S[:, 1:])
        torque = max(torque, np.max(np.abs(U) / lim - 1))
    rate = 0.0
    if plant.sigma_rate_max is not None:
        active = dt > 0
        excess = np.abs(np.diff(S, axis=1))[:, active] / (
            plant.sigma_rate_max[:, None] * dt[active]
        )
        rate = np.max(excess - 1, initial=0.0)
    return {
        "stiffness": max(float(stiffness), 0.0),
        "torque": max(float(torque), 0.0),
        "stiffness_rate": max(float(rate), 0.0),
    }


_CHECK_NAMES = {
    "dynamics": "dynamics (node states against a finer re-integration)",
    "bounds": "bounds",
    "injury": "injury bound",
}


def describe_failure(violations: dict, status: str, converged: bool) -> str:
    """Why a solve is not a success: the solver's status, and each check over its tolerance
    with its size (``"injury bound: 3.8 % over the bound (tolerance 1 %)"``)."""
    parts = [] if converged else [f"the solver did not converge (status {status!r})"]
    for key, tol in CHECK_TOLERANCES.items():
        value = violations.get(key, 0.0)
        if value > tol:
            detail = ""
            if key == "bounds":
                worst = max(
                    ("stiffness", "torque", "stiffness_rate"), key=lambda k: violations.get(k, 0)
                )
                detail = f" ({worst.replace('_', ' ')})"
            parts.append(
                f"{_CHECK_NAMES[key]}{detail}: {100 * value:.3g} % over (tolerance {100 * tol:g} %)"
            )
    return "; ".join(parts)


def extract_solution(
    plant: Plant, layout: Layout, fine: ca.Function, z: np.ndarray, p: np.ndarray
) -> Solution:
    """The motion of the physical decision vector ``z`` under parameters ``p``, re-checked.

    ``fine`` is :func:`fine_check_function` of the problem. The solver report is left
    blank (``success=False``, no status) for the caller to fill in.

    Raises:
        SolverError: ``z`` has non-finite entries.
    """
    n, N = plant.n, layout.N
    T, X, S, U = layout.split(z)
    if not np.all(np.isfinite(z)):
        raise SolverError("the solver returned non-finite values")
    weights = p[1 : 1 + N]
    # Intervals of zero weight (a re-solve's collapsed head) sit at the initial state:
    # the solution is the rest, and the head is checked as copies of its first node.
    c = collapsed_count(weights)
    X_chk, S_chk = X.copy(), S.copy()
    X_chk[:, :c], S_chk[:, :c] = X[:, c : c + 1], S[:, c : c + 1]
    dyn, over, under = (
        float(v)
        for v in fine(X_chk, U, S_chk, T * weights[None, :], p[1 + N :].reshape(N + 1, -1).T)
    )
    t = float(T) * np.concatenate([[0.0], np.cumsum(weights[c:])])
    t[-1] = float(T)
    X, S, U = X[:, c:], S[:, c:], U[:, c:]
    injury = max(over, under, 0.0)
    bounds = _bound_violations(plant, S, U, np.diff(t))
    violations = {"dynamics": dyn, "bounds": max(bounds.values()), "injury": injury, **bounds}
    squeeze = (lambda a: a[0]) if n == 1 else (lambda a: a)
    return Solution(
        T=float(T),
        t=t,
        q=squeeze(X[:n]),
        qdot=squeeze(X[n : 2 * n]),
        theta=squeeze(X[2 * n : 3 * n]),
        theta_dot=squeeze(X[3 * n :]),
        sigma=squeeze(S),
        u=squeeze(U),
        success=False,
        status="",
        iterations=0,
        solve_time_s=0.0,
        max_violation=max(dyn, violations["bounds"], injury),
        violations=violations,
    )


def _initial_state(sol: Solution) -> np.ndarray:
    rows = (sol.q, sol.qdot, sol.theta, sol.theta_dot)
    return np.concatenate([np.atleast_1d(np.atleast_2d(a)[:, 0]) for a in rows])


def simulate(plant: Plant, sol: Solution, rtol: float = 1e-10, atol: float = 1e-12):
    """Re-simulate ``sol``'s controls with ``scipy.integrate.solve_ivp`` (DOP853).

    ``u`` piecewise constant and ``sigma`` linear between nodes, from the
    solution's initial state. Returns ``(t, x, sigma)``: times (s), the state
    ``x`` of shape ``(4n, len(t))`` sampled at 20 points per interval, and ``sigma``
    (N m/rad) there.
    """
    U = np.atleast_2d(sol.u)
    S = np.atleast_2d(sol.sigma)
    x = _initial_state(sol)
    ode = plant.ode
    ts, xs, ss = [], [], []
    for k in range(sol.N):
        t0, t1 = sol.t[k], sol.t[k + 1]

        def rhs(t, y, k=k, t0=t0, t1=t1):
            s = S[:, k] + (t - t0) / (t1 - t0) * (S[:, k + 1] - S[:, k])
            return np.asarray(ode(y, U[:, k], s)).ravel()

        grid = np.linspace(t0, t1, 21)[1:]
        r = solve_ivp(rhs, (t0, t1), x, method="DOP853", rtol=rtol, atol=atol, t_eval=grid)
        x = r.y[:, -1]
        ts.append(grid)
        xs.append(r.y)
        ss.append(
            S[:, k : k + 1] + (grid - t0) / (t1 - t0) * (S[:, k + 1 : k + 2] - S[:, k : k + 1])
        )
    return np.concatenate(ts), np.concatenate(xs, axis=1), np.concatenate(ss, axis=1)
