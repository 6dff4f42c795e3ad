"""Passive compliance: variable stiffness actuators, injury models and the safe brachistochrone.

Implements Section IV and the experiments of Section VI of Schiavi, Flacco and
Bicchi (ICRA 2009), with the safe brachistochrone of Tonietti, Schiavi and
Bicchi (ICRA 2005) solved by CasADi as the reference every stiffness law is
measured against.

The top level holds the core types and functions: the arm and its actuators, the
injury bounds, the optimal control problem and its solution, the stiffness laws
and the safety filter, the simulator, and the errors (those of :mod:`cforce`
with the optimiser's own). The experiments are reached through their
subpackages: :mod:`safe_brachistochrone.experiments` (Table I, the laws against
the optimum, the trade-off, the campaign, the reproduction of the paper) and
:mod:`safe_brachistochrone.closed_loop` (the integrated system with a person).
"""

from cforce._version import __version__ as __version__  # one version for the distribution
from safe_brachistochrone.control import (
    BlendedVST,
    CForceVST,
    ConstantStiffness,
    MaxStiffness,
    MinStiffness,
    SafetyFilter,
    StiffnessLaw,
    VelocityVST,
)
from safe_brachistochrone.errors import (
    InfeasibleProblem,
    InvalidInputError,
    ModelError,
    NonFiniteStateError,
    SafeBrachistochroneError,
    SolverError,
)
from safe_brachistochrone.hardware import Arm, CasadiDynamics, McKibbenPair, VSAJoint, load_arm
from safe_brachistochrone.injury import HICSafety, ISO15066Safety, LinearSafety, Safety, hic, impact
from safe_brachistochrone.ocp import JointState, SafeBrachistochrone, Solution, WarmStart
from safe_brachistochrone.sim import ArmSimulator

__all__ = [
    "Arm",
    "ArmSimulator",
    "BlendedVST",
    "CForceVST",
    "CasadiDynamics",
    "ConstantStiffness",
    "HICSafety",
    "ISO15066Safety",
    "InfeasibleProblem",
    "InvalidInputError",
    "JointState",
    "LinearSafety",
    "MaxStiffness",
    "McKibbenPair",
    "MinStiffness",
    "ModelError",
    "NonFiniteStateError",
    "SafeBrachistochrone",
    "SafeBrachistochroneError",
    "Safety",
    "SafetyFilter",
    "Solution",
    "SolverError",
    "StiffnessLaw",
    "VSAJoint",
    "VelocityVST",
    "WarmStart",
    "hic",
    "impact",
    "load_arm",
]
