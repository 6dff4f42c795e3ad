"""Injury models and injury bounds: what an unforeseen impact of the elastic arm does to a person.

The Head Injury Criterion literature's impact of a robot on a free body part
(:mod:`~safe_brachistochrone.injury.impact_model`, :mod:`~safe_brachistochrone.injury.head_injury`),
the ISO/TS 15066 body regions and permissible forces
(:mod:`~safe_brachistochrone.injury.iso15066`), their tabulation over the
transmission stiffness (:mod:`~safe_brachistochrone.injury.table`), and the
bound ``f(sigma, v) <= K_sigma`` of Eq. 1 of the paper (Sec. IV, after the
safe brachistochrone of Tonietti, Schiavi and Bicchi) written as speed limits
(:mod:`~safe_brachistochrone.injury.safety`).
"""

from safe_brachistochrone.injury.head_injury import (
    HALF_SINE_BEST_HALF_WIDTH,
    HALF_SINE_BEST_WINDOW_FACTOR,
    HIC_WINDOW,
    STANDARD_GRAVITY,
    hic,
    hic_brute_force,
    hic_rigid,
)
from safe_brachistochrone.injury.impact_model import ImpactResult, impact, peak_force_rigid
from safe_brachistochrone.injury.iso15066 import (
    BODY_REGIONS,
    BodyRegion,
    body_region,
    iso15066_effective_mass,
    iso15066_max_speed,
)
from safe_brachistochrone.injury.safety import (
    HICSafety,
    ISO15066Safety,
    LinearSafety,
    Safety,
    SpeedLimit,
    fit_speed_limit,
)
from safe_brachistochrone.injury.table import InjuryTable, injury_table

__all__ = [
    "BODY_REGIONS",
    "BodyRegion",
    "HALF_SINE_BEST_HALF_WIDTH",
    "HALF_SINE_BEST_WINDOW_FACTOR",
    "HICSafety",
    "HIC_WINDOW",
    "ISO15066Safety",
    "ImpactResult",
    "InjuryTable",
    "LinearSafety",
    "STANDARD_GRAVITY",
    "Safety",
    "SpeedLimit",
    "body_region",
    "fit_speed_limit",
    "hic",
    "hic_brute_force",
    "hic_rigid",
    "impact",
    "injury_table",
    "iso15066_effective_mass",
    "iso15066_max_speed",
    "peak_force_rigid",
]
