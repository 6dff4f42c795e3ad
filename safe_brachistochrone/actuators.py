"""Variable stiffness actuators: the antagonistic McKibben pair of the SoftArm.

Tondu-Lopez muscle model (REFERENCE.md; Tondu and Lopez, IEEE Control Systems
Magazine 20(2), 2000): a muscle of initial radius ``r0`` and braid angle
``alpha0`` at gauge pressure ``P`` (Pa) and contraction ratio ``eps`` pulls with

.. math:: F = \\pi r_0^2 P \\left[a (1 - \\epsilon)^2 - b\\right], \\quad
          a = 3 / \\tan^2\\alpha_0, \\quad b = 1 / \\sin^2\\alpha_0 .

Two muscles act on a pulley of radius ``r`` in opposition. Muscle 1 pulls the
joint towards positive ``q``: its contraction is ``eps1 = eps0 + r q / L0``,
and the other's is ``eps2 = eps0 - r q / L0``. With ``f(eps) = a (1 - eps)^2 - b``,
``c = pi r0^2 r`` and ``k0 = 2 a pi r0^2 r^2 / L0``:

.. math::
    \\tau = c \\,[P_1 f(\\epsilon_1) - P_2 f(\\epsilon_2)], \\qquad
    \\sigma = -\\frac{d\\tau}{dq} = k_0 \\,[P_1 (1 - \\epsilon_1) + P_2 (1 - \\epsilon_2)].

At ``q = 0`` the stiffness is ``k0 (1 - eps0) P_t`` with ``P_t = P1 + P2``: it is
set by the total pressure (paper, Sec. IV; Bicchi and Tonietti, IEEE RAM 2004),
and the largest torque at a given stiffness is reached with one muscle empty,
so a softer joint is a weaker one. The *simplified* joint used by the optimiser
(:meth:`McKibbenPair.to_vsa_joint`) keeps only the terms linear in ``q``::

    sigma_s = k0 (1 - eps0) P_t,      tau_s = c f(eps0) (P1 - P2) - sigma_s q,

which differs from the full model by exactly (derived by expanding ``f``, with
``d = r q / L0``)::

    tau - tau_s = c a d^2 (P1 - P2),      sigma - sigma_s = -k0 d (P1 - P2),

so ``|sigma - sigma_s| / sigma_s <= d / (1 - eps0)`` and
``|tau - tau_s| <= a d^2 / f(eps0)`` times the torque capacity at 100 %.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from safe_brachistochrone.errors import InvalidInputError, ModelError
from safe_brachistochrone.vsa import VSAJoint

_TOL = 1e-9  # relative slack before a bound counts as hit (round-off of the 2x2 solve)


@dataclass(frozen=True)
class PressureSolution:
    """Muscle pressures realising a torque and stiffness command, and what saturated.

    Every field has the broadcast shape of the command. Units: Pa, N m, N m/rad.

    Attributes:
        P1: pressure of muscle 1 (pulls towards +q), Pa.
        P2: pressure of muscle 2, Pa.
        tau: torque these pressures give at ``q``, N m (the command when nothing saturated).
        sigma: stiffness they give at ``q``, N m/rad.
        stiffness_saturated: the commanded stiffness lay outside the range the
            pair reaches at ``q`` and was clamped to it.
        torque_saturated: the commanded torque exceeded the torque capacity at
            the (clamped) stiffness and was clamped to it.
        pressure_saturated: the exact solution of the command had ``P1`` or
            ``P2`` outside ``[0, muscle_pressure_max]``.
        total_pressure_saturated: the exact solution had ``P_t = P1 + P2``
            outside ``[total_pressure_min, total_pressure_max]``.
    """

    P1: np.ndarray
    P2: np.ndarray
    tau: np.ndarray
    sigma: np.ndarray
    stiffness_saturated: np.ndarray
    torque_saturated: np.ndarray
    pressure_saturated: np.ndarray
    total_pressure_saturated: np.ndarray

    @property
    def total_pressure(self) -> np.ndarray:
        """``P_t = P1 + P2``, Pa."""
        return self.P1 + self.P2

    @property
    def saturated(self) -> np.ndarray:
        """True where the command could not be realised exactly."""
        return (
            self.stiffness_saturated
            | self.torque_saturated
            | self.pressure_saturated
            | self.total_pressure_saturated
        )


class _PairPhysics:
    """The antagonistic pair's equations (module docstring), vectorised with numpy.

    Shared by :class:`McKibbenPair` (float parameters, one joint) and
    :class:`McKibbenBank` (array parameters, one entry per joint): every
    method broadcasts its arguments against the parameters.
    """

    pulley_radius: Any
    muscle_rest_length: Any
    rest_contraction: Any
    max_contraction: Any
    muscle_pressure_max: Any
    total_pressure_max: Any
    total_pressure_min: Any
    a: Any
    b: Any
    _c: Any  # pi r0^2 r, m^3
    _k0: Any  # 2 a pi r0^2 r^2 / L0, m^3
    _rL: Any  # r / L0, 1/rad

    @property
    def valid_angle(self) -> Any:
        """Largest ``|q|`` (rad) keeping both contractions in ``[0, max_contraction]``."""
        eps0 = self.rest_contraction
        return np.minimum(eps0, self.max_contraction - eps0) / self._rL

    def contractions(self, q: Any, clip: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """``(eps1, eps2) = eps0 +- r q / L0`` for joint angles ``q`` (rad).

        Raises:
            InvalidInputError: a contraction leaves ``[0, max_contraction]`` and
                ``clip`` is False; with ``clip`` it is clamped to that range.
        """
        d = self._rL * np.asarray(q, dtype=float)
        eps1 = self.rest_contraction + d
        eps2 = self.rest_contraction - d
        if clip:
            return (
                np.clip(eps1, 0.0, self.max_contraction),
                np.clip(eps2, 0.0, self.max_contraction),
            )
        self._check_contraction(eps1, eps2, q)
        return eps1, eps2

    def _check_contraction(self, eps1: np.ndarray, eps2: np.ndarray, q: Any) -> None:
        bad = (
            (eps1 < 0) | (eps1 > self.max_contraction) | (eps2 < 0) | (eps2 > self.max_contraction)
        )
        if np.any(bad) or not np.all(np.isfinite(eps1)):
            qa = np.broadcast_to(np.asarray(q, dtype=float), np.shape(bad))
            raise InvalidInputError(
                f"joint angle(s) {qa[bad].tolist() or np.asarray(q).tolist()} rad take a muscle "
                "out of the "
                f"contraction range [0, {self.max_contraction}] where the Tondu-Lopez model holds "
                f"(|q| <= {np.round(self.valid_angle, 4).tolist()} rad); pass clip=True to clamp"
            )

    def _f(self, eps: np.ndarray) -> np.ndarray:
        return self.a * (1.0 - eps) ** 2 - self.b

    def muscle_force(self, P: Any, eps: Any, clip: bool = False) -> np.ndarray:
        """Tondu-Lopez pull ``F = pi r0^2 P [a (1 - eps)^2 - b]`` of one muscle, N.

        Args:
            P: gauge pressure, Pa (>= 0).
            eps: contraction ratio; must lie in ``[0, max_contraction]`` unless ``clip``.
        """
        P = np.asarray(P, dtype=float)
        eps = np.asarray(eps, dtype=float)
        if not np.all(np.isfinite(P)) or np.any(P < 0):
            raise InvalidInputError(f"muscle pressure must be finite and >= 0 Pa, got {P.tolist()}")
        if clip:
            eps = np.clip(eps, 0.0, self.max_contraction)
        elif not np.all(np.isfinite(eps)) or np.any((eps < 0) | (eps > self.max_contraction)):
            raise InvalidInputError(
                f"contraction {eps.tolist()} is outside [0, {self.max_contraction}] where the "
                "Tondu-Lopez model holds; pass clip=True to clamp"
            )
        return (self._c / self.pulley_radius) * P * self._f(eps)

    def torque(self, P1: Any, P2: Any, q: Any, clip: bool = False) -> np.ndarray:
        """Joint torque ``tau = r (F1 - F2)``, N m, at pressures ``P1, P2`` (Pa), angle ``q``."""
        eps1, eps2 = self.contractions(q, clip)
        return self._c * (P1 * self._f(eps1) - P2 * self._f(eps2))

    def stiffness(self, P1: Any, P2: Any, q: Any, clip: bool = False) -> np.ndarray:
        """Joint stiffness ``sigma = -d tau / d q = k0 [P1 (1 - eps1) + P2 (1 - eps2)]``, N m/rad.

        With ``clip``, a muscle held at a contraction bound contributes nothing
        (its contraction no longer changes with ``q``), so this stays the exact
        derivative of :meth:`torque`.
        """
        d = self._rL * np.asarray(q, dtype=float)
        eps1 = self.rest_contraction + d
        eps2 = self.rest_contraction - d
        if clip:
            in1 = (eps1 >= 0) & (eps1 <= self.max_contraction)
            in2 = (eps2 >= 0) & (eps2 <= self.max_contraction)
            return self._k0 * (P1 * (1.0 - eps1) * in1 + P2 * (1.0 - eps2) * in2)
        self._check_contraction(eps1, eps2, q)
        return self._k0 * (P1 * (1.0 - eps1) + P2 * (1.0 - eps2))

    def elastic_energy(self, P1: Any, P2: Any, q: Any) -> np.ndarray:
        """Potential ``V(q) = -int_0^q tau dq`` of the pair at constant pressures, J.

        With ``F(eps) = -a (1 - eps)^3 / 3 - b eps`` (so ``F' = f``):
        ``V = -(c / (r / L0)) [P1 (F(eps1) - F(eps0)) + P2 (F(eps2) - F(eps0))]``.
        """
        eps1, eps2 = self.contractions(q)

        def F(eps: Any) -> Any:
            return -self.a * (1.0 - eps) ** 3 / 3.0 - self.b * eps

        F0 = F(self.rest_contraction)
        return -(self._c / self._rL) * (P1 * (F(eps1) - F0) + P2 * (F(eps2) - F0))

    def _polygon(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vertices of the pressure polygon: ``(P1, P2, is_vertex)``, each ``(15, *param_shape)``.

        The polygon is ``0 <= P_i <= muscle_pressure_max``,
        ``total_pressure_min <= P1 + P2 <= total_pressure_max``; each vertex is
        the crossing of two of its six boundary lines (15 pairs; parallel pairs
        and crossings outside are masked). It does not depend on ``q``: cached.
        """
        cached = self.__dict__.get("_polygon_cache")
        if cached is not None:
            return cached
        pm = np.asarray(self.muscle_pressure_max, dtype=float)
        one, zero = np.ones(pm.shape), np.zeros(pm.shape)
        lines = [
            (one, zero, zero),
            (one, zero, pm),
            (zero, one, zero),
            (zero, one, pm),
            (one, one, self.total_pressure_min * one),
            (one, one, self.total_pressure_max * one),
        ]
        p1s, p2s = [], []
        for i in range(len(lines)):
            for j in range(i + 1, len(lines)):
                (a1, a2, b), (c1, c2, d) = lines[i], lines[j]
                det = a1 * c2 - c1 * a2
                safe = np.where(det == 0, 1.0, det)
                p1s.append(np.where(det == 0, -1.0, (b * c2 - d * a2) / safe))
                p2s.append(np.where(det == 0, -1.0, (a1 * d - c1 * b) / safe))
        p1, p2 = np.stack(p1s), np.stack(p2s)
        ok = self._in_polygon(p1, p2)
        cached = (np.where(ok, p1, 0.0), np.where(ok, p2, 0.0), ok)
        self.__dict__["_polygon_cache"] = cached
        return cached

    def _in_polygon(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        pm = self.muscle_pressure_max
        slack = _TOL * pm
        with np.errstate(invalid="ignore"):
            total = p1 + p2
            return (
                (p1 >= -slack)
                & (p2 >= -slack)
                & (p1 <= pm + slack)
                & (p2 <= pm + slack)
                & (total >= self.total_pressure_min - slack)
                & (total <= self.total_pressure_max + slack)
            )

    def stiffness_range(self, q: Any) -> tuple[np.ndarray, np.ndarray]:
        """Softest and stiffest ``sigma`` (N m/rad) reachable at ``q`` within the pressure bounds.

        ``sigma / k0 = (1 - eps1) P1 + (1 - eps2) P2`` is linear in the
        pressures, so its extremes over the pressure polygon lie at its vertices.
        """
        eps1, eps2 = self.contractions(q, clip=True)
        return self._stiffness_range(1.0 - eps1, 1.0 - eps2)

    def _polygon_for(self, ndim: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The polygon's vertices shaped to broadcast against arrays of ``ndim`` dimensions."""
        v1, v2, ok = self._polygon()
        extra = ndim - (v1.ndim - 1)
        if extra <= 0:
            return v1, v2, ok
        shape = (v1.shape[0],) + (1,) * extra + v1.shape[1:]
        return v1.reshape(shape), v2.reshape(shape), ok.reshape(shape)

    def _stiffness_range(self, g1: Any, g2: Any) -> tuple[np.ndarray, np.ndarray]:
        v1, v2, ok = self._polygon_for(np.ndim(g1))
        s = g1 * v1 + g2 * v2
        return self._k0 * np.where(ok, s, np.inf).min(axis=0), self._k0 * np.where(
            ok, s, -np.inf
        ).max(axis=0)

    def _torque_range(
        self, g1: Any, g2: Any, f1: Any, f2: Any, s: Any
    ) -> tuple[np.ndarray, np.ndarray]:
        """Torque extremes over the polygon cut by ``g1 P1 + g2 P2 <= s`` (``s = sigma / k0``).

        Its vertices are the polygon's own vertices below the cut and the
        crossings of the cut's line with the six boundary lines.
        """
        v1, v2, ok = self._polygon_for(max(np.ndim(g1), np.ndim(s)))
        ok = ok & (g1 * v1 + g2 * v2 <= s * (1 + _TOL))
        tv = self._c * (v1 * f1 - v2 * f2)
        pm, lo_t, hi_t = self.muscle_pressure_max, self.total_pressure_min, self.total_pressure_max
        with np.errstate(divide="ignore", invalid="ignore"):
            x_lo = (s - g2 * lo_t) / (g1 - g2)
            x_hi = (s - g2 * hi_t) / (g1 - g2)
            x1 = np.stack(
                np.broadcast_arrays(0.0 * s, pm + 0.0 * s, s / g1, (s - g2 * pm) / g1, x_lo, x_hi)
            )
            x2 = np.stack(
                np.broadcast_arrays(
                    s / g2, (s - g1 * pm) / g2, 0.0 * s, pm + 0.0 * s, lo_t - x_lo, hi_t - x_hi
                )
            )
            okx = self._in_polygon(x1, x2) & np.isfinite(x1)
            tx = self._c * (x1 * f1 - x2 * f2)
        lo = np.minimum(np.where(ok, tv, np.inf).min(axis=0), np.where(okx, tx, np.inf).min(axis=0))
        hi = np.maximum(
            np.where(ok, tv, -np.inf).max(axis=0), np.where(okx, tx, -np.inf).max(axis=0)
        )
        return lo, hi

    def torque_range(self, sigma: Any, q: Any = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Torque extremes (N m) at a stiffness of at most ``sigma`` (N m/rad), angle ``q`` (rad).

        The pressures allowed are those of the polygon whose stiffness does not
        exceed ``sigma`` (clamped first to :meth:`stiffness_range`): never
        stiffer than asked. The torque is linear in the pressures, so its
        extremes lie at the vertices of that region.
        """
        eps1, eps2 = self.contractions(q, clip=True)
        g1, g2 = 1.0 - eps1, 1.0 - eps2
        lo_s, hi_s = self._stiffness_range(g1, g2)
        s = np.clip(sigma, lo_s, hi_s) / self._k0
        return self._torque_range(g1, g2, self._f(eps1), self._f(eps2), s)

    def torque_capacity(self, sigma: Any, q: Any = 0.0) -> np.ndarray:
        """Largest torque (N m) at a stiffness of at most ``sigma`` (N m/rad) and angle ``q`` (rad).

        At ``q = 0`` it is ``torque_per_stiffness * sigma`` (one muscle empty)
        for ``sigma`` in the stiffness range: softer is weaker. By symmetry the
        most negative torque at ``q`` is ``-torque_capacity(sigma, -q)``.
        """
        return self.torque_range(sigma, q)[1]

    def pressures_for(self, tau: Any, sigma: Any, q: Any) -> PressureSolution:
        """Pressures giving torque ``tau`` (N m) and stiffness ``sigma`` (N m/rad) at ``q`` (rad).

        The exact solution of the 2x2 linear system
        ``[c f1, -c f2; k0 g1, k0 g2] [P1, P2] = [tau, sigma]`` (``g = 1 - eps``)
        is returned when it lies within the pressure bounds. Otherwise the
        joint is never made stiffer than asked: ``sigma`` is clamped to
        :meth:`stiffness_range`, ``tau`` to :meth:`torque_range` at that
        stiffness (the stiffness-dependent capacity), and of the pressures
        giving that torque the stiffest one not above ``sigma`` is taken (on a
        line of constant torque the stiffness grows with ``P1``). The flags of
        the result say what saturated. Angles outside :attr:`valid_angle` are
        evaluated at the nearest valid contraction.
        """
        tau = np.asarray(tau, dtype=float)
        sigma = np.asarray(sigma, dtype=float)
        for label, value in (("tau", tau), ("sigma", sigma), ("q", q)):
            if not np.all(np.isfinite(value)):
                raise InvalidInputError(
                    f"pressures_for needs finite {label}, got {np.asarray(value).tolist()}"
                )
        eps1, eps2 = self.contractions(q, clip=True)
        g1, g2 = 1.0 - eps1, 1.0 - eps2
        f1, f2 = self._f(eps1), self._f(eps2)
        c, k0 = self._c, self._k0
        det = c * k0 * (f1 * g2 + f2 * g1)
        p1 = (k0 * g2 * tau + c * f2 * sigma) / det
        p2 = (c * f1 * sigma - k0 * g1 * tau) / det
        pm = self.muscle_pressure_max
        slack = _TOL * pm
        pressure_sat = (p1 < -slack) | (p2 < -slack) | (p1 > pm + slack) | (p2 > pm + slack)
        total = p1 + p2
        total_sat = (total < self.total_pressure_min - slack) | (
            total > self.total_pressure_max + slack
        )
        exact = ~(pressure_sat | total_sat)
        shape = np.shape(exact)
        stiff_sat = np.zeros(shape, dtype=bool)
        torque_sat = np.zeros(shape, dtype=bool)
        if not np.all(exact):
            lo_s, hi_s = self._stiffness_range(g1, g2)
            sigma_c = np.clip(sigma, lo_s, hi_s)
            s = sigma_c / k0
            t_lo, t_hi = self._torque_range(g1, g2, f1, f2, s)
            tau_slack = _TOL * (np.abs(t_hi) + np.abs(t_lo))
            torque_sat = ~exact & ((tau < t_lo - tau_slack) | (tau > t_hi + tau_slack))
            tau_c = np.clip(tau, t_lo, t_hi)
            # On the line of constant torque P2 = (P1 f1 - u) / f2, u = tau_c / c:
            # the range of P1 inside the polygon.
            u = tau_c / c
            lo = np.maximum(
                np.maximum(0.0, u / f1), (self.total_pressure_min + u / f2) / (1 + f1 / f2)
            )
            hi = np.minimum(
                np.minimum(pm, (pm * f2 + u) / f1),
                (self.total_pressure_max + u / f2) / (1 + f1 / f2),
            )
            p1_at_s = (s + g2 * u / f2) / (g1 + g2 * f1 / f2)
            p1_c = np.clip(np.clip(np.minimum(p1_at_s, hi), lo, np.maximum(lo, hi)), 0.0, pm)
            p2_c = np.clip((p1_c * f1 - u) / f2, 0.0, pm)
            p1 = np.where(exact, p1, p1_c)
            p2 = np.where(exact, p2, p2_c)
        realised = self.stiffness(p1, p2, q, clip=True)
        if not np.all(exact):
            stiff_sat = ~exact & (np.abs(realised - sigma) > 1e-6 * (np.abs(sigma) + k0 * pm))
        return PressureSolution(
            P1=p1,
            P2=p2,
            tau=c * (p1 * f1 - p2 * f2),
            sigma=realised,
            stiffness_saturated=stiff_sat,
            torque_saturated=torque_sat,
            pressure_saturated=np.asarray(pressure_sat),
            total_pressure_saturated=np.asarray(total_sat),
        )

    def simplified_stiffness(self, P1: Any, P2: Any) -> np.ndarray:
        """The optimiser's stiffness ``sigma_s = k0 (1 - eps0) P_t``, N m/rad (no ``q``)."""
        return self._k0 * (1.0 - self.rest_contraction) * (np.asarray(P1) + np.asarray(P2))

    def simplified_torque(self, P1: Any, P2: Any, q: Any) -> np.ndarray:
        """The optimiser's linear torque ``tau_s = c f(eps0) (P1 - P2) - sigma_s q``, N m.

        It is the rotor-spring-link torque ``sigma_s (theta - q)`` of
        :class:`~safe_brachistochrone.vsa.VSAJoint` with the rotor angle
        ``theta = c f(eps0) (P1 - P2) / sigma_s``.
        """
        f0 = self._f(self.rest_contraction)
        return (
            self._c * f0 * (np.asarray(P1) - np.asarray(P2)) - self.simplified_stiffness(P1, P2) * q
        )


@dataclass(frozen=True)
class McKibbenPair(_PairPhysics):
    """Parameters of one joint's antagonistic McKibben pair (SI units, gauge pressures).

    Attributes:
        pulley_radius: ``r``, m.
        muscle_rest_length: ``L0``, m.
        muscle_radius: ``r0``, m.
        braid_angle_deg: ``alpha0``, degrees.
        rest_contraction: ``eps0``, contraction of both muscles at ``q = 0``.
        max_contraction: largest contraction for which the model holds.
        muscle_pressure_max: largest gauge pressure of one muscle, Pa.
        total_pressure_max: ``P_t`` at 100 % stiffness, Pa.
        total_pressure_min: softest usable ``P_t``, Pa.
        pressure_time_constant: first-order pressure dynamics, s.
        rotor_inertia: reflected inertia of the moving actuator parts, kg m^2.
        damping: viscous joint damping, N m s/rad.
    """

    pulley_radius: float
    muscle_rest_length: float
    muscle_radius: float
    braid_angle_deg: float
    rest_contraction: float
    max_contraction: float
    muscle_pressure_max: float
    total_pressure_max: float
    total_pressure_min: float
    pressure_time_constant: float
    rotor_inertia: float
    damping: float

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ModelError(f"{f.name} must be a finite number, got {value!r}")
        positive = (
            "pulley_radius",
            "muscle_rest_length",
            "muscle_radius",
            "muscle_pressure_max",
            "total_pressure_max",
            "total_pressure_min",
            "pressure_time_constant",
            "rotor_inertia",
        )
        for name in positive:
            if getattr(self, name) <= 0:
                raise ModelError(f"{name} must be positive, got {getattr(self, name)}")
        if self.damping < 0:
            raise ModelError(f"damping must be non-negative, got {self.damping}")
        if not 0 < self.braid_angle_deg < 54.7356:
            # Above the 'magic' angle atan(sqrt(2)) = 54.74 deg a muscle extends
            # instead of contracting.
            raise ModelError(
                f"braid_angle_deg must lie in (0, 54.74) deg, got {self.braid_angle_deg}"
            )
        if not 0 <= self.rest_contraction < self.max_contraction < 1:
            raise ModelError(
                "need 0 <= rest_contraction < max_contraction < 1, got "
                f"{self.rest_contraction} and {self.max_contraction}"
            )
        if self.a * (1 - self.max_contraction) ** 2 - self.b <= 0:
            raise ModelError(
                f"max_contraction {self.max_contraction} is past the muscle's free contraction "
                f"{self.free_contraction:.3f}: the muscle would push"
            )
        if not self.total_pressure_min < self.total_pressure_max <= self.muscle_pressure_max:
            raise ModelError(
                "need total_pressure_min < total_pressure_max <= muscle_pressure_max, got "
                f"{self.total_pressure_min}, {self.total_pressure_max}, {self.muscle_pressure_max} Pa"
            )

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any], where: str = "") -> McKibbenPair:
        """Build from a TOML table; ``where`` names the file and joint in errors."""
        names = {f.name for f in fields(cls)}
        missing = sorted(names - set(table))
        unknown = sorted(set(table) - names)
        if missing or unknown:
            parts = []
            if missing:
                parts.append(f"missing keys {missing}")
            if unknown:
                parts.append(f"unknown keys {unknown}")
            raise ModelError(f"{where}: " + "; ".join(parts))
        try:
            return cls(**{k: table[k] for k in names})
        except ModelError as exc:
            raise ModelError(f"{where}: {exc}") from None

    @property
    def a(self) -> float:
        """Tondu-Lopez ``a = 3 / tan^2(alpha0)``."""
        return 3.0 / math.tan(math.radians(self.braid_angle_deg)) ** 2

    @property
    def b(self) -> float:
        """Tondu-Lopez ``b = 1 / sin^2(alpha0)``."""
        return 1.0 / math.sin(math.radians(self.braid_angle_deg)) ** 2

    @property
    def _c(self) -> float:
        return math.pi * self.muscle_radius**2 * self.pulley_radius

    @property
    def _k0(self) -> float:
        return 2.0 * self.a * self._c * self.pulley_radius / self.muscle_rest_length

    @property
    def _rL(self) -> float:
        return self.pulley_radius / self.muscle_rest_length

    @property
    def free_contraction(self) -> float:
        """Contraction at which a pressurised muscle pulls with zero force."""
        return 1.0 - math.sqrt(self.b / self.a)

    @property
    def stiffness_per_pressure(self) -> float:
        """``d sigma / d P_t`` at ``q = 0``: ``2 a pi r0^2 r^2 (1 - eps0) / L0``, N m/rad per Pa."""
        r, L0, eps0 = self.pulley_radius, self.muscle_rest_length, self.rest_contraction
        return 2.0 * self.a * math.pi * self.muscle_radius**2 * r**2 * (1.0 - eps0) / L0

    @property
    def torque_per_pressure(self) -> float:
        """Largest torque per Pa of ``P_t`` at ``q = 0``: ``r pi r0^2 (a (1 - eps0)^2 - b)``, N m/Pa."""
        eps0 = self.rest_contraction
        return (
            self.pulley_radius
            * math.pi
            * self.muscle_radius**2
            * (self.a * (1.0 - eps0) ** 2 - self.b)
        )

    @property
    def sigma_max(self) -> float:
        """Joint stiffness at 100 % (``P_t = total_pressure_max``), N m/rad."""
        return self.stiffness_per_pressure * self.total_pressure_max

    @property
    def sigma_min(self) -> float:
        """Joint stiffness at the softest usable ``P_t``, N m/rad."""
        return self.stiffness_per_pressure * self.total_pressure_min

    @property
    def torque_per_stiffness(self) -> float:
        """Torque capacity per unit stiffness at ``q = 0`` (rad): ``tau_max = this * sigma``."""
        return self.torque_per_pressure / self.stiffness_per_pressure

    def stiffness_fraction(self, fraction: float) -> float:
        """Stiffness at ``fraction`` of the largest total pressure (1.0 = 100 %), N m/rad."""
        return self.sigma_max * fraction

    def to_vsa_joint(self, link_inertia: float, sigma_rate_max: float | None = None) -> VSAJoint:
        """The simplified rotor-spring-link joint of the optimiser (module docstring).

        Stiffness ``sigma_s = stiffness_per_pressure * P_t`` in
        ``[sigma_min, sigma_max]``, rotor inertia ``rotor_inertia``, rotor torque
        bound the capacity at 100 % (``torque_per_stiffness * sigma_max``, N m) and
        the pair's damping.

        Args:
            link_inertia: ``J_l``, the link inertia about the joint axis, kg m^2.
            sigma_rate_max: bound on ``|d sigma / dt|``, N m/(rad s), or None.
        """
        return VSAJoint(
            link_inertia=float(link_inertia),
            rotor_inertia=self.rotor_inertia,
            torque_max=self.torque_per_stiffness * self.sigma_max,
            sigma_min=self.sigma_min,
            sigma_max=self.sigma_max,
            sigma_rate_max=sigma_rate_max,
            damping=self.damping,
        )


class McKibbenBank(_PairPhysics):
    """The McKibben pairs of all joints as arrays: the same equations, vectorised over joints.

    Every parameter of :class:`McKibbenPair` becomes an array of shape
    ``(n_joints,)``; the methods take per-joint arrays (or arrays whose last
    axis is the joint). The simulator uses this to evaluate all joints in one
    numpy expression.
    """

    def __init__(self, pairs: tuple[McKibbenPair, ...] | list[McKibbenPair]) -> None:
        if len(pairs) == 0 or not all(isinstance(p, McKibbenPair) for p in pairs):
            raise InvalidInputError(f"McKibbenBank needs McKibbenPair objects, got {pairs!r}")
        self.pairs = tuple(pairs)
        for f in fields(McKibbenPair):
            setattr(self, f.name, np.array([getattr(p, f.name) for p in pairs], dtype=float))
        for name in (
            "a",
            "b",
            "_c",
            "_k0",
            "_rL",
            "sigma_max",
            "sigma_min",
            "torque_per_stiffness",
            "stiffness_per_pressure",
        ):
            setattr(self, name, np.array([getattr(p, name) for p in pairs], dtype=float))

    def __len__(self) -> int:
        return len(self.pairs)
