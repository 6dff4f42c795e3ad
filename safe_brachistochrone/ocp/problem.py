"""The safe brachistochrone: minimum-time rest-to-rest motion under an injury bound (CasADi).

Tonietti, Schiavi and Bicchi (ICRA 2005), quoted as Eq. (1) of the paper:
minimise ``T`` subject to the joint model (REFERENCE.md, :mod:`safe_brachistochrone.hardware.vsa`)

.. math::
    J_l \\ddot q = \\sigma (\\theta - q), \\quad J_r \\ddot\\theta = u - \\sigma (\\theta - q),
    \\quad |u| \\le u_{max}, \\quad \\sigma_{min} \\le \\sigma \\le \\sigma_{max},

rest to rest from ``q0`` to ``qf`` and the injury bound ``f(sigma, qdot) <= K_sigma``
(a :mod:`safe_brachistochrone.injury.safety` speed limit) at every instant of the
discretisation (nodes and interval midpoints). The transcription is in
:mod:`safe_brachistochrone.ocp.transcription`; IPOPT solves it on the expanded
(SX) graph. The solution is re-checked after the solve
(:class:`~safe_brachistochrone.ocp.solution.Solution`).

Two time bounds are known before solving: the rotor-plus-link "centre of
inertia" ``(J_l q + J_r theta) / (J_l + J_r)`` obeys ``(J_l + J_r) a = u``,
so ``T >= 2 sqrt(|qf - q0| (J_l + J_r) / u_max)`` (the rigid bang-bang
time); and the link never moves faster than the injury bound allows at the
softest stiffness, ``T >= |qf - q0| / qdot_max(sigma_min)``. A request whose
lower bound exceeds ``T_max`` raises :class:`InfeasibleProblem` naming it.

The shape of the optimum ("stiff and slow, fast and soft", Bicchi and Tonietti,
RAM 2004): where the bound is active the stiffness is ``sigma = K / |qdot|``
(linear rule), softest at the speed peak. Where it is inactive the stiffness
is not unique; the regularisation picks the stiffest profile of equal time.
Without a stiffness-rate bound the exact optimum also "catapults": it winds
the spring at ``sigma_min`` right after the start and stiffens it abruptly
(raising the stiffness of a deflected spring adds energy at no cost in this
model), and mirrors this before the stop (design example: ``T`` 0.2667 s,
against 0.2779 s with ``sigma = sigma_max`` forced on the first and last 8 %).
A ``sigma_rate_max`` (as a real VSA has) limits it and gives the textbook
profile: stiff at both ends, softest at the peak.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from dataclasses import replace

import casadi as ca
import numpy as np

from safe_brachistochrone.errors import InfeasibleProblem, InvalidInputError, SolverError
from safe_brachistochrone.injury.safety import Safety, SpeedLimit
from safe_brachistochrone.ocp.solution import Solution
from safe_brachistochrone.ocp.transcription import NLP, Plant, rk4_function, transcribe
from safe_brachistochrone.hardware.vsa import VSAJoint

CHECK_TOLERANCES = {"dynamics": 1e-3, "bounds": 1e-6, "injury": 1e-2}
"""Largest relative re-checked violations for which a converged solve counts as a success.

``dynamics``: node states against a 16 times finer RK4 re-integration, relative to
the state scales (the transcription's own error: 1e-7 for one joint at N = 100 with
RK4; 5e-4 for the arm's Hermite-Simpson collocation at N = 100, whose fast rotor
modes, 20-75 rad/s, are resolved by only a few points per period).
``bounds``: torque, stiffness and rate bounds (the solver's tolerance).
``injury``: relative excess of the speed over the bound between the points where it
is enforced (the RK4 substeps or collocation midpoints): an O(dt^2) effect, largest
where the stiffness changes fastest (0.2 % measured at N = 100 for the design example).
"""


_BUILD_LOCK = threading.RLock()
"""Held while CasADi graphs and Functions are built: building them is not thread-safe
(reference counts of shared nodes), and the trade-off sweep builds problems in threads."""


def joint_plant(joint: VSAJoint, limit: SpeedLimit) -> Plant:
    """The one-joint plant: link and rotor on a spring, the injury bound on ``qdot``."""
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u")
    s = ca.SX.sym("s")
    q, qd, th, thd = x[0], x[1], x[2], x[3]
    tau = s * (th - q)
    ode = ca.Function(
        "ode",
        [x, u, s],
        [
            ca.vertcat(
                qd,
                (tau - joint.damping * qd) / joint.link_inertia,
                thd,
                (u - tau) / joint.rotor_inertia,
            )
        ],
    )
    p = ca.SX.sym("p")
    safety = ca.Function("safety", [x, s, p], [qd / limit.v_max(s)])
    grid = np.geomspace(joint.sigma_min, joint.sigma_max, 400)
    v_grid = np.asarray(limit.v_max(grid), dtype=float)

    def sigma_guess(qdot: np.ndarray) -> np.ndarray:
        ok = v_grid[None, :] >= np.abs(qdot).reshape(-1, 1) / 0.95
        last = np.where(ok.any(axis=1), ok.shape[1] - 1 - np.argmax(ok[:, ::-1], axis=1), 0)
        return grid[last].reshape(qdot.shape)

    return Plant(
        n=1,
        ode=ode,
        safety=safety,
        safety_lower=-1.0,
        safety_params=lambda q0, qf, N: np.zeros((1, N + 1)),
        sigma_min=np.array([joint.sigma_min]),
        sigma_max=np.array([joint.sigma_max]),
        sigma_rate_max=None if joint.sigma_rate_max is None else np.array([joint.sigma_rate_max]),
        torque_max=np.array([joint.torque_max]),
        capacity=None,
        gravity=None,
        inertia=lambda q: np.array([[joint.link_inertia]]),
        rotor_inertia=np.array([joint.rotor_inertia]),
        speed_cap=lambda q0, qf: np.array([float(limit.v_max(joint.sigma_min))]),
        sigma_guess=sigma_guess,
        describe_injury=(
            type(limit).__name__ if limit.K_sigma is None else "linear rule sigma |qdot| <= K"
        ),
        omega_max=joint.natural_frequency(joint.sigma_max),
    )


class SafeBrachistochrone:
    """The minimum-time safe motion of one VSA joint (or, via :meth:`for_arm`, of an arm).

    Args:
        joint: the :class:`VSAJoint`.
        safety: the injury bound (:class:`LinearSafety`, :class:`HICSafety`,
            :class:`ISO15066Safety`).
        q0, qf: start and target link angle, rad (rest to rest).
        N: number of intervals.
        substeps: RK4 steps per interval (even); ``None`` picks the smallest even
            number with ``omega_max h <= 0.25`` on the initial guess's grid,
            ``omega_max`` the fastest rotor-link frequency (at ``sigma_max``), and at
            least 4, or ``400 / N`` where that is fewer (2 from ``N = 200``): the
            injury bound is enforced at the substeps.
        regularization: ``rho`` of the stiffness regularisation
            (:mod:`safe_brachistochrone.ocp.transcription`).
        T_max: longest acceptable motion, s.
        tol: IPOPT's tolerance.
    """

    ON_PATH = 1e-4
    """Largest deviation of the state from ``warm_start`` (relative to the state scales)
    for which :meth:`resolve` keeps its multipliers. Measured at N = 200 (design
    example, speeds scaled by ``1 - eps``): up to 1e-4 they give 0-2 SQP steps and T
    within 3e-5 of IPOPT; at 1e-3 T was up to 4e-4 off, where zero multipliers stayed
    within 3e-5."""

    def __init__(
        self,
        joint: VSAJoint,
        safety: Safety,
        q0: float = 0.0,
        qf: float = 1.0,
        N: int = 100,
        substeps: int | None = None,
        regularization: float = 1e-4,
        T_max: float = 60.0,
        tol: float = 1e-9,
        *,
        _plant: Plant | None = None,
        _limits: dict | None = None,
    ) -> None:
        if not isinstance(N, int) or N < 4:
            raise InvalidInputError(f"N must be an integer >= 4, got {N!r}")
        if substeps is not None and (not isinstance(substeps, int) or substeps < 2 or substeps % 2):
            raise InvalidInputError(
                f"substeps must be an even integer >= 2 or None, got {substeps!r}"
            )
        if not (regularization >= 0 and math.isfinite(regularization)):
            raise InvalidInputError(f"regularization must be >= 0, got {regularization!r}")
        if not (T_max > 0 and math.isfinite(T_max)):
            raise InvalidInputError(f"T_max must be positive, got {T_max!r} s")
        self.joint, self.safety = joint, safety
        if _plant is None:
            if not isinstance(joint, VSAJoint):
                raise InvalidInputError(f"joint must be a VSAJoint, got {type(joint).__name__}")
            if not isinstance(safety, Safety):
                raise InvalidInputError(
                    f"safety must be a Safety (LinearSafety, ...), got {type(safety).__name__}"
                )
            with _BUILD_LOCK:
                self.limit = safety.for_joint(joint)
                _plant = joint_plant(joint, self.limit)
        self.plant = _plant
        n = self.plant.n
        self.q0 = self._vector("q0", q0, n)
        self.qf = self._vector("qf", qf, n)
        self.N, self.rho, self.T_max, self.tol = N, regularization, T_max, tol
        self.substeps = 4
        self.T_lower, self._binding = self._time_lower_bound(self.q0, self.qf)
        if substeps is None:
            # RK4 is accurate (and stable) for omega_max h <= 0.25 on the guess's grid. The
            # injury bound holds at the substeps: 4 per interval, or 400 in all where that
            # is fewer (N >= 200), keep the excess between them at 0.2-0.3 % (measured on
            # the design example at N = 100 and 200; 1.8 % with 2 substeps at N = 100).
            T_guess = self._guess_profile(self.q0, self.qf)[0]
            need = max(
                math.ceil(self.plant.omega_max * T_guess / N / 0.25), min(4, math.ceil(400 / N))
            )
            substeps = max(2, need + need % 2)
        self.substeps = substeps
        self._nlps: dict[str, NLP] = {}
        self._solvers: dict[tuple[str, str, bool], ca.Function] = {}
        self._fine = None
        self._guess_step = None

    @classmethod
    def for_arm(cls, arm, q0, qf, safety: Safety, N: int = 100, **kwargs) -> SafeBrachistochrone:
        """The elastic joints of an :class:`~safe_brachistochrone.hardware.arm.Arm` (see :mod:`.arm_ocp`)."""
        from safe_brachistochrone.ocp.arm_plant import arm_plant

        kw = {
            k: kwargs.pop(k)
            for k in ("impact_frames", "capacity", "sigma_rate", "sigma_floor")
            if k in kwargs
        }
        with _BUILD_LOCK:
            plant = arm_plant(arm, safety, np.asarray(q0, float), np.asarray(qf, float), **kw)
        kwargs.setdefault("tol", 1e-8)
        problem = cls(None, safety, q0, qf, N, _plant=plant, **kwargs)
        problem.arm = arm
        return problem

    @staticmethod
    def _vector(name: str, value, n: int) -> np.ndarray:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
        if arr.shape != (n,) or not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"{name} must be {n} finite angle(s) in rad, got {value!r}")
        return arr

    # -- bounds known before solving -------------------------------------------------
    def _time_lower_bound(self, q0: np.ndarray, qf: np.ndarray) -> tuple[float, str]:
        p = self.plant
        dq = np.abs(qf - q0)
        inertia = np.diag(p.inertia(q0)) + p.rotor_inertia
        u_lim = p.torque_max if p.torque_max is not None else p.capacity * p.sigma_max
        if p.gravity is not None:
            for q in (q0, qf):
                g = np.abs(np.asarray(p.gravity(q), dtype=float).ravel())
                bad = np.flatnonzero(g > u_lim * (1 - 1e-9))
                if bad.size:
                    j = int(bad[0])
                    raise InfeasibleProblem(
                        f"torque bound: joint {j} needs {g[j]:.3f} N m to hold gravity at "
                        f"q = {q.tolist()} but can give at most {u_lim[j]:.3f} N m "
                        f"(at sigma_max = {p.sigma_max[j]:.3f} N m/rad)"
                    )
        if not p.rigorous_time_bounds:
            return 0.0, "no lower bound on T is known before solving for this plant"
        t_rigid = float(np.max(2 * np.sqrt(dq * inertia / u_lim)))
        cap = p.speed_cap(q0, qf)
        with np.errstate(divide="ignore"):
            t_safe = float(np.max(np.where(dq > 0, dq / cap, 0.0)))
        if t_safe >= t_rigid:
            j = int(np.argmax(np.where(dq > 0, dq / cap, 0.0)))
            why = (
                f"injury bound ({p.describe_injury}): at sigma_min = {p.sigma_min[j]:g} N m/rad "
                f"joint {j} may move at most {cap[j]:.4g} rad/s, so {dq[j]:g} rad take at least "
                f"{t_safe:.4g} s"
            )
        else:
            why = f"torque bound: the rigid bang-bang time is {t_rigid:.4g} s"
        return max(t_rigid, t_safe), why

    def check_feasible(self) -> None:
        """Raise :class:`InfeasibleProblem` if the time lower bound exceeds ``T_max``."""
        if self.T_lower > self.T_max:
            raise InfeasibleProblem(f"{self._binding}, more than T_max = {self.T_max:g} s")

    # -- transcription ----------------------------------------------------------------
    def _scales(self, q0, qf) -> tuple[np.ndarray, float]:
        dq = np.maximum(np.abs(qf - q0), 0.05)
        T = self._guess_profile(q0, qf)[0]
        speed = np.maximum(2 * dq / T, 1e-3)
        x_scale = np.concatenate(
            [
                np.maximum(np.abs(q0), np.abs(qf)) + dq,
                speed,
                np.maximum(np.abs(q0), np.abs(qf)) + dq,
                speed,
            ]
        )
        return x_scale, T

    def _nlp(self, start: str) -> NLP:
        if start not in self._nlps:
            x_scale, T_scale = self._scales(self.q0, self.qf)
            n_params = self.plant.safety.size1_in(2)
            with _BUILD_LOCK:
                self._nlps[start] = transcribe(
                    self.plant, self.N, start, self.substeps, self.rho, x_scale, T_scale, n_params
                )
        return self._nlps[start]

    def _solver(self, start: str, method: str, expand: bool = True) -> ca.Function:
        key = (start, method, expand)
        if key not in self._solvers:
            nlp = self._nlp(start)
            # MUMPS's default pivot tolerance (1e-6) let IPOPT crawl for thousands of
            # iterations on the arm at N = 100 (wrong inertia, heavy regularisation);
            # 1e-2 solves it in about 40.
            if method in ("ipopt", "ipopt-warm"):
                ipopt = {
                    "print_level": 0,
                    "sb": "yes",
                    "tol": self.tol,
                    "max_iter": 3000,
                    "acceptable_iter": 0,
                    "mumps_pivtol": 1e-2,
                }
                if method == "ipopt":
                    ipopt["mu_strategy"] = "adaptive"
                else:  # start from the given primal-dual point, barrier already small
                    ipopt |= {
                        "warm_start_init_point": "yes",
                        "mu_init": 1e-6,
                        "warm_start_bound_push": 1e-9,
                        "warm_start_mult_bound_push": 1e-9,
                    }
                opts = {"expand": expand, "print_time": False, "ipopt": ipopt}
            elif method in ("sqpmethod", "sqpmethod-fast"):
                # OSQP needs a convex QP: the exact Hessian is regularised to positive definite.
                # OSQP's duals are accurate to about its eps, and the regularised steps make the
                # dual residual converge slowly, so the dual tolerance is loose (1e-3); the
                # primal one is OSQP's eps (1e-5 of the scales: a tighter 1e-6 kept the SQP
                # stepping on OSQP's noise from some states). T is held to 1e-4 relative
                # against IPOPT (tests).
                # "sqpmethod-fast" is the warm path of resolve(): 4 steps at most, and no
                # polishing (OSQP's polish failed on every QP of this problem measured).
                opts = {
                    "expand": expand,
                    "print_time": False,
                    "print_header": False,
                    "print_iteration": False,
                    "print_status": False,
                    "qpsol": "osqp",
                    "convexify_strategy": "regularize",
                    "max_iter": 4 if method == "sqpmethod-fast" else 20,
                    "tol_pr": 1e-5,
                    "tol_du": 1e-3,
                    "error_on_fail": False,
                    "qpsol_options": {
                        "error_on_fail": False,
                        "print_time": False,
                        "warm_start_primal": True,
                        "warm_start_dual": True,
                        "osqp": {
                            "verbose": False,
                            "eps_abs": 1e-5,
                            "eps_rel": 1e-5,
                            "max_iter": 4000,
                            "polish": method != "sqpmethod-fast",
                        },
                    },
                }
            else:
                raise InvalidInputError(f"solver must be 'ipopt' or 'sqpmethod', got {method!r}")
            with _BUILD_LOCK:
                self._solvers[key] = ca.nlpsol(
                    f"sb_{start}_{method.replace('-', '_')}", method.split("-")[0], nlp.nlp, opts
                )
        return self._solvers[key]

    # -- initial guess ----------------------------------------------------------------
    def _guess_profile(self, q0, qf):
        """Time-scaled profile along the straight line: ``(T, s, sdot, sddot)`` at the nodes.

        A trapezoid of speed (cruising at 0.9 of the injury cap) for one joint;
        a quintic for plants with gravity. ``T`` meets the torque (half of it
        with gravity) and the speed cap.
        """
        p = self.plant
        dq = np.abs(qf - q0)
        moving = dq > 1e-12
        if not moving.any():
            return 1e-2, *(np.zeros(self.N + 1) for _ in range(3))
        inertia = np.diag(p.inertia(q0)) + p.rotor_inertia
        u_lim = p.torque_max if p.torque_max is not None else p.capacity * p.sigma_max
        if p.gravity is not None:
            u_lim = 0.5 * u_lim
        A = float(np.min(u_lim[moving] / inertia[moving] / dq[moving]))
        V = float(np.min(0.9 * p.speed_cap(q0, qf)[moving] / dq[moving]))
        if p.gravity is not None:
            # Quintic (minimum-jerk) profile: smooth accelerations give a smooth spring
            # deflection theta - q = tau / sigma for the stiff, fast rotors of an arm.
            T = max(1.875 / V, math.sqrt(5.7735 / A))
            tau = np.linspace(0.0, 1.0, self.N + 1)
            s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
            sdot = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
            sddot = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
            return T, s, sdot, sddot
        if V * V / A >= 1.0:
            T = 2.0 / math.sqrt(A)
            V = A * T / 2
        else:
            T = 1.0 / V + V / A
        t = np.linspace(0.0, T, self.N + 1)
        ta = V / A
        sdot = np.minimum.reduce([A * t, np.full_like(t, V), A * (T - t)])
        s = np.where(
            t < ta,
            0.5 * A * t**2,
            np.where(t > T - ta, 1.0 - 0.5 * A * (T - t) ** 2, 0.5 * A * ta**2 + V * (t - ta)),
        )
        sddot = np.where(t < ta, A, np.where(t > T - ta, -A, 0.0))
        return T, s, sdot, sddot

    def initial_guess(self, q0=None, qf=None) -> np.ndarray:
        """The physical decision vector of the trapezoid guess (stiffest safe ``sigma``)."""
        p = self.plant
        q0 = self.q0 if q0 is None else q0
        qf = self.qf if qf is None else qf
        T, s, sdot, sddot = self._guess_profile(q0, qf)
        dq = qf - q0
        Q = q0[:, None] + dq[:, None] * s[None, :]
        Qd, Qdd = dq[:, None] * sdot[None, :], dq[:, None] * sddot[None, :]
        S = np.clip(p.sigma_guess(Qd), p.sigma_min[:, None], p.sigma_max[:, None])
        tau = np.stack([p.inertia(Q[:, k]) @ Qdd[:, k] for k in range(self.N + 1)], axis=1)
        if p.gravity is not None:
            tau += np.stack(
                [np.asarray(p.gravity(Q[:, k])).ravel() for k in range(self.N + 1)], axis=1
            )
        Th = Q + tau / S
        U = (tau + p.rotor_inertia[:, None] * Qdd)[:, :-1]
        X = np.concatenate([Q, Qd, Th, np.gradient(Th, T / self.N, axis=1)], axis=0)
        return self._join(self._nlp("rest").layout, T, X, S, U)

    def _join(self, lay, T, X, S, U) -> np.ndarray:
        """Decision vector; collocation extras from finite differences and midpoint averages."""
        if not lay.collocation:
            return lay.join(T, X, S, U)
        n = self.plant.n
        A = np.gradient(X[n : 2 * n], T / self.N, axis=1)
        XM = 0.5 * (X[:, :-1] + X[:, 1:])
        AM = 0.5 * (A[:, :-1] + A[:, 1:])
        return lay.join(T, X, S, U, A, XM, AM)

    # -- solving ----------------------------------------------------------------------
    def _bounds(self, start: str, x_init: np.ndarray | None = None, sigma_init=None):
        p, n, N = self.plant, self.plant.n, self.N
        nlp = self._nlp(start)
        lay = nlp.layout
        inf = np.inf
        lo_X, hi_X = np.full((4 * n, N + 1), -inf), np.full((4 * n, N + 1), inf)
        lo_S, hi_S = (
            np.tile(p.sigma_min[:, None], (1, N + 1)),
            np.tile(p.sigma_max[:, None], (1, N + 1)),
        )
        if p.torque_max is not None:
            lo_U, hi_U = (
                np.tile(-p.torque_max[:, None], (1, N)),
                np.tile(p.torque_max[:, None], (1, N)),
            )
        else:
            lo_U, hi_U = np.full((n, N), -inf), np.full((n, N), inf)
        if p.q_lower is not None:
            lo_X[:n, :] = p.q_lower[:, None]
            hi_X[:n, :] = p.q_upper[:, None]
        if start == "rest":
            for k, q in ((0, self.q0), (N, self.qf)):
                lo_X[:n, k] = hi_X[:n, k] = q
                lo_X[n : 2 * n, k] = hi_X[n : 2 * n, k] = 0.0
                lo_X[3 * n :, k] = hi_X[3 * n :, k] = 0.0
        else:
            lo_X[:, 0] = hi_X[:, 0] = x_init
            if sigma_init is not None and p.sigma_rate_max is not None:
                lo_S[:, 0] = hi_S[:, 0] = sigma_init
            lo_X[:n, N] = hi_X[:n, N] = self.qf
            lo_X[n : 2 * n, N] = hi_X[n : 2 * n, N] = 0.0
            lo_X[3 * n :, N] = hi_X[3 * n :, N] = 0.0
        T_lo = (
            0.9 * self.T_lower
            if start == "rest"
            else 1e-3 * self._guess_profile(self.q0, self.qf)[0]
        )
        free = (
            [np.full((n, N + 1), inf), np.full((4 * n, N), inf), np.full((n, N), inf)]
            if lay.collocation
            else []
        )
        lbx = lay.join(T_lo, lo_X, lo_S, lo_U, *[-f for f in free]) / nlp.scale
        ubx = lay.join(self.T_max, hi_X, hi_S, hi_U, *free) / nlp.scale
        return lbx, ubx

    def _params(
        self, T_ref: float, q0: np.ndarray, weights: np.ndarray | None = None
    ) -> np.ndarray:
        """``[T_ref, interval weights (uniform by default), safety parameters]``."""
        P = np.asarray(self.plant.safety_params(q0, self.qf, self.N), dtype=float)
        if weights is None:
            weights = np.full(self.N, 1.0 / self.N)
        return np.concatenate([[T_ref], weights, P.T.ravel()])

    def solve(
        self, solver: str = "ipopt", expand: bool = True, guess: np.ndarray | None = None
    ) -> Solution:
        """Solve from rest at ``q0`` to rest at ``qf`` (cold start from :meth:`initial_guess`).

        Raises:
            InfeasibleProblem: known before solving (the message names the binding
                bound) or reported by the solver.
        """
        self.check_feasible()
        nlp = self._nlp("rest")
        z0 = (self.initial_guess() if guess is None else guess) / nlp.scale
        lbx, ubx = self._bounds("rest")
        T_ref = self._guess_profile(self.q0, self.qf)[0]
        return self._run("rest", solver, expand, z0, lbx, ubx, self._params(T_ref, self.q0), None)

    def resolve(
        self,
        from_state: Mapping,
        warm_start: Solution | None = None,
        solver: str = "sqpmethod",
        expand: bool = True,
    ) -> Solution:
        """Re-solve from the current state to rest at ``qf``, warm-started from ``warm_start``.

        ``from_state`` holds ``q, qdot, theta, theta_dot`` (rad, rad/s) and
        ``sigma`` (N m/rad), one value per joint, and optionally ``t``, the time
        along ``warm_start`` it was taken at (as :meth:`Solution.state_at` gives).
        ``solver`` is ``"sqpmethod"`` (CasADi's SQP with OSQP as QP solver) or
        ``"ipopt"`` (a warm-started interior point).

        The grid (RK4 layout): the re-solve keeps the nodes of ``warm_start``
        still ahead of ``t``, so its intervals are those of the previous solution
        (the first one shortened when ``t`` falls between nodes); the problem's
        remaining ``N - len(ahead)`` intervals get zero length and collapse onto
        the initial state (:mod:`~safe_brachistochrone.ocp.transcription`; the returned
        solution leaves them out, so it has fewer intervals than ``N``). By the
        principle of optimality the rest of the previous optimum is then a KKT point
        of the re-solve, up to the previous solve's tolerance and a different
        first interval, when the state lies on it. Without a usable grid (no ``t``
        in range, or a ``warm_start`` with more intervals than ``N``) the grid is
        uniform over the rest of the previous time, as for a cold re-solve. The
        arm's Hermite-Simpson layout needs the previous accelerations and midpoints:
        from a node of ``warm_start`` the rest of its decision vector is copied, and
        for the SQP its multipliers too (:meth:`_previous_rest`,
        :meth:`_carry_multipliers`); between nodes its grid is uniform.

        The warm start: stiffness interpolated, the torque's integral over each new
        interval kept (the previous torques themselves on the previous intervals),
        the states re-simulated from the current state by the transcription's own
        RK4, and the multipliers of ``warm_start`` moved onto the new grid
        (:meth:`_shift_multipliers`); at most 4 SQP steps. That is for a state within
        :attr:`ON_PATH` of ``warm_start``; farther off, and if this fast path does
        not converge, the re-solve runs from the interpolated guess with zero
        multipliers (up to 20 steps); the reported ``solve_time_s`` is the sum. The
        solvers are built once per problem and reused; the state enters through the
        bounds and the grid through the parameters.

        Accuracy against IPOPT from the same state (design example, N = 60 and 200,
        the linear rule): on the previous solution 1e-7 relative; with link and rotor
        1 % slower than planned 1e-5 or better. From 3 % slower at mid-motion the SQP
        (its dual tolerance is loose, 1e-3, for OSQP's inexact duals) was seen to stop
        1e-3 above the optimum, reporting success: IPOPT from its point goes on down.
        Under the HIC bound (N = 60): 2e-6 on the plan, 2e-5 from 1e-4 off it, 4e-4
        from 1 % off; under ISO/TS 15066 (chest) 1e-7 from 1 % off.
        The arm (ISO/TS 15066 chest bound): from a node of the plan 1-3 SQP steps,
        T within 1e-5 of the rest of the plan (N = 30 and 100, 0.04-0.8 s against
        IPOPT's 0.4-11 s); from 1 % slower, 5 steps at N = 30 and T 3e-4 above IPOPT.

        Without ``warm_start`` the SQP
        starts from the straight-line guess and can diverge (a :class:`SolverError`
        says so); IPOPT is the cold solver.

        Raises:
            InvalidInputError: a missing or non-finite state entry, or an unknown solver.
            SolverError: the solver failed (message from CasADi).
        """
        n = self.plant.n
        if solver not in ("sqpmethod", "ipopt"):
            raise InvalidInputError(f"solver must be 'sqpmethod' or 'ipopt', got {solver!r}")
        if warm_start is not None and not isinstance(warm_start, Solution):
            raise InvalidInputError(
                f"warm_start must be a Solution of this problem or None, got "
                f"{type(warm_start).__name__}"
            )
        try:
            x_init = np.concatenate(
                [self._vector(k, from_state[k], n) for k in ("q", "qdot", "theta", "theta_dot")]
            )
            sigma_init = self._vector("sigma", from_state["sigma"], n)
        except KeyError as exc:
            raise InvalidInputError(
                f"from_state needs q, qdot, theta, theta_dot and sigma; missing {exc}"
            ) from None
        nlp = self._nlp("state")
        lay = nlp.layout
        weights = None
        c = 0  # collapsed intervals
        z_interp = None
        lam_x = lam_g = None
        params = None
        carry = False
        if warm_start is None:
            z0 = self.initial_guess(q0=x_init[:n])
            T_ref = z0[0]
        else:
            t0 = float(from_state.get("t", 0.0))
            if not math.isfinite(t0):
                raise InvalidInputError(f"from_state['t'] must be a finite time in s, got {t0!r}")
            data = warm_start.solver_data or {}
            times, c = self._remaining_grid(warm_start, t0)
            exact = None
            if lay.collocation:
                # Hermite-Simpson needs the previous accelerations and midpoints: the rest
                # of the previous decision vector, from a node of it; else a uniform grid.
                exact = self._previous_rest(warm_start, times, c)
                if exact is None:
                    times, c = self._remaining_grid(warm_start, t0, uniform=True)
            T_rest = times[-1] - times[0]
            weights = np.concatenate([np.zeros(c), np.diff(times) / T_rest])
            old = [
                np.atleast_2d(a)
                for a in (
                    warm_start.q,
                    warm_start.qdot,
                    warm_start.theta,
                    warm_start.theta_dot,
                    warm_start.sigma,
                )
            ]

            def at_nodes(rows):  # values at the new nodes; the collapsed head at the first
                v = np.array([np.interp(times, warm_start.t, row) for row in rows])
                return np.concatenate([np.repeat(v[:, :1], c, axis=1), v], axis=1)

            X_i = np.concatenate([at_nodes(a) for a in old[:4]])
            x_scale = self._scales(self.q0, self.qf)[0]
            off_path = float(np.max(np.abs(x_init - X_i[:, c]) / x_scale))
            X_i[:, : c + 1] = x_init[:, None]
            S = at_nodes(old[4])
            S[:, : c + 1] = sigma_init[:, None]
            U_old = np.atleast_2d(warm_start.u)
            # The torque's integral over each new interval is kept (the old torque is
            # piecewise constant: on the previous intervals it is copied).
            cum = np.concatenate(
                [np.zeros((n, 1)), np.cumsum(U_old * np.diff(warm_start.t), axis=1)], axis=1
            )
            U_act = np.diff(
                np.array([np.interp(times, warm_start.t, row) for row in cum]), axis=1
            ) / np.diff(times)
            U = np.concatenate([np.repeat(U_act[:, :1], c, axis=1), U_act], axis=1)
            if exact is not None:
                z_prev, params = exact
                _, Xz, Sz, Uz = (np.array(a) for a in lay.split(z_prev))
                extras = [np.array(e) for e in lay.extras(z_prev)]
                Xz[:, : c + 1] = x_init[:, None]  # the head takes the current state
                Sz[:, : c + 1] = sigma_init[:, None]
                extras[1][:, :c] = x_init[:, None]
                z0 = z_interp = lay.join(T_rest, Xz, Sz, Uz, *extras)
            elif lay.collocation:
                z0 = self._join(lay, T_rest, X_i, S, U)
            else:
                z_interp = self._join(lay, T_rest, X_i, S, U)
                # The states re-simulated from x_init by the transcription's own RK4: the
                # guess meets the dynamics exactly, and only the drift at the end (none
                # when the state lies on the previous solution) is left to correct.
                X = self._simulate_guess(x_init, U, S, T_rest * weights)
                z0 = self._join(lay, T_rest, X, S, U)
            T_ref = data.get("T_ref", T_rest)
            lam_x, lam_g = self._shift_multipliers(warm_start, times, c)
            # The arm's collocation layout carries the multipliers on the same places.
            carry = exact is not None and solver == "sqpmethod" and off_path <= self.ON_PATH
            if solver == "ipopt":
                lam_x = lam_g = None  # IPOPT's warm start takes the primal point only
            elif off_path > self.ON_PATH and z_interp is not None:
                # Off the previous solution its multipliers belong to another problem: in
                # the Hessian they led the regularised SQP astray (no convergence in 20
                # steps, or T up to 4e-3 too high, from 1 % slower speeds), where the
                # previous states with zero multipliers converge in 1-4 steps.
                z0, lam_x, lam_g = z_interp, None, None
        if params is None:
            params = self._params(T_ref, x_init[:n], weights)
        params[1 : 1 + self.N] = weights if weights is not None else 1.0 / self.N
        lbx, ubx = self._bounds("state", x_init, sigma_init)
        lbg, ubg = nlp.lbg, nlp.ubg
        z0 = z0 / nlp.scale
        if c > 0:
            lbx, ubx, lbg, ubg = self._inert_head(c, z0, lbx, ubx)
        method = (
            "sqpmethod"
            if solver == "sqpmethod"
            else ("ipopt-warm" if warm_start is not None else "ipopt")
        )
        z0 = np.clip(z0, lbx, ubx)
        if carry:
            lam_x, lam_g = self._carry_multipliers(
                warm_start, z0, params, (lbx, ubx), (lbg, ubg), expand
            )

        def run(how: str, z: np.ndarray, lams) -> Solution:
            return self._run(
                "state", how, expand, z, lbx, ubx, params, lams, x_init[:n], (lbg, ubg)
            )

        elapsed = 0.0
        if method == "sqpmethod" and lam_g is not None:
            # Fast path, from a state within ON_PATH of the previous solution: re-simulated
            # guess and shifted (or, for the arm, carried) multipliers, at most 4 SQP steps
            # (0 when the rest of the previous optimum passes sqpmethod's convergence test
            # as it is). Should it not converge, the robust path below runs from the
            # interpolated guess with zero multipliers, as from a state farther off.
            fast = run("sqpmethod-fast", z0, (lam_x, lam_g))
            if fast.status == "Solve_Succeeded":
                fast.solver_data["warm_multipliers"] = True
                return fast
            z0, lam_x, lam_g = np.clip(z_interp / nlp.scale, lbx, ubx), None, None
            elapsed = fast.solve_time_s
        try:
            sol = run(method, z0, (lam_x, lam_g))
        except SolverError as exc:
            if warm_start is None and method == "sqpmethod":
                raise SolverError(
                    f"{exc}; the SQP diverged from the cold guess (measured from N / 10 at "
                    "N = 60 and 200): re-solve cold with solver='ipopt', or pass warm_start"
                ) from None
            raise
        sol.solver_data["warm_multipliers"] = lam_g is not None
        return replace(sol, solve_time_s=sol.solve_time_s + elapsed)

    def _inert_head(self, c, z0, lbx, ubx):
        """Bounds that make the ``c`` collapsed intervals inert: ``(lbx, ubx, lbg, ubg)``.

        Their variables are fixed at their values in the scaled guess ``z0`` (the
        states at the initial state, the stiffness at the current one, the torques,
        which act for no time, at the first active one's), and so is the initial
        node. Their constraints are dropped (infinite bounds), except the injury
        bound at the first active node (RK4: the end of the last collapsed interval).
        Without this the zero-length continuity constraints tied the first active node
        to the initial state only to the solver's tolerance, and left free directions.
        """
        nlp = self._nlp("state")
        lay, N, m = nlp.layout, self.N, self.substeps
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

    def _previous_rest(self, warm: Solution, times: np.ndarray, c: int):
        """The rest of ``warm``'s decision vector and parameters, when ``times`` are its nodes.

        On the remaining grid from a node of ``warm`` the active intervals keep their
        places in the decision vector (the head only grows), so the rest is a copy:
        ``(z (physical), params)``, the head filled with the first active node's
        values. ``None`` without the stored vector or off a node.
        """
        data = warm.solver_data or {}
        nlp = self._nlp("state")
        N = self.N
        z, p = data.get("z"), data.get("p")
        if z is None or p is None or z.size != nlp.layout.size or p.size != nlp.nlp["p"].size1():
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
            extras[1][:, :c] = X[:, c : c + 1]  # the collapsed midpoints at the node
        P = p[1 + N :].reshape(N + 1, -1).T.copy()
        P[:, :c] = P[:, c : c + 1]
        params = np.concatenate([p[:1], np.zeros(N), P.T.ravel()])
        return lay.join(T, X, S, U, *extras), params

    def _carry_multipliers(self, warm: Solution, z0, params, x_bounds, g_bounds, expand=True):
        """``warm``'s multipliers on the same places, for the rest of it (:meth:`_previous_rest`).

        Constraint multipliers are copied (the 'rest' block from the last one), zero on
        the dropped rows (both bounds infinite); those of fixed variables are their
        exact values at ``z0``, ``-(grad f + J' lam_g)``, from one Jacobian evaluation.
        """
        data = warm.solver_data
        old_nlp, new_nlp = self._nlp(data["start"]), self._nlp("state")
        lam_g = np.zeros(new_nlp.lbg.size)
        old_blocks = [b for b in old_nlp.g_kinds if b[0] != "rest"]
        new_blocks = [b for b in new_nlp.g_kinds if b[0] != "rest"]
        pairs = list(zip(old_blocks, new_blocks, strict=True))
        pairs.append((("rest", *old_nlp.blocks("rest")[-1]), ("rest", *new_nlp.blocks("rest")[-1])))
        for (_, a_o, b_o), (_, a_n, b_n) in pairs:
            lam_g[a_n:b_n] = data["lam_g"][a_o:b_o]
        lbg, ubg = g_bounds
        lam_g[~np.isfinite(lbg) & ~np.isfinite(ubg)] = 0.0
        lam_x = np.array(data["lam_x"], dtype=float)
        jac = self._solver("state", "sqpmethod-fast", expand).get_function("nlp_jac_fg")
        _, grad_f, _, jac_g = jac(z0, params)
        residual = np.asarray(grad_f).ravel() + np.asarray(ca.mtimes(jac_g.T, lam_g)).ravel()
        fixed = x_bounds[0] == x_bounds[1]
        lam_x[fixed] = -residual[fixed]
        return lam_x, lam_g

    @staticmethod
    def _collapsed(weights: np.ndarray) -> int:
        """The number of leading intervals of zero weight."""
        active = np.flatnonzero(np.asarray(weights) > 0)
        return int(active[0]) if active.size else 0

    def _remaining_grid(self, warm: Solution, t0: float, uniform: bool = False):
        """Node times ``(t0, nodes of warm ahead of t0)`` and the number of collapsed intervals.

        A node closer to ``t0`` than 1e-6 of an interval is ``t0`` itself. Uniform over
        ``[t0, warm.T]`` (at least 1 ms) with none collapsed when ``uniform``, when
        ``t0`` is outside ``warm``'s time span, or when more nodes are ahead than
        the problem has intervals.
        """
        t_old = np.asarray(warm.t, dtype=float)
        tol = 1e-6 * (t_old[-1] - t_old[0]) / max(warm.N, 1)
        if not uniform and t_old[0] - tol <= t0 < t_old[-1] - tol:
            ahead = t_old[t_old > t0 + tol]
            if 1 <= ahead.size <= self.N:
                return np.concatenate([[t0], ahead]), self.N - ahead.size
        return t0 + np.linspace(0.0, max(warm.T - t0, 1e-3), self.N + 1), 0

    def _simulate_guess(self, x_init, U, S, dts) -> np.ndarray:
        """Node states of the controls ``U``, ``S`` from ``x_init`` by the transcription's RK4.

        ``dts`` are the ``N`` interval lengths (zero for collapsed intervals).
        """
        if self._guess_step is None:
            with _BUILD_LOCK:
                step = rk4_function(self.plant.ode, self.plant.n, self.substeps, "guess")
                self._guess_step = step.mapaccum("guess_run", self.N)
        X_end = self._guess_step(x_init, U, S[:, :-1], S[:, 1:], np.asarray(dts)[None, :])[0]
        return np.concatenate([x_init[:, None], np.asarray(X_end)], axis=1)

    def _shift_multipliers(self, warm: Solution, times: np.ndarray, c: int):
        """Multipliers of ``warm`` moved onto the re-solve's grid: nodes ``times``, ``c`` collapsed.

        The continuity constraints' multipliers are the costates at the interval ends
        (independent of the step), so they are interpolated in time; those of pointwise
        constraints (the injury bound at the RK4 substeps, the stiffness and torque
        bounds) approximate a multiplier density times the spacing of the points, so
        they are interpolated and scaled by the ratio of the steps. On the previous
        grid (:meth:`_remaining_grid`) both are copies. The bound fixing the first
        active node (the initial state) takes the negative of the costate at ``t0``,
        which keeps the stationarity there as it was at that node of ``warm``; the
        collapsed head is inert (:meth:`_inert_head`). Other blocks start at zero.
        ``(None, None)`` for the collocation layout or without solver data.
        """
        data = warm.solver_data
        lay = self._nlp("state").layout
        if lay.collocation or not data or "start" not in data or warm.N > self.N:
            return None, None
        n, N, m = self.plant.n, self.N, self.substeps
        old_nlp, new_nlp = self._nlp(data["start"]), self._nlp("state")
        c_old = int(data.get("collapsed", 0))
        if N - c_old != warm.N:
            return None, None
        lg_old, lx_old = data["lam_g"], data["lam_x"]
        t_old = np.asarray(warm.t)
        dt_old, dt_new = np.diff(t_old), np.diff(times)
        j_of = np.clip(np.searchsorted(t_old, times[:-1], side="right") - 1, 0, warm.N - 1)
        ratio = dt_new / dt_old[j_of]

        def interp_rows(rows, t_from, t_to):
            return np.array([np.interp(t_to, t_from, r) for r in rows])

        def head(values, rows):  # zeros (rows, c) before the values of the active part
            return np.concatenate([np.zeros((rows, c)), values], axis=1)

        lam_g = np.zeros(new_nlp.lbg.size)
        (a_o, b_o), (a_n, b_n) = old_nlp.blocks("dynamics")[0], new_nlp.blocks("dynamics")[0]
        dyn = lg_old[a_o:b_o].reshape(N, 4 * n).T[:, c_old:]
        costate0 = interp_rows(dyn, t_old[1:], times[:1])
        dyn_new = np.concatenate(
            [np.zeros((4 * n, c)), interp_rows(dyn, t_old[1:], times[1:])], axis=1
        )
        lam_g[a_n:b_n] = dyn_new.T.ravel()
        inj_o, inj_n = old_nlp.blocks("injury"), new_nlp.blocks("injury")
        n_c = inj_o[0][1] - inj_o[0][0]
        sub = np.arange(1, m + 1) / m

        def points(t):
            return (t[:-1, None] + sub[None, :] * np.diff(t)[:, None]).ravel()

        # The bound at the first active node is the node-0 block without a collapsed head,
        # else the last substep of the last collapsed interval.
        (a_o, b_o), (a_n, b_n) = inj_o[1], inj_n[1]
        subs = lg_old[a_o:b_o].reshape(N * m, n_c).T
        first = lg_old[inj_o[0][0] : inj_o[0][1]] if c_old == 0 else subs[:, c_old * m - 1]
        vals = np.concatenate([np.reshape(first, (n_c, 1)), subs[:, c_old * m :]], axis=1)
        t_pts_old = np.concatenate([t_old[:1], points(t_old)])
        moved = interp_rows(vals, t_pts_old, points(times)) * np.repeat(ratio, m)
        at_t0 = interp_rows(vals, t_pts_old, times[:1])[:, 0]
        new_subs = np.concatenate([np.zeros((n_c, c * m)), moved], axis=1)
        if c == 0:
            lam_g[inj_n[0][0] : inj_n[0][1]] = at_t0
        else:
            new_subs[:, c * m - 1] = at_t0
        lam_g[a_n:b_n] = new_subs.T.ravel()
        (a_o, b_o), (a_n, b_n) = old_nlp.blocks("rest")[-1], new_nlp.blocks("rest")[-1]
        lam_g[a_n:b_n] = lg_old[a_o:b_o]
        _, X_o, S_o, U_o = lay.split(lx_old)
        X_new = np.zeros((4 * n, N + 1))
        X_new[:, c] = -costate0[:, 0]
        X_new[:, N] = X_o[:, N]
        mid_old = 0.5 * (t_old[:-1] + t_old[1:])
        mid_new = 0.5 * (times[:-1] + times[1:])
        S_new = interp_rows(S_o[:, c_old:], t_old, times) * np.append(ratio, ratio[-1])
        U_new = interp_rows(U_o[:, c_old:], mid_old, mid_new) * ratio
        lam_x = lay.join(0.0, X_new, head(S_new, n), head(U_new, n))
        return lam_x, lam_g

    def _run(
        self, start, method, expand, z0, lbx, ubx, p, lams, q_start=None, g_bounds=None
    ) -> Solution:
        nlp = self._nlp(start)
        solver = self._solver(start, method, expand)
        lbg, ubg = (nlp.lbg, nlp.ubg) if g_bounds is None else g_bounds
        args = {"x0": z0, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg, "p": p}
        if lams is not None and lams[0] is not None:
            args["lam_x0"], args["lam_g0"] = lams
        t_start = time.perf_counter()
        try:
            out = solver(**args)
        except RuntimeError as exc:  # e.g. OSQP refusing a diverged SQP iterate
            last = [line for line in str(exc).splitlines() if line.strip()][-1]
            raise SolverError(f"{method.split('-')[0]} failed on this problem: {last}") from None
        elapsed = time.perf_counter() - t_start
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        z = np.asarray(out["x"]).ravel()
        if method.startswith("sqpmethod"):
            # OSQP meets the simple bounds to its eps (1e-5) only: the iterate is put back
            # in its box (the re-check below measures what this does to the dynamics).
            z = np.clip(z, lbx, ubx)
        if status in ("Infeasible_Problem_Detected", "infeasible") or "nfeasib" in status:
            g = np.asarray(out["g"]).ravel()
            excess = np.maximum(g - nlp.ubg, nlp.lbg - g)
            worst = max(
                nlp.g_kinds, key=lambda kd: float(np.max(excess[kd[1] : kd[2]], initial=-np.inf))
            )
            T_last = float(z[0] * nlp.scale[0])
            at_cap = (
                f"T = {T_last:.4g} s sits at its bound T_max = {self.T_max:g} s; "
                if T_last >= self.T_max * (1 - 1e-6)
                else ""
            )
            size = float(np.max(excess[worst[1] : worst[2]]))
            raise InfeasibleProblem(
                f"{method} reports the problem infeasible ({status}): {at_cap}the most violated "
                f"constraints at its last iterate are the {worst[0]} ones ({size:.3g}, relative); "
                f"lower bound on T known before solving: {self.T_lower:.4g} s ({self._binding})"
            )
        sol = self._extract(start, z * nlp.scale, p, q_start)
        violations = sol.violations
        success = bool(stats.get("success", False)) and all(
            violations[k] <= tol for k, tol in CHECK_TOLERANCES.items()
        )
        return replace(
            sol,
            success=success,
            status=status,
            iterations=int(stats.get("iter_count", -1)),
            solve_time_s=elapsed,
            solver=method.split("-")[0],
            solver_data={
                "start": start,
                "z": z * nlp.scale,
                "p": np.array(p, dtype=float),
                "T_ref": float(p[0]),
                "collapsed": self._collapsed(p[1 : 1 + self.N]),
                "lam_x": np.asarray(out["lam_x"]).ravel(),
                "lam_g": np.asarray(out["lam_g"]).ravel(),
            },
        )

    # -- re-check ---------------------------------------------------------------------
    def _fine_check(self) -> ca.Function:
        """``(X, U, S, dt (1, N), P) -> (dynamics, injury excess, excess below the lower bound)``.

        The node states against a 16 times finer RK4 re-integration of each interval
        (largest error relative to the state scales), and the injury ratios at every
        fine substep and node (largest ``r - 1`` and ``safety_lower - r``). Built once
        per problem, evaluated in one call (only three numbers leave CasADi).
        """
        plant, n, N = self.plant, self.plant.n, self.N
        m = 16 * self.substeps
        n_p = self.plant.safety.size1_in(2)
        X = ca.MX.sym("X", 4 * n, N + 1)
        U = ca.MX.sym("U", n, N)
        S = ca.MX.sym("S", n, N + 1)
        dt = ca.MX.sym("dt", 1, N)
        P = ca.MX.sym("P", n_p, N + 1)
        fine = rk4_function(plant.ode, n, m, "fine").map(N, "serial")
        X_end, samples = fine(X[:, :-1], U, S[:, :-1], S[:, 1:], dt)
        x_scale, _ = self._scales(self.q0, self.qf)
        dyn = ca.mmax(ca.fabs(X_end - X[:, 1:]) / ca.repmat(ca.DM(x_scale), 1, N))
        frac = ca.DM(np.tile(np.arange(1, m + 1) / m, N)).T
        k_of = np.repeat(np.arange(N), m)
        S_fine = S[:, k_of] + ca.repmat(frac, n, 1) * (S[:, k_of + 1] - S[:, k_of])
        r = plant.safety.map(N + 1 + N * m, "serial")(
            ca.horzcat(X, samples), ca.horzcat(S, S_fine), ca.horzcat(P, P[:, k_of])
        )
        lower = plant.safety_lower if np.isfinite(plant.safety_lower) else -1e300
        return ca.Function(
            "fine_check", [X, U, S, dt, P], [dyn, ca.mmax(r) - 1.0, lower - ca.mmin(r)]
        )

    def _extract(self, start: str, z: np.ndarray, p: np.ndarray, q_start=None) -> Solution:
        nlp = self._nlp(start)
        plant, n, N = self.plant, self.plant.n, self.N
        T, X, S, U = nlp.layout.split(z)
        if not np.all(np.isfinite(z)):
            raise SolverError("the solver returned non-finite values")
        if self._fine is None:
            with _BUILD_LOCK:
                self._fine = self._fine_check()
        weights = p[1 : 1 + N]
        # Intervals of zero weight (a re-solve's collapsed head) sit at the initial state:
        # the solution is the rest, and the head is checked as copies of its first node.
        c = self._collapsed(weights)
        X_chk, S_chk = X.copy(), S.copy()
        X_chk[:, :c], S_chk[:, :c] = X[:, c : c + 1], S[:, c : c + 1]
        dyn, over, under = (
            float(v)
            for v in self._fine(
                X_chk, U, S_chk, T * weights[None, :], p[1 + N :].reshape(N + 1, -1).T
            )
        )
        t = float(T) * np.concatenate([[0.0], np.cumsum(weights[c:])])
        t[-1] = float(T)
        X, S, U = X[:, c:], S[:, c:], U[:, c:]
        dt = np.diff(t)
        injury = max(over, under, 0.0)
        bounds = [
            np.max((plant.sigma_min[:, None] - S) / plant.sigma_min[:, None]),
            np.max((S - plant.sigma_max[:, None]) / plant.sigma_max[:, None]),
        ]
        if plant.torque_max is not None:
            bounds.append(np.max(np.abs(U) / plant.torque_max[:, None] - 1))
        else:
            lim = plant.capacity[:, None] * np.minimum(S[:, :-1], S[:, 1:])
            bounds.append(np.max(np.abs(U) / lim - 1))
        if plant.sigma_rate_max is not None:
            bounds.append(
                np.max(np.abs(np.diff(S, axis=1)) / (plant.sigma_rate_max[:, None] * dt) - 1)
            )
        violations = {"dynamics": dyn, "bounds": max(float(max(bounds)), 0.0), "injury": injury}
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
            max_violation=max(violations.values()),
            violations=violations,
        )

    def simulate(self, sol: Solution, rtol: float = 1e-10, atol: float = 1e-12):
        """Re-simulate ``sol``'s controls with ``scipy.integrate.solve_ivp`` (DOP853).

        ``u`` piecewise constant and ``sigma`` linear between nodes, from the
        solution's initial state. Returns ``(t, x)`` with ``x`` of shape
        ``(4n, len(t))`` sampled at 20 points per interval, and ``sigma`` there.
        """
        from scipy.integrate import solve_ivp

        N = sol.N
        U = np.atleast_2d(sol.u)
        S = np.atleast_2d(sol.sigma)
        x = np.concatenate(
            [
                np.atleast_1d(a)
                for a in (
                    np.atleast_2d(sol.q)[:, 0],
                    np.atleast_2d(sol.qdot)[:, 0],
                    np.atleast_2d(sol.theta)[:, 0],
                    np.atleast_2d(sol.theta_dot)[:, 0],
                )
            ]
        )
        ode = self.plant.ode
        ts, xs, ss = [], [], []
        for k in range(N):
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
