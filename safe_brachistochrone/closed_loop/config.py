"""The closed loop's configuration, by concern: the task, the C-force, the law, the monitor.

Everything a run needs besides the person's intrusion, as plain frozen data
(picklable, so a campaign can ship it to a worker). :class:`ClosedLoopConfig`
is made of one frozen sub-configuration per concern, each with defaults:

* :class:`TaskConfig`: the arm, its simulation steps, the move and the
  Arimoto gains (Section III, ``tau_C``);
* :class:`~safe_brachistochrone.closed_loop.perception.PerceptionConfig`: the
  depth camera and the C-space grid (Eq. 2);
* :class:`ForceConfig`: the C-force's gains and how it becomes a torque (Section III);
* :class:`LawConfig`: the stiffness laws' allowances (Section IV);
* :class:`FallbackConfig`: what the loop does while perception is degraded;
* :class:`WatchdogConfig`: when perception is declared degraded;
* :class:`MonitorConfig`: how a run's outcome is decided and its contact measured.

The C-force and the law are chosen by :class:`Method` and :class:`Law`
(string enums: ``Law("blended")``; :meth:`Law.parse` and :meth:`Method.parse`
turn a name given as text into the enum, or raise naming it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from cforce import checks
from cforce.choices import Choice
from cforce.forces.method import Method
from safe_brachistochrone.closed_loop.perception import PerceptionConfig
from safe_brachistochrone.control.filter_activity import FilterSettings
from safe_brachistochrone.control.laws import Law
from safe_brachistochrone.control.mpc_arm import MPCArmSettings
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.sim.elastic_joints import JointModel


class ForceMetric(Choice):
    """How the C-force ``F_R`` (per radian of each joint) becomes a joint torque.

    ``IDENTITY`` (the default): the paper's literal ``tau = tau_C + F_R``;
    ``INERTIA``: ``tau_R = M(q) F_R / m_ref`` (the kinetic-energy metric,
    :mod:`safe_brachistochrone.closed_loop.controller`). Over the same 50
    intrusions (seed 9001, MD and blended) both collide with the same three,
    and the inertia-weighted mapping's clearance is 0.9 mm smaller on average
    (95 % interval -2.1 to +0.4 mm):
    :mod:`safe_brachistochrone.experiments.torque_mapping`.
    """

    INERTIA = "inertia"
    IDENTITY = "identity"

    @classmethod
    def what(cls) -> str:
        return "force metric"


#: The names of the laws and C-forces, as the command line spells them.
LAW_NAMES = tuple(m.value for m in Law)
METHOD_NAMES = tuple(m.value for m in Method)


def _positive_time(owner: object, *names: str) -> None:
    for name in names:
        checks.positive(name, getattr(owner, name), "s")


def _joint_vector(name: str, v, n: int | None = None) -> None:
    try:
        ok = len(v) >= 1 and all(math.isfinite(checks.finite_number(name, x)) for x in v)
    except (TypeError, InvalidInputError):
        ok = False
    if not ok or (n is not None and len(v) != n):
        count = (
            "one finite number per joint" if n is None else f"{n} finite numbers (one per joint)"
        )
        raise InvalidInputError(f"{name} must hold {count}, got {v!r}")


@dataclass(frozen=True)
class TaskConfig:
    """The arm's task: a base-yaw sweep with the forearm pointing down in front of the arm.

    The per-joint tuples have one entry per joint (base yaw, shoulder pitch,
    elbow pitch on the shipped arm).

    Attributes:
        arm: shipped arm name.
        joint_model: the simulator's joint model (:class:`JointModel`).
        physics_dt, control_dt: integration and control steps, s.
        q0, q_target: start and target configurations, rad.
        move_time: the controller's reference moves from ``q0`` to ``q_target``
            on a minimum-jerk profile in this time, s (0: a step, as in Table I).
        Kp, Kd: Arimoto gains, N m/rad and N m s/rad.
        duration: longest run, s, extended to the person's withdrawal plus 1.5 s
            but not beyond ``max_duration``.
        max_duration: hard limit of a run, s.
    """

    arm: str = "softarm"
    joint_model: JointModel = JointModel.VSA
    physics_dt: float = 5e-4
    control_dt: float = 1e-3
    q0: tuple[float, ...] = (-0.9, -0.3, 0.9)
    q_target: tuple[float, ...] = (0.9, -0.3, 0.9)
    move_time: float = 2.5
    Kp: tuple[float, ...] = (6.0, 12.0, 3.0)
    Kd: tuple[float, ...] = (2.0, 3.0, 0.6)
    duration: float = 6.0
    max_duration: float = 12.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "joint_model", JointModel.parse(self.joint_model))
        _positive_time(self, "physics_dt", "control_dt", "duration")
        _joint_vector("q0", self.q0)
        for name in ("q_target", "Kp", "Kd"):
            _joint_vector(name, getattr(self, name), len(self.q0))

    @property
    def n_joints(self) -> int:
        """Number of joints of the task."""
        return len(self.q0)

    def reference(self, t: float) -> np.ndarray:
        """The controller's set point at ``t`` (s), rad: minimum jerk from ``q0`` to ``q_target``.

        ``q0 + (q_target - q0) (10 s^3 - 15 s^4 + 6 s^5)``, ``s = t / move_time``
        clipped to ``[0, 1]`` (Flash and Hogan's minimum-jerk profile).
        """
        q0 = np.asarray(self.q0, dtype=float)
        qT = np.asarray(self.q_target, dtype=float)
        T = self.move_time
        if T <= 0 or t >= T:
            return qT
        s = max(t, 0.0) / T
        return q0 + s**3 * (10.0 - 15.0 * s + 6.0 * s * s) * (qT - q0)


@dataclass(frozen=True)
class ForceConfig:
    """The C-force's gains (Section III, ``cforce.forces``).

    Attributes:
        metric: how ``F_R`` becomes a torque (:class:`ForceMetric`; the paper's by default).
        K_S: static C-force gain (N m per unit of ``1/d``).
        K_velocity: gain of the velocity term of the cog and md forces (N m per rad/s).
        K_derivative: gain of the pd force's derivative term, s.
        radius: C-force cut-off radius, rad.
    """

    metric: ForceMetric = ForceMetric.IDENTITY
    K_S: float = 0.4
    K_velocity: float = 2.0
    K_derivative: float = 0.05
    radius: float = 0.45

    def __post_init__(self) -> None:
        try:
            metric = ForceMetric(self.metric)
        except ValueError:
            raise InvalidInputError(
                f"force metric must be 'inertia' or 'identity', got {self.metric!r}"
            ) from None
        object.__setattr__(self, "metric", metric)


@dataclass(frozen=True)
class LawConfig:
    """The stiffness laws' allowances (Section IV, ``safe_brachistochrone.control.laws``).

    Attributes:
        K_sigma: injury allowance of V-VST and the blended law, ``sigma |qdot|``,
            N m/s, one per joint.
        gamma_F0: the blended law's allowance reaches zero at ``|F_R| = gamma_F0`` (N m).
        cf_F0: CF-VST starts softening at ``|F_R| = cf_F0`` (N m).
        mpc: MPC-VST's settings
            (:class:`~safe_brachistochrone.control.mpc_arm_settings.MPCArmSettings`).
    """

    K_sigma: tuple[float, ...] = (5.0, 8.0, 5.0)
    gamma_F0: float = 8.0
    cf_F0: float = 2.0
    mpc: MPCArmSettings = field(default_factory=MPCArmSettings)

    def __post_init__(self) -> None:
        _joint_vector("K_sigma", self.K_sigma)


@dataclass(frozen=True)
class FallbackConfig:
    """What the loop does while the watchdog declares perception degraded (module ``run``).

    Attributes:
        F_blind: risk added to ``|F_R|`` by the fallback, N m (fed to the blended law).
        gain: scale of ``Kp`` in fallback (dimensionless).
        damping: damping added in fallback, N m s/rad.
    """

    F_blind: float = 6.0
    gain: float = 0.5
    damping: float = 1.0


@dataclass(frozen=True)
class WatchdogConfig:
    """The thresholds of :class:`~safe_brachistochrone.closed_loop.faults.PerceptionWatchdog`.

    Attributes:
        max_age: largest accepted age of the newest frame's capture, s.
        min_valid_fraction: smallest accepted fraction of valid pixels.
    """

    max_age: float = 0.1
    min_valid_fraction: float = 0.9


@dataclass(frozen=True)
class MonitorConfig:
    """How :class:`~safe_brachistochrone.closed_loop.outcome.OutcomeMonitor` decides a run.

    Attributes:
        reach_tol, reach_speed: reached when ``|q - q_target| < reach_tol`` (rad) and
            ``|qdot| < reach_speed`` (rad/s).
        stall_speed, stall_error, stall_time: a stall is ``|qdot| < stall_speed`` (rad/s)
            with ``|q - q_target| > stall_error`` (rad) for ``stall_time`` s.
        balance_ratio: a stall is a balance when ``|F_R| >= balance_ratio |tau_PD|``.
        progress_time, progress_min: no progress = the error fell less than
            ``progress_min`` rad in ``progress_time`` s.
        static_jaccard: the failure modes are declared only in a static scene: the
            C-obstacle's Jaccard index against the frame ``stall_time`` older at least this.
        stop_on_failure: stop a run when a failure mode is declared (default). With
            ``False`` the failure is recorded (``failure``, ``failure_at``) and the run
            goes on, so that a safety campaign sees the person's whole intrusion.
        impulse_window: contact impulse window after first contact, s (the paper's 3 s).
        after_contact: how long a run goes on after the first contact, s.
    """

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


@dataclass(frozen=True)
class ClosedLoopConfig:
    """Everything a closed-loop run needs besides the intrusion, by concern (SI units).

    Each part has defaults, so ``ClosedLoopConfig()`` is the shipped task and
    ``ClosedLoopConfig(monitor=MonitorConfig(stop_on_failure=False))`` changes one
    concern; ``dataclasses.replace(cfg, task=replace(cfg.task, max_duration=8.0))``
    changes one field.

    Attributes:
        task: the arm, the move and the gains (:class:`TaskConfig`).
        perception: the vision pipeline (:class:`PerceptionConfig`).
        force: the C-force (:class:`ForceConfig`).
        law: the stiffness laws (:class:`LawConfig`).
        fallback: the degraded-perception fallback (:class:`FallbackConfig`).
        watchdog: the perception watchdog (:class:`WatchdogConfig`).
        monitor: the outcome and contact measures (:class:`MonitorConfig`).
        safety_filter: the safety filter between the law and the actuators,
            under the law's ``K_sigma``
            (:class:`~safe_brachistochrone.control.filter_activity.FilterSettings`;
            on by default, ``enabled=False`` for the ablation).
    """

    task: TaskConfig = field(default_factory=TaskConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    force: ForceConfig = field(default_factory=ForceConfig)
    law: LawConfig = field(default_factory=LawConfig)
    fallback: FallbackConfig = field(default_factory=FallbackConfig)
    watchdog: WatchdogConfig = field(default_factory=WatchdogConfig)
    monitor: MonitorConfig = field(default_factory=MonitorConfig)
    safety_filter: FilterSettings = field(default_factory=FilterSettings)

    def __post_init__(self) -> None:
        _joint_vector("K_sigma", self.law.K_sigma, self.task.n_joints)

    def quick(self, max_duration: float = 6.0) -> ClosedLoopConfig:
        """A copy for tests and smoke runs: a 16^3 grid, runs of ``max_duration`` s at most."""
        return replace(
            self,
            perception=replace(self.perception, grid_shape=(16, 16, 16)),
            task=replace(self.task, max_duration=max_duration),
        )


def reference(task: TaskConfig, t: float) -> np.ndarray:
    """The controller's set point at ``t`` (s), rad: :meth:`TaskConfig.reference`."""
    return task.reference(t)
