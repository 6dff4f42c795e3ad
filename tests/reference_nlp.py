"""A variable-stiffness reference for the one-joint safe brachistochrone: multi-start
Hermite-Simpson collocation (CasADi ``Opti``, IPOPT), bracketed by exact bounds.

Discretisation (the project's): ``u_k`` constant and ``sigma`` linear on each of ``N``
intervals of ``h = T / N``. Each interval is cut into ``s = m / 2`` collocation steps of
``h / s`` (``m`` of :func:`~tests.reference_ocp.inner_points`), and on each step
``[x_a, x_b]`` with stiffnesses ``sigma_a, sigma_b`` (interpolated from the nodes):

.. math::
    x_c = (x_a + x_b) / 2 + \\delta (f_a - f_b) / 8, \\qquad
    x_b - x_a = \\delta (f_a + 4 f_c + f_b) / 6

(Hermite-Simpson, ``f_c = f(x_c, u_k, (sigma_a + sigma_b) / 2)``, fourth order). The
speed bound holds at the steps' ends and centres: ``m`` points per interval, the points
of the fixed-stiffness linear programme. Constraints: ``|u| <= u_max`` (and
``|u| <= c sigma`` at both ends of the interval, hence all along it),
``sigma_min <= sigma <= sigma_max``, ``|sigma_{k+1} - sigma_k| <= sigma_rate_max h``.

Starts (:func:`multi_start`): the trapezoid, fixed-stiffness optima, perturbations of
them, and motions of another optimiser (:func:`motion_start`), which the collocation
re-solves in its own discretisation. Any iterate that meets every constraint to
:data:`FEASIBLE` is a motion of the problem, so its ``T`` bounds the optimum from above
and counts even when the run does not converge.

Bracket (:func:`time_bounds`): ``T >= max(rigid bang-bang, dq / v_max(sigma_min))``
(:func:`~tests.reference_ocp.time_lower_bound`) and ``T <=`` the fixed-stiffness optimum
at any ``sigma`` in ``[sigma_min, sigma_max]`` (a constant stiffness is one of the
variable profiles), taken on a log-spaced grid of stiffnesses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp

from tests.reference_ocp import (
    JointProblem,
    LPMotion,
    _substep_maps,
    fixed_stiffness_time,
    inner_points,
    system_matrices,
    time_lower_bound,
)

CONVERGED = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})
FEASIBLE = 1e-8
"""Largest constraint violation (scaled: defects relative to the state scales, speeds to
the bound, torques to ``u_max``) of an iterate kept as a feasible motion: IPOPT's own
tolerance on this problem (``tol = 1e-8``)."""
POLISH = {
    "ipopt.mu_strategy": "monotone",
    "ipopt.mu_init": 1e-5,
    "ipopt.bound_push": 1e-8,
    "ipopt.bound_frac": 1e-8,
}
"""IPOPT's options for a start from a given motion (:func:`motion_start`): with the default
barrier (0.1, the point pushed 1 % into its bounds) IPOPT left a feasible motion of the
seeded problem ``problem_family(7, 14, "variable")[13]`` at ``T = 0.366 s`` and wandered
near ``0.79 s`` for 3000 iterations; with these it stays near the start."""


@dataclass(frozen=True)
class Start:
    """An initial guess: time (s), states on the collocation grid ``(4, N s + 1)`` (positive
    direction from 0), torques ``(N,)`` (N m) and node stiffnesses ``(N + 1,)`` (N m/rad)."""

    name: str
    T: float
    x: np.ndarray
    u: np.ndarray
    sigma: np.ndarray


@dataclass(frozen=True)
class Run:
    """One IPOPT run: its start, status, time ``T`` (s, NaN if it raised) and stiffnesses."""

    start: str
    status: str
    T: float
    sigma: np.ndarray


@dataclass(frozen=True)
class NLPReference:
    """The multi-start optimum.

    Attributes:
        T: the reference time, s: the best run that counts (converged, or a feasible
            iterate: :meth:`Collocation.solve`) inside the bracket, or the upper bound if
            that is lower (a fixed stiffness beat every local optimum found).
        T_lower, T_upper: the bracket of :func:`time_bounds`, s.
        sigma_upper: the fixed stiffness of ``T_upper``, N m/rad.
        runs: every run, in the order tried.
        best: the best run that counts, or ``None``.
    """

    T: float
    T_lower: float
    T_upper: float
    sigma_upper: float
    runs: tuple[Run, ...]
    best: Run | None


def steps_per_interval(p: JointProblem) -> int:
    """``m / 2`` collocation steps per interval, ``m`` of :func:`inner_points` at
    ``sigma_max`` and the lower bound on ``T``."""
    return inner_points(p, p.sigma_max, time_lower_bound(p)) // 2


def fixed_optima(p: JointProblem, n_sigma: int = 5) -> list[LPMotion]:
    """The fixed-stiffness optima (:func:`~tests.reference_ocp.fixed_stiffness_time`) at
    ``n_sigma`` stiffnesses log-spaced on ``[sigma_min, sigma_max]`` (one if they are equal),
    checked at the collocation's points."""
    m = 2 * steps_per_interval(p)
    grid = np.geomspace(p.sigma_min, p.sigma_max, 1 if p.fixed else n_sigma)
    return [fixed_stiffness_time(p, s, m, 1e-7) for s in grid]


def time_bounds(p: JointProblem, optima: list[LPMotion]) -> tuple[float, float, LPMotion]:
    """``(T_lower, T_upper, the optimum achieving T_upper)``, s: the lower bound of
    :func:`~tests.reference_ocp.time_lower_bound` and the least of the fixed-stiffness
    ``optima``."""
    best = min(optima, key=lambda r: r.T)
    return time_lower_bound(p), best.T, best


def _ode(p: JointProblem, x, u, s):
    tau = s * (x[2] - x[0])
    return ca.vertcat(x[1], (tau - p.damping * x[1]) / p.J_l, x[3], (u - tau) / p.J_r)


def _step_function(p: JointProblem, x_scale: np.ndarray) -> ca.Function:
    """``(x_a, x_b, u, sigma_a, sigma_b, delta) -> (scaled defect, centre speed ratio)``."""
    xa, xb = ca.SX.sym("xa", 4), ca.SX.sym("xb", 4)
    u, sa, sb, d = ca.SX.sym("u"), ca.SX.sym("sa"), ca.SX.sym("sb"), ca.SX.sym("d")
    fa, fb = _ode(p, xa, u, sa), _ode(p, xb, u, sb)
    xc = 0.5 * (xa + xb) + d * (fa - fb) / 8
    sc = 0.5 * (sa + sb)
    defect = (xb - xa - d * (fa + 4 * _ode(p, xc, u, sc) + fb) / 6) / x_scale
    return ca.Function("hs", [xa, xb, u, sa, sb, d], [defect, xc[1] / p.v_max(sc)])


def _interpolation(N: int, s: int) -> np.ndarray:
    """``(N + 1, N s + 1)``: node stiffnesses to the collocation grid, linear in between."""
    W = np.zeros((N + 1, N * s + 1))
    for k in range(N):
        for j in range(s + (k == N - 1)):
            W[k, k * s + j] += 1 - j / s
            W[k + 1, k * s + j] += j / s
    return W


class Collocation:
    """The collocation NLP of ``p``, built once and solved from any :class:`Start`.

    Scaled: ``T`` by ``T_scale`` (s), states by ``dq`` and ``dq / T_scale``, ``u`` by
    ``u_max``, ``sigma`` by ``sigma_max``; the positive direction from 0.
    """

    def __init__(self, p: JointProblem, T_scale: float, tol: float = 1e-8) -> None:
        N, s = p.N, steps_per_interval(p)
        self.p, self.xs = p, np.array([p.dq, p.dq / T_scale, p.dq, p.dq / T_scale])
        opti = self.opti = ca.Opti()
        self.Ts, self.X = opti.variable(), opti.variable(4, N * s + 1)
        self.U, self.S = opti.variable(N), opti.variable(N + 1)
        self.T, self.sig, self.T_scale = T_scale * self.Ts, p.sigma_max * self.S, T_scale
        Xp, sig, u = ca.diag(self.xs) @ self.X, self.sig, p.u_max * self.U
        sig_grid = (ca.DM(sp.csc_matrix(_interpolation(N, s).T)) @ sig).T
        u_grid = ca.reshape(ca.repmat(u.T, s, 1), 1, N * s)
        hs = _step_function(p, self.xs).map(N * s)
        defect, ratio_c = hs(
            Xp[:, :-1], Xp[:, 1:], u_grid, sig_grid[:-1], sig_grid[1:], self.T / (N * s)
        )
        T_low = time_lower_bound(p)
        opti.subject_to(ca.vec(defect) == 0)
        opti.subject_to(self.X[:, 0] == 0)
        opti.subject_to(self.X[:, -1] == ca.DM([1, 0, 1, 0]))
        opti.subject_to(opti.bounded(-1, ratio_c, 1))
        opti.subject_to(opti.bounded(-1, Xp[1, :] / p.v_max(sig_grid), 1))
        opti.subject_to(opti.bounded(-1, self.U, 1))
        opti.subject_to(opti.bounded(p.sigma_min / p.sigma_max, self.S, 1))
        opti.subject_to(opti.bounded(0.2 * T_low / T_scale, self.Ts, 100 * T_low / T_scale))
        if p.capacity is not None:
            opti.subject_to(ca.fabs(u) <= p.capacity * sig[:-1])
            opti.subject_to(ca.fabs(u) <= p.capacity * sig[1:])
        if p.sigma_rate_max is not None:
            rate = (sig[1:] - sig[:-1]) / (self.T / N) / p.sigma_rate_max
            opti.subject_to(opti.bounded(-1, rate, 1))
        opti.minimize(self.Ts)
        self.tol, self._polish = tol, None
        self._feasible: tuple[float, np.ndarray] | None = None
        self._check = ca.Function("check", [opti.x], [opti.g, opti.lbg, opti.ubg, self.T, self.sig])
        opti.callback(self._watch)

    def _watch(self, _iteration: int) -> None:
        """After each IPOPT iteration: keep the fastest iterate whose constraints all hold
        to :data:`FEASIBLE` (a motion of the discretised problem, its ``T`` an upper bound on
        the optimum, whether or not the run converges)."""
        g, lbg, ubg, T, sig = self._check(self.opti.debug.value(self.opti.x))
        if float(ca.mmax(ca.fmax(lbg - g, g - ubg))) <= FEASIBLE:
            if self._feasible is None or float(T) < self._feasible[0]:
                self._feasible = (float(T), np.asarray(sig).ravel())

    def _set_solver(self, polish: bool) -> None:
        if self._polish is polish:
            return
        options = {"ipopt.tol": self.tol, "ipopt.max_iter": 3000, "ipopt.print_level": 0}
        if polish:  # from a motion near an optimum: a small monotone barrier keeps it there
            options |= POLISH | {"ipopt.max_iter": 1000}
        self.opti.solver(
            "ipopt", {"expand": True, "print_time": False, "ipopt.sb": "yes", **options}
        )
        self._polish = polish

    def solve(self, start: Start, polish: bool = False) -> Run:
        """One IPOPT solve from ``start`` (``polish``: with the options :data:`POLISH`). A run
        that does not converge reports its fastest feasible iterate, if it had one, as
        ``"feasible iterate (<status>)"``."""
        p, opti = self.p, self.opti
        self._set_solver(polish)
        self._feasible = None
        opti.set_initial(self.Ts, start.T / self.T_scale)
        opti.set_initial(self.X, start.x / self.xs[:, None])
        opti.set_initial(self.U, np.clip(start.u / p.u_max, -1, 1))
        opti.set_initial(self.S, np.clip(start.sigma, p.sigma_min, p.sigma_max) / p.sigma_max)
        try:
            sol = opti.solve()
        except RuntimeError:
            status = str(opti.stats().get("return_status", "raised"))
            if self._feasible is not None:
                return Run(start.name, f"feasible iterate ({status})", *self._feasible)
            return Run(start.name, status, math.nan, np.zeros(0))
        status = str(sol.stats()["return_status"])
        return Run(start.name, status, float(sol.value(self.T)), np.atleast_1d(sol.value(self.sig)))


# -- starts -------------------------------------------------------------------------------
def trapezoid_start(p: JointProblem) -> Start:
    """The straight-line guess: a trapezoidal speed profile (a quarter of ``T`` accelerating,
    a quarter braking) at ``T = 1.2 max(T_lower, dq / (0.75 v_max(sigma_min)))``, so its
    peak speed ``dq / (0.75 T)`` is safe at ``sigma_min``; the stiffest safe ``sigma`` at each
    node (with 10 % margin); ``theta = q + J_l qdd / sigma``; ``u = (J_l + J_r) qdd``."""
    N, s = p.N, steps_per_interval(p)
    T = 1.2 * max(time_lower_bound(p), p.dq / (0.75 * float(p.v_max(p.sigma_min))))
    v_peak, t_acc = p.dq / (0.75 * T), T / 4
    t = np.linspace(0, T, N * s + 1)
    acc = np.where(t < t_acc, 1.0, np.where(t > T - t_acc, -1.0, 0.0)) * v_peak / t_acc
    qd = v_peak * np.clip(np.minimum(t, T - t) / t_acc, 0, 1)
    q = np.concatenate([[0.0], np.cumsum(0.5 * (qd[1:] + qd[:-1]) * np.diff(t))])
    q *= p.dq / q[-1]
    grid = np.geomspace(p.sigma_min, p.sigma_max, 200)
    v_grid = np.asarray(p.v_max(grid), float)
    nodes = qd[::s]
    sigma = np.array([grid[v_grid >= v / 0.9].max(initial=p.sigma_min) for v in nodes])
    sig_grid = _interpolation(N, s).T @ sigma
    x = np.vstack([q, qd, q + p.J_l * acc / sig_grid, qd])
    t_mid = (np.arange(N) + 0.5) * T / N
    a_mid = np.where(t_mid < t_acc, 1.0, np.where(t_mid > T - t_acc, -1.0, 0.0)) * v_peak / t_acc
    return Start("trapezoid", T, x, (p.J_l + p.J_r) * a_mid, sigma)


def lp_start(p: JointProblem, opt: LPMotion, name: str) -> Start:
    """A fixed-stiffness optimum as a start: its node states carried onto the collocation
    grid by the exact zero-order-hold maps, in the positive direction from 0."""
    N, s = p.N, steps_per_interval(p)
    sign = 1.0 if p.qf >= p.q0 else -1.0
    nodes = sign * (opt.x - np.array([p.q0, 0.0, p.q0, 0.0]))
    u = sign * opt.u
    maps = _substep_maps(*system_matrices(p, opt.sigma), opt.T / N, s)
    x = np.zeros((4, N * s + 1))
    for k in range(N):
        for j, (Phi, Gam) in enumerate(maps[:-1]):
            x[:, k * s + j + 1] = Phi @ nodes[k] + Gam * u[k]
        x[:, k * s] = nodes[k]
    x[:, -1] = nodes[-1]
    return Start(name, opt.T, x, u, np.full(N + 1, opt.sigma))


def motion_start(p: JointProblem, T: float, x: np.ndarray, u: np.ndarray, sigma, name: str):
    """A given motion as a start (another optimiser's, which this one then re-solves in its
    own discretisation): time ``T`` (s), node states ``x`` ``(N + 1, 4)`` (rad, rad/s),
    torques ``u`` ``(N,)`` (N m) and node stiffnesses ``sigma`` ``(N + 1,)``; the points
    inside each interval by the exact zero-order-hold maps at the interval's mean stiffness."""
    N, s = p.N, steps_per_interval(p)
    sign = 1.0 if p.qf >= p.q0 else -1.0
    nodes = sign * (np.asarray(x, float) - np.array([p.q0, 0.0, p.q0, 0.0]))
    u, sigma = sign * np.asarray(u, float), np.asarray(sigma, float)
    grid = np.zeros((4, N * s + 1))
    for k in range(N):
        maps = _substep_maps(*system_matrices(p, 0.5 * (sigma[k] + sigma[k + 1])), T / N, s)
        grid[:, k * s] = nodes[k]
        for j, (Phi, Gam) in enumerate(maps[:-1]):
            grid[:, k * s + j + 1] = Phi @ nodes[k] + Gam * u[k]
    grid[:, -1] = nodes[-1]
    return Start(name, float(T), grid, u, sigma)


def perturbed(p: JointProblem, start: Start, rng: np.random.Generator, name: str) -> Start:
    """``start`` with ``T`` times ``1 + 0.1 r``, the stiffness times ``exp(0.5 r)`` (``r``
    standard normal, smoothed over 5 nodes) and the torque plus ``0.2 u_max r``."""
    noise = np.convolve(rng.standard_normal(p.N + 5), np.ones(5) / math.sqrt(5), "valid")
    sigma = np.clip(start.sigma * np.exp(0.5 * noise[: p.N + 1]), p.sigma_min, p.sigma_max)
    u = np.clip(start.u + 0.2 * p.u_max * rng.standard_normal(p.N), -p.u_max, p.u_max)
    T = start.T * (1 + 0.1 * abs(rng.standard_normal()))
    return Start(name, T, start.x, u, sigma)


def multi_start(
    p: JointProblem, n_random: int = 2, seed: int = 0, n_sigma: int = 5, motions=()
) -> NLPReference:
    """The best collocation optimum over the starts: the trapezoid, the fixed optima at
    ``sigma_max``, ``sigma_min`` and the best fixed stiffness, ``n_random`` seeded
    perturbations of the best of those, and the given ``motions`` (:class:`Start`, e.g.
    :func:`motion_start`, each solved with :data:`POLISH`). A run counts if IPOPT
    converged or kept a feasible iterate (:meth:`Collocation.solve`) and its ``T`` is no
    lower than ``T_lower`` by more than 0.1 % (the collocation checks the speed at points
    only, so it may beat the continuous bound by a little)."""
    optima = fixed_optima(p, n_sigma)
    T_lower, T_upper, upper = time_bounds(p, optima)
    starts = [trapezoid_start(p), lp_start(p, optima[-1], "fixed sigma_max")]
    if not p.fixed:
        starts.append(lp_start(p, optima[0], "fixed sigma_min"))
        if upper.sigma not in (optima[0].sigma, optima[-1].sigma):
            starts.append(lp_start(p, upper, "best fixed sigma"))
    rng = np.random.default_rng(seed)
    best_start = lp_start(p, upper, "best fixed sigma")
    starts += [perturbed(p, best_start, rng, f"perturbed {i}") for i in range(n_random)]
    nlp = Collocation(p, T_upper)
    runs = tuple(nlp.solve(start) for start in starts)
    runs += tuple(nlp.solve(start, polish=True) for start in motions)
    counts = [r for r in runs if r.status in CONVERGED or r.status.startswith("feasible")]
    ok = [r for r in counts if r.T >= T_lower * (1 - 1e-3)]
    best = min(ok, key=lambda r: r.T, default=None)
    T = min(T_upper, best.T if best is not None else math.inf)
    return NLPReference(T, T_lower, T_upper, upper.sigma, runs, best)
