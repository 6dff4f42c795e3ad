"""Variable stiffness actuators: the antagonistic McKibben pair of the SoftArm.

Tondu-Lopez muscle model (REFERENCE.md; Tondu and Lopez, IEEE Control Systems
Magazine 20(2), 2000): a muscle of initial radius ``r0`` and braid angle
``alpha0`` at gauge pressure ``P`` and contraction ratio ``eps`` pulls with

.. math:: F = \\pi r_0^2 P \\left[a (1 - \\epsilon)^2 - b\\right], \\quad
          a = 3 / \\tan^2\\alpha_0, \\quad b = 1 / \\sin^2\\alpha_0 .

Two muscles act on a pulley of radius ``r`` in opposition. Muscle 1 pulls the
joint towards positive ``q``: its contraction is ``eps1 = eps0 + r q / L0``,
and the other's is ``eps2 = eps0 - r q / L0``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from safe_brachistochrone.errors import ModelError


@dataclass(frozen=True)
class McKibbenPair:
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
