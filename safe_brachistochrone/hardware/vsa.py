"""The variable-stiffness joint of the safe brachistochrone: rotor, spring, link.

Model (Tonietti, Schiavi and Bicchi, ICRA 2005):

.. math::
    J_l \\ddot q = \\sigma (\\theta - q), \\qquad
    J_r \\ddot\\theta = u - \\sigma (\\theta - q),

with the rotor torque ``|u| <= torque_max``, the stiffness
``sigma_min <= sigma <= sigma_max`` (N m/rad) and, optionally,
``|d sigma / dt| <= sigma_rate_max``. The elastic torque ``sigma (theta - q)``
is what the joint transmits to the link.

An antagonistic McKibben pair couples torque and stiffness: both grow with the
muscles' pressures, so the torque it can give is at most ``c sigma``
(``torque_per_stiffness``, rad; :mod:`~safe_brachistochrone.hardware.mckibben`).
A joint with ``torque_per_stiffness=None`` is the *ideal* actuator, whose torque
bound does not depend on its stiffness. The joints of the shipped arm, with their
coupling, come from :meth:`safe_brachistochrone.hardware.arm.Arm.vsa_joint`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from safe_brachistochrone.errors import ModelError


@dataclass(frozen=True)
class VSAJoint:
    """One variable-stiffness joint (SI units).

    Attributes:
        link_inertia: ``J_l``, kg m^2 (the link's inertia about the joint axis).
        rotor_inertia: ``J_r``, kg m^2 (the actuator side of the spring).
        torque_max: bound on the rotor torque ``|u|``, N m.
        sigma_min: softest stiffness, N m/rad.
        sigma_max: stiffest stiffness, N m/rad.
        sigma_rate_max: bound on ``|d sigma/dt|``, N m/(rad s); ``None`` for none.
        damping: viscous damping on the link, N m s/rad (0 in the optimiser's model).
        torque_per_stiffness: ``c`` of the McKibben coupling ``|u| <= c sigma``, rad, or
            ``None`` for the ideal actuator (no coupling).
    """

    link_inertia: float
    rotor_inertia: float
    torque_max: float
    sigma_min: float
    sigma_max: float
    sigma_rate_max: float | None = None
    damping: float = 0.0
    torque_per_stiffness: float | None = None

    def __post_init__(self) -> None:
        for name in (
            "link_inertia",
            "rotor_inertia",
            "torque_max",
            "sigma_min",
            "sigma_max",
            "sigma_rate_max",
            "damping",
        ):
            value = getattr(self, name)
            optional = name == "sigma_rate_max" and value is None
            if not optional and (isinstance(value, bool) or not isinstance(value, int | float)):
                raise ModelError(
                    f"VSAJoint.{name} must be a number, got {value!r}", name=f"VSAJoint.{name}"
                )
            if name in ("sigma_rate_max", "damping"):
                continue
            if not math.isfinite(value) or value <= 0:
                raise ModelError(f"VSAJoint.{name} must be a positive finite number, got {value!r}")
        if self.sigma_min > self.sigma_max:
            raise ModelError(
                "VSAJoint needs sigma_min <= sigma_max, got "
                f"{self.sigma_min} > {self.sigma_max} N m/rad"
            )
        if self.sigma_rate_max is not None and not (
            math.isfinite(self.sigma_rate_max) and self.sigma_rate_max > 0
        ):
            raise ModelError(
                "VSAJoint.sigma_rate_max must be positive and finite or None, got "
                f"{self.sigma_rate_max!r}"
            )
        c = self.torque_per_stiffness
        if c is not None and (
            isinstance(c, bool) or not isinstance(c, int | float) or not math.isfinite(c) or c <= 0
        ):
            raise ModelError(
                f"VSAJoint.torque_per_stiffness must be positive and finite or None, got {c!r}"
            )
        if not math.isfinite(self.damping) or self.damping < 0:
            raise ModelError(f"VSAJoint.damping must be non-negative, got {self.damping!r}")

    @property
    def ideal(self) -> bool:
        """Whether the torque bound is independent of the stiffness (no McKibben coupling)."""
        return self.torque_per_stiffness is None

    def torque_limit(self, sigma: float) -> float:
        """The largest rotor torque at stiffness ``sigma``, N m: ``min(torque_max, c sigma)``."""
        if self.torque_per_stiffness is None:
            return self.torque_max
        return min(self.torque_max, self.torque_per_stiffness * sigma)

    @property
    def total_inertia(self) -> float:
        """``J_l + J_r``, kg m^2: the inertia a rigid joint would move."""
        return self.link_inertia + self.rotor_inertia

    def natural_frequency(self, sigma: float) -> float:
        """Frequency of the rotor-link oscillation at stiffness ``sigma``, rad/s.

        ``sqrt(sigma (1/J_l + 1/J_r))``: the relative mode of the free two-inertia system.
        """
        return math.sqrt(sigma * (1.0 / self.link_inertia + 1.0 / self.rotor_inertia))
