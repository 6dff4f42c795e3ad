"""The inverse of the antagonistic McKibben pair: the pressures for a torque and a stiffness.

Given a desired torque ``tau`` (N m) and stiffness ``sigma`` (N m/rad) at a
joint angle ``q``, the pressures ``P1, P2`` solve the 2x2 linear system
(notation of :mod:`safe_brachistochrone.hardware.mckibben`, ``g = 1 - eps``)::

    c [f(eps1) P1 - f(eps2) P2] = tau,      k0 [g1 P1 + g2 P2] = sigma.

The pressures are bounded: ``0 <= P_i <= muscle_pressure_max`` and
``total_pressure_min <= P1 + P2 <= total_pressure_max``, a convex polygon.
Torque and stiffness are linear in the pressures, so the stiffness range at
``q``, and the torque range at a stiffness of at most ``sigma`` (the
stiffness-dependent torque capacity: softer is weaker), are extremes of a
linear function over a polygon, found at its vertices. Out of reach, the
command saturates with a rule that never makes the joint stiffer than asked
(:meth:`_PairInverse.pressures_for`), and :class:`PressureSolution` says which
bound was hit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from safe_brachistochrone.errors import InvalidInputError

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
        stiffness_saturated: the realised stiffness differs from the command:
            it lay outside the range the pair reaches at ``q``, or it was
            lowered because no pressures give the torque at exactly it.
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


class _PairInverse:
    """Mixin of :class:`~safe_brachistochrone.hardware.mckibben.McKibbenPair` and ``McKibbenBank``.

    Uses the pair's parameters and its forward equations (``contractions``,
    ``_f``, ``stiffness``); every method broadcasts over numpy arrays.
    """

    muscle_pressure_max: Any
    total_pressure_max: Any
    total_pressure_min: Any
    _c: Any
    _k0: Any
    contractions: Any
    stiffness: Any
    _f: Any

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
