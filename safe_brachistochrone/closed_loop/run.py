"""The integrated system in closed loop: a person reaches into the arm's task (paper, Sec. VI-B/C).

One control step (every ``control_dt = 1 ms``,
:class:`~safe_brachistochrone.closed_loop.controller.ClosedLoopController`):

1. **Vision** (:class:`~safe_brachistochrone.closed_loop.perception.DepthPipeline`): at
   30 Hz the person and the arm are rendered, degraded by the sensor model and
   the injected faults, and queued; a frame arriving after its latency goes to
   the watchdog, is self-filtered and turned into the C-obstacle (Eq. 2),
   which the C-force observes at the frame's capture time.
2. **Active compliance**: ``tau = tau_C + tau_R`` (Section III), ``tau_C``
   the Arimoto controller (PD plus gravity compensation), ``F_R`` the C-force
   (``static``, ``cog``, ``md`` or ``pd``) and ``tau_R`` its torque. The grid
   measures C-space in radians per joint, and a force there needs a metric to
   become a torque: ``ForceMetric.IDENTITY`` (default) is the paper's literal
   ``tau = tau_C + F_R``, which kicks the light elbow about seven times harder
   than the base; with ``ForceMetric.INERTIA`` ``tau_R = M(q) F_R / m_ref``,
   the kinetic-energy metric, so that the repulsion accelerates the arm along
   ``F_R`` whatever the joint's inertia (``m_ref`` is the largest diagonal
   entry of ``M(q0)``: the heavy joints feel about ``F_R``, the light elbow
   proportionally less). A campaign of both found no gain in the second
   (:mod:`safe_brachistochrone.experiments.torque_mapping`).
3. **Passive compliance**: the stiffness law (MAX, MIN, V-VST, CF-VST a/b or
   blended, Section IV) maps ``qdot`` and ``|F_R|`` to the joint stiffness; MPC-VST
   (:mod:`safe_brachistochrone.control.mpc_arm`) gives it from each joint's plan,
   re-solved at 50 Hz from the measured state, its bound tightened near the perceived
   C-obstacle.
4. **Fallback** (when the watchdog declares perception degraded and the
   fallback is enabled): the conservative C-obstacle of the perception
   module, and the blended law ``P_t = (K1 - gamma |F_R|)/|qdot|`` fed with
   ``|F_R| + F_blind``: the vision's unreliability is a collision risk, so
   the allowed injury drops and with it the stiffness, while the controller's
   proportional gain is scaled down and damping injected, which lowers the speed.
5. **Safety checks**: no NaN reaches an actuator (:class:`NonFiniteStateError`
   otherwise); the true distance arm-person (Coal, every control step) and the
   contact force of the simulator (the same penalty contact model as the force
   sensor, one body per capsule of the person) are logged.
6. **Outcome** (:class:`~safe_brachistochrone.closed_loop.outcome.OutcomeMonitor`,
   :class:`~safe_brachistochrone.closed_loop.outcome.Outcome`): ``reached``, ``collided``,
   ``stalled_balance`` (the repulsion balancing the controller: the paper's
   first "undesired stability condition", Sec. VI-B), ``target_unreachable``
   (the target cell inside the C-obstacle for ``stall_time`` while the arm is
   stalled or makes no progress: the second), or ``timeout``. The two failure
   modes are declared only in a static scene (the perceived C-obstacle's
   Jaccard index against the frame ``stall_time`` older at least
   ``static_jaccard``): a person still moving may clear the way, or come
   closer, and the run must go on to see it. ``reached`` waits until the
   person has withdrawn. A run stops as soon as its outcome is settled; the
   collision outcome ``after_contact`` seconds after the first contact (to
   measure the impulse). A run that reached its target and then meets the
   time limit is ``reached``.

The simulator is :class:`safe_brachistochrone.sim.simulator.ArmSimulator`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from cforce import checks
from cforce.forces.method import Method
from safe_brachistochrone.closed_loop.config import ClosedLoopConfig
from safe_brachistochrone.closed_loop.controller import (
    ClosedLoopController,
    ControllerParts,
    PersonMotion,
    StopRun,
)
from safe_brachistochrone.closed_loop.factories import make_force, make_law
from safe_brachistochrone.closed_loop.faults import FAULT_NAMES, first_fault_start, named_fault
from safe_brachistochrone.closed_loop.intrusion import PERSON_CONTACT_PARTS, Intrusion
from safe_brachistochrone.closed_loop.outcome import Outcome, OutcomeMonitor
from safe_brachistochrone.closed_loop.perception import DepthPipeline, shared_atlas
from safe_brachistochrone.closed_loop.person_track import PersonTrack
from safe_brachistochrone.closed_loop.result import ClosedLoopResult, TrialSummary, contact_metrics
from safe_brachistochrone.control.laws import Law
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.sim.simulator import ArmSimulator

#: The person's withdrawal plus this margin sets a run's duration, s.
AFTER_WITHDRAWAL = 1.5


def default_intrusion(speed: float = 0.2) -> Intrusion:
    """A hand reaching from the front into the middle of the arm's path (Fig. 12's situation).

    ``speed`` in m/s; the hand arrives at 1 s and holds 1.5 s.
    """
    return Intrusion(
        start=(0.85, 0.05, 0.55),
        target=(0.52, 0.0, 0.36),
        speed=speed,
        t_arrive=1.0,
        hold=1.5,
    )


@dataclass(frozen=True)
class TrialSpec:
    """One closed-loop run as plain, picklable data (a campaign's work item).

    Attributes:
        config: the set-up.
        intrusion: the person's reach.
        method: the C-force (a :class:`Method` or its name).
        law: the stiffness law (a :class:`Law` or its name).
        fault: sensor fault, a name of :data:`safe_brachistochrone.closed_loop.faults.FAULT_NAMES`.
        fallback: enable the degraded-perception fallback.
        seed: seed of the sensor noise and fault randomness.
        index: trial number within a campaign.
        fault_start: when the fault starts, s.
    """

    config: ClosedLoopConfig
    intrusion: Intrusion
    method: Method
    law: Law
    fault: str
    fallback: bool
    seed: int
    index: int = 0
    fault_start: float = 0.3

    def __post_init__(self) -> None:
        """Checked where it is made, before a worker runs it: each bad field named."""
        object.__setattr__(self, "method", Method.parse(self.method))
        object.__setattr__(self, "law", Law.parse(self.law))
        if self.fault not in FAULT_NAMES:
            raise InvalidInputError(
                f"unknown fault {self.fault!r}; faults: {', '.join(FAULT_NAMES)}",
                name="fault",
                value=self.fault,
            )
        object.__setattr__(
            self, "fault_start", checks.nonnegative("fault_start", self.fault_start, "s")
        )
        for name in ("seed", "index"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise InvalidInputError(
                    f"{name} must be an integer, got {value!r}", name=name, value=value
                )
        if not isinstance(self.fallback, bool | np.bool_):
            raise InvalidInputError(
                f"fallback must be True or False, got {self.fallback!r}", name="fallback"
            )


def _simulate(sim: ArmSimulator, q0, duration: float, controller) -> str | None:
    """Run the simulator until the controller settles the outcome; return it (``None``: time limit).

    The controller logs everything the result needs (the contact forces with
    the simulator's own :class:`~safe_brachistochrone.sim.contact.ContactSet`), so
    stopping early by an exception loses nothing.
    """
    try:
        sim.run(np.asarray(q0, dtype=float), duration, controller)
    except StopRun as stop:
        return str(stop)
    return None


def _duration(config: ClosedLoopConfig, intrusion: Intrusion) -> float:
    """How long the run may last, s: to the person's withdrawal plus a margin, within the limit."""
    task = config.task
    return min(max(task.duration, intrusion.t_end + AFTER_WITHDRAWAL), task.max_duration)


def _controller(spec: TrialSpec, faults, reference: bool = False) -> ClosedLoopController:
    """The controller of ``spec``'s run, with its pipeline, C-force, laws and monitor."""
    config = spec.config
    arm, cam, grid, atlas = shared_atlas(config.task.arm, config.perception)
    pipeline = DepthPipeline(
        arm, cam, grid, atlas, config.perception, faults, spec.seed, reference=reference
    )
    n_steps = int(math.ceil(_duration(config, spec.intrusion) / config.task.control_dt))
    track = PersonTrack(spec.intrusion, config.task.control_dt, n_steps + 2)
    person = PersonMotion(spec.intrusion.human(), track)
    q_target = np.asarray(config.task.q_target, dtype=float)
    force = make_force(spec.method, grid, config.force)
    force.remember_neighbours = not reference
    monitor = OutcomeMonitor(config.monitor, q_target, spec.intrusion.t_end)
    parts = ControllerParts(
        config=config,
        arm=arm,
        pipeline=pipeline,
        force=force,
        law=make_law(spec.law, arm, config.law, config.task, grid),
        fallback_law=make_law(Law.BLENDED, arm, config.law),
        person=person,
        monitor=monitor,
        fallback_enabled=spec.fallback,
        n_steps=n_steps,
        reference=reference,
    )
    return ClosedLoopController(parts)


def _first_alarm_after(t: np.ndarray, degraded: np.ndarray, start: float | None) -> float:
    """First logged time at or after ``start`` (s) with the watchdog's alarm (``nan``: none)."""
    if start is None:
        return math.nan
    idx = np.flatnonzero(degraded & (t >= start))
    return float(t[idx[0]]) if idx.size else math.nan


def _outcome(monitor: OutcomeMonitor, log: dict, peak: float) -> Outcome:
    """The run's outcome: the monitor's, or reached/timeout; any contact makes it ``COLLIDED``."""
    outcome = monitor.outcome or monitor.failure
    if outcome is None:
        outcome = Outcome.REACHED if monitor.reached else Outcome.TIMEOUT
    if peak > 0 or (log["distance"].size and log["distance"].min() < 0):
        outcome = Outcome.COLLIDED
    return outcome


def _result(spec: TrialSpec, controller: ClosedLoopController, faults, wall: float):
    """The :class:`ClosedLoopResult` of a finished run (``wall``: its wall time, s)."""
    config, monitor, pipeline = spec.config, controller.monitor, controller.pipeline
    log = controller.logged()
    window = config.monitor.impulse_window
    metrics = [
        contact_metrics(log["t"], log["contact_force"][:, b], window, mass)
        for b, (_, _, mass) in enumerate(PERSON_CONTACT_PARTS)
    ]
    peak = max(m[0] for m in metrics)
    start_fault = first_fault_start(faults)
    first_alarm = _first_alarm_after(log["t"], log["degraded"], start_fault)
    detection = (
        first_alarm - start_fault
        if start_fault is not None and not math.isnan(first_alarm)
        else math.nan
    )
    return ClosedLoopResult(
        method=spec.method,
        law=spec.law,
        fault=spec.fault,
        fallback_enabled=spec.fallback,
        intrusion=spec.intrusion,
        outcome=_outcome(monitor, log, peak),
        q_target=np.asarray(config.task.q_target, dtype=float),
        reached_at=monitor.reached_at,
        min_distance=float(log["distance"].min()) if log["distance"].size else math.inf,
        peak_force=peak,
        impulse=sum(m[1] for m in metrics),
        hic=max(m[2] for m in metrics),
        detection_delay=detection,
        wall_time_s=wall,
        frames=pipeline.captures,
        grid=pipeline.grid,
        failure=monitor.failure,
        failure_at=monitor.failure_at,
        occupied_snapshots=controller.snapshots,
        filter_activity=controller.safety.activity.as_dict(),
        mpc=controller.law_figures(),
        timing=dict(
            controller.seconds,
            render=pipeline.render_seconds,
            c_obstacle=pipeline.map_seconds,
            wall=wall,
        ),
        **log,
    )


def run_trial(spec: TrialSpec, reference: bool = False) -> ClosedLoopResult:
    """Run the closed loop of ``spec`` (see :func:`run_closed_loop`).

    ``reference=True`` takes the obvious paths that the default's shortcuts are
    tested against (:class:`~safe_brachistochrone.closed_loop.controller.ControllerParts`):
    the same run, computed the slow way.
    """
    config = spec.config
    faults = named_fault(spec.fault, start=spec.fault_start)
    controller = _controller(spec, faults, reference)
    sim = ArmSimulator(
        controller.parts.arm,
        joint_model=config.task.joint_model.value,
        physics_dt=config.task.physics_dt,
        control_dt=config.task.control_dt,
        contacts=controller.person.contact_bodies(),
    )
    sim.contacts.exhaustive = reference
    controller.contacts = sim.contacts
    start = time.perf_counter()
    _simulate(sim, config.task.q0, _duration(config, spec.intrusion), controller)
    return _result(spec, controller, faults, time.perf_counter() - start)


def run_closed_loop(
    config: ClosedLoopConfig | None = None,
    intrusion: Intrusion | None = None,
    method: Method | str = Method.MD,
    law: Law | str = Law.BLENDED,
    fault: str = "none",
    fallback: bool = True,
    seed: int = 0,
    fault_start: float = 0.3,
) -> ClosedLoopResult:
    """One closed-loop run of the arm's task with a person intruding.

    Args:
        config: the set-up (default :class:`ClosedLoopConfig`).
        intrusion: the person's reach (default: a hand coming into the middle
            of the arm's path at 0.2 m/s, arriving at 1 s, holding 1.5 s).
        method: C-force, a :class:`Method` or its name (``"md"``); unknown names raise.
        law: stiffness law, a :class:`Law` or its name (``"blended"``); unknown names raise.
        fault: sensor fault, a name of :data:`safe_brachistochrone.closed_loop.faults.FAULT_NAMES`.
        fallback: enable the degraded-perception fallback.
        seed: seed of the sensor noise and fault randomness.
        fault_start: when the fault starts, s.
    """
    spec = TrialSpec(
        config=config or ClosedLoopConfig(),
        intrusion=intrusion or default_intrusion(),
        method=method,
        law=law,
        fault=fault,
        fallback=fallback,
        seed=seed,
        fault_start=fault_start,
    )
    return run_trial(spec)


def run_trial_spec(spec: TrialSpec) -> TrialSummary:
    """Run one :class:`TrialSpec` into its
    :class:`~safe_brachistochrone.closed_loop.result.TrialSummary`."""
    return run_trial(spec).summary(spec.index)
