"""Passive compliance: variable stiffness actuators, injury models and the safe brachistochrone.

Implements Section IV and the experiments of Section VI of Schiavi, Flacco and
Bicchi (ICRA 2009), with the safe brachistochrone of Tonietti, Schiavi and
Bicchi (ICRA 2005) solved by CasADi as the reference every stiffness law is
measured against.
"""

from safe_brachistochrone.hardware.mckibben import McKibbenBank, McKibbenPair, PressureSolution
from safe_brachistochrone.hardware.arm import Arm, available_arms, load_arm, load_arm_from_files
from safe_brachistochrone.experiments.campaign import CampaignResult, run_campaign, run_fault_study
from safe_brachistochrone.closed_loop.run import ClosedLoopConfig, ClosedLoopResult, run_closed_loop
from safe_brachistochrone.experiments.compare import CompareScenario, compare_laws
from safe_brachistochrone.sim.contact import ContactBody, ForceSensor
from safe_brachistochrone.control.free_motion import ArimotoController
from safe_brachistochrone.hardware.dynamics import CasadiDynamics
from safe_brachistochrone.errors import (
    InfeasibleProblem,
    InvalidInputError,
    ModelError,
    NonFiniteStateError,
    SafeBrachistochroneError,
    SolverError,
)
from safe_brachistochrone.closed_loop.faults import PerceptionWatchdog
from safe_brachistochrone.injury.models import BodyRegion, ImpactResult, hic, hic_rigid, impact, injury_table
from safe_brachistochrone.closed_loop.intrusion import Intrusion, sample_intrusions
from safe_brachistochrone.control.laws import (
    BlendedVST,
    CForceVST,
    ConstantStiffness,
    MaxStiffness,
    MinStiffness,
    StiffnessLaw,
    StiffnessRange,
    VelocityVST,
)
from safe_brachistochrone.ocp.problem import SafeBrachistochrone
from safe_brachistochrone.injury.safety import HICSafety, ISO15066Safety, LinearSafety, Safety, SpeedLimit
from safe_brachistochrone.control.safety_filter import FilterResult, SafetyFilter
from safe_brachistochrone.sim.simulator import ArmSimulator, Command, Trajectory
from safe_brachistochrone.ocp.solution import Solution
from safe_brachistochrone.experiments.table_i import Table1Setup, table1
from safe_brachistochrone.experiments.tradeoff import TradeoffPoint, plot_tradeoff, tradeoff_curve
from safe_brachistochrone.hardware.vsa import VSAJoint

__all__ = [
    "ArimotoController",
    "Arm",
    "ArmSimulator",
    "BlendedVST",
    "BodyRegion",
    "CForceVST",
    "CampaignResult",
    "CasadiDynamics",
    "ClosedLoopConfig",
    "ClosedLoopResult",
    "Command",
    "CompareScenario",
    "ConstantStiffness",
    "ContactBody",
    "FilterResult",
    "ForceSensor",
    "HICSafety",
    "ISO15066Safety",
    "ImpactResult",
    "InfeasibleProblem",
    "Intrusion",
    "InvalidInputError",
    "LinearSafety",
    "MaxStiffness",
    "McKibbenBank",
    "McKibbenPair",
    "MinStiffness",
    "ModelError",
    "NonFiniteStateError",
    "PerceptionWatchdog",
    "PressureSolution",
    "SafeBrachistochrone",
    "SafeBrachistochroneError",
    "Safety",
    "SafetyFilter",
    "Solution",
    "SolverError",
    "SpeedLimit",
    "StiffnessLaw",
    "StiffnessRange",
    "Table1Setup",
    "TradeoffPoint",
    "Trajectory",
    "VSAJoint",
    "VelocityVST",
    "available_arms",
    "compare_laws",
    "hic",
    "hic_rigid",
    "impact",
    "injury_table",
    "load_arm",
    "load_arm_from_files",
    "plot_tradeoff",
    "run_campaign",
    "run_closed_loop",
    "run_fault_study",
    "sample_intrusions",
    "table1",
    "tradeoff_curve",
]
