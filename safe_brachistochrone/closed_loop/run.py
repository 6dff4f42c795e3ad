"""The integrated system in closed loop: a person reaches into the arm's task (paper, Sec. VI-B/C).

One control step (every ``control_dt = 1 ms``, :class:`ClosedLoopController`):

1. **Vision** (:class:`~safe_brachistochrone.closed_loop.perception.DepthPipeline`): at
   30 Hz the person and the arm are rendered, degraded by the sensor model and
   the injected faults, and queued; a frame arriving after its latency goes to
   the watchdog, is self-filtered and turned into the C-obstacle (Eq. 2),
   which the C-force observes at the frame's capture time.
2. **Active compliance**: ``tau = tau_C + tau_R`` (Section III), ``tau_C``
   the Arimoto controller (PD plus gravity compensation), ``F_R`` the C-force
   (``static``, ``cog``, ``md`` or ``pd``) and ``tau_R`` its torque. The grid
   measures C-space in radians per joint, and a force there needs a metric to
   become a torque: with ``force_metric="inertia"`` (default) ``tau_R =
   M(q) F_R / m_ref``, the kinetic-energy metric, so that the repulsion
   accelerates the arm along ``F_R`` whatever the joint's inertia (``m_ref``
   is the largest diagonal entry of ``M(q0)``: the heavy joints feel about
   ``F_R``, the light elbow proportionally less); ``"identity"`` is the
   paper's literal ``tau = tau_C + F_R``, which kicks the light elbow about
   seven times harder than the base.
3. **Passive compliance**: the stiffness law (MAX, MIN, V-VST, CF-VST a/b or
   blended, Section IV) maps ``qdot`` and ``|F_R|`` to the joint stiffness.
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
6. **Outcome** (:class:`OutcomeMonitor`): ``reached``, ``collided``,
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
from collections import deque
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from safe_brachistochrone.closed_loop.config import (
    LAW_NAMES,
    METHOD_NAMES,
    ClosedLoopConfig,
    make_force,
    make_law,
    reference,
)
from safe_brachistochrone.closed_loop.result import ClosedLoopResult, contact_metrics
from safe_brachistochrone.errors import InvalidInputError, NonFiniteStateError
from safe_brachistochrone.closed_loop.faults import PerceptionWatchdog, first_fault_start, named_fault
from safe_brachistochrone.closed_loop.intrusion import BODY_REGIONS, Intrusion, contact_parameters
from safe_brachistochrone.closed_loop.outcome import OUTCOMES, OutcomeMonitor
from safe_brachistochrone.closed_loop.perception import DepthPipeline, shared_atlas

__all__ = [
    "LAW_NAMES",
    "METHOD_NAMES",
    "OUTCOMES",
    "ClosedLoopConfig",
    "ClosedLoopController",
    "ClosedLoopResult",
    "OutcomeMonitor",
    "PersonMotion",
    "StopRun",
    "TrialSpec",
    "contact_metrics",
    "default_intrusion",
    "make_force",
    "make_law",
    "reference",
    "run_closed_loop",
    "run_trial_spec",
]


class PersonMotion:
    """The person's capsules with their placements memoised by time.

    The simulator asks for each capsule's placement separately, and for
    ``t +- h`` to get the body's velocity at a contact; :meth:`primitives`
    computes the three placements once per distinct time.
    """

    def __init__(self, human) -> None:
        self.human = human
        self._cache: dict[float, list] = {}

    def primitives(self, t: float = 0.0) -> list:
        hit = self._cache.get(t)
        if hit is None:
            if len(self._cache) > 8:
                self._cache.clear()
            hit = self._cache[t] = self.human.primitives(t)
        return hit

    def placement(self, k: int):
        """A callable ``t -> SE3`` of capsule ``k`` (for :class:`ContactBody`)."""
        return lambda t: self.primitives(t)[k][1]

    def contact_bodies(self):
        """One :class:`~safe_brachistochrone.sim.contact.ContactBody` per capsule (ISO/TS 15066)."""
        from safe_brachistochrone.sim.contact import ContactBody

        shapes = [s for s, _ in self.primitives(0.0)]
        return tuple(
            ContactBody(
                shape=shapes[k],
                placement=self.placement(k),
                stiffness=stiff,
                damping=damp,
                name=name,
            )
            for k, (name, stiff, damp) in enumerate(contact_parameters())
        )


class StopRun(Exception):
    """Raised by the controller once the outcome of a run is settled."""


class ClosedLoopController:
    """The 1 kHz control step of the module docstring: ``(t, q, qdot) -> Command(tau, sigma)``."""

    def __init__(
        self,
        config,
        arm,
        pipeline,
        force,
        law,
        fallback_law,
        person,
        monitor,
        fallback_enabled,
        n_steps,
    ):
        from safe_brachistochrone.closed_loop.ground_truth import TrueDistance

        self.config = config
        self.arm = arm
        self.pipeline = pipeline
        self.force = force
        self.law = law
        self.fallback_law = fallback_law
        self.person = person
        self.monitor = monitor
        self.fallback_enabled = fallback_enabled
        self.watchdog = PerceptionWatchdog(
            max_age=config.watchdog_max_age, min_valid_fraction=config.watchdog_min_valid
        )
        self.truth = TrueDistance(arm.model, arm.collision_model)
        self.q_target = np.asarray(config.q_target, dtype=float)
        self.q0 = np.asarray(config.q0, dtype=float)
        M0 = pin.crba(arm.model, arm.model.createData(), self.q0)
        self.m_ref = float(np.max(np.diag(M0)))
        self.Kp = np.asarray(config.Kp, dtype=float)
        self.Kd = np.asarray(config.Kd, dtype=float)
        self._model = arm.model
        self._data = arm.model.createData()
        self.target_cell = tuple(int(i) for i in pipeline.grid.index_of(self.q_target))
        n = n_steps + 2
        self.log = {
            "t": np.zeros(n),
            "q": np.zeros((n, 3)),
            "qdot": np.zeros((n, 3)),
            "tau_C": np.zeros((n, 3)),
            "F_R": np.zeros((n, 3)),
            "tau": np.zeros((n, 3)),
            "sigma": np.zeros((n, 3)),
            "distance": np.zeros(n),
            "degraded": np.zeros(n, dtype=bool),
            "fallback": np.zeros(n, dtype=bool),
            "contact_force": np.zeros((n, len(BODY_REGIONS))),
        }
        self.contacts = None  # the simulator's ContactSet, set by run_closed_loop
        self._tau_tmp = np.zeros(3)
        self._force_tmp = np.zeros((len(BODY_REGIONS), 3))
        self.k = 0
        self._history: deque = deque()
        self._scene_static = False
        self.snapshots: list = []
        self.seconds = {"perception": 0.0, "force": 0.0, "law": 0.0, "truth": 0.0, "total": 0.0}

    # ------------------------------------------------------------------ vision
    def _observe(self, occupied: np.ndarray, stamp: float) -> None:
        last = self.force.t_frame
        if last is not None and stamp <= last:
            return
        self.force.observe(occupied, stamp)
        # Is the scene static? Compare with the frame about stall_time older (Jaccard index).
        self._history.append((stamp, occupied))
        window = self.config.stall_time
        while len(self._history) > 1 and self._history[1][0] <= stamp - window:
            self._history.popleft()
        old_t, old = self._history[0]
        if stamp - old_t < window - 1.5 / self.pipeline.config.frame_rate:
            self._scene_static = False  # not enough history yet
            return
        union = np.count_nonzero(old | occupied)
        same = np.count_nonzero(old & occupied)
        self._scene_static = union == 0 or same / union >= self.config.static_jaccard

    def _vision(self, t: float, q: np.ndarray) -> bool:
        """Run the camera pipeline up to ``t``; return whether the fallback acts."""
        p = self.pipeline
        if p.capture_due(t):
            p.capture(t, q, self.person)
        used = False
        for frame in p.arrivals(t):
            self.watchdog.receive(frame)
            verdict = self.watchdog.health(t)
            degraded = self.fallback_enabled and not verdict.ok
            if degraded and "frozen" in verdict.reasons:
                continue  # a repeated image carries no news: hold the last good C-obstacle instead
            occ = p.c_obstacle(frame, degraded)
            if occ is not None:
                self._observe(occ, frame.t_capture)
                used = True
                if len(self.snapshots) < 400:
                    self.snapshots.append((frame.t_capture, np.packbits(occ)))
        health = self.watchdog.health(t)
        fallback = self.fallback_enabled and not health.ok
        if fallback and not used:
            held = p.held(t)
            if (
                held is not None
                and self.force.t_frame is not None
                and t - self.force.t_frame >= p.config.dilate_period
            ):
                self._observe(held, t)
        p.forget_captures_before(t - 1.0)
        self._degraded = not health.ok
        return fallback

    # ------------------------------------------------------------------ control
    def reference(self, t: float) -> np.ndarray:
        """The Arimoto set point at ``t`` (s), :func:`reference`."""
        return reference(self.config, t)

    def __call__(self, t: float, q: np.ndarray, qdot: np.ndarray):
        from safe_brachistochrone.sim.simulator import Command

        start = time.perf_counter()
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qdot))):
            raise NonFiniteStateError(f"non-finite state at t={t} s: q={q}, qdot={qdot}")
        fallback = self._vision(t, q)
        t1 = time.perf_counter()
        F_R = self.force.force(q, qdot, t) if self.force.t_frame is not None else np.zeros(3)
        if not np.all(np.isfinite(F_R)):
            raise NonFiniteStateError(
                f"non-finite C-force at t={t} s: F_R={F_R}; no command is sent"
            )
        t2 = time.perf_counter()
        gravity = pin.computeGeneralizedGravity(self._model, self._data, q)
        Kp = self.Kp * (self.config.fallback_gain if fallback else 1.0)
        tau_pd = Kp * (self.reference(t) - q) - self.Kd * qdot
        if fallback:
            tau_pd = tau_pd - self.config.fallback_damping * qdot
        tau_C = tau_pd + gravity
        if fallback:
            risk = np.abs(F_R) + self.config.F_blind
            sigma = self.fallback_law.stiffness(qdot, risk)
        else:
            sigma = self.law.stiffness(qdot, F_R)
        if self.config.force_metric == "inertia":
            M = pin.crba(self._model, self._data, q)
            M = np.triu(M) + np.triu(M, 1).T
            tau_R = M @ F_R / self.m_ref
        else:
            tau_R = F_R
        tau = tau_C + tau_R
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(sigma))):
            raise NonFiniteStateError(f"non-finite command at t={t} s: tau={tau}, sigma={sigma}")
        t3 = time.perf_counter()
        distance = self.truth(q, self.person.primitives(t))[0]
        if distance < 0.0 and self.contacts is not None:
            # The simulator's own contact model at this tick's state: the values its
            # trajectory logs at the first physics step of the tick.
            self._tau_tmp[:] = 0.0
            self.contacts.forces(q, qdot, t, self._tau_tmp, self._force_tmp)
            self.log["contact_force"][min(self.k, self.log["t"].size - 1)] = np.linalg.norm(
                self._force_tmp, axis=1
            )
        t4 = time.perf_counter()
        k = min(self.k, self.log["t"].size - 1)
        log = self.log
        log["t"][k] = t
        log["q"][k] = q
        log["qdot"][k] = qdot
        log["tau_C"][k] = tau_C
        log["F_R"][k] = F_R
        log["tau"][k] = tau
        log["sigma"][k] = sigma
        log["distance"][k] = distance
        log["degraded"][k] = self._degraded
        log["fallback"][k] = fallback
        self.k = k + 1
        occupied = self.force.occupied
        target_occupied = bool(occupied is not None and occupied[self.target_cell])
        outcome = self.monitor.update(
            t,
            q,
            qdot,
            F_R,
            tau_pd,
            target_occupied,
            distance < 0.0,
            scene_static=self._scene_static,
        )
        self.seconds["perception"] += t1 - start
        self.seconds["force"] += t2 - t1
        self.seconds["law"] += t3 - t2
        self.seconds["truth"] += t4 - t3
        self.seconds["total"] += time.perf_counter() - start
        if outcome is not None:
            raise StopRun(outcome)
        return Command(tau=tau, sigma=sigma)

    def logged(self) -> dict:
        return {k: v[: self.k] for k, v in self.log.items()}


def _simulate(sim, q0, duration, controller) -> str | None:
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


def run_closed_loop(
    config: ClosedLoopConfig | None = None,
    intrusion: Intrusion | None = None,
    method: str = "md",
    law: str = "blended",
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
        method: C-force, one of :data:`METHOD_NAMES`.
        law: stiffness law, one of :data:`LAW_NAMES`.
        fault: sensor fault, a name of :data:`safe_brachistochrone.closed_loop.faults.FAULT_NAMES`.
        fallback: enable the degraded-perception fallback.
        seed: seed of the sensor noise and fault randomness.
        fault_start: when the fault starts, s.
    """
    from safe_brachistochrone.sim.simulator import ArmSimulator

    config = config or ClosedLoopConfig()
    intrusion = intrusion or default_intrusion()
    if method not in METHOD_NAMES:
        raise InvalidInputError(
            f"unknown C-force method {method!r}; known: {', '.join(METHOD_NAMES)}"
        )
    if law not in LAW_NAMES:
        raise InvalidInputError(f"unknown stiffness law {law!r}; known: {', '.join(LAW_NAMES)}")
    faults = named_fault(fault, start=fault_start)
    arm, cam, grid, atlas = shared_atlas(config.arm, config.perception)
    pipeline = DepthPipeline(arm, cam, grid, atlas, config.perception, faults, seed)
    person = PersonMotion(intrusion.human())
    monitor = OutcomeMonitor(config, np.asarray(config.q_target, dtype=float), intrusion.t_end)
    duration = min(max(config.duration, intrusion.t_end + 1.5), config.max_duration)
    n_steps = int(math.ceil(duration / config.control_dt))
    controller = ClosedLoopController(
        config,
        arm,
        pipeline,
        make_force(method, grid, config),
        make_law(law, arm, config),
        make_law("blended", arm, config),
        person,
        monitor,
        fallback,
        n_steps,
    )
    sim = ArmSimulator(
        arm,
        joint_model=config.joint_model,
        physics_dt=config.physics_dt,
        control_dt=config.control_dt,
        contacts=person.contact_bodies(),
    )
    controller.contacts = sim.contacts
    start = time.perf_counter()
    _simulate(sim, config.q0, duration, controller)
    wall = time.perf_counter() - start
    log = controller.logged()
    metrics = [
        contact_metrics(log["t"], log["contact_force"][:, b], config.impulse_window, mass)
        for b, (_, _, mass) in enumerate(BODY_REGIONS)
    ]
    peak = max(m[0] for m in metrics)
    impulse = sum(m[1] for m in metrics)
    hic_value = max(m[2] for m in metrics)
    outcome = monitor.outcome or monitor.failure or ("reached" if monitor.reached else "timeout")
    if peak > 0 or (log["distance"].size and log["distance"].min() < 0):
        outcome = "collided"
    start_fault = first_fault_start(faults)
    first_alarm = _first_alarm_after(log["t"], log["degraded"], start_fault)
    detection = (
        first_alarm - start_fault
        if start_fault is not None and not math.isnan(first_alarm)
        else math.nan
    )
    return ClosedLoopResult(
        method=method,
        law=law,
        fault=fault,
        fallback_enabled=fallback,
        intrusion=intrusion,
        outcome=outcome,
        q_target=np.asarray(config.q_target, dtype=float),
        reached_at=monitor.reached_at,
        min_distance=float(log["distance"].min()) if log["distance"].size else math.inf,
        peak_force=peak,
        impulse=impulse,
        hic=hic_value,
        detection_delay=detection,
        wall_time=wall,
        frames=pipeline.captures,
        grid=grid,
        failure=monitor.failure,
        failure_at=monitor.failure_at,
        occupied_snapshots=controller.snapshots,
        timing=dict(
            controller.seconds,
            render=pipeline.render_seconds,
            c_obstacle=pipeline.map_seconds,
            wall=wall,
        ),
        **log,
    )


def _first_alarm_after(t: np.ndarray, degraded: np.ndarray, start: float | None) -> float:
    if start is None:
        return math.nan
    idx = np.flatnonzero(degraded & (t >= start))
    return float(t[idx[0]]) if idx.size else math.nan


def default_intrusion(speed: float = 0.2) -> Intrusion:
    """A hand reaching from the front into the middle of the arm's path (Fig. 12's situation)."""
    return Intrusion(
        start=(0.85, 0.05, 0.55),
        target=(0.52, 0.0, 0.36),
        speed=speed,
        t_arrive=1.0,
        hold=1.5,
    )


@dataclass(frozen=True)
class TrialSpec:
    """One campaign work item: plain data, picklable."""

    config: ClosedLoopConfig
    intrusion: Intrusion
    method: str
    law: str
    fault: str
    fallback: bool
    seed: int
    index: int = 0
    fault_start: float = 0.3


def run_trial_spec(spec: TrialSpec):
    """Run one :class:`TrialSpec` into a :class:`~safe_brachistochrone.experiments.campaign.TrialSummary`."""
    result = run_closed_loop(
        spec.config,
        spec.intrusion,
        spec.method,
        spec.law,
        spec.fault,
        spec.fallback,
        spec.seed,
        spec.fault_start,
    )
    return result.summary(spec.index)
