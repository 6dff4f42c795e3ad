"""The integrated system in closed loop: a person reaches into the arm's task (paper, Sec. VI-B/C).

One control step (every ``control_dt = 1 ms``, :class:`ClosedLoopController`):

1. **Vision** (:class:`~safe_brachistochrone.perception.DepthPipeline`): at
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

The simulator is :class:`safe_brachistochrone.simulator.ArmSimulator`.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from safe_brachistochrone.errors import InvalidInputError, NonFiniteStateError
from safe_brachistochrone.faults import PerceptionWatchdog, first_fault_start, named_fault
from safe_brachistochrone.intrusion import BODY_REGIONS, Intrusion, contact_parameters
from safe_brachistochrone.perception import DepthPipeline, PerceptionConfig, shared_atlas

LAW_NAMES = ("MAX", "MIN", "V-VST", "CF-VSTa", "CF-VSTb", "blended")
METHOD_NAMES = ("static", "cog", "md", "pd")
OUTCOMES = ("reached", "collided", "stalled_balance", "target_unreachable", "timeout")
STANDARD_GRAVITY = 9.80665


@dataclass(frozen=True)
class ClosedLoopConfig:
    """Everything a closed-loop run needs besides the intrusion (SI units; plain, picklable data).

    Task: a base-yaw sweep with the forearm pointing down in front of the arm.
    The gains are stated per joint (base yaw, shoulder pitch, elbow pitch).

    Attributes:
        arm: shipped arm name.
        joint_model: ``"mckibben"`` or ``"vsa"`` (the simulator's joint model).
        physics_dt, control_dt: integration and control steps, s.
        q0, q_target: start and target configurations, rad.
        move_time: the controller's reference moves from ``q0`` to ``q_target``
            on a minimum-jerk profile in this time, s (0: a step, as in Table I).
        Kp, Kd: Arimoto gains, N m/rad and N m s/rad.
        force_metric: ``"inertia"`` or ``"identity"``: how ``F_R`` becomes a torque (module docstring).
        K_S: static C-force gain (N m per unit of ``1/d``).
        K_velocity: gain of the velocity term of the cog and md forces (N m per rad/s).
        K_derivative: gain of the pd force's derivative term, s.
        radius: C-force cut-off radius, rad.
        K_sigma: injury allowance of V-VST and the blended law, ``sigma |qdot|``, N m/s per joint.
        gamma_F0: the blended law's allowance reaches zero at ``|F_R| = gamma_F0`` (N m).
        cf_F0: CF-VST starts softening at ``|F_R| = cf_F0`` (N m).
        F_blind: risk added to ``|F_R|`` by the fallback, N m.
        fallback_gain: scale of ``Kp`` in fallback.
        fallback_damping: damping added in fallback, N m s/rad.
        duration: longest run, s, extended to the person's withdrawal plus 0.5 s
            but not beyond ``max_duration``.
        max_duration: hard limit of a run, s.
        reach_tol, reach_speed: reached when ``|q - q_target| < reach_tol`` (rad) and ``|qdot| < reach_speed`` (rad/s).
        stall_speed, stall_error, stall_time: a stall is ``|qdot| < stall_speed`` with
            ``|q - q_target| > stall_error`` for ``stall_time`` s.
        balance_ratio: a stall is a balance when ``|F_R| >= balance_ratio |tau_PD|``.
        static_jaccard: the failure modes are declared only in a static scene: the
            C-obstacle's Jaccard index against the frame ``stall_time`` older at least this.
        stop_on_failure: stop a run when a failure mode is declared (default). With
            ``False`` the failure is recorded (``failure``, ``failure_at``) and the run
            goes on, so that a safety campaign sees the person's whole intrusion.
        progress_time, progress_min: no progress = the error fell less than ``progress_min`` rad in ``progress_time`` s.
        impulse_window: contact impulse window after first contact, s (the paper's 3 s).
        after_contact: how long a run goes on after the first contact, s.
        watchdog_max_age, watchdog_min_valid: the watchdog's thresholds (s, fraction).
        perception: the vision pipeline's configuration.
    """

    arm: str = "softarm"
    joint_model: str = "vsa"
    physics_dt: float = 5e-4
    control_dt: float = 1e-3
    q0: tuple[float, float, float] = (-0.9, -0.3, 0.9)
    q_target: tuple[float, float, float] = (0.9, -0.3, 0.9)
    move_time: float = 2.5
    Kp: tuple[float, float, float] = (6.0, 12.0, 3.0)
    Kd: tuple[float, float, float] = (2.0, 3.0, 0.6)
    force_metric: str = "inertia"
    K_S: float = 0.4
    K_velocity: float = 2.0
    K_derivative: float = 0.05
    radius: float = 0.45
    K_sigma: tuple[float, float, float] = (5.0, 8.0, 5.0)
    gamma_F0: float = 8.0
    cf_F0: float = 2.0
    F_blind: float = 6.0
    fallback_gain: float = 0.5
    fallback_damping: float = 1.0
    duration: float = 6.0
    max_duration: float = 12.0
    reach_tol: float = 0.06
    reach_speed: float = 0.15
    stall_speed: float = 0.05
    stall_error: float = 0.15
    stall_time: float = 1.0
    balance_ratio: float = 0.5
    progress_time: float = 1.5
    progress_min: float = 0.02
    static_jaccard: float = 0.8
    stop_on_failure: bool = True
    impulse_window: float = 3.0
    after_contact: float = 3.0
    watchdog_max_age: float = 0.1
    watchdog_min_valid: float = 0.9
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)

    def __post_init__(self) -> None:
        if self.force_metric not in ("inertia", "identity"):
            raise InvalidInputError(f"force_metric must be 'inertia' or 'identity', got {self.force_metric!r}")
        if self.joint_model not in ("mckibben", "vsa"):
            raise InvalidInputError(f"joint_model must be 'mckibben' or 'vsa', got {self.joint_model!r}")
        for name in ("physics_dt", "control_dt", "duration"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise InvalidInputError(f"{name} must be a positive time (s), got {v!r}")
        for name in ("q0", "q_target", "Kp", "Kd", "K_sigma"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(float(x)) for x in v):
                raise InvalidInputError(f"{name} must hold three finite numbers, got {v!r}")

    def quick(self, **changes) -> ClosedLoopConfig:
        """A smaller copy for tests and smoke runs: a 16^3 grid, runs of at most 6 s (other fields as given)."""
        perception = replace(self.perception, grid_shape=(16, 16, 16))
        changes.setdefault("max_duration", 6.0)
        return replace(self, perception=perception, **changes)


def make_law(name: str, arm, config: ClosedLoopConfig):
    """The stiffness law ``name`` (one of :data:`LAW_NAMES`) set up for ``arm``."""
    from safe_brachistochrone.laws import BlendedVST, CForceVST, MaxStiffness, MinStiffness, VelocityVST

    spp = np.array([a.stiffness_per_pressure for a in arm.actuators])
    K1 = np.asarray(config.K_sigma) / spp  # Pa rad/s: sigma |qdot| = spp K1 = K_sigma
    K2 = arm.sigma_max / spp * config.cf_F0  # Pa N m: softening from |F_R| = cf_F0 on
    floor = arm.levels["cf_vst_b_floor"]
    low = arm.levels["min"]
    if name == "MAX":
        return MaxStiffness(arm)
    if name == "MIN":
        return MinStiffness(arm, fraction=low)
    if name == "V-VST":
        return VelocityVST(K1, lo=low, hi=1.0, actuators=arm)
    if name == "CF-VSTa":
        return CForceVST(K2, lo=low, hi=1.0, actuators=arm)
    if name == "CF-VSTb":
        return CForceVST(K2, lo=floor, hi=1.0, actuators=arm)
    if name == "blended":
        return BlendedVST(K1, gamma=K1 / config.gamma_F0, lo=floor, hi=1.0, actuators=arm)
    raise InvalidInputError(f"unknown stiffness law {name!r}; known: {', '.join(LAW_NAMES)}")


def make_force(method: str, grid, config: ClosedLoopConfig):
    """The C-force ``method`` (one of :data:`METHOD_NAMES`) on ``grid``."""
    from cforce.forces import COGCForce, MDCForce, PDCForce, StaticCForce

    if method == "static":
        return StaticCForce(grid, K_S=config.K_S, radius=config.radius)
    if method == "cog":
        return COGCForce(grid, K_S=config.K_S, K=config.K_velocity, radius=config.radius)
    if method == "md":
        return MDCForce(grid, K_S=config.K_S, K=config.K_velocity, radius=config.radius)
    if method == "pd":
        return PDCForce(grid, K_S=config.K_S, K=config.K_derivative, radius=config.radius)
    raise InvalidInputError(f"unknown C-force method {method!r}; known: {', '.join(METHOD_NAMES)}")


def reference(config: ClosedLoopConfig, t: float) -> np.ndarray:
    """The controller's set point at ``t`` (s), rad: minimum jerk from ``q0`` to ``q_target`` in ``move_time``.

    ``q0 + (q_target - q0) (10 s^3 - 15 s^4 + 6 s^5)``, ``s = t / move_time``
    clipped to ``[0, 1]`` (Flash and Hogan's minimum-jerk profile).
    """
    q0 = np.asarray(config.q0, dtype=float)
    qT = np.asarray(config.q_target, dtype=float)
    T = config.move_time
    if T <= 0 or t >= T:
        return qT
    s = max(t, 0.0) / T
    return q0 + s**3 * (10.0 - 15.0 * s + 6.0 * s * s) * (qT - q0)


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
        """One :class:`safe_brachistochrone.contact.ContactBody` per capsule (ISO/TS 15066 stiffness)."""
        from safe_brachistochrone.contact import ContactBody

        shapes = [s for s, _ in self.primitives(0.0)]
        return tuple(
            ContactBody(shape=shapes[k], placement=self.placement(k), stiffness=stiff, damping=damp, name=name)
            for k, (name, stiff, damp) in enumerate(contact_parameters())
        )


class StopRun(Exception):
    """Raised by the controller once the outcome of a run is settled."""


@dataclass
class OutcomeMonitor:
    """Decides a run's outcome from the controller's view (see the module docstring)."""

    config: ClosedLoopConfig
    q_target: np.ndarray
    person_t_end: float
    reached_at: float = math.nan
    contact_at: float = math.nan
    outcome: str | None = None
    failure: str | None = None
    failure_at: float = math.nan
    _slow_since: float = math.nan
    _blocked_since: float = math.nan
    _best_error: float = math.inf
    _best_at: float = 0.0

    @property
    def reached(self) -> bool:
        """The target was reached at some time (``reached_at`` is set)."""
        return not math.isnan(self.reached_at)

    def update(
        self, t: float, q, qdot, F_R, tau_pd, target_occupied: bool, in_contact: bool, scene_static: bool = True
    ) -> str | None:
        """Feed one control step; return the settled outcome, or ``None`` while running.

        ``scene_static``: the perceived C-obstacle has not changed over the last
        ``stall_time`` (a moving person may still clear the way or come closer,
        so the failure modes are only declared in a static scene).
        """
        c = self.config
        if in_contact and math.isnan(self.contact_at):
            self.contact_at = t
        if not math.isnan(self.contact_at):
            if t >= self.contact_at + c.after_contact:
                self.outcome = "collided"
            return self.outcome
        err = float(np.linalg.norm(q - self.q_target))
        speed = float(np.linalg.norm(qdot))
        if err < self._best_error - c.progress_min:
            self._best_error, self._best_at = err, t
        if err < c.reach_tol and speed < c.reach_speed:
            if math.isnan(self.reached_at):
                self.reached_at = t
            if t >= self.person_t_end or t >= self.reached_at + 1.0 and math.isinf(self.person_t_end):
                self.outcome = "reached"
            return self.outcome
        if speed < c.stall_speed and err > c.stall_error:
            if math.isnan(self._slow_since):
                self._slow_since = t
        else:
            self._slow_since = math.nan
        if target_occupied:
            if math.isnan(self._blocked_since):
                self._blocked_since = t
        else:
            self._blocked_since = math.nan
        stalled = not math.isnan(self._slow_since) and t - self._slow_since >= c.stall_time
        no_progress = t - self._best_at >= c.progress_time and err > c.stall_error
        blocked = not math.isnan(self._blocked_since) and t - self._blocked_since >= c.stall_time
        if not scene_static:
            return None
        failure = None
        if blocked and (stalled or no_progress):
            failure = "target_unreachable"
        elif stalled and np.linalg.norm(F_R) >= c.balance_ratio * np.linalg.norm(tau_pd):
            failure = "stalled_balance"
        if failure is not None and self.failure is None:
            self.failure, self.failure_at = failure, t
        if failure is not None and c.stop_on_failure:
            self.outcome = failure
        return self.outcome


@dataclass
class ClosedLoopResult:
    """One closed-loop run, logged at every control step.

    Arrays have one row per control step: ``t`` (s), ``q``, ``qdot`` (rad,
    rad/s), ``tau_C``, ``F_R``, ``tau`` (N m), ``sigma`` (N m/rad),
    ``distance`` (Coal's true distance arm-person, m), ``degraded`` (the
    watchdog's alarm), ``fallback`` (fallback acting), ``contact_force``
    (N, magnitude of the force of each of the person's capsules, upper arm,
    forearm, hand, computed with the simulator's contact model). Scalars
    summarise: ``peak_force`` is the largest force on one capsule, ``impulse``
    the sum over capsules of the impulse over ``impulse_window`` after each
    one's first contact, ``hic`` the largest over capsules.
    """

    method: str
    law: str
    fault: str
    fallback_enabled: bool
    intrusion: Intrusion
    outcome: str
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    tau_C: np.ndarray
    F_R: np.ndarray
    tau: np.ndarray
    sigma: np.ndarray
    distance: np.ndarray
    degraded: np.ndarray
    fallback: np.ndarray
    contact_force: np.ndarray
    q_target: np.ndarray
    reached_at: float
    min_distance: float
    peak_force: float
    impulse: float
    hic: float
    detection_delay: float
    wall_time: float
    frames: int
    grid: object = None
    failure: str | None = None
    failure_at: float = math.nan
    occupied_snapshots: list = field(default_factory=list)
    timing: dict = field(default_factory=dict)

    def occupied_at(self, t: float) -> np.ndarray | None:
        """The C-obstacle (bool, grid shape) of the last frame captured at or before ``t`` (s)."""
        best = None
        for stamp, packed in self.occupied_snapshots:
            if stamp <= t + 1e-12:
                best = packed
        if best is None or self.grid is None:
            return None
        n = int(np.prod(self.grid.shape))
        return np.unpackbits(best, count=n).astype(bool).reshape(self.grid.shape)

    @property
    def collided(self) -> bool:
        """The arm touched the person (true distance below zero, or contact force)."""
        return bool(self.min_distance < 0.0 or self.peak_force > 0.0)

    @property
    def reached(self) -> bool:
        return not math.isnan(self.reached_at)

    @property
    def sim_time(self) -> float:
        return float(self.t[-1]) if self.t.size else 0.0

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.inf

    def summary(self, index: int = 0):
        """The campaign's :class:`~safe_brachistochrone.campaign.TrialSummary` of this run."""
        from safe_brachistochrone.campaign import TrialSummary

        sigma_speed = np.abs(self.sigma * self.qdot)
        return TrialSummary(
            index=index,
            method=self.method,
            law=self.law,
            fault=self.fault,
            fallback=self.fallback_enabled,
            speed=self.intrusion.speed,
            outcome=self.outcome,
            collided=self.collided,
            min_distance=self.min_distance,
            peak_force=self.peak_force,
            impulse=self.impulse,
            hic=self.hic,
            reached=self.reached,
            time_to_target=self.reached_at,
            sim_time=self.sim_time,
            wall_time=self.wall_time,
            detection_delay=self.detection_delay,
            max_sigma_speed=float(sigma_speed.max()) if sigma_speed.size else math.nan,
            failure=self.failure or "",
        )


class ClosedLoopController:
    """The 1 kHz control step of the module docstring: ``(t, q, qdot) -> Command(tau, sigma)``."""

    def __init__(self, config, arm, pipeline, force, law, fallback_law, person, monitor, fallback_enabled, n_steps):
        from safe_brachistochrone.ground_truth import TrueDistance

        self.config = config
        self.arm = arm
        self.pipeline = pipeline
        self.force = force
        self.law = law
        self.fallback_law = fallback_law
        self.person = person
        self.monitor = monitor
        self.fallback_enabled = fallback_enabled
        self.watchdog = PerceptionWatchdog(max_age=config.watchdog_max_age, min_valid_fraction=config.watchdog_min_valid)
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
            if held is not None and self.force.t_frame is not None and t - self.force.t_frame >= p.config.dilate_period:
                self._observe(held, t)
        p.forget_captures_before(t - 1.0)
        self._degraded = not health.ok
        return fallback

    # ------------------------------------------------------------------ control
    def reference(self, t: float) -> np.ndarray:
        """The Arimoto set point at ``t`` (s), :func:`reference`."""
        return reference(self.config, t)

    def __call__(self, t: float, q: np.ndarray, qdot: np.ndarray):
        from safe_brachistochrone.simulator import Command

        start = time.perf_counter()
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qdot))):
            raise NonFiniteStateError(f"non-finite state at t={t} s: q={q}, qdot={qdot}")
        fallback = self._vision(t, q)
        t1 = time.perf_counter()
        F_R = self.force.force(q, qdot, t) if self.force.t_frame is not None else np.zeros(3)
        if not np.all(np.isfinite(F_R)):
            raise NonFiniteStateError(f"non-finite C-force at t={t} s: F_R={F_R}; no command is sent")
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
            self.log["contact_force"][min(self.k, self.log["t"].size - 1)] = np.linalg.norm(self._force_tmp, axis=1)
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
            t, q, qdot, F_R, tau_pd, target_occupied, distance < 0.0, scene_static=self._scene_static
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


def contact_metrics(
    t: np.ndarray, force: np.ndarray, window: float, body_mass: float
) -> tuple[float, float, float]:
    """Peak force (N), impulse over ``window`` s after first contact (N s) and HIC of one body's contact.

    ``force`` is the magnitude of the contact force on the body, N, sampled at ``t`` (s).
    HIC (:func:`safe_brachistochrone.injury.hic`) uses the acceleration
    ``F / body_mass`` of a free body part of the region's effective mass
    (ISO/TS 15066, REFERENCE.md): the person's motion is prescribed in the
    simulation, so this is the acceleration the contact force would give the
    struck part, an estimate.
    """
    force = np.asarray(force, dtype=float)
    if force.size == 0 or not np.any(force > 0):
        return 0.0, 0.0, 0.0
    first = int(np.argmax(force > 0))
    sel = (t >= t[first]) & (t <= t[first] + window)
    if np.count_nonzero(sel) < 2:
        return float(force.max()), 0.0, 0.0
    from safe_brachistochrone.injury import hic

    impulse = float(np.trapezoid(force[sel], t[sel]))
    hic_value = float(hic(t[sel], force[sel] / body_mass / STANDARD_GRAVITY)[0])
    return float(force.max()), impulse, hic_value


def _simulate(sim, q0, duration, controller) -> str | None:
    """Run the simulator until the controller settles the outcome; return it (``None``: time limit).

    The controller logs everything the result needs (the contact forces with
    the simulator's own :class:`~safe_brachistochrone.contact.ContactSet`), so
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
        fault: sensor fault, a name of :data:`safe_brachistochrone.faults.FAULT_NAMES`.
        fallback: enable the degraded-perception fallback.
        seed: seed of the sensor noise and fault randomness.
        fault_start: when the fault starts, s.
    """
    from safe_brachistochrone.simulator import ArmSimulator

    config = config or ClosedLoopConfig()
    intrusion = intrusion or default_intrusion()
    if method not in METHOD_NAMES:
        raise InvalidInputError(f"unknown C-force method {method!r}; known: {', '.join(METHOD_NAMES)}")
    if law not in LAW_NAMES:
        raise InvalidInputError(f"unknown stiffness law {law!r}; known: {', '.join(LAW_NAMES)}")
    faults = named_fault(fault, start=fault_start)
    arm, cam, grid, atlas = shared_atlas(config.arm, config.perception)
    pipeline = DepthPipeline(arm, cam, grid, atlas, config.perception, faults, seed)
    person = PersonMotion(intrusion.human())
    monitor = OutcomeMonitor(config, np.asarray(config.q_target, dtype=float), intrusion.t_end)
    duration = min(max(config.duration, intrusion.t_end + 0.5), config.max_duration)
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
    detection = first_alarm - start_fault if start_fault is not None and not math.isnan(first_alarm) else math.nan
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
        timing=dict(controller.seconds, render=pipeline.render_seconds, c_obstacle=pipeline.map_seconds, wall=wall),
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
    """Run one :class:`TrialSpec` and return its :class:`~safe_brachistochrone.campaign.TrialSummary`."""
    result = run_closed_loop(
        spec.config, spec.intrusion, spec.method, spec.law, spec.fault, spec.fallback, spec.seed, spec.fault_start
    )
    return result.summary(spec.index)
