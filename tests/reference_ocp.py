"""Independent references for the one-joint safe brachistochrone, and seeded problem families.

The tests judge :class:`safe_brachistochrone.SafeBrachistochrone` against the code here,
which shares nothing with ``safe_brachistochrone.ocp``: it reads the problem's data only
(:class:`~safe_brachistochrone.VSAJoint` and ``safety.for_joint(joint).v_max``).

The model: state ``x = (q, qdot, theta, theta_dot)`` (rad, rad/s),

.. math::
    J_l \\ddot q = \\sigma (\\theta - q) - D \\dot q, \\qquad
    J_r \\ddot\\theta = u - \\sigma (\\theta - q),

rest to rest from ``q0`` to ``qf``, ``|u| <= u_max`` (N m), optionally
``|u| <= c sigma``, ``sigma_min <= sigma <= sigma_max`` (N m/rad), optionally
``|d sigma/dt| <= sigma_rate_max`` and the injury bound ``|qdot| <= v_max(sigma)``.
The discretisation is the project's: ``u`` constant on ``N`` equal intervals,
``sigma`` linear between nodes, the bound enforced at the nodes and at points inside
each interval.

* Fixed stiffness (:func:`fixed_stiffness_time`): the dynamics are linear and
  time-invariant, the zero-order-hold discretisation is exact (matrix
  exponential), and for a given ``T`` the largest reachable rest-to-rest distance is a
  linear programme (HiGHS). The minimum time is its first crossing of ``|qf - q0|``,
  found by a scan and Brent's method: a global optimum of the discretised problem.
* Variable stiffness (:mod:`tests.reference_nlp`): a multi-start Hermite-Simpson
  collocation, bracketed by exact bounds.
* :func:`problem_family`: seeded draws of one-joint problems (:class:`Family`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
from scipy.linalg import expm
from scipy.optimize import brentq, linprog

from cforce.choices import Choice
from safe_brachistochrone import HICSafety, ISO15066Safety, LinearSafety, VSAJoint


@dataclass(frozen=True)
class JointProblem:
    """One rest-to-rest problem of one elastic joint, SI units.

    Attributes:
        J_l, J_r: link and rotor inertia, kg m^2.
        u_max: rotor torque bound, N m.
        sigma_min, sigma_max: stiffness bounds, N m/rad.
        v_max: ``sigma -> `` largest safe ``|qdot|``, rad/s (numpy or casadi argument).
        q0, qf: start and target link angle, rad.
        N: number of intervals.
        sigma_rate_max: ``|d sigma/dt|`` bound, N m/(rad s), or ``None``.
        capacity: ``c`` of ``|u| <= c sigma`` (rad), or ``None``.
        damping: link damping ``D``, N m s/rad.
        label: a short description for tables and messages.
        joint, safety: the project's objects the problem was read from (for the judge).
    """

    J_l: float
    J_r: float
    u_max: float
    sigma_min: float
    sigma_max: float
    v_max: Callable = field(repr=False)
    q0: float
    qf: float
    N: int
    sigma_rate_max: float | None = None
    capacity: float | None = None
    damping: float = 0.0
    label: str = ""
    joint: VSAJoint | None = field(default=None, repr=False)
    safety: object = field(default=None, repr=False)

    @property
    def dq(self) -> float:
        """``|qf - q0|``, rad."""
        return abs(self.qf - self.q0)

    @property
    def fixed(self) -> bool:
        """``sigma_min == sigma_max``."""
        return self.sigma_min == self.sigma_max

    def torque_limit(self, sigma: float) -> float:
        """``min(u_max, c sigma)``, N m: the torque bound at stiffness ``sigma``."""
        return self.u_max if self.capacity is None else min(self.u_max, self.capacity * sigma)

    def with_N(self, N: int) -> JointProblem:
        """The same problem on ``N`` intervals."""
        return JointProblem(**{**self.__dict__, "N": int(N)})


def from_project(joint: VSAJoint, safety, q0: float, qf: float, N: int, label: str = ""):
    """The :class:`JointProblem` of a project joint and injury bound (``v_max`` of its
    ``safety.for_joint(joint)``, the speed limit the project enforces)."""
    limit = _speed_limit(joint, safety)
    return JointProblem(
        J_l=joint.link_inertia,
        J_r=joint.rotor_inertia,
        u_max=joint.torque_max,
        sigma_min=joint.sigma_min,
        sigma_max=joint.sigma_max,
        v_max=limit.v_max,
        q0=float(q0),
        qf=float(qf),
        N=int(N),
        sigma_rate_max=joint.sigma_rate_max,
        capacity=joint.torque_per_stiffness,
        damping=joint.damping,
        label=label,
        joint=joint,
        safety=safety,
    )


@lru_cache(maxsize=256)
def _speed_limit(joint: VSAJoint, safety):
    """``safety.for_joint(joint)``, once per joint and bound (tabulated bounds are slow)."""
    return safety.for_joint(joint)


# -- closed forms -----------------------------------------------------------------------
def rigid_time(J: float, u_max: float, dq: float, v: float = math.inf) -> float:
    """Minimum rest-to-rest time of a rigid inertia ``J`` (kg m^2) over ``dq`` rad, s.

    Bang-bang ``2 sqrt(dq J / u_max)`` when its peak speed ``sqrt(dq u_max / J)`` is at
    most ``v`` (rad/s); else the trapezoid ``dq / v + v J / u_max`` (accelerate at
    ``u_max / J`` to ``v``, cruise, brake).
    """
    if math.sqrt(dq * u_max / J) <= v:
        return 2.0 * math.sqrt(dq * J / u_max)
    return dq / v + v * J / u_max


def time_lower_bound(p: JointProblem) -> float:
    """A true lower bound on ``T``, s: ``max(2 sqrt(dq (J_l+J_r) / u), dq / v_max(sigma_min))``.

    The centre of inertia ``(J_l q + J_r theta) / (J_l + J_r)`` obeys
    ``(J_l + J_r) a = u - D qdot`` (without damping, ``= u``), so it is a rigid body under
    ``|u| <= u`` (``u = torque_limit(sigma_max)``) moving ``dq`` from rest to rest; and the
    link never moves faster than ``v_max(sigma_min)`` (injury grows with stiffness). The
    second bound holds for the continuous problem; a discretisation that checks the speed
    at points only may beat it by a little.
    """
    t_rigid = 2.0 * math.sqrt(p.dq * (p.J_l + p.J_r) / p.torque_limit(p.sigma_max))
    return max(t_rigid, p.dq / float(p.v_max(p.sigma_min)))


# -- the exact discretisation at fixed stiffness -----------------------------------------
def system_matrices(p: JointProblem, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """``xdot = A x + B u`` at fixed ``sigma``: ``A`` (4, 4), ``B`` (4,)."""
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-sigma / p.J_l, -p.damping / p.J_l, sigma / p.J_l, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [sigma / p.J_r, 0.0, -sigma / p.J_r, 0.0],
        ]
    )
    return A, np.array([0.0, 0.0, 0.0, 1.0 / p.J_r])


def zero_order_hold(A: np.ndarray, B: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ``x(t + tau) = Phi x(t) + Gamma u`` for ``u`` constant: the matrix exponential
    of the augmented system, ``expm([[A, B], [0, 0]] tau) = [[Phi, Gamma], [0, 1]]``."""
    big = np.zeros((5, 5))
    big[:4, :4], big[:4, 4] = A, B
    E = expm(big * tau)
    return E[:4, :4], E[:4, 4]


def _substep_maps(A: np.ndarray, B: np.ndarray, h: float, m: int) -> list:
    """``[(Phi_j, Gamma_j)]`` of :func:`zero_order_hold` at ``tau = j h / m``, ``j = 1 .. m``:
    the powers ``E^j`` of the augmented exponential ``E`` at ``h / m`` (one ``expm``)."""
    Phi1, Gam1 = zero_order_hold(A, B, h / m)
    out, Phi, Gam = [], np.eye(4), np.zeros(4)
    for _ in range(m):
        Phi, Gam = Phi1 @ Phi, Phi1 @ Gam + Gam1
        out.append((Phi, Gam))
    return out


@dataclass(frozen=True)
class LPMotion:
    """The optimum of :func:`fixed_stiffness_time`.

    Attributes:
        T: minimum time, s.
        sigma: the stiffness, N m/rad.
        u: torque on each interval, N m (``N``).
        x: state at the nodes, ``(N + 1, 4)``.
        lp_solves: linear programmes solved at this ``N``.
    """

    T: float
    sigma: float
    u: np.ndarray
    x: np.ndarray
    lp_solves: int


def _lp(p: JointProblem, sigma: float, T: float, m: int):
    """The linear programme on ``z = [x_0 .. x_N (4 each), w_0 .. w_{N-1}, d]``.

    ``x_{k+1} = Phi x_k + Gamma u_w w_k`` (exact), ``x_0 = 0``, ``x_N = d (1, 0, 1, 0)``,
    ``|w_k| <= 1`` (``u = u_w w``, ``u_w = min(u_max, c sigma)``), ``|qdot| <= v_max(sigma)``
    at the nodes (variable bounds) and at ``t_k + j h / m``, ``j = 1 .. m - 1`` (rows);
    maximise ``d``. Motion in the positive direction from 0; the caller shifts and mirrors.
    """
    N, h, v, u_w = p.N, T / p.N, float(p.v_max(sigma)), p.torque_limit(sigma)
    steps = _substep_maps(*system_matrices(p, sigma), h, m)
    Phi, Gam = steps[-1]
    nx, nz = 4 * (N + 1), 4 * (N + 1) + N + 1
    eye4 = sp.identity(4)
    dyn = sp.hstack(
        [
            sp.kron(sp.eye(N, N + 1, 1), eye4) - sp.kron(sp.eye(N, N + 1), sp.csr_matrix(Phi)),
            sp.kron(sp.identity(N), sp.csr_matrix(-u_w * Gam[:, None])),
            sp.csr_matrix((4 * N, 1)),
        ]
    )
    end = sp.hstack(
        [
            sp.csr_matrix((4, 4 * N)),
            eye4,
            sp.csr_matrix((4, N)),
            sp.csr_matrix(-np.c_[[1, 0, 1, 0]]),
        ]
    )
    # Row j - 1 of each interval's block: qdot(t_k + j h / m) = Phi_j[1] x_k + Gam_j[1] u_w w_k.
    speed_x = np.array([Ph[1] for Ph, _ in steps[:-1]]).reshape(m - 1, 4)
    speed_u = np.array([u_w * G[1] for _, G in steps[:-1]]).reshape(m - 1, 1)
    inner = sp.hstack(
        [
            sp.kron(sp.eye(N, N + 1), sp.csr_matrix(speed_x)),
            sp.kron(sp.identity(N), sp.csr_matrix(speed_u)),
            sp.csr_matrix((N * (m - 1), 1)),
        ]
    )
    bounds = np.zeros((nz, 2))
    bounds[:nx] = [-np.inf, np.inf]
    bounds[1:nx:4] = [-v, v]
    bounds[:4] = 0.0
    bounds[nx : nx + N] = [-1.0, 1.0]
    bounds[-1] = [0.0, np.inf]
    c = np.zeros(nz)
    c[-1] = -1.0
    # HiGHS's choice (dual simplex here) stopped with status 4, numerical difficulties, on
    # the seeded long problem ``problem_family(7, 3, "long")[2]`` at T = 2.077 s, where its
    # interior point method solved it: the interior point method is the second try.
    for method in ("highs", "highs-ipm"):
        res = linprog(
            c,
            A_ub=sp.vstack([inner, -inner]).tocsc(),
            b_ub=np.full(2 * inner.shape[0], v),
            A_eq=sp.vstack([dyn, end]).tocsc(),
            b_eq=np.zeros(4 * N + 4),
            bounds=bounds,
            method=method,
        )
        if res.status != 4:
            break
    return res, u_w, nx


def inner_points(p: JointProblem, sigma: float, T: float) -> int:
    """Points per interval at which the speed is checked (the node and ``m - 1`` inside):
    the smallest even ``m >= 2`` with ``omega h / m <= 0.25`` at ``h = T / N``, ``omega``
    the rotor-link frequency ``sqrt(sigma (1/J_l + 1/J_r))`` (rad/s): 25 points or more
    per period of the oscillation that rides on the link speed (the project picks its RK4
    substeps by the same rule)."""
    omega = math.sqrt(sigma * (1.0 / p.J_l + 1.0 / p.J_r))
    m = max(2, math.ceil(omega * T / p.N / 0.25))
    return m + m % 2


def max_distance(p: JointProblem, sigma: float, T: float, m: int = 2):
    """``(D_N(T), x, u)``: the largest distance, rad, a rest-to-rest motion of time ``T`` (s)
    can cover at fixed ``sigma`` under the torque and speed bounds (a linear programme, so
    a global maximum), with its node states ``(N + 1, 4)`` and torques (N m), moving in the
    positive direction from 0."""
    res, u_w, nx = _lp(p, sigma, T, m)
    if res.status != 0:
        raise RuntimeError(f"HiGHS failed on max_distance(T={T}): {res.message}")
    return float(res.x[-1]), res.x[:nx].reshape(-1, 4), u_w * res.x[nx:-1]


def fixed_stiffness_time(
    p: JointProblem, sigma: float | None = None, m: int | None = None, rtol: float = 1e-6
) -> LPMotion:
    """Global minimum time of the discretised problem at fixed ``sigma`` (default
    ``sigma_max``), s, with the bound at the nodes and ``m - 1`` points inside each interval
    (default :func:`inner_points` at the time lower bound).

    ``T* = min {T : D_N(T) >= dq}`` (:func:`max_distance`). A bracket ``D_N(lo) < dq <=
    D_N(hi)`` is found by a scan up by factors of 1.15 from the rigid time at ``sigma``'s
    torque and speed limits (:func:`rigid_time`, a lower bound as in :func:`time_lower_bound`;
    lowered first until ``D_N < dq``, since points-only checks can beat the speed bound),
    or, for ``N > 200``, around the optimum at ``N // 2``; Brent's method then finds the
    crossing to ``rtol``. At a ``T`` with ``D_N(T) = d >= dq`` the maximising motion scaled
    by ``dq / d`` (the dynamics are linear; torques and speeds shrink) is the returned one.
    """
    sigma = p.sigma_max if sigma is None else float(sigma)
    m = inner_points(p, sigma, time_lower_bound(p)) if m is None else m
    found: dict[float, tuple] = {}

    def gap(T: float) -> float:
        found[T] = max_distance(p, sigma, T, m)
        return found[T][0] - p.dq

    if p.N > 200:
        lo = 0.99 * fixed_stiffness_time(p.with_N(p.N // 2), sigma, m, 1e-4).T
        hi = lo * 1.02
    else:
        lo = rigid_time(p.J_l + p.J_r, p.torque_limit(sigma), p.dq, float(p.v_max(sigma)))
        hi = lo * 1.15
    while gap(lo) >= 0:
        lo *= 0.9
    while gap(hi) < 0:
        lo, hi = hi, hi * 1.15
    T = brentq(gap, lo, hi, xtol=rtol * lo, rtol=rtol)
    if gap(T) < 0:
        T = min(t for t, (d, _, _) in found.items() if d >= p.dq)
    d, x, u = found[T]
    sign = (1.0 if p.qf >= p.q0 else -1.0) * p.dq / d
    x = sign * x
    x[:, [0, 2]] += p.q0
    return LPMotion(T, sigma, sign * u, x, len(found))


# -- seeded problem families --------------------------------------------------------------
class Family(Choice):
    """Which one-joint problems :func:`problem_family` draws."""

    FIXED = "fixed"  # sigma_min == sigma_max, linear injury rule
    VARIABLE = "variable"  # sigma_min in [0.1, 1) sigma_max, linear injury rule
    LONG = "long"  # a slow speed limit: T many natural periods long
    INJURY = "injury"  # HIC or ISO/TS 15066 bound, fixed or variable stiffness
    MIXED = "mixed"  # each problem from one of the above


TABLE_POINTS = 9  # injury-table stiffnesses of the HIC and ISO bounds (each costs a simulation)
ISO_REGIONS = ("skull", "face", "chest", "abdomen", "upper_arm", "lower_arm", "hand", "thigh")


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _draw_safety(rng, kind: Family, joint: VSAJoint, v_bb: float):
    """The injury bound and its speed ratio ``r = v_max(sigma_max) / v_bb`` aimed at
    (``v_bb`` the rigid bang-bang peak speed): ``r`` log-uniform on [0.3, 3] (binding
    below about 1); for long motions ``r = v_max(sigma_min) / v_bb`` on [0.03, 0.15].
    The ISO/TS 15066 bound is a region's permissible force, so it is drawn through the
    region and the lever (0.2-1 m) instead."""
    r = _log_uniform(rng, 0.03, 0.15) if kind is Family.LONG else _log_uniform(rng, 0.3, 3.0)
    if kind is Family.LONG:  # slow at every stiffness: aimed at sigma_min
        return LinearSafety(K_sigma=r * v_bb * joint.sigma_min)
    if kind is not Family.INJURY:
        return LinearSafety(K_sigma=r * v_bb * joint.sigma_max)
    if rng.uniform() < 0.5:
        # HIC: v_max is proportional to HIC_max ** 0.4 (the table is homogeneous in speed).
        probe = HICSafety(HIC_max=1.0, n_table=2).for_joint(joint)
        HIC_max = (r * v_bb / float(probe.v_max(joint.sigma_max))) ** 2.5
        return HICSafety(HIC_max=HIC_max, n_table=TABLE_POINTS)
    region = ISO_REGIONS[int(rng.integers(len(ISO_REGIONS)))]
    return ISO15066Safety(region=region, lever=rng.uniform(0.2, 1.0), n_table=TABLE_POINTS)


def draw_problem(rng: np.random.Generator, kind: Family, N_range=(25, 400)) -> JointProblem:
    """One problem: inertias 0.01-0.2 kg m^2 and torque 2-20 N m (log-uniform),
    ``sigma_max`` 20-2000 N m/rad (log-uniform; 20-200 for long motions, so that ``T`` is
    tens to hundreds of the natural periods ``2 pi / sqrt(sigma (1/J_l + 1/J_r))`` and
    not thousands, which no grid of ``N <= 400`` resolves), ``sigma_min`` equal to it
    (fixed) or 0.1-1 of it, a motion of 0.2-2 rad (1-2 rad for long motions) either way
    from ``q0`` in [-1, 1] rad, the injury bound of :func:`_draw_safety`, for a third of
    the variable joints a stiffness-rate bound (a full swing in 0.05-0.5 s), ``N``
    log-uniform on ``N_range``, and for a quarter of all joints the McKibben coupling
    ``|u| <= c sigma`` with ``c = u_max / sigma_max`` (drawn last, so that the other draws
    do not depend on it)."""
    if kind is Family.MIXED:
        kind = [Family.FIXED, Family.VARIABLE, Family.LONG, Family.INJURY][int(rng.integers(4))]
    J_l, J_r = _log_uniform(rng, 0.01, 0.2), _log_uniform(rng, 0.01, 0.2)
    u_max = _log_uniform(rng, 2.0, 20.0)
    sigma_max = _log_uniform(rng, 20.0, 200.0 if kind is Family.LONG else 2000.0)
    fixed = kind is Family.FIXED or (kind is not Family.VARIABLE and rng.uniform() < 0.5)
    sigma_min = sigma_max if fixed else sigma_max * rng.uniform(0.1, 1.0)
    dq = rng.uniform(1.0, 2.0) if kind is Family.LONG else rng.uniform(0.2, 2.0)
    q0 = rng.uniform(-1.0, 1.0)
    qf = q0 + dq * (1.0 if rng.uniform() < 0.5 else -1.0)
    rate = None
    if not fixed and rng.uniform() < 1 / 3:  # a full stiffness swing takes 0.05-0.5 s
        rate = (sigma_max - sigma_min) / rng.uniform(0.05, 0.5)
    joint = VSAJoint(J_l, J_r, u_max, sigma_min, sigma_max, sigma_rate_max=rate)
    safety = _draw_safety(rng, kind, joint, math.sqrt(dq * u_max / (J_l + J_r)))
    N = int(round(_log_uniform(rng, *N_range)))
    if rng.uniform() < 0.25:
        joint = replace(joint, torque_per_stiffness=u_max / sigma_max)
    label = f"{kind.value} {type(safety).__name__}"
    return from_project(joint, safety, q0, qf, N, label)


def problem_family(seed: int, n: int, kind: Family | str = Family.MIXED, N_range=(25, 400)):
    """``n`` problems of ``kind`` (:class:`Family`), problem ``i`` drawn by
    :func:`draw_problem` from ``numpy.random.default_rng([seed, i])``: the same seed gives
    the same problems, and the first ``n`` of a larger family are the smaller one."""
    kind = Family.parse(kind)
    return [draw_problem(np.random.default_rng([seed, i]), kind, N_range) for i in range(n)]
