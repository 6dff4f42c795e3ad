"""The closed loop's 1 kHz control step (paper, Sec. III-IV and VI-C), and what it logs.

:class:`ClosedLoopController` is called by the simulator every
``control_dt`` with ``(t, q, qdot)`` and returns the command ``(tau, sigma)``
(the steps are listed in :mod:`safe_brachistochrone.closed_loop.run`). Its
parts come in one frozen :class:`ControllerParts`; each step's torques and
stiffness are a frozen :class:`StepCommand`, written into a
:class:`ControlLog` (one row per control step, one column per joint).
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from cforce.checks import all_finite
from safe_brachistochrone.closed_loop.config import ClosedLoopConfig, ForceMetric
from safe_brachistochrone.closed_loop.faults import PerceptionWatchdog
from safe_brachistochrone.closed_loop.ground_truth import TrueDistance
from safe_brachistochrone.closed_loop.intrusion import PERSON_CONTACT_PARTS, contact_parameters
from safe_brachistochrone.closed_loop.outcome import OutcomeMonitor
from safe_brachistochrone.closed_loop.perception import DepthPipeline
from safe_brachistochrone.closed_loop.person_track import PersonTrack
from safe_brachistochrone.control.filter_activity import FilterStage
from safe_brachistochrone.control.law_step import JointStiffness
from safe_brachistochrone.errors import NonFiniteStateError
from safe_brachistochrone.hardware.arm import Arm
from safe_brachistochrone.sim.contact import ContactBody
from safe_brachistochrone.sim.simulator import Command

#: Most C-obstacle snapshots a run keeps (packed bits, for the figures).
MAX_SNAPSHOTS = 400


class PersonMotion:
    """The person's capsules with their placements memoised by time.

    The simulator asks for each capsule's placement separately, and for
    ``t +- h`` to get the body's velocity at a contact; :meth:`primitives`
    computes the three placements once per distinct time. With a ``track``
    (:class:`~safe_brachistochrone.closed_loop.person_track.PersonTrack`, the
    placements of every control tick computed at once) a tick's placements
    are read from it, and only the times off the ticks ask ``human``.
    """

    def __init__(self, human, track: PersonTrack | None = None) -> None:
        self.human = human
        self.track = track
        self._shapes = [shape for shape, _ in human.primitives(0.0)]
        self._cache: dict[float, list] = {}

    def primitives(self, t: float = 0.0) -> list:
        """The person's ``(coal shape, world SE3)`` pairs at time ``t`` (s)."""
        hit = self._cache.get(t)
        if hit is None:
            if len(self._cache) > 8:
                self._cache.clear()
            k = None if self.track is None else self.track.tick(t)
            if k is None:
                hit = self.human.primitives(t)
            else:
                hit = list(zip(self._shapes, self.track.placements(k), strict=True))
            self._cache[t] = hit
        return hit

    def placement(self, k: int):
        """A callable ``t -> SE3`` of capsule ``k`` (for :class:`ContactBody`)."""
        return lambda t: self.primitives(t)[k][1]

    def contact_bodies(self) -> tuple[ContactBody, ...]:
        """One :class:`~safe_brachistochrone.sim.contact.ContactBody` per capsule (ISO/TS 15066)."""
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


@dataclass(frozen=True)
class ControllerParts:
    """What a :class:`ClosedLoopController` is made of.

    Attributes:
        config: the run's configuration.
        arm: the :class:`~safe_brachistochrone.hardware.arm.Arm`.
        pipeline: the vision pipeline (camera frames to C-obstacles).
        force: the C-force (a ``cforce.forces`` object: ``observe``, ``force``).
        law: the stiffness law, asked through its hook
            (:meth:`~safe_brachistochrone.control.laws.StiffnessLaw.stiffness_at`, N m/rad).
        fallback_law: the law used while the fallback acts (the blended law).
        person: the person's capsules.
        monitor: decides the outcome.
        fallback_enabled: whether the degraded-perception fallback may act.
        n_steps: control steps of the longest run (sizes the log).
        reference: the obvious paths (the ground truth computed on its own, the arm
            cast anew for each use in a frame, the laws through NumPy, the fallback's
            held C-obstacle dilated at every step, used or not) that tests and the
            benchmark compare with.
    """

    config: ClosedLoopConfig
    arm: Arm
    pipeline: DepthPipeline
    force: object
    law: object
    fallback_law: object
    person: PersonMotion
    monitor: OutcomeMonitor
    fallback_enabled: bool
    n_steps: int
    reference: bool = False


@dataclass(frozen=True)
class StepCommand:
    """One control step's torques (N m), stiffness (N m/rad) and C-force, per joint.

    ``tau_pd`` is the Arimoto PD part (no gravity), ``tau_C`` adds gravity,
    ``tau = tau_C + tau_R`` with ``tau_R`` the torque of ``F_R``.
    """

    F_R: np.ndarray
    tau_pd: np.ndarray
    tau_C: np.ndarray
    tau: np.ndarray
    sigma: np.ndarray


class ControlLog:
    """Preallocated logs of a run: ``rows`` control steps, ``n_joints`` joints, ``n_bodies`` bodies.

    :attr:`arrays` maps each :class:`~safe_brachistochrone.closed_loop.result.ClosedLoopResult`
    log field to its array; writes past the last row overwrite the last row.
    """

    JOINT_FIELDS = ("q", "qdot", "tau_C", "F_R", "tau", "sigma")

    def __init__(self, rows: int, n_joints: int, n_bodies: int) -> None:
        self.arrays: dict[str, np.ndarray] = {"t": np.zeros(rows)}
        for name in self.JOINT_FIELDS:
            self.arrays[name] = np.zeros((rows, n_joints))
        self.arrays["distance"] = np.zeros(rows)
        self.arrays["degraded"] = np.zeros(rows, dtype=bool)
        self.arrays["fallback"] = np.zeros(rows, dtype=bool)
        self.arrays["contact_force"] = np.zeros((rows, n_bodies))
        self.k = 0

    def row(self) -> int:
        """The row the current step writes."""
        return min(self.k, self.arrays["t"].size - 1)

    def record(self, t, q, qdot, step: StepCommand, distance, degraded, fallback) -> None:
        """Write one control step and move to the next row."""
        k = self.row()
        a = self.arrays
        a["t"][k] = t
        a["q"][k] = q
        a["qdot"][k] = qdot
        a["tau_C"][k] = step.tau_C
        a["F_R"][k] = step.F_R
        a["tau"][k] = step.tau
        a["sigma"][k] = step.sigma
        a["distance"][k] = distance
        a["degraded"][k] = degraded
        a["fallback"][k] = fallback
        self.k = k + 1

    def logged(self) -> dict[str, np.ndarray]:
        """The rows written so far."""
        return {k: v[: self.k] for k, v in self.arrays.items()}


class ClosedLoopController:
    """The 1 kHz control step: ``(t, q, qdot) -> Command(tau, sigma)`` (module ``run``)."""

    def __init__(self, parts: ControllerParts) -> None:
        config = parts.config
        self.parts = parts
        self.config = config
        self.pipeline = parts.pipeline
        self.force = parts.force
        self.person = parts.person
        self.monitor = parts.monitor
        self.watchdog = PerceptionWatchdog(
            max_age=config.watchdog.max_age, min_valid_fraction=config.watchdog.min_valid_fraction
        )
        arm = parts.arm
        self.truth = TrueDistance(arm.model, arm.collision_model)
        self.q_target = np.asarray(config.task.q_target, dtype=float)
        self.q0 = np.asarray(config.task.q0, dtype=float)
        self._move_time = config.task.move_time
        self._travel = self.q_target - self.q0
        M0 = pin.crba(arm.model, arm.model.createData(), self.q0)
        self.m_ref = float(np.max(np.diag(M0)))
        self.Kp = np.asarray(config.task.Kp, dtype=float)
        self.Kd = np.asarray(config.task.Kd, dtype=float)
        self._model = arm.model
        self._data = arm.model.createData()
        self.target_cell = tuple(int(i) for i in self.pipeline.grid.index_of(self.q_target))
        n_joints = self.q0.size
        self._lower = np.tril_indices(n_joints, -1)
        self.log = ControlLog(parts.n_steps + 2, n_joints, len(PERSON_CONTACT_PARTS))
        self.contacts = None  # the simulator's ContactSet, set by run_closed_loop
        self._tau_tmp = np.zeros(n_joints)
        self._force_tmp = np.zeros((len(PERSON_CONTACT_PARTS), 3))
        self._history: deque = deque()
        self._scene_static = False
        self._degraded = False
        self.snapshots: list = []
        self.seconds = {"perception": 0.0, "force": 0.0, "law": 0.0, "truth": 0.0, "total": 0.0}
        # Between the law and the actuators: the injury bound and the torque capacity.
        self.safety = FilterStage.for_arm(arm, config.law.K_sigma, config.safety_filter)
        # The laws on Python floats (the same numbers); the reference asks the laws themselves.
        laws = (parts.law, parts.fallback_law)
        self._law, self._fallback_law = (
            law if parts.reference else JointStiffness(law) for law in laws
        )

    # ------------------------------------------------------------------ vision
    def _observe(self, occupied: np.ndarray, stamp: float) -> None:
        last = self.force.t_frame
        if last is not None and stamp <= last:
            return
        self.force.observe(occupied, stamp)
        # Is the scene static? Compare with the frame about stall_time older (Jaccard index).
        self._history.append((stamp, occupied))
        window = self.config.monitor.stall_time
        while len(self._history) > 1 and self._history[1][0] <= stamp - window:
            self._history.popleft()
        old_t, old = self._history[0]
        if stamp - old_t < window - 1.5 / self.pipeline.config.frame_rate:
            self._scene_static = False  # not enough history yet
            return
        union = np.count_nonzero(old | occupied)
        same = np.count_nonzero(old & occupied)
        self._scene_static = union == 0 or same / union >= self.config.monitor.static_jaccard

    def _receive_frames(self, t: float) -> bool:
        """Hand the frames arrived by ``t`` to the watchdog and the C-force; was one used?"""
        p = self.pipeline
        used = False
        for frame in p.arrivals(t):
            self.watchdog.receive(frame)
            verdict = self.watchdog.health(t)
            degraded = self.parts.fallback_enabled and not verdict.ok
            if degraded and "frozen" in verdict.reasons:
                continue  # a repeated image carries no news: hold the last good C-obstacle instead
            occ = p.c_obstacle(frame, degraded)
            if occ is not None:
                self._observe(occ, frame.t_capture)
                used = True
                if len(self.snapshots) < MAX_SNAPSHOTS:
                    self.snapshots.append((frame.t_capture, np.packbits(occ)))
        return used

    def _vision(self, t: float, q: np.ndarray) -> bool:
        """Run the camera pipeline up to ``t``; return whether the fallback acts."""
        p = self.pipeline
        if p.capture_due(t):
            p.capture(t, q, self.person)
        used = self._receive_frames(t)
        health = self.watchdog.health(t)
        fallback = self.parts.fallback_enabled and not health.ok
        if fallback and not used:
            due = (
                self.force.t_frame is not None and t - self.force.t_frame >= p.config.dilate_period
            )
            # The held C-obstacle (a dilation) only when it is due; the reference every step.
            held = p.held(t) if due or self.parts.reference else None
            if held is not None and due:
                self._observe(held, t)
        p.forget_captures_before(t - 1.0)
        self._degraded = not health.ok
        return fallback

    # ------------------------------------------------------------------ control
    def reference(self, t: float) -> np.ndarray:
        """The Arimoto set point at ``t`` (s), rad: :meth:`TaskConfig.reference`'s arithmetic.

        The same operations on arrays made once (the returned array is not to be changed).
        """
        T = self._move_time
        if T <= 0 or t >= T:
            return self.q_target
        s = max(t, 0.0) / T
        return self.q0 + s**3 * (10.0 - 15.0 * s + 6.0 * s * s) * self._travel

    def _c_force(self, t: float, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """``F_R`` at ``t`` (zero before the first frame); a non-finite one raises."""
        if self.force.t_frame is None:
            return np.zeros(q.size)
        F_R = self.force.force(q, qdot, t)
        if not all_finite(F_R):
            raise NonFiniteStateError(
                f"non-finite C-force at t={t} s: F_R={F_R}; no command is sent"
            )
        return F_R

    def _command(self, t, q, qdot, F_R, fallback: bool) -> StepCommand:
        """``tau = tau_C + tau_R`` and the law's stiffness (fallback: softer, slower)."""
        fb = self.config.fallback
        gravity = pin.computeGeneralizedGravity(self._model, self._data, q)
        Kp = self.Kp * (fb.gain if fallback else 1.0)
        tau_pd = Kp * (self.reference(t) - q) - self.Kd * qdot
        if fallback:
            tau_pd = tau_pd - fb.damping * qdot
        law, F_law = (
            (self._fallback_law, np.abs(F_R) + fb.F_blind) if fallback else (self._law, F_R)
        )
        sigma = law.stiffness_at(t, q, qdot, F_law, self.force.occupied)
        plan = None if fallback else self.parts.law.set_point_at(t)
        if plan is not None:  # a planning law's motion in place of the reference
            tau_pd = plan.torque(tau_pd, self.reference(t), Kp, self.Kd)
        tau_C = tau_pd + gravity
        if self.config.force.metric is ForceMetric.INERTIA:
            M = pin.crba(self._model, self._data, q)  # the upper triangle is filled
            M[self._lower] = M.T[self._lower]
            tau_R = M @ F_R / self.m_ref
        else:
            tau_R = F_R
        tau = tau_C + tau_R
        if not (all_finite(tau) and all_finite(sigma)):
            raise NonFiniteStateError(f"non-finite command at t={t} s: tau={tau}, sigma={sigma}")
        return StepCommand(F_R=F_R, tau_pd=tau_pd, tau_C=tau_C, tau=tau, sigma=sigma)

    def _ground_truth(self, t: float, q: np.ndarray, qdot: np.ndarray) -> float:
        """Coal's true distance at ``t`` (m); in contact, log the simulator's contact forces."""
        primitives = self.person.primitives(t)
        if self.contacts is None or self.parts.reference:
            distance = self.truth(q, primitives)[0]
        else:  # the simulator's broad phase asks for the same pairs at this tick
            distance = self.truth.at_tick(self.contacts, q, t, primitives)
        if distance < 0.0 and self.contacts is not None:
            # The simulator's own contact model at this tick's state: the values its
            # trajectory logs at the first physics step of the tick.
            self._tau_tmp[:] = 0.0
            self.contacts.forces(q, qdot, t, self._tau_tmp, self._force_tmp)
            self.log.arrays["contact_force"][self.log.row()] = np.linalg.norm(
                self._force_tmp, axis=1
            )
        return distance

    def __call__(self, t: float, q: np.ndarray, qdot: np.ndarray) -> Command:
        """The command at ``t`` (s) for the state ``q`` (rad), ``qdot`` (rad/s).

        Raises :class:`StopRun` once the outcome is settled and
        :class:`NonFiniteStateError` before a non-finite value reaches an actuator.
        """
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        if not (all_finite(q) and all_finite(qdot)):
            raise NonFiniteStateError(f"non-finite state at t={t} s: q={q}, qdot={qdot}")
        start = time.perf_counter()
        fallback = self._vision(t, q)
        t1 = time.perf_counter()
        F_R = self._c_force(t, q, qdot)
        t2 = time.perf_counter()
        step = self._command(t, q, qdot, F_R, fallback)
        tau, sigma = self.safety(step.tau, step.sigma, qdot)
        step = StepCommand(step.F_R, step.tau_pd, step.tau_C, tau, sigma)
        t3 = time.perf_counter()
        distance = self._ground_truth(t, q, qdot)
        t4 = time.perf_counter()
        self.log.record(t, q, qdot, step, distance, self._degraded, fallback)
        occupied = self.force.occupied
        target_occupied = bool(occupied is not None and occupied[self.target_cell])
        outcome = self.monitor.update(
            t,
            q,
            qdot,
            step.F_R,
            step.tau_pd,
            target_occupied,
            distance < 0.0,
            scene_static=self._scene_static,
        )
        spent = (t1 - start, t2 - t1, t3 - t2, t4 - t3)
        for name, seconds in zip(("perception", "force", "law", "truth"), spent, strict=True):
            self.seconds[name] += seconds
        self.seconds["total"] += time.perf_counter() - start
        if outcome is not None:
            raise StopRun(outcome.value)
        return Command(tau=step.tau, sigma=step.sigma)

    def law_figures(self) -> dict:
        """What the law counted over the run
        (:meth:`~safe_brachistochrone.control.laws.StiffnessLaw.figures`: MPC-VST's re-solves
        and fallbacks), or ``{}`` for a law that counts nothing."""
        return self.parts.law.figures() or {}

    def logged(self) -> dict[str, np.ndarray]:
        """The logs of the steps run so far (:meth:`ControlLog.logged`)."""
        return self.log.logged()
