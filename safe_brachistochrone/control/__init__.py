"""Run-time compliance: the free-motion controller, the stiffness laws and the safety filter.

The Arimoto controller of the paper's free motion
(:mod:`~safe_brachistochrone.control.free_motion`), the real-time stiffness
laws of Sec. IV-B with the MAX and MIN settings of Table I (Sec. VI-A):
V-VST, CF-VST and the blended law (:mod:`~safe_brachistochrone.control.laws`, the
actuators' range they saturate to in :mod:`~safe_brachistochrone.control.stiffness_range`),
and a per-step safety filter holding the injury bound of Eq. 1 and the
stiffness-dependent torque capacity (:mod:`~safe_brachistochrone.control.safety_filter`,
its quadratic program's closed form in :mod:`~safe_brachistochrone.control.filter_qp`,
its OSQP reference in :mod:`~safe_brachistochrone.control.filter_osqp`), and the stage
that puts it between every experiment's law and actuators and records what it did
(:mod:`~safe_brachistochrone.control.filter_activity`).
"""

from safe_brachistochrone.control.filter_activity import FilterActivity, FilterSettings, FilterStage
from safe_brachistochrone.control.filter_qp import (
    SigmaBound,
    closed_form_joint,
    closed_form_solution,
)
from safe_brachistochrone.control.filter_result import FilterResult, FilterSolver
from safe_brachistochrone.control.free_motion import (
    DEFAULT_TARGET,
    ArimotoController,
    default_gains,
    point_to_point,
)
from safe_brachistochrone.control.laws import (
    BlendedVST,
    CForceVST,
    ConstantStiffness,
    Law,
    MaxStiffness,
    MinStiffness,
    StiffnessLaw,
    VelocityVST,
)
from safe_brachistochrone.control.safety_filter import SafetyFilter
from safe_brachistochrone.control.stiffness_range import StiffnessRange, resolve_range

__all__ = [
    "ArimotoController",
    "BlendedVST",
    "CForceVST",
    "ConstantStiffness",
    "DEFAULT_TARGET",
    "FilterActivity",
    "FilterResult",
    "FilterSettings",
    "FilterSolver",
    "FilterStage",
    "Law",
    "MaxStiffness",
    "MinStiffness",
    "SafetyFilter",
    "SigmaBound",
    "StiffnessLaw",
    "StiffnessRange",
    "VelocityVST",
    "closed_form_joint",
    "closed_form_solution",
    "default_gains",
    "point_to_point",
    "resolve_range",
]
