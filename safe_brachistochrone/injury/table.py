"""The injury table: HIC and peak force of the impact at 1 m/s, tabulated over stiffness.

By the positive homogeneity of the impact in its speed (module docstring of
:mod:`safe_brachistochrone.injury.impact_model`), ``HIC(sigma, v) = h(sigma) v^2.5``
and ``F(sigma, v) = g(sigma) v`` exactly, so one simulation at ``v = 1 m/s``
per stiffness gives the whole table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cforce.checks import nonnegative, positive
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.injury.impact_model import impact


@dataclass(frozen=True)
class InjuryTable:
    """``h(sigma)`` and ``g(sigma)``: HIC and peak force at 1 m/s, by homogeneity
    ``HIC(sigma, v) = h(sigma) v^2.5`` and ``F(sigma, v) = g(sigma) v``.

    Attributes:
        sigma: translational transmission stiffness, N/m (increasing).
        h: HIC at 1 m/s (per (m/s)^2.5).
        g: peak force at 1 m/s, N s/m.
        rotor_mass, link_mass, body_mass: kg; K_cov: N/m.
    """

    sigma: np.ndarray
    h: np.ndarray
    g: np.ndarray
    rotor_mass: float
    link_mass: float
    body_mass: float
    K_cov: float

    def hic(self, sigma: float, v: float) -> float:
        """HIC at stiffness ``sigma`` (N/m, positive) and speed ``v`` (m/s, ``>= 0``).

        Interpolated in log-log over the table (held constant beyond its ends).
        """
        sigma = positive("sigma", sigma, "N/m")
        v = nonnegative("v", v, "m/s")
        return (
            float(np.exp(np.interp(math.log(sigma), np.log(self.sigma), np.log(self.h)))) * v**2.5
        )


def injury_table(
    sigmas: np.ndarray,
    rotor_mass: float,
    link_mass: float,
    body_mass: float,
    K_cov: float,
    samples_per_period: int = 400,
) -> InjuryTable:
    """Tabulate ``h(sigma)`` and ``g(sigma)`` by simulating :func:`impact` at ``v = 1`` m/s."""
    sigmas = np.asarray(sigmas, dtype=float)
    if sigmas.ndim != 1 or sigmas.size == 0 or np.any(np.diff(sigmas) <= 0):
        raise InvalidInputError("sigmas must be a non-empty increasing 1-D array (N/m)")
    if not np.all(np.isfinite(sigmas)) or sigmas[0] <= 0:
        raise InvalidInputError(
            f"sigmas must be positive and finite (N/m), got {sigmas}", name="sigmas"
        )
    results = [
        impact(s, 1.0, rotor_mass, link_mass, body_mass, K_cov, samples_per_period) for s in sigmas
    ]
    return InjuryTable(
        sigma=sigmas,
        h=np.array([r.hic for r in results]),
        g=np.array([r.peak_force for r in results]),
        rotor_mass=float(rotor_mass),
        link_mass=float(link_mass),
        body_mass=float(body_mass),
        K_cov=float(K_cov),
    )
