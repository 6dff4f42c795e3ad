"""The closed loop's configuration: the task, the gains, the laws and C-forces by name.

Everything a run needs besides the person's intrusion, as plain frozen data
(picklable, so a campaign can ship it to a worker), and the factories that
turn names into the stiffness law (Section IV) and the C-force (Section III).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.closed_loop.perception import PerceptionConfig

LAW_NAMES = ("MAX", "MIN", "V-VST", "CF-VSTa", "CF-VSTb", "blended")
METHOD_NAMES = ("static", "cog", "md", "pd")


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
        force_metric: ``"inertia"`` or ``"identity"``: how ``F_R`` becomes a torque
            (module docstring).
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
        duration: longest run, s, extended to the person's withdrawal plus 1.5 s
            but not beyond ``max_duration``.
        max_duration: hard limit of a run, s.
        reach_tol, reach_speed: reached when ``|q - q_target| < reach_tol`` (rad) and
            ``|qdot| < reach_speed`` (rad/s).
        stall_speed, stall_error, stall_time: a stall is ``|qdot| < stall_speed`` with
            ``|q - q_target| > stall_error`` for ``stall_time`` s.
        balance_ratio: a stall is a balance when ``|F_R| >= balance_ratio |tau_PD|``.
        static_jaccard: the failure modes are declared only in a static scene: the
            C-obstacle's Jaccard index against the frame ``stall_time`` older at least this.
        stop_on_failure: stop a run when a failure mode is declared (default). With
            ``False`` the failure is recorded (``failure``, ``failure_at``) and the run
            goes on, so that a safety campaign sees the person's whole intrusion.
        progress_time, progress_min: no progress = the error fell less than
            ``progress_min`` rad in ``progress_time`` s.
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
            raise InvalidInputError(
                f"force_metric must be 'inertia' or 'identity', got {self.force_metric!r}"
            )
        if self.joint_model not in ("mckibben", "vsa"):
            raise InvalidInputError(
                f"joint_model must be 'mckibben' or 'vsa', got {self.joint_model!r}"
            )
        for name in ("physics_dt", "control_dt", "duration"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise InvalidInputError(f"{name} must be a positive time (s), got {v!r}")
        for name in ("q0", "q_target", "Kp", "Kd", "K_sigma"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(float(x)) for x in v):
                raise InvalidInputError(f"{name} must hold three finite numbers, got {v!r}")

    def quick(self, **changes) -> ClosedLoopConfig:
        """A smaller copy for tests and smoke runs: a 16^3 grid, runs of at most 6 s.

        Other fields as given in ``changes``.
        """
        perception = replace(self.perception, grid_shape=(16, 16, 16))
        changes.setdefault("max_duration", 6.0)
        return replace(self, perception=perception, **changes)


def make_law(name: str, arm, config: ClosedLoopConfig):
    """The stiffness law ``name`` (one of :data:`LAW_NAMES`) set up for ``arm``."""
    from safe_brachistochrone.control.laws import (
        BlendedVST,
        CForceVST,
        MaxStiffness,
        MinStiffness,
        VelocityVST,
    )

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
        return VelocityVST(arm, K1=K1, lo=low, hi=1.0)
    if name == "CF-VSTa":
        return CForceVST(arm, K2=K2, lo=low, hi=1.0)
    if name == "CF-VSTb":
        return CForceVST(arm, K2=K2, lo=floor, hi=1.0)
    if name == "blended":
        return BlendedVST(arm, K1=K1, gamma=K1 / config.gamma_F0, lo=floor, hi=1.0)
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
    """The controller's set point at ``t`` (s), rad: minimum jerk from ``q0`` to ``q_target``.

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
