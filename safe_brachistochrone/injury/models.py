"""The injury models under their first dotted path, re-exported from the modules named after them.

New code imports from :mod:`safe_brachistochrone.injury` (or from
:mod:`~safe_brachistochrone.injury.impact`, :mod:`~safe_brachistochrone.injury.hic`,
:mod:`~safe_brachistochrone.injury.iso15066` and :mod:`~safe_brachistochrone.injury.table`).
"""

from safe_brachistochrone.injury.hic import (
    HALF_SINE_BEST_HALF_WIDTH,
    HALF_SINE_BEST_WINDOW_FACTOR,
    HIC_WINDOW,
    STANDARD_GRAVITY,
    hic,
    hic_brute_force,
    hic_rigid,
)
from safe_brachistochrone.injury.impact import ImpactResult, impact, peak_force_rigid
from safe_brachistochrone.injury.iso15066 import (
    BODY_REGIONS,
    BodyRegion,
    body_region,
    iso15066_effective_mass,
    iso15066_max_speed,
)
from safe_brachistochrone.injury.table import InjuryTable, injury_table

__all__ = [
    "BODY_REGIONS",
    "BodyRegion",
    "HALF_SINE_BEST_HALF_WIDTH",
    "HALF_SINE_BEST_WINDOW_FACTOR",
    "HIC_WINDOW",
    "ImpactResult",
    "InjuryTable",
    "STANDARD_GRAVITY",
    "body_region",
    "hic",
    "hic_brute_force",
    "hic_rigid",
    "impact",
    "injury_table",
    "iso15066_effective_mass",
    "iso15066_max_speed",
    "peak_force_rigid",
]
