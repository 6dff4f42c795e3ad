"""The transcription of the safe brachistochrone of ``n`` elastic joints into an NLP (CasADi).

The plant (:class:`~safe_brachistochrone.ocp.plant.Plant`) gives the state equation of
``x = (q, qdot, theta, theta_dot)`` under rotor torques ``u`` and stiffnesses ``sigma``,
and the injury bound as relative constraints ``c(x, sigma, p) <= 0``. The transcription:

- free final time ``T`` (s), steps ``dt_k = T w_k`` with fixed weights ``w`` (a
  parameter; ``w_k = 1 / N`` for a solve from rest; a re-solve keeps the
  previous solution's remaining grid, and intervals of zero weight are then
  collapsed onto the initial state);
- ``u`` piecewise constant, ``sigma`` a decision variable at every node and
  linear in between (the state ``sigma`` under a piecewise-constant rate),
  with ``|sigma_{k+1} - sigma_k| <= sigma_rate_max dt`` when a rate bound is set;
- the dynamics by one of two named schemes (:class:`~safe_brachistochrone.ocp.modes.Scheme`):
  :attr:`~Scheme.MULTIPLE_SHOOTING`, each interval integrated in ``substeps`` steps
  (the plant's exact flow under the substep's stiffness where it has one, as the
  one joint does, else RK4), the injury bound at every node and every substep state; or
  :attr:`~Scheme.HERMITE_SIMPSON` collocation for plants with an inverse-dynamics
  residual (the arm), the link accelerations as variables and the bound at nodes
  and midpoints;
- rest to rest (:attr:`~safe_brachistochrone.ocp.modes.StartKind.REST`): speeds zero
  at both ends and the spring holding gravity, ``sigma (theta - q) = g(q)``, so that
  the arm rests before and after; from a state
  (:attr:`~safe_brachistochrone.ocp.modes.StartKind.STATE`) only at the end;
- objective ``T`` plus a light regularisation of the stiffness, which is not
  unique where the injury bound is inactive::

      rho T_ref [ mean(((sigma_max - sigma) / range)^2)
                  + 0.01 mean((N (sigma_{k+1} - sigma_k) / range)^2) ]

  The first term picks, among the stiffness profiles of equal time, the
  stiffest one ("stiff and slow"); the second keeps it smooth. Its weights are
  per node and per interval, whatever ``w``: on a re-solve's remaining grid the
  terms of the nodes still ahead are those of the first solve.

Variables are scaled to order one (angles by the motion, speeds by the cap,
stiffness by ``sigma_max``, torques by their bound, ``T`` by its guess).

With ``lift_time`` the solver's vector carries, after the layout's, one copy ``T_k`` of
``T`` per interval, tied to it by ``T_k - T = 0`` (the last rows of ``g``), and interval
``k`` steps ``T_k w_k``. The problem is the same; only ``T``'s column in the constraint
Jacobian shrinks from every dynamics and injury row to the ``N`` linking rows. That
column made the KKT matrix's factorisation fill in: IPOPT spent 94 ms per iteration in
MUMPS on a one-joint problem of 1850 rows (``N = 50``, 28 substeps) whose iterations take
9 ms with ``T`` held fixed (measured).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import casadi as ca
import numpy as np

from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.ocp.modes import Scheme, StartKind
from safe_brachistochrone.ocp.plant import Plant

BUILD_LOCK = threading.RLock()
"""Held while CasADi graphs and Functions are built: building them is not thread-safe
(reference counts of shared nodes), and the trade-off sweep builds problems in threads."""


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


def flow_function(flow: ca.Function, n: int, substeps: int, name: str) -> ca.Function:
    """As :func:`rk4_function`, with each substep the exact ``flow`` under the substep's
    midpoint stiffness (exact for constant ``sigma``; second order in its change)."""
    x = ca.SX.sym("x", 4 * n)
    u = ca.SX.sym("u", n)
    s0 = ca.SX.sym("s0", n)
    s1 = ca.SX.sym("s1", n)
    dt = ca.SX.sym("dt")
    samples = []
    xk = x
    for i in range(substeps):
        xk = flow(xk, u, s0 + (i + 0.5) / substeps * (s1 - s0), dt / substeps)
        samples.append(xk)
    return ca.Function(name, [x, u, s0, s1, dt], [xk, ca.horzcat(*samples)])


def step_function(plant: Plant, substeps: int, name: str) -> ca.Function:
    """``(x, u, sigma0, sigma1, dt) -> (x_end, X_samples)`` of one interval: the plant's
    exact flow where it has one, else RK4 of its ODE."""
    if plant.flow is not None:
        return flow_function(plant.flow, plant.n, substeps, name)
    return rk4_function(plant.ode, plant.n, substeps, name)


@dataclass(frozen=True)
class Layout:
    """Where ``T``, states, stiffnesses, torques and collocation extras sit in the decision vector.

    Order: ``T``, ``X (4n, N+1)``, ``S (n, N+1)``, ``U (n, N)``, then for
    Hermite-Simpson ``A (n, N+1)`` (link accelerations at the nodes),
    ``XM (4n I, N)`` and ``AM (n I, N)``: the states and link accelerations at the
    ``I = 2 M - 1`` collocation points inside each interval, stacked per interval in
    time order (the ``M`` segments' midpoints and the ``M - 1`` ends between them;
    with one segment, the interval's midpoint).
    """

    n: int
    N: int
    scheme: Scheme = Scheme.MULTIPLE_SHOOTING
    segments: int = 1

    @property
    def collocation(self) -> bool:
        """Whether the layout carries the Hermite-Simpson extras ``A, XM, AM``."""
        return self.scheme is Scheme.HERMITE_SIMPSON

    @property
    def inner(self) -> int:
        """Collocation points inside one interval: ``2 segments - 1``."""
        return 2 * self.segments - 1

    @property
    def size(self) -> int:
        return 1 + sum(rows * cols for rows, cols in self._blocks())

    def _blocks(self):
        n, N = self.n, self.N
        shapes = [(4 * n, N + 1), (n, N + 1), (n, N)]
        if self.collocation:
            shapes += [(n, N + 1), (4 * n * self.inner, N), (n * self.inner, N)]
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
        """The decision vector of the blocks (collocation extras zero when not given)."""
        blocks = [X, S, U, *extras]
        if self.collocation and not extras:
            blocks += [np.zeros(shape) for shape in self._blocks()[3:]]
        return np.concatenate([[T]] + [np.asarray(b, dtype=float).T.ravel() for b in blocks])


@dataclass(frozen=True)
class NLP:
    """The transcribed problem: casadi ``nlp`` dict pieces and the scaled layout."""

    layout: Layout
    scale: np.ndarray
    nlp: dict
    g_kinds: list[tuple[str, int, int]]  # (kind, start, stop) slices of g
    lbg: np.ndarray
    ubg: np.ndarray
    substeps: int
    lifted: int = 0  # copies of T appended to the solver's vector (module docstring)

    def lift(self, z: np.ndarray, fill: float | None = None) -> np.ndarray:
        """A scaled vector of the layout with the copies of ``T`` appended: the solver's
        vector (``z`` itself when nothing is lifted). The copies are ``z[0]``, or ``fill``
        where given: a bound of the copies is infinite (``T``'s own bound and the linking
        rows bound them), so that IPOPT's barrier is the plain formulation's, one term
        for ``T``; with ``N + 1`` of them, its path was seen to take 94 iterations where
        the plain one took 26 (a variable-stiffness joint at ``N = 400``)."""
        z = np.asarray(z, dtype=float)
        if not self.lifted:
            return z
        return np.concatenate([z, np.full(self.lifted, z[0] if fill is None else fill)])

    def lift_g(self, v: np.ndarray) -> np.ndarray:
        """A vector over the layout's constraints (bounds, multipliers) with the linking
        rows' zeros appended."""
        v = np.asarray(v, dtype=float)
        return np.concatenate([v, np.zeros(self.lifted)]) if self.lifted else v

    def blocks(self, kind: str) -> list[tuple[int, int]]:
        """The ``(start, stop)`` slices of ``g`` of one kind, in order."""
        return [(a, b) for kd, a, b in self.g_kinds if kd == kind]


class _Constraints:
    """The constraint vector ``g`` as it is built: parts, bounds and ``(kind, start, stop)``."""

    def __init__(self) -> None:
        self.parts: list = []
        self.lbg: list[np.ndarray] = []
        self.ubg: list[np.ndarray] = []
        self.kinds: list[tuple[str, int, int]] = []

    def add(self, kind: str, expr, lo: float, hi: float) -> None:
        """Append ``lo <= vec(expr) <= hi`` as constraints of ``kind``."""
        expr = ca.vec(expr)
        start_i = sum(e.size1() for e in self.parts)
        self.parts.append(expr)
        self.lbg.append(np.full(expr.size1(), lo))
        self.ubg.append(np.full(expr.size1(), hi))
        self.kinds.append((kind, start_i, start_i + expr.size1()))


def _tile(v, cols: int) -> np.ndarray:
    return np.tile(np.asarray(v, float)[:, None], (1, cols))


def _points(first, inner, last, M: int):
    """``(rows, (2M + 1) N)``: each interval's start, inner points and end, in time order."""
    rows, N = first.shape
    return ca.reshape(ca.vertcat(first, inner, last), rows, (2 * M + 1) * N)


def _hermite_simpson(g: _Constraints, plant: Plant, lay: Layout, extras, X, S, U, dt, P, xs):
    """Hermite-Simpson defects on the ``M`` segments of each interval (the torque held
    over the interval, the stiffness linear), the link residual and the injury bound at
    the nodes and at every inner collocation point."""
    n, N, M = plant.n, lay.N, lay.segments
    A, XM, AM = extras
    width = 2 * M + 1  # points per interval, its two nodes included
    frac = np.arange(width) / (2 * M)
    S_all = ca.reshape(
        ca.vertcat(*[(1 - f) * S[:, :-1] + f * S[:, 1:] for f in frac]), n, width * N
    )
    X_all = _points(X[:, :-1], XM, X[:, 1:], M)
    A_all = _points(A[:, :-1], AM, A[:, 1:], M)
    U_all = ca.reshape(ca.repmat(U, width, 1), n, width * N)
    J_r = ca.repmat(ca.DM(plant.rotor_inertia), 1, width * N)
    q, qd, th, thd = (X_all[i * n : (i + 1) * n, :] for i in range(4))
    f_all = ca.vertcat(qd, A_all, thd, (U_all - S_all * (th - q)) / J_r)
    left = [k * width + 2 * j for k in range(N) for j in range(M)]
    mid = [i + 1 for i in left]
    right = [i + 2 for i in left]
    h = ca.repmat(ca.reshape(ca.repmat(dt / M, M, 1), 1, M * N), 4 * n, 1)
    xs_seg = ca.repmat(xs[:, :1], 1, M * N)
    XL, XC, XR = X_all[:, left], X_all[:, mid], X_all[:, right]
    fL, fC, fR = f_all[:, left], f_all[:, mid], f_all[:, right]
    g.add("dynamics", (XC - 0.5 * (XL + XR) - h / 8 * (fL - fR)) / xs_seg, 0.0, 0.0)
    g.add("dynamics", (XR - XL - h / 6 * (fL + 4 * fC + fR)) / xs_seg, 0.0, 0.0)
    inner = [k * width + i for k in range(N) for i in range(1, width - 1)]
    S_in = S_all[:, inner]
    us_n = ca.DM(plant.torque_scale)
    residual = plant.link_residual
    count = len(inner)
    g.add("dynamics", residual.map(N + 1, "serial")(X, A, S) / ca.repmat(us_n, 1, N + 1), 0.0, 0.0)
    g.add(
        "dynamics",
        residual.map(count, "serial")(X_all[:, inner], A_all[:, inner], S_in)
        / ca.repmat(us_n, 1, count),
        0.0,
        0.0,
    )
    # The injury bound at the nodes and at the inner points (with their interval's parameters).
    lo_r = plant.safety_lower
    P_in = ca.reshape(ca.repmat(P[:, :-1], width - 2, 1), P.size1(), count)
    g.add("injury", plant.safety.map(N + 1, "serial")(X, S, P), lo_r, 1.0)
    g.add("injury", plant.safety.map(count, "serial")(X_all[:, inner], S_in, P_in), lo_r, 1.0)


def interval_function(plant: Plant, substeps: int) -> ca.Function:
    """One interval of the multiple-shooting transcription as one SX Function:
    ``(x, u, sigma0, sigma1, dt, p) -> (x_end, r (n_c, substeps))``, the end state and the
    injury ratios at every substep state (``sigma`` linear over the interval). Mapped over
    the intervals, its derivatives are built once for one interval."""
    n = plant.n
    step = step_function(plant, substeps, "step")
    x, u = ca.SX.sym("x", 4 * n), ca.SX.sym("u", n)
    s0, s1, dt = ca.SX.sym("s0", n), ca.SX.sym("s1", n), ca.SX.sym("dt")
    p = ca.SX.sym("p", plant.safety.size1_in(2))
    x_end, samples = step(x, u, s0, s1, dt)
    frac = np.arange(1, substeps + 1) / substeps
    ratios = [plant.safety(samples[:, i], s0 + frac[i] * (s1 - s0), p) for i in range(substeps)]
    return ca.Function("interval", [x, u, s0, s1, dt, p], [x_end, ca.horzcat(*ratios)])


def _multiple_shooting(g: _Constraints, plant: Plant, N: int, substeps: int, X, S, U, dt, P, xs):
    """Continuity of each interval and the injury bound at node 0 and every substep state."""
    lo_r = plant.safety_lower
    interval = interval_function(plant, substeps).map(N, "serial")
    X_end, R = interval(X[:, :-1], U, S[:, :-1], S[:, 1:], dt, P[:, :-1])
    g.add("dynamics", (X_end - X[:, 1:]) / xs, 0.0, 0.0)
    g.add("injury", plant.safety(X[:, 0], S[:, 0], P[:, 0]), lo_r, 1.0)
    g.add("injury", R, lo_r, 1.0)


def _path_bounds(g: _Constraints, plant: Plant, N: int, S, U, dt) -> None:
    """The torque capacity ``|u| <= c sigma`` and the stiffness-rate bound, where set."""
    n = plant.n
    if plant.capacity is not None:
        c = ca.repmat(ca.DM(plant.capacity), 1, N)
        us = ca.repmat(ca.DM(plant.torque_scale), 1, N)
        for Sk in (S[:, :-1], S[:, 1:]):
            g.add("torque", (U - c * Sk) / us, -np.inf, 0.0)
            g.add("torque", (-U - c * Sk) / us, -np.inf, 0.0)
    if plant.sigma_rate_max is not None:
        s_scale = plant.sigma_max
        r = ca.repmat(ca.DM(plant.sigma_rate_max), 1, N) * ca.repmat(dt, n, 1)
        dS = (S[:, 1:] - S[:, :-1]) / ca.repmat(ca.DM(s_scale), 1, N)
        rs = r / ca.repmat(ca.DM(s_scale), 1, N)
        g.add("sigma_rate", dS - rs, -np.inf, 0.0)
        g.add("sigma_rate", -dS - rs, -np.inf, 0.0)


def _rest_nodes(start: StartKind, N: int) -> tuple[int, ...]:
    """The nodes where the spring holds gravity at rest: both ends from rest, else the last."""
    match start:
        case StartKind.REST:
            return (0, N)
        case StartKind.STATE:
            return (N,)
    raise InvalidInputError(f"start must be a StartKind, got {start!r}")


def _objective(plant: Plant, N: int, rho: float, T, T_ref, S):
    """``T`` plus the stiffness regularisation of weight ``rho`` (module docstring)."""
    n = plant.n
    span = np.where(plant.sigma_max > plant.sigma_min, plant.sigma_max - plant.sigma_min, 1.0)
    if not (rho > 0 and np.any(plant.sigma_max > plant.sigma_min)):
        return T
    span_m = ca.repmat(ca.DM(span), 1, N + 1)
    pull = ca.sumsqr((ca.repmat(ca.DM(plant.sigma_max), 1, N + 1) - S) / span_m) / (n * (N + 1))
    smooth = ca.sumsqr(N * (S[:, 1:] - S[:, :-1]) / span_m[:, :-1]) / (n * N)
    return T + rho * T_ref * (pull + 0.01 * smooth)


def _scale(plant: Plant, lay: Layout, x_scale: np.ndarray, T_scale: float) -> np.ndarray:
    """The decision vector's scale: ``z_physical = z * scale``."""
    n, N = plant.n, lay.N
    a_scale = x_scale[n : 2 * n] / T_scale
    blocks = [_tile(x_scale, N + 1), _tile(plant.sigma_max, N + 1), _tile(plant.torque_scale, N)]
    if lay.collocation:
        inner = lay.inner
        blocks += [
            _tile(a_scale, N + 1),
            _tile(np.tile(x_scale, inner), N),
            _tile(np.tile(a_scale, inner), N),
        ]
    return lay.join(T_scale, *blocks)


def transcribe(
    plant: Plant,
    N: int,
    start: StartKind,
    substeps: int,
    rho: float,
    x_scale: np.ndarray,
    T_scale: float,
    n_params: int,
    segments: int = 1,
    lift_time: bool = False,
) -> NLP:
    """Build the scaled NLP (MX graph with mapped SX integrator and constraints).

    ``start`` is :attr:`StartKind.REST` (speeds zero, spring holding gravity, at both
    ends) or :attr:`StartKind.STATE` (the whole initial state fixed by bounds). The
    scheme is ``plant.scheme``. ``x_scale`` (4n) and ``T_scale`` (s) scale the state and
    the time. ``segments`` Hermite-Simpson segments share each interval's torque
    (collocation only). ``lift_time`` carries one copy of ``T`` per interval (module
    docstring). The NLP's parameter vector is ``[T_ref (s),
    w (N interval weights, summing to one), vec(safety params (n_params, N+1))]``.
    """
    n = plant.n
    if plant.scheme is Scheme.HERMITE_SIMPSON and plant.link_residual is None:
        raise InvalidInputError("Hermite-Simpson collocation needs the plant's link_residual")
    rest_nodes = _rest_nodes(start, N)
    lay = Layout(n, N, plant.scheme, segments if plant.scheme is Scheme.HERMITE_SIMPSON else 1)
    scale = _scale(plant, lay, x_scale, T_scale)
    lifted = N if lift_time else 0
    z_all = ca.MX.sym("z", lay.size + lifted)
    z = z_all[: lay.size]
    p = ca.MX.sym("p", 1 + N + n_params * (N + 1))
    T, X, S, U = lay.split(z * scale)
    T_ref = p[0]
    T_k = z_all[lay.size :].T * T_scale if lifted else T
    dt = T_k * p[1 : 1 + N].T  # (1, N) interval lengths
    P = ca.reshape(p[1 + N :], n_params, N + 1)
    g = _Constraints()
    xs = ca.repmat(ca.DM(x_scale), 1, N)
    match plant.scheme:
        case Scheme.HERMITE_SIMPSON:
            _hermite_simpson(g, plant, lay, lay.extras(z * scale), X, S, U, dt, P, xs)
        case Scheme.MULTIPLE_SHOOTING:
            _multiple_shooting(g, plant, N, substeps, X, S, U, dt, P, xs)
    _path_bounds(g, plant, N, S, U, dt)
    for k in rest_nodes:
        q, th = X[:n, k], X[2 * n : 3 * n, k]
        hold = S[:, k] * (th - q)
        if plant.gravity is not None:
            hold = hold - plant.gravity(q)
        g.add("rest", hold / ca.DM(plant.torque_scale), 0.0, 0.0)
    objective = _objective(plant, N, rho, T, T_ref, S)
    link = [z_all[lay.size :] - z[0]] if lifted else []  # scaled T_k - T
    nlp = {"x": z_all, "p": p, "f": objective, "g": ca.vertcat(*g.parts, *link)}
    lbg, ubg = (np.concatenate(b + [np.zeros(lifted)]) for b in (g.lbg, g.ubg))
    return NLP(lay, scale, nlp, g.kinds, lbg, ubg, substeps, lifted)


def collapsed_count(weights: np.ndarray) -> int:
    """The number of leading intervals of zero weight (a re-solve's collapsed head)."""
    active = np.flatnonzero(np.asarray(weights) > 0)
    return int(active[0]) if active.size else 0
