"""The safe brachistochrone on ``N`` intervals: settings, scales, guess, bounds and built solvers.

:class:`DiscreteProblem` holds what a solve and a re-solve share: the plant, the
end points, the grid and its RK4 substeps, the lower bound on ``T`` known before
solving, the scaling, the initial guess, the variable bounds and the parameter
vector, and the CasADi NLPs and solvers (built once per start kind and profile).
:class:`~safe_brachistochrone.ocp.problem.SafeBrachistochrone` is its public face.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from cforce.checks import at_most
from safe_brachistochrone.errors import InfeasibleProblem, InvalidInputError
from safe_brachistochrone.ocp.modes import Scheme, SolverProfile, StartKind
from safe_brachistochrone.ocp.plant import Plant
from safe_brachistochrone.ocp.recheck import fine_check_function
from safe_brachistochrone.ocp.solver_options import plant_options
from safe_brachistochrone.ocp.transcription import (
    BUILD_LOCK,
    NLP,
    Layout,
    step_function,
    transcribe,
)

MAX_N = 5000
"""Most intervals of a transcription: 25 times the benchmark's 200 (each interval adds a
few hundred graph nodes; 10^6 would build for hours)."""

MAX_SUBSTEPS = 256
"""Most RK4 steps per interval (the automatic choice stays below 20 for the shipped arm)."""


def check_settings(N, substeps, regularization: float, T_max: float) -> None:
    """Raise :class:`InvalidInputError` for a bad grid, substeps, ``rho`` or ``T_max`` (s).

    ``N`` is an integer in ``[4, MAX_N]``, ``substeps`` an even integer in
    ``[2, MAX_SUBSTEPS]`` or ``None``.
    """
    if isinstance(N, bool) or not isinstance(N, int) or N < 4:
        raise InvalidInputError(f"N must be an integer >= 4, got {N!r}", name="N", value=N)
    at_most("N", N, MAX_N, "intervals of the transcription")
    if substeps is not None and (
        isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 2 or substeps % 2
    ):
        raise InvalidInputError(f"substeps must be an even integer >= 2 or None, got {substeps!r}")
    if substeps is not None:
        at_most("substeps", substeps, MAX_SUBSTEPS, "RK4 steps per interval")
    if not (regularization >= 0 and math.isfinite(regularization)):
        raise InvalidInputError(f"regularization must be >= 0, got {regularization!r}")
    if not (T_max > 0 and math.isfinite(T_max)):
        raise InvalidInputError(f"T_max must be positive, got {T_max!r} s")


SEGMENT_OMEGA_H = 0.5
"""Largest ``omega_max h`` of one Hermite-Simpson segment (see ``_pick_segments``)."""


def _count(segments) -> int:
    """``segments`` as a positive int, or :class:`InvalidInputError` naming it."""
    if isinstance(segments, bool) or not isinstance(segments, (int, np.integer)) or segments < 1:
        raise InvalidInputError(f"segments must be a positive integer, got {segments!r}")
    return int(segments)


def as_angles(name: str, value, n: int) -> np.ndarray:
    """``value`` as ``n`` finite floats, else :class:`InvalidInputError` naming ``name``."""
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be {n} finite angle(s) in rad, got {value!r}")
    return arr


class DiscreteProblem:
    """The transcribed safe brachistochrone of ``plant`` from ``q0`` to ``qf`` (rad).

    Args:
        plant: the :class:`~safe_brachistochrone.ocp.plant.Plant`.
        q0, qf: start and target link angles, rad (one per joint).
        N: number of intervals.
        substeps: RK4 steps per interval (even), or ``None`` to pick them from the
            plant's fastest frequency (:meth:`_pick_substeps`).
        regularization: ``rho`` of the stiffness regularisation.
        T_max: longest acceptable motion, s.
        tol: IPOPT's tolerance.

    Attributes:
        lift_time: the solve from rest carries one copy of ``T`` per interval
            (:meth:`set_time_lifting`; default ``True``).
        plain_guard: the variable-stiffness guard always runs its third solve, from the
            optimum at ``sigma_min`` (default ``False``: only when the solve from the
            guess failed or was slower than that optimum; :func:`~.solve.solve_cold`).
        reference_path: the previous cold solve, kept as the reference: the certificate's
            previous LP (:mod:`~.feasibility`) and IPOPT's previous barrier (default ``False``).
    """

    ON_PATH = 1e-4
    """Largest deviation of a re-solve's state from its warm start (relative to the state
    scales) for which the warm start's multipliers are kept."""

    def __init__(
        self, plant: Plant, q0, qf, N: int, substeps, regularization, T_max, tol, segments=None
    ):
        check_settings(N, substeps, regularization, T_max)
        self.plant = plant
        n = plant.n
        self.q0 = as_angles("q0", q0, n)
        self.qf = as_angles("qf", qf, n)
        self.N, self.rho, self.T_max, self.tol = N, regularization, T_max, tol
        self.substeps = 4
        self.T_lower, self._binding = self._time_lower_bound(self.q0, self.qf)
        self.substeps = self._pick_substeps() if substeps is None else substeps
        self.segments = self._pick_segments() if segments is None else _count(segments)
        self._nlps: dict[StartKind, NLP] = {}
        self._solvers: dict[tuple, ca.Function] = {}
        self._fine = self._guess_step = None
        self.lift_time, self.plain_guard, self.reference_path = True, False, False

    def _pick_substeps(self) -> int:
        """The smallest even count with ``omega_max h <= 0.25`` on the guess's grid, and at
        least 4, or ``400 / N`` where that is fewer (the injury bound holds at the substeps).

        With RK4 (no exact flow) the grid is that of 1.5 times the guess's ``T``: the guess
        ignores the torque capacity and the bound's shape, and was seen 33 % short, which
        left RK4's error over the fastest oscillation above the re-check's tolerance
        (1.5e-3 on the compared joint at ``N = 20``).
        """
        T_guess = self.guess_profile(self.q0, self.qf)[0]
        if self.plant.flow is None and self.plant.scheme is Scheme.MULTIPLE_SHOOTING:
            T_guess *= 1.5
        need = max(
            math.ceil(self.plant.omega_max * T_guess / self.N / 0.25),
            min(4, math.ceil(400 / self.N)),
        )
        return max(2, need + need % 2)

    def _pick_segments(self) -> int:
        """Hermite-Simpson segments per interval: the fewest with ``omega_max h_s <= 0.5``
        on the guess's grid (1 for multiple shooting, which uses substeps). The cold solve
        refines the mesh from there where the re-check asks for it (seen: the guess's
        ``T`` 1.8-2 times the optimum's, and 0.2-0.25 needed on the optimum's grid)."""
        if self.plant.scheme is not Scheme.HERMITE_SIMPSON:
            return 1
        T_guess = self.guess_profile(self.q0, self.qf)[0]
        return max(1, math.ceil(self.plant.omega_max * T_guess / self.N / SEGMENT_OMEGA_H))

    def set_segments(self, segments: int) -> None:
        """Re-mesh the collocation with ``segments`` per interval (the NLPs are rebuilt)."""
        self.segments = _count(segments)
        self._nlps.clear()
        self._solvers.clear()

    def set_time_lifting(self, on: bool) -> None:
        """Whether the solve from rest carries one copy of ``T`` per interval (the default;
        :mod:`~safe_brachistochrone.ocp.transcription`) or the single ``T`` of the plain
        formulation (the NLPs are rebuilt)."""
        self.lift_time = bool(on)
        self._nlps.clear()
        self._solvers.clear()

    # -- bounds known before solving -------------------------------------------------
    def _hold_gravity_or_raise(self, q0: np.ndarray, qf: np.ndarray, u_lim: np.ndarray) -> None:
        p = self.plant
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

    def _time_lower_bound(self, q0: np.ndarray, qf: np.ndarray) -> tuple[float, str]:
        """``(T_lower (s), the binding bound in words)``: the rigid bang-bang time and
        ``|dq| / speed_cap``; 0 for plants without rigorous bounds."""
        p = self.plant
        dq = np.abs(qf - q0)
        inertia = np.diag(p.inertia(q0)) + p.rotor_inertia
        u_lim = p.torque_scale
        if p.gravity is not None:
            self._hold_gravity_or_raise(q0, qf, u_lim)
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

    # -- transcription and solvers ----------------------------------------------------
    def scales(self, q0: np.ndarray, qf: np.ndarray) -> tuple[np.ndarray, float]:
        """``(x_scale (4n), T_scale (s))``: angles by the motion, speeds by ``2 dq / T``."""
        dq = np.maximum(np.abs(qf - q0), 0.05)
        T = self.guess_profile(q0, qf)[0]
        speed = np.maximum(2 * dq / T, 1e-3)
        angle = np.maximum(np.abs(q0), np.abs(qf)) + dq
        return np.concatenate([angle, speed, angle, speed]), T

    def nlp(self, start: StartKind) -> NLP:
        """The transcribed NLP from rest or from a state (built once)."""
        if start not in self._nlps:
            x_scale, T_scale = self.scales(self.q0, self.qf)
            n_params = self.plant.safety.size1_in(2)
            with BUILD_LOCK:
                self._nlps[start] = transcribe(
                    self.plant,
                    self.N,
                    start,
                    self.substeps,
                    self.rho,
                    x_scale,
                    T_scale,
                    n_params,
                    self.segments,
                    lift_time=self.lift_time and start is StartKind.REST,
                )
        return self._nlps[start]

    def solver_function(
        self, start: StartKind, profile: SolverProfile, expand: bool = True
    ) -> ca.Function:
        """The CasADi ``nlpsol`` of ``nlp(start)`` with ``profile``'s options (built once)."""
        key = (start, profile, expand, self.reference_path)
        if key not in self._solvers:
            nlp = self.nlp(start)
            collocation = self.plant.scheme is Scheme.HERMITE_SIMPSON
            fixed = bool(np.all(self.plant.sigma_min == self.plant.sigma_max))
            never = fixed and not (collocation or self.reference_path)
            opts = plant_options(profile, self.tol, expand, collocation, never)
            name = f"sb_{start.value}_{profile.value.replace('-', '_')}"
            with BUILD_LOCK:
                self._solvers[key] = ca.nlpsol(name, profile.plugin, nlp.nlp, opts)
        return self._solvers[key]

    def fine_check(self) -> ca.Function:
        """The re-check Function (:func:`~.recheck.fine_check_function`, built once)."""
        if self._fine is None:
            with BUILD_LOCK:
                x_scale = self.scales(self.q0, self.qf)[0]
                self._fine = fine_check_function(self.plant, self.N, self.substeps, x_scale)
        return self._fine

    def guess_step(self) -> ca.Function:
        """The transcription's RK4 accumulated over the ``N`` intervals (built once)."""
        if self._guess_step is None:
            with BUILD_LOCK:
                step = step_function(self.plant, self.substeps, "guess")
                self._guess_step = step.mapaccum("guess_run", self.N)
        return self._guess_step

    # -- initial guess ----------------------------------------------------------------
    def guess_profile(self, q0, qf):
        """Time-scaled profile along the straight line: ``(T, s, sdot, sddot)`` at the nodes.

        A trapezoid of speed (cruising at 0.9 of the injury cap) for one joint;
        a quintic (minimum jerk: a smooth spring deflection ``tau / sigma`` for an
        arm's stiff, fast rotors) for plants with gravity. ``T`` (s) meets the torque
        (half of it with gravity) and the speed cap.
        """
        p = self.plant
        dq = np.abs(qf - q0)
        moving = dq > 1e-12
        if not moving.any():
            return 1e-2, *(np.zeros(self.N + 1) for _ in range(3))
        inertia = np.diag(p.inertia(q0)) + p.rotor_inertia
        u_lim = p.torque_scale
        if p.gravity is not None:
            u_lim = 0.5 * u_lim
        A = float(np.min(u_lim[moving] / inertia[moving] / dq[moving]))
        V = float(np.min(0.9 * p.speed_cap(q0, qf)[moving] / dq[moving]))
        if p.gravity is not None:
            return self._quintic(A, V)
        return self._trapezoid(A, V)

    def _quintic(self, A: float, V: float):
        T = max(1.875 / V, math.sqrt(5.7735 / A))
        tau = np.linspace(0.0, 1.0, self.N + 1)
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        sdot = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
        sddot = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
        return T, s, sdot, sddot

    def _trapezoid(self, A: float, V: float):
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

    def initial_guess(self, q0=None, qf=None, slowdown: float = 1.0) -> np.ndarray:
        """The physical decision vector of the trapezoid guess (stiffest safe ``sigma``),
        time-scaled by ``slowdown`` (``T`` times it, speeds divided by it, accelerations
        by its square: the same path, slower)."""
        p = self.plant
        q0 = self.q0 if q0 is None else q0
        qf = self.qf if qf is None else qf
        if not (slowdown >= 1.0 and math.isfinite(slowdown)):
            raise InvalidInputError(f"slowdown must be a finite factor >= 1, got {slowdown!r}")
        T, s, sdot, sddot = self.guess_profile(q0, qf)
        T, sdot, sddot = T * slowdown, sdot / slowdown, sddot / slowdown**2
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
        return self.join(self.nlp(StartKind.REST).layout, T, X, S, U)

    def join(self, lay: Layout, T, X, S, U) -> np.ndarray:
        """Decision vector; collocation extras from finite differences and midpoint averages."""
        if not lay.collocation:
            return lay.join(T, X, S, U)
        n = self.plant.n
        A = np.gradient(X[n : 2 * n], T / self.N, axis=1)
        frac = np.arange(1, lay.inner + 1) / (lay.inner + 1)
        XM = np.concatenate([(1 - f) * X[:, :-1] + f * X[:, 1:] for f in frac])
        AM = np.concatenate([(1 - f) * A[:, :-1] + f * A[:, 1:] for f in frac])
        return lay.join(T, X, S, U, A, XM, AM)

    def remesh(self, coarse: Layout, z: np.ndarray) -> np.ndarray:
        """The physical decision vector ``z`` of the collocation on ``coarse`` carried onto
        the current mesh: nodes kept, the states at the new inner points from each coarse
        segment's Hermite cubic (the polynomial the collocation enforces), the link
        accelerations from its quadratic (Simpson's rule)."""
        n, N, Mc = self.plant.n, self.N, coarse.segments
        T, X, S, U = coarse.split(z)
        A, XM, AM = coarse.extras(z)
        width = 2 * Mc + 1
        pts = np.stack([X[:, :-1], *np.split(XM, coarse.inner), X[:, 1:]])  # (width, 4n, N)
        acc = np.stack([A[:, :-1], *np.split(AM, coarse.inner), A[:, 1:]])
        frac = (np.arange(width) / (2 * Mc))[:, None, None]
        sig = S[None, :, :-1] + frac * (S[None, :, 1:] - S[None, :, :-1])
        q, th, thd = pts[:, :n], pts[:, 2 * n : 3 * n], pts[:, 3 * n :]
        spring = (U[None] - sig * (th - q)) / self.plant.rotor_inertia[None, :, None]
        f = np.concatenate([pts[:, n : 2 * n], acc, thd, spring], axis=1)
        h = T / N / Mc  # a coarse segment's length, s
        lay = self.nlp(StartKind.REST).layout
        XM_f, AM_f = [], []
        for i in range(1, lay.inner + 1):
            phi = i / (2 * lay.segments) * Mc
            j = min(int(phi), Mc - 1)
            t = phi - j
            L, C, R = 2 * j, 2 * j + 1, 2 * j + 2
            XM_f.append(
                (2 * t**3 - 3 * t**2 + 1) * pts[L]
                + (t**3 - 2 * t**2 + t) * h * f[L]
                + (3 * t**2 - 2 * t**3) * pts[R]
                + (t**3 - t**2) * h * f[R]
            )
            weights = (2 * (t - 0.5) * (t - 1), -4 * t * (t - 1), 2 * t * (t - 0.5))
            AM_f.append(sum(w * acc[k] for w, k in zip(weights, (L, C, R), strict=True)))
        return lay.join(T, X, S, U, A, np.concatenate(XM_f), np.concatenate(AM_f))

    # -- bounds and parameters --------------------------------------------------------
    def _box(self):
        """Variable bounds of ``X``, ``S``, ``U`` before the end conditions: ``(lo, hi)`` each."""
        p, n, N = self.plant, self.plant.n, self.N
        inf = np.inf
        lo_X, hi_X = np.full((4 * n, N + 1), -inf), np.full((4 * n, N + 1), inf)
        lo_S = np.tile(p.sigma_min[:, None], (1, N + 1))
        hi_S = np.tile(p.sigma_max[:, None], (1, N + 1))
        if p.torque_max is not None:
            lo_U = np.tile(-p.torque_max[:, None], (1, N))
            hi_U = np.tile(p.torque_max[:, None], (1, N))
        else:
            lo_U, hi_U = np.full((n, N), -inf), np.full((n, N), inf)
        if p.q_lower is not None:
            lo_X[:n, :] = p.q_lower[:, None]
            hi_X[:n, :] = p.q_upper[:, None]
        return lo_X, hi_X, lo_S, hi_S, lo_U, hi_U

    def bounds(self, start: StartKind, x_init: np.ndarray | None = None, sigma_init=None):
        """``(lbx, ubx)`` of the scaled decision vector: at rest at both ends, or from
        ``x_init`` (4n) with ``sigma_init`` (N m/rad, held when the rate is bounded)."""
        p, n, N = self.plant, self.plant.n, self.N
        nlp = self.nlp(start)
        lay = nlp.layout
        lo_X, hi_X, lo_S, hi_S, lo_U, hi_U = self._box()
        ends = [(0, self.q0), (N, self.qf)] if start is StartKind.REST else [(N, self.qf)]
        if start is StartKind.STATE:
            lo_X[:, 0] = hi_X[:, 0] = x_init
            if sigma_init is not None and p.sigma_rate_max is not None:
                lo_S[:, 0] = hi_S[:, 0] = sigma_init
        for k, q in ends:
            lo_X[:n, k] = hi_X[:n, k] = q
            lo_X[n : 2 * n, k] = hi_X[n : 2 * n, k] = 0.0
            lo_X[3 * n :, k] = hi_X[3 * n :, k] = 0.0
        T_lo = (
            0.9 * self.T_lower
            if start is StartKind.REST
            else 1e-3 * self.guess_profile(self.q0, self.qf)[0]
        )
        free = (
            [np.full((n, N + 1), np.inf)]
            + [np.full((rows * lay.inner, N), np.inf) for rows in (4 * n, n)]
            if lay.collocation
            else []
        )
        lbx = lay.join(T_lo, lo_X, lo_S, lo_U, *[-f for f in free]) / nlp.scale
        ubx = lay.join(self.T_max, hi_X, hi_S, hi_U, *free) / nlp.scale
        return lbx, ubx

    def params(self, T_ref: float, q0: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
        """``[T_ref (s), interval weights (uniform by default), safety parameters]``."""
        P = np.asarray(self.plant.safety_params(q0, self.qf, self.N), dtype=float)
        if weights is None:
            weights = np.full(self.N, 1.0 / self.N)
        return np.concatenate([[T_ref], weights, P.T.ravel()])
