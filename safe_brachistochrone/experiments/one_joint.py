"""The one-joint scenario of the law comparison, and the cascade that drives a law on it.

:class:`CompareScenario` holds every number (SI units); :class:`OneJointSetup` builds the
joint (the shipped arm's base yaw as a rotor-spring-link VSA), the person's static C-force
and the five laws; :func:`simulate_law` drives one law as fast as its stiffness allows
under the injury bound. :mod:`safe_brachistochrone.experiments.compare` puts them beside
the safe brachistochrone and explains the scenario.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cforce import checks
from cforce.forces import StaticCForce
from cforce.grid import CGrid
from safe_brachistochrone.control.filter_activity import FilterSettings, FilterStage
from safe_brachistochrone.control.laws import (
    BlendedVST,
    CForceVST,
    MaxStiffness,
    MinStiffness,
    StiffnessLaw,
    StiffnessRange,
    VelocityVST,
)
from safe_brachistochrone.errors import InvalidInputError, SolverError
from safe_brachistochrone.hardware.arm import Arm, load_arm
from safe_brachistochrone.hardware.vsa import VSAJoint

MAX_STEPS = 10**8
"""Most integration steps of one law's run (``duration / physics_dt``): the default
run takes 16000; 10^8 is hours of simulation."""


@dataclass(frozen=True)
class CompareScenario:
    """The one-joint comparison (:mod:`~safe_brachistochrone.experiments.compare`'s
    docstring). Units: rad, rad/s, s, N m, N m/s.

    Attributes:
        joint_index: which joint of the arm (0 = base yaw: no gravity).
        q0, qf: start and goal, rad.
        K_sigma: the linear injury bound ``sigma |qdot| <= K_sigma``, N m/s. With the
            base yaw's 5.93 N m/rad at 100 %, 6 N m/s allows 1.0 rad/s when
            stiff and 10 rad/s at the softest (10 %).
        obstacle_lo, obstacle_hi: the person's C-obstacle interval, rad.
        K_S: gain of the static C-force, N m per unit of ``1/d`` (1/rad).
        radius: C-force cut-off radius, rad.
        cells: cells of the 1-D C-space grid over the joint's limits.
        F_soften: CF-VST stays at 100 % until ``|F_R|`` exceeds this, N m
            (sets ``K2 = F_soften sigma_max / stiffness_per_pressure``).
        near_distance: the "near the person" part of the motion: within this
            distance (rad) of the person's C-obstacle.
        gamma_fraction: the blended law's ``gamma`` takes this fraction of
            ``K1`` away at the largest ``F_R`` along the path.
        cf_lo: CF-VST's floor (0.30: variant b of Table I).
        control_dt, physics_dt: controller and integrator steps, s.
        duration: simulated time, s.
        reach_tol, reach_speed: the goal is reached within this distance (rad)
            at a speed below this (rad/s).
        N: the optimiser's number of intervals.
        safety_filter: the safety filter between each law and the joint, under
            ``K_sigma`` (:class:`~safe_brachistochrone.control.filter_activity.FilterSettings`:
            on by default; ``enabled=False`` for the ablation).

    Raises:
        InvalidInputError: a field out of its range (named), or ``duration /
            physics_dt`` above :data:`MAX_STEPS`.
    """

    joint_index: int = 0
    q0: float = 0.0
    qf: float = 1.2
    K_sigma: float = 6.0
    obstacle_lo: float = 1.35
    obstacle_hi: float = 1.5
    K_S: float = 0.5
    radius: float = 1.0
    cells: int = 120
    F_soften: float = 0.3
    gamma_fraction: float = 0.5
    near_distance: float = 0.35
    cf_lo: float = 0.30
    control_dt: float = 1e-3
    physics_dt: float = 2.5e-4
    duration: float = 4.0
    reach_tol: float = 0.01
    reach_speed: float = 0.05
    N: int = 60
    speed_gain: float = 25.0
    rotor_bandwidth: float = 150.0
    approach_gain: float = 6.0
    safety_filter: FilterSettings = field(default_factory=FilterSettings)

    def __post_init__(self) -> None:
        """Every field in its range, named when not; the run's length checked before it starts."""
        for name in (
            "K_sigma", "K_S", "radius", "F_soften", "near_distance", "control_dt", "physics_dt",
            "duration", "reach_tol", "reach_speed", "speed_gain", "rotor_bandwidth",
            "approach_gain",
        ):  # fmt: skip
            checks.positive(name, getattr(self, name))
        for name in ("q0", "qf", "obstacle_lo", "obstacle_hi"):
            checks.finite_number(name, getattr(self, name), "rad")
        for name, low, high in (("gamma_fraction", 0.0, 1.0), ("cf_lo", 0.0, 1.0)):
            value = getattr(self, name)
            if not low <= value <= high:
                raise InvalidInputError(
                    f"{name} must lie in [{low}, {high}], got {value!r}", name=name, value=value
                )
        checks.positive_int("cells", self.cells, limit=checks.MAX_ELEMENTS)
        checks.positive_int("N", self.N)
        if isinstance(self.joint_index, bool) or not isinstance(self.joint_index, int):
            raise InvalidInputError(f"joint_index must be an integer, got {self.joint_index!r}")
        if not self.obstacle_lo < self.obstacle_hi:
            raise InvalidInputError(
                f"need obstacle_lo < obstacle_hi, got {self.obstacle_lo} and {self.obstacle_hi} rad"
            )
        if self.physics_dt > self.control_dt or self.duration < self.control_dt:
            raise InvalidInputError(
                f"need physics_dt <= control_dt <= duration, got {self.physics_dt}, "
                f"{self.control_dt} and {self.duration} s",
                name="physics_dt" if self.physics_dt > self.control_dt else "duration",
            )
        checks.at_most(
            "duration / physics_dt",
            self.duration / self.physics_dt,
            MAX_STEPS,
            f"integration steps: duration = {self.duration} s, physics_dt = {self.physics_dt} s",
        )


@dataclass(frozen=True)
class LawRun:
    """One law's closed-loop motion and its figures against the optimum."""

    name: str
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    sigma: np.ndarray
    u: np.ndarray
    F_R: np.ndarray
    T: float
    max_injury_ratio: float
    max_injury_ratio_near: float
    T_ratio: float = float("nan")
    sigma_rms_dev: float = float("nan")
    filter_activity: dict = field(default_factory=dict)

    def figures(self) -> dict:
        """The JSON figures of the run."""
        return {
            "T": self.T,
            "T_ratio": self.T_ratio,
            "max_injury_ratio": self.max_injury_ratio,
            "sigma_rms_dev": self.sigma_rms_dev,
            "max_injury_ratio_near_person": self.max_injury_ratio_near,
            "safety_filter": self.filter_activity,
        }


class OneJointSetup:
    """The joint, its stiffness range, the C-force along the path and the laws of a scenario."""

    def __init__(self, scenario: CompareScenario, arm: Arm | None = None) -> None:
        self.scenario = s = scenario
        self.arm = arm = load_arm() if arm is None else arm
        j = s.joint_index
        if not 0 <= j < arm.nq:
            raise InvalidInputError(f"joint_index must be in [0, {arm.nq}), got {j}")
        lower, upper = arm.model.lowerPositionLimit[j], arm.model.upperPositionLimit[j]
        for name in ("q0", "qf", "obstacle_lo", "obstacle_hi"):
            if not lower <= getattr(s, name) <= upper:
                raise InvalidInputError(
                    f"{name}={getattr(s, name)} rad is outside joint {j}'s limits [{lower}, "
                    f"{upper}]"
                )
        if s.K_sigma <= 0:
            raise InvalidInputError(f"K_sigma must be positive (N m/s), got {s.K_sigma}")
        self.actuator = act = arm.actuators[j]
        self.joint = arm.vsa_joint(j)
        self.capacity_per_sigma = act.torque_per_stiffness
        self.range = StiffnessRange.from_actuators([act])
        grid = CGrid([lower], [upper], [s.cells])
        occupied = (grid.axes[0] >= s.obstacle_lo) & (grid.axes[0] <= s.obstacle_hi)
        self.cforce = StaticCForce(grid, K_S=s.K_S, radius=s.radius)
        self.cforce.observe(occupied, 0.0)
        path = np.linspace(s.q0, s.qf, 200)
        self.F_R_max = float(max(abs(self.F_R(q)) for q in path))
        if self.F_R_max <= 0:
            raise InvalidInputError(
                "the C-obstacle exerts no force along the path: move it or raise radius"
            )

    def safety_stage(self) -> FilterStage:
        """The safety filter of one run: the joint's stiffness range and capacity, ``K_sigma``."""
        s, joint = self.scenario, self.joint
        if not s.safety_filter.enabled:
            return FilterStage(None)
        filt = s.safety_filter.make_filter(
            [joint.sigma_min], [joint.sigma_max], [self.capacity_per_sigma], s.K_sigma
        )
        return FilterStage(filt, s.safety_filter.limit_torque)

    def F_R(self, q: float) -> float:
        """The vision's C-force on the joint at ``q``, N m."""
        return float(self.cforce.force(np.array([q]))[0])

    def laws(self) -> dict[str, StiffnessLaw]:
        """The five laws of the comparison, tuned to the scenario's bound (module docstring)."""
        s, rng = self.scenario, self.range
        kp = rng.stiffness_per_pressure[0]
        K1 = s.K_sigma / kp  # V-VST meets sigma |qdot| = K exactly while unsaturated
        K2 = s.F_soften * rng.sigma_max[0] / kp
        gamma = s.gamma_fraction * K1 / self.F_R_max
        return {
            "MAX": MaxStiffness(rng),
            "MIN": MinStiffness(rng),
            "V-VST": VelocityVST(K1=K1, lo=0.68, hi=1.0, actuators=rng),
            "CF-VST": CForceVST(K2=K2, lo=s.cf_lo, hi=1.0, actuators=rng),
            "blended": BlendedVST(K1=K1, gamma=gamma, lo=0.68, hi=1.0, actuators=rng),
        }

    def speed_plan(self, law: StiffnessLaw, q: np.ndarray, vision: bool = True) -> np.ndarray:
        """``v_plan(q)``: the largest speed at which ``law`` keeps ``sigma v <= K`` (rad/s).

        The blended law plans with its own allowance ``K_sigma = K1 - gamma F_R``
        where that is smaller (the paper's time-varying ``K_sigma``, Sec. IV).

        ``sigma(v) v`` does not decrease with ``v`` for these laws, so the
        largest admissible speed is found on a fine grid of speeds (1e-3 rad/s
        apart) up to the softest range's limit ``K / sigma_min``.
        """
        s = self.scenario
        v_top = s.K_sigma / self.joint.sigma_min
        speeds = np.linspace(0.0, v_top, int(v_top / 1e-3) + 1)
        out = np.empty(len(q))
        for i, qi in enumerate(q):
            F = self.F_R(qi) if vision else 0.0
            allowed = s.K_sigma
            if isinstance(law, BlendedVST):  # the blended law's own, shrunken K_sigma (Sec. IV)
                allowed = min(allowed, float(law.injury_allowance([F])[0]))
            sigma = law.stiffness(speeds[:, None], np.full((len(speeds), 1), F))[:, 0]
            ok = sigma * speeds <= allowed * (1 + 1e-12)  # the bound holds with equality on V-VST
            out[i] = speeds[ok][-1] if ok.any() else 0.0
        return out


def _vsa_rhs(x: np.ndarray, u: float, sigma: float, joint: VSAJoint) -> np.ndarray:
    q, qd, th, thd = x
    spring = sigma * (th - q)
    return np.array(
        [
            qd,
            (spring - joint.damping * qd) / joint.link_inertia,
            thd,
            (u - spring) / joint.rotor_inertia,
        ]
    )


def _speed_reference(
    s: CompareScenario, direction: float, q: float, grid_q: np.ndarray, plan: np.ndarray,
    a_brake: float,
) -> float:  # fmt: skip
    """``v_ref`` (rad/s): the plan, the braking curve and the approach, the least of them."""
    remaining = direction * (s.qf - q)
    v_cap = float(np.interp(q, grid_q, plan))
    v_ref = direction * max(
        0.0,
        min(
            v_cap,
            np.sqrt(2 * a_brake * max(remaining, 0.0)),
            s.approach_gain * max(remaining, 0.0),
        ),
    )
    if remaining < 0:
        v_ref = direction * s.approach_gain * remaining
    return v_ref


def _rotor_torque(setup: OneJointSetup, x: np.ndarray, sigma: float, v_ref: float) -> float:
    """The cascade's rotor torque (N m): link torque through the spring by the rotor loop.

    Clipped to the McKibben capacity ``c sigma`` and to ``torque_max``.
    """
    s, joint = setup.scenario, setup.joint
    q, qd, th, thd = x
    wb = s.rotor_bandwidth
    tau_link = joint.link_inertia * s.speed_gain * (v_ref - qd)
    limit = min(joint.torque_max, setup.capacity_per_sigma * sigma)
    tau_link = float(np.clip(tau_link, -limit, limit))
    theta_ref = q + tau_link / sigma
    u = joint.rotor_inertia * (wb * wb * (theta_ref - th) + 2 * wb * (qd - thd)) + sigma * (th - q)
    return float(np.clip(u, -limit, limit))


def _rk4(x: np.ndarray, u: float, sigma: float, joint: VSAJoint, h: float, sub: int) -> np.ndarray:
    """``sub`` RK4 steps of ``h`` seconds of the joint under a held ``(u, sigma)``."""
    for _ in range(sub):
        k1 = _vsa_rhs(x, u, sigma, joint)
        k2 = _vsa_rhs(x + 0.5 * h * k1, u, sigma, joint)
        k3 = _vsa_rhs(x + 0.5 * h * k2, u, sigma, joint)
        k4 = _vsa_rhs(x + h * k3, u, sigma, joint)
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def simulate_law(setup: OneJointSetup, law: StiffnessLaw, name: str, vision: bool = True) -> LawRun:
    """Drive ``law`` on the scenario's joint as fast as its stiffness allows (module docstring).

    ``vision=False``: the plan is made with the vision's C-force, but during
    the motion the law sees ``F_R = 0``. The law's stiffness goes through the
    safety filter (:meth:`OneJointSetup.safety_stage`) and the cascade's torque
    is computed for the filtered stiffness, within its capacity ``c sigma``.
    """
    s, joint = setup.scenario, setup.joint
    direction = 1.0 if s.qf >= s.q0 else -1.0
    grid_q = np.linspace(min(s.q0, s.qf), max(s.q0, s.qf), 241)
    plan = setup.speed_plan(law, grid_q, vision=True)
    c = setup.capacity_per_sigma
    a_brake = 0.8 * min(joint.torque_max, c * float(law.sigma_lo[0])) / joint.total_inertia
    steps = int(round(s.duration / s.control_dt))
    sub = max(1, int(round(s.control_dt / s.physics_dt)))
    h = s.control_dt / sub
    x = np.array([s.q0, 0.0, s.q0, 0.0])
    log = np.zeros((steps + 1, 7))
    safety = setup.safety_stage()
    for k in range(steps + 1):
        q, qd, th, thd = x
        F = setup.F_R(q) if vision else 0.0
        sigma = float(law.stiffness(np.array([qd]), np.array([F]))[0])
        sigma = float(safety([0.0], [sigma], [qd])[1][0])
        v_ref = _speed_reference(s, direction, q, grid_q, plan, a_brake)
        u = _rotor_torque(setup, x, sigma, v_ref)
        log[k] = (k * s.control_dt, q, qd, sigma, u, F, th)
        if k == steps:
            break
        x = _rk4(x, u, sigma, joint, h, sub)
        if not np.all(np.isfinite(x)):
            raise SolverError(
                f"{name}: the simulated joint diverged at t = {k * s.control_dt:.3f} s"
            )
    return _law_run(s, name, direction, log, safety.activity.as_dict())


def _law_run(
    s: CompareScenario, name: str, direction: float, log: np.ndarray, activity: dict
) -> LawRun:
    """The :class:`LawRun` of a logged motion: its time to the goal and injury ratios."""
    t, q, qd, sigma, u, F = (log[:, i] for i in range(6))
    reached = (np.abs(q - s.qf) <= s.reach_tol) & (np.abs(qd) <= s.reach_speed)
    T = float(t[np.argmax(reached)]) if reached.any() else float("nan")
    upto = t <= (T if np.isfinite(T) else t[-1])
    injury = sigma * np.abs(qd) / s.K_sigma
    near = upto & (
        direction * (s.obstacle_lo - q) * np.sign(s.obstacle_lo - s.q0) <= s.near_distance
    )
    return LawRun(
        name=name,
        t=t,
        q=q,
        qdot=qd,
        sigma=sigma,
        u=u,
        F_R=F,
        T=T,
        max_injury_ratio=float(np.max(injury[upto])),
        max_injury_ratio_near=float(np.max(injury[near])) if near.any() else 0.0,
        filter_activity=activity,
    )
