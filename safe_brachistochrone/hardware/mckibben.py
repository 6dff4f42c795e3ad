"""Variable stiffness actuators: the antagonistic McKibben pair of the SoftArm.

Tondu-Lopez muscle model (Tondu and Lopez, IEEE Control Systems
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

The inverse, pressures for a desired torque and stiffness with saturation
reported, is :mod:`safe_brachistochrone.hardware.pressure_inverse`; both pair classes
here carry it (``pressures_for``, ``stiffness_range``, ``torque_range``,
``torque_capacity``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from safe_brachistochrone.errors import InvalidInputError, ModelError
from safe_brachistochrone.hardware.pressure_inverse import PressureSolution, _PairInverse
from safe_brachistochrone.hardware.vsa import VSAJoint

__all__ = ["McKibbenBank", "McKibbenPair", "PressureSolution"]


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

    def simplified_stiffness(self, P1: Any, P2: Any) -> np.ndarray:
        """The optimiser's stiffness ``sigma_s = k0 (1 - eps0) P_t``, N m/rad (no ``q``)."""
        return self._k0 * (1.0 - self.rest_contraction) * (np.asarray(P1) + np.asarray(P2))

    def simplified_torque(self, P1: Any, P2: Any, q: Any) -> np.ndarray:
        """The optimiser's linear torque ``tau_s = c f(eps0) (P1 - P2) - sigma_s q``, N m.

        It is the rotor-spring-link torque ``sigma_s (theta - q)`` of
        :class:`~safe_brachistochrone.hardware.vsa.VSAJoint` with the rotor angle
        ``theta = c f(eps0) (P1 - P2) / sigma_s``.
        """
        f0 = self._f(self.rest_contraction)
        return (
            self._c * f0 * (np.asarray(P1) - np.asarray(P2)) - self.simplified_stiffness(P1, P2) * q
        )


@dataclass(frozen=True)
class McKibbenPair(_PairPhysics, _PairInverse):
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
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not math.isfinite(value)
            ):
                raise ModelError(f"{f.name} must be a finite number, got {value!r}", name=f.name)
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
                f"{self.total_pressure_min}, {self.total_pressure_max}, "
                f"{self.muscle_pressure_max} Pa"
            )
        for derived, unit in (("sigma_min", "N m/rad"), ("torque_per_stiffness", "rad")):
            value = getattr(self, derived)
            if not (math.isfinite(value) and value > 0):
                raise ModelError(
                    f"the parameters give {derived} = {value!r} {unit}, not a positive finite "
                    f"number (pulley_radius = {self.pulley_radius!r} m, muscle_radius = "
                    f"{self.muscle_radius!r} m: check the units)",
                    name=derived,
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
        """Largest torque per Pa of ``P_t`` at ``q = 0``, N m/Pa.

        ``r pi r0^2 (a (1 - eps0)^2 - b)``: one muscle at ``P_t``, the other empty.
        """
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

    def to_vsa_joint(
        self,
        link_inertia: float,
        sigma_rate_max: float | None = None,
        *,
        coupled: bool = False,
    ) -> VSAJoint:
        """The simplified rotor-spring-link joint of the optimiser (module docstring).

        Stiffness ``sigma_s = stiffness_per_pressure * P_t`` in
        ``[sigma_min, sigma_max]``, rotor inertia ``rotor_inertia``, rotor torque
        bound the capacity at 100 % (``torque_per_stiffness * sigma_max``, N m) and
        the pair's damping.

        Args:
            link_inertia: ``J_l``, the link inertia about the joint axis, kg m^2.
            sigma_rate_max: bound on ``|d sigma / dt|``, N m/(rad s), or None.
            coupled: keep the pair's coupling ``|u| <= c sigma``; ``False`` gives the
                ideal actuator (the torque bound of 100 % at any stiffness).
        """
        return VSAJoint(
            link_inertia=float(link_inertia),
            rotor_inertia=self.rotor_inertia,
            torque_max=self.torque_per_stiffness * self.sigma_max,
            sigma_min=self.sigma_min,
            sigma_max=self.sigma_max,
            sigma_rate_max=sigma_rate_max,
            damping=self.damping,
            torque_per_stiffness=self.torque_per_stiffness if coupled else None,
        )


class McKibbenBank(_PairPhysics, _PairInverse):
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
