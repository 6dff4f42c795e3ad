"""Direct multiple shooting of the safe brachistochrone for ``n`` elastic joints (CasADi).

The plant (:class:`Plant`) gives the state equation of ``x = (q, qdot, theta,
theta_dot)`` under rotor torques ``u`` and stiffnesses ``sigma``, and the
injury bound as relative constraints ``c(x, sigma, p) <= 0``. The transcription:

- free final time ``T``, steps ``dt_k = T w_k`` with fixed weights ``w`` (a
  parameter; ``w_k = 1 / N`` for a solve from rest; a re-solve keeps the
  previous solution's remaining grid, and intervals of zero weight are then
  collapsed onto the initial state);
- ``u`` piecewise constant, ``sigma`` a decision variable at every node and
  linear in between (the state ``sigma`` under a piecewise-constant rate),
  with ``|sigma_{k+1} - sigma_k| <= sigma_rate_max dt`` when a rate bound is set;
- each interval integrated by ``substeps`` RK4 steps (multiple shooting);
  the injury bound holds at every node and at every RK4 substep state inside
  the intervals (``substeps`` points per interval); or, for plants with an
  inverse-dynamics residual (the arm), Hermite-Simpson collocation with the
  link accelerations as variables and the bound at nodes and midpoints;
- rest to rest: speeds zero at both ends and the spring holding gravity,
  ``sigma (theta - q) = g(q)``, so that the arm rests before and after;
- objective ``T`` plus a light regularisation of the stiffness, which is not
  unique where the injury bound is inactive::

      rho T_ref [ mean(((sigma_max - sigma) / range)^2)
                  + 0.01 mean((N (sigma_{k+1} - sigma_k) / range)^2) ]

  The first term picks, among the stiffness profiles of equal time, the
  stiffest one ("stiff and slow"); the second keeps it smooth. With the
  default ``rho = 1e-4`` it is at most ``1e-4`` of ``T_ref`` and, measured on
  the design example (N = 50), changes ``T`` by 3e-11 relative against
  ``rho = 0`` (by 1e-4 at ``rho = 1e-3``): it moves the stiffness only where
  the time does not care. Its weights are per node and per interval, whatever
  ``w``: on a re-solve's remaining grid the terms of the nodes still ahead are
  those of the first solve.

Variables are scaled to order one (angles by the motion, speeds by the cap,
stiffness by ``sigma_max``, torques by their bound, ``T`` by its guess).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Plant:
    """What the transcription needs to know about ``n`` elastic joints (SI units).

    Attributes:
        n: number of joints.
        ode: casadi Function ``(x[4n], u[n], sigma[n]) -> xdot[4n]``.
        safety: casadi Function ``(x[4n], sigma[n], p[n_p]) -> r[n_c]``, relative
            injury ratios with ``safety_lower <= r <= 1`` (``v / v_max`` two-sided,
            ``safety_lower = -1``, or ``|v|^2 / v_max^2``, ``safety_lower = -inf``).
        safety_params: ``(q0, qf, N) -> (n_p, N + 1)`` node parameters of ``safety``.
        sigma_min, sigma_max: stiffness bounds, N m/rad.
        sigma_rate_max: stiffness-rate bounds, N m/(rad s), or ``None``.
        torque_max: ``|u| <= torque_max`` (N m), or ``None`` when ``capacity`` is used.
        capacity: ``|u| <= capacity * sigma`` (rad), or ``None``.
        gravity: casadi Function ``q -> g(q)`` or ``None`` (no gravity).
        inertia: ``q -> (n, n)`` numpy link inertia matrix, for the initial guess.
        rotor_inertia: kg m^2 per joint.
        speed_cap: ``(q0, qf) -> (n,)`` largest joint speeds the injury bound can
            allow anywhere (at ``sigma_min``), rad/s, for the guess and the
            infeasibility check.
        sigma_guess: ``(qdot (n, N+1)) -> sigma (n, N+1)``, the stiffest safe profile.
        describe_injury: one line naming the injury bound, for error messages.
        rigorous_time_bounds: the rigid bang-bang time and ``|dq| / speed_cap`` are
            true lower bounds on ``T`` (one joint without gravity); else they only
            seed the guess.
        q_lower, q_upper: joint position limits, rad, or ``None``.
        link_residual: casadi Function ``(x[4n], qdd[n], sigma[n]) -> r[n]``, the
            link dynamics in inverse form (``rnea(q, qd, qdd) + D qd - sigma (theta - q)``).
            When given, the problem is transcribed by Hermite-Simpson collocation
            with the link accelerations as variables (no mass-matrix inverse in
            the graph), else by RK4 multiple shooting of ``ode``.
        omega_max: fastest natural frequency, rad/s (picks the RK4 substeps).
    """

    n: int
    ode: ca.Function
    safety: ca.Function
    safety_params: Callable[[np.ndarray, np.ndarray, int], np.ndarray]
    sigma_min: np.ndarray
    sigma_max: np.ndarray
    sigma_rate_max: np.ndarray | None
    torque_max: np.ndarray | None
    capacity: np.ndarray | None
    gravity: ca.Function | None
    inertia: Callable[[np.ndarray], np.ndarray]
    rotor_inertia: np.ndarray
    speed_cap: Callable[[np.ndarray, np.ndarray], np.ndarray]
    sigma_guess: Callable[[np.ndarray], np.ndarray]
    describe_injury: str
    rigorous_time_bounds: bool = True
    q_lower: np.ndarray | None = None
    q_upper: np.ndarray | None = None
    link_residual: ca.Function | None = None
    omega_max: float = 0.0
    safety_lower: float = -np.inf


def rk4_function(ode: ca.Function, n: int, substeps: int, name: str) -> ca.Function:
    """``(x, u, sigma0, sigma1, dt) -> (x_end, X_samples[4n, substeps])``, sigma linear."""
    x = ca.SX.sym("x", 4 * n)
    u = ca.SX.sym("u", n)
    s0 = ca.SX.sym("s0", n)
    s1 = ca.SX.sym("s1", n)
    dt = ca.SX.sym("dt")
    h = dt / substeps
    samples = []
    xk = x
    for i in range(substeps):
        a, b = i / substeps, (i + 1) / substeps
        sa, sm, sb = s0 + a * (s1 - s0), s0 + 0.5 * (a + b) * (s1 - s0), s0 + b * (s1 - s0)
        k1 = ode(xk, u, sa)
        k2 = ode(xk + 0.5 * h * k1, u, sm)
        k3 = ode(xk + 0.5 * h * k2, u, sm)
        k4 = ode(xk + h * k3, u, sb)
        xk = xk + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        samples.append(xk)
    return ca.Function(name, [x, u, s0, s1, dt], [xk, ca.horzcat(*samples)])


@dataclass
class Layout:
    """Where ``T``, states, stiffnesses, torques and collocation extras sit in the decision vector.

    Order: ``T``, ``X (4n, N+1)``, ``S (n, N+1)``, ``U (n, N)``, then for
    Hermite-Simpson ``A (n, N+1)`` (link accelerations at the nodes),
    ``XM (4n, N)`` and ``AM (n, N)`` (state and link acceleration at the midpoints).
    """

    n: int
    N: int
    collocation: bool = False

    @property
    def size(self) -> int:
        n, N = self.n, self.N
        base = 1 + 4 * n * (N + 1) + n * (N + 1) + n * N
        return base + (n * (N + 1) + 4 * n * N + n * N if self.collocation else 0)

    def _blocks(self):
        n, N = self.n, self.N
        shapes = [(4 * n, N + 1), (n, N + 1), (n, N)]
        if self.collocation:
            shapes += [(n, N + 1), (4 * n, N), (n, N)]
        return shapes

    def _split_all(self, z):
        out, i = [z[0]], 1
        for rows, cols in self._blocks():
            block = z[i : i + rows * cols]
            i += rows * cols
            out.append(
                block.reshape(cols, rows).T
                if isinstance(z, np.ndarray)
                else ca.reshape(block, rows, cols)
            )
        return out

    def split(self, z):
        """``(T, X (4n, N+1), S (n, N+1), U (n, N))`` of a (casadi or numpy) vector."""
        return tuple(self._split_all(z)[:4])

    def extras(self, z):
        """``(A, XM, AM)`` of a collocation layout."""
        return tuple(self._split_all(z)[4:])

    def join(self, T, X, S, U, *extras) -> np.ndarray:
        blocks = [X, S, U, *extras]
        if self.collocation and not extras:
            blocks += [np.zeros(shape) for shape in self._blocks()[3:]]
        return np.concatenate([[T]] + [np.asarray(b, dtype=float).T.ravel() for b in blocks])


@dataclass
class NLP:
    """The transcribed problem: casadi ``nlp`` dict pieces and the scaled layout."""

    layout: Layout
    scale: np.ndarray
    nlp: dict
    g_kinds: list[tuple[str, int, int]]  # (kind, start, stop) slices of g
    lbg: np.ndarray
    ubg: np.ndarray
    substeps: int

    def blocks(self, kind: str) -> list[tuple[int, int]]:
        """The ``(start, stop)`` slices of ``g`` of one kind, in order."""
        return [(a, b) for kd, a, b in self.g_kinds if kd == kind]


def transcribe(
    plant: Plant,
    N: int,
    start: str,
    substeps: int,
    rho: float,
    x_scale: np.ndarray,
    T_scale: float,
    n_params: int,
) -> NLP:
    """Build the scaled NLP (MX graph with mapped SX integrator and constraints).

    ``start`` is ``"rest"`` (speeds zero, spring holding gravity) or ``"state"``
    (the whole initial state fixed by bounds). The NLP's parameter vector is
    ``[T_ref, w (N interval weights, summing to one), vec(safety params (n_p, N+1))]``.
    """
    n = plant.n
    hs = plant.link_residual is not None
    lay = Layout(n, N, hs)
    s_scale = plant.sigma_max
    u_scale = plant.torque_max if plant.torque_max is not None else plant.capacity * plant.sigma_max
    tile = lambda v, cols: np.tile(np.asarray(v, float)[:, None], (1, cols))  # noqa: E731
    a_scale = x_scale[n : 2 * n] / T_scale
    blocks = [tile(x_scale, N + 1), tile(s_scale, N + 1), tile(u_scale, N)]
    if hs:
        blocks += [tile(a_scale, N + 1), tile(x_scale, N), tile(a_scale, N)]
    scale = lay.join(T_scale, *blocks)
    z = ca.MX.sym("z", lay.size)
    p = ca.MX.sym("p", 1 + N + n_params * (N + 1))
    T, X, S, U = lay.split(z * scale)
    T_ref = p[0]
    dt = T * p[1 : 1 + N].T  # (1, N) interval lengths
    P = ca.reshape(p[1 + N :], n_params, N + 1)
    g_parts, lbg, ubg, kinds = [], [], [], []
    lo_r = plant.safety_lower

    def add(kind: str, expr, lo: float, hi: float):
        expr = ca.vec(expr)
        start_i = sum(e.size1() for e in g_parts)
        g_parts.append(expr)
        lbg.append(np.full(expr.size1(), lo))
        ubg.append(np.full(expr.size1(), hi))
        kinds.append((kind, start_i, start_i + expr.size1()))

    xs = ca.repmat(ca.DM(x_scale), 1, N)
    if hs:
        A, XM, AM = lay.extras(z * scale)
        J_r = ca.repmat(ca.DM(plant.rotor_inertia), 1, N)

        def f_of(Xc, Ac, Sc):  # xdot under the interval's torque U
            q, qd, th, thd = Xc[:n, :], Xc[n : 2 * n, :], Xc[2 * n : 3 * n, :], Xc[3 * n :, :]
            return ca.vertcat(qd, Ac, thd, (U - Sc * (th - q)) / J_r)

        S_mid = 0.5 * (S[:, :-1] + S[:, 1:])
        f_left = f_of(X[:, :-1], A[:, :-1], S[:, :-1])
        f_right = f_of(X[:, 1:], A[:, 1:], S[:, 1:])
        f_mid = f_of(XM, AM, S_mid)
        h = ca.repmat(dt, 4 * n, 1)
        add(
            "dynamics",
            (XM - 0.5 * (X[:, :-1] + X[:, 1:]) - h / 8 * (f_left - f_right)) / xs,
            0.0,
            0.0,
        )
        add(
            "dynamics",
            (X[:, 1:] - X[:, :-1] - h / 6 * (f_left + 4 * f_mid + f_right)) / xs,
            0.0,
            0.0,
        )
        us_n = ca.DM(u_scale)
        add(
            "dynamics",
            plant.link_residual.map(N + 1, "serial")(X, A, S) / ca.repmat(us_n, 1, N + 1),
            0.0,
            0.0,
        )
        add(
            "dynamics",
            plant.link_residual.map(N, "serial")(XM, AM, S_mid) / ca.repmat(us_n, 1, N),
            0.0,
            0.0,
        )
        # The injury bound at the nodes and the midpoints.
        add("injury", plant.safety.map(N + 1, "serial")(X, S, P), lo_r, 1.0)
        add("injury", plant.safety.map(N, "serial")(XM, S_mid, P[:, :-1]), lo_r, 1.0)
    else:
        step = rk4_function(plant.ode, n, substeps, "step").map(N, "serial")
        X_end, X_samples = step(X[:, :-1], U, S[:, :-1], S[:, 1:], dt)
        add("dynamics", (X_end - X[:, 1:]) / xs, 0.0, 0.0)
        # The injury bound at node 0 and at every RK4 substep state (the last of each
        # interval is the next node), with sigma interpolated linearly.
        frac = np.tile(np.arange(1, substeps + 1) / substeps, N)
        k_of = np.repeat(np.arange(N), substeps)
        S_sub = S[:, k_of] + ca.repmat(ca.DM(frac).T, n, 1) * (S[:, k_of + 1] - S[:, k_of])
        add("injury", plant.safety(X[:, 0], S[:, 0], P[:, 0]), lo_r, 1.0)
        add(
            "injury",
            plant.safety.map(N * substeps, "serial")(X_samples, S_sub, P[:, k_of]),
            lo_r,
            1.0,
        )
    if plant.capacity is not None:
        c = ca.repmat(ca.DM(plant.capacity), 1, N)
        us = ca.repmat(ca.DM(u_scale), 1, N)
        for Sk in (S[:, :-1], S[:, 1:]):
            add("torque", (U - c * Sk) / us, -np.inf, 0.0)
            add("torque", (-U - c * Sk) / us, -np.inf, 0.0)
    if plant.sigma_rate_max is not None:
        r = ca.repmat(ca.DM(plant.sigma_rate_max), 1, N) * ca.repmat(dt, n, 1)
        dS = (S[:, 1:] - S[:, :-1]) / ca.repmat(ca.DM(s_scale), 1, N)
        rs = r / ca.repmat(ca.DM(s_scale), 1, N)
        add("sigma_rate", dS - rs, -np.inf, 0.0)
        add("sigma_rate", -dS - rs, -np.inf, 0.0)
    ends = [0, N] if start == "rest" else [N]
    for k in ends:
        q, th = X[:n, k], X[2 * n : 3 * n, k]
        hold = S[:, k] * (th - q)
        if plant.gravity is not None:
            hold = hold - plant.gravity(q)
        add("rest", hold / ca.DM(u_scale), 0.0, 0.0)
    span = np.where(plant.sigma_max > plant.sigma_min, plant.sigma_max - plant.sigma_min, 1.0)
    objective = T
    if rho > 0 and np.any(plant.sigma_max > plant.sigma_min):
        span_m = ca.repmat(ca.DM(span), 1, N + 1)
        pull = ca.sumsqr((ca.repmat(ca.DM(plant.sigma_max), 1, N + 1) - S) / span_m) / (n * (N + 1))
        smooth = ca.sumsqr(N * (S[:, 1:] - S[:, :-1]) / span_m[:, :-1]) / (n * N)
        objective = T + rho * T_ref * (pull + 0.01 * smooth)
    nlp = {"x": z, "p": p, "f": objective, "g": ca.vertcat(*g_parts)}
    return NLP(lay, scale, nlp, kinds, np.concatenate(lbg), np.concatenate(ubg), substeps)
