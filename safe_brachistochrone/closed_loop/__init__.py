"""The integrated system in closed loop with a person reaching in (paper, Sections VI-B and VI-C).

A depth camera at 30 Hz, its faults and the watchdog (:mod:`.perception`,
:mod:`.faults`), the C-force and the stiffness law in the 1 kHz control step
(:mod:`.controller`, :mod:`.factories`), the person's intrusion
(:mod:`.intrusion`), Coal's true distance (:mod:`.ground_truth`), the
outcome (:mod:`.outcome`) and the run with its result (:mod:`.run`,
:mod:`.result`); the configuration by concern is in :mod:`.config`.
"""

from .config import (
    LAW_NAMES,
    METHOD_NAMES,
    ClosedLoopConfig,
    FallbackConfig,
    ForceConfig,
    ForceMetric,
    LawConfig,
    MonitorConfig,
    TaskConfig,
    WatchdogConfig,
    reference,
)
from .controller import (
    ClosedLoopController,
    ControllerParts,
    ControlLog,
    PersonMotion,
    StepCommand,
    StopRun,
)
from .factories import make_force, make_law
from .faults import FAULT_NAMES, FaultInjector, Frame, PerceptionWatchdog, named_fault
from .ground_truth import TrueDistance
from .intrusion import Intrusion, contact_parameters, planned_points, sample_intrusions
from .outcome import Outcome, OutcomeMonitor
from .perception import DepthPipeline, PerceptionConfig, shared_atlas
from .result import ClosedLoopResult, TrialSummary, contact_metrics
from .run import TrialSpec, default_intrusion, run_closed_loop, run_trial, run_trial_spec

__all__ = [
    "FAULT_NAMES",
    "LAW_NAMES",
    "METHOD_NAMES",
    "ClosedLoopConfig",
    "ClosedLoopController",
    "ClosedLoopResult",
    "ControlLog",
    "ControllerParts",
    "DepthPipeline",
    "FallbackConfig",
    "FaultInjector",
    "ForceConfig",
    "ForceMetric",
    "Frame",
    "Intrusion",
    "LawConfig",
    "MonitorConfig",
    "Outcome",
    "OutcomeMonitor",
    "PerceptionConfig",
    "PerceptionWatchdog",
    "PersonMotion",
    "StepCommand",
    "StopRun",
    "TaskConfig",
    "TrialSpec",
    "TrialSummary",
    "TrueDistance",
    "WatchdogConfig",
    "contact_metrics",
    "contact_parameters",
    "default_intrusion",
    "make_force",
    "make_law",
    "named_fault",
    "planned_points",
    "reference",
    "run_closed_loop",
    "run_trial",
    "run_trial_spec",
    "sample_intrusions",
    "shared_atlas",
]
