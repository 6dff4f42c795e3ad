"""ISO/TS 15066 body regions and the speed limit of a transient contact.

Each body region has an effective stiffness, an effective mass and a
permissible quasi-static force (twice that for a transient contact); the
largest relative speed of a rigid robot mass is ``F_max / sqrt(mu k)``, the
rigid limit of :func:`~safe_brachistochrone.injury.impact_model.impact`'s peak force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cforce.checks import nonnegative, positive
from safe_brachistochrone.errors import InvalidInputError


@dataclass(frozen=True)
class BodyRegion:
    """An ISO/TS 15066 body region (effective stiffness N/m, effective mass kg, force N)."""

    name: str
    stiffness: float
    mass: float
    force_quasi_static: float

    def max_force(self, transient: bool = True) -> float:
        """Permissible force, N: transient contact may reach twice the quasi-static value."""
        return (2.0 if transient else 1.0) * self.force_quasi_static


# ISO/TS 15066:2016 Annex A, as quoted in public code and notes (not checked
# against the standard itself): k (N/mm -> N/m), m_h (kg), F (N).
BODY_REGIONS: dict[str, BodyRegion] = {
    r.name: r
    for r in (
        BodyRegion("skull", 150e3, 4.4, 130.0),
        BodyRegion("face", 75e3, 4.4, 65.0),
        BodyRegion("neck", 50e3, 1.2, 150.0),
        BodyRegion("back", 35e3, 40.0, 210.0),
        BodyRegion("chest", 25e3, 40.0, 140.0),
        BodyRegion("abdomen", 10e3, 40.0, 110.0),
        BodyRegion("pelvis", 25e3, 40.0, 180.0),
        BodyRegion("upper_arm", 30e3, 3.0, 150.0),
        BodyRegion("lower_arm", 40e3, 2.0, 160.0),
        BodyRegion("hand", 75e3, 0.6, 140.0),
        BodyRegion("thigh", 50e3, 75.0, 220.0),
        BodyRegion("lower_leg", 60e3, 75.0, 130.0),
    )
}


def body_region(name: str) -> BodyRegion:
    """The ISO/TS 15066 region called ``name`` (see :data:`BODY_REGIONS`)."""
    try:
        return BODY_REGIONS[name]
    except KeyError:
        raise InvalidInputError(
            f"unknown body region {name!r}; known: {', '.join(BODY_REGIONS)}"
        ) from None


def iso15066_effective_mass(moving_mass: float, payload: float = 0.0) -> float:
    """ISO/TS 15066 effective robot mass ``M/2 + m_payload``, kg (as quoted in public notes).

    ``moving_mass`` must be positive and ``payload`` finite and ``>= 0`` (kg).
    """
    return 0.5 * positive("moving_mass", moving_mass, "kg") + nonnegative("payload", payload, "kg")


def iso15066_max_speed(
    region: str | BodyRegion, robot_mass: float, transient: bool = True
) -> float:
    """ISO/TS 15066 largest relative speed ``F_max / sqrt(mu k)``, m/s.

    ``mu = (1/m_h + 1/m_r)^-1`` with ``robot_mass`` the effective robot mass, kg.
    This is the rigid limit of :func:`impact`'s peak force (``g(inf) = sqrt(mu k)``).
    """
    r = region if isinstance(region, BodyRegion) else body_region(region)
    if not isinstance(transient, bool):
        raise InvalidInputError(
            f"transient must be True or False, got {transient!r}", name="transient", value=transient
        )
    m_r = positive("robot_mass", robot_mass)
    mu = 1.0 / (1.0 / r.mass + 1.0 / m_r)
    return r.max_force(transient) / math.sqrt(mu * r.stiffness)
