"""Every stiffness law against the safe brachistochrone, on one joint under one injury bound.

The scenario (all SI units; :class:`CompareScenario` holds every number):

* The joint is the shipped arm's base yaw: its McKibben pair as the
  optimiser's rotor-spring-link :class:`~safe_brachistochrone.hardware.vsa.VSAJoint`
  (``McKibbenPair.to_vsa_joint``), with the link inertia of the arm about the
  yaw axis at ``q = 0`` (Pinocchio's CRBA). It moves rest to rest from
  ``q0`` to ``qf``.
* The injury bound is the paper's linear rule ``sigma |qdot| <= K`` (Eq. 1,
  :class:`~safe_brachistochrone.injury.safety.LinearSafety`), at every instant: an
  unforeseen impact may come at any time. The *injury ratio* is
  ``sigma |qdot| / K``; at most 1 is safe.
* A person stands just past the goal, seen by the vision system as a
  C-obstacle interval ``[obstacle_lo, obstacle_hi]`` of the joint; the
  static C-force :class:`cforce.StaticCForce` of that interval gives
  ``F_R(q)``, which grows as the arm approaches. ``F_R`` feeds the stiffness
  laws only; it is not added to the torque (the goal lies outside the
  obstacle, and the comparison is about stiffness).

Each law is driven "as fast as its stiffness allows" by one time-optimal-ish
controller (:func:`simulate_law`): a speed plan ``v_plan(q)``, the largest
speed at which the law's stiffness (with the C-force the vision reports)
keeps ``sigma v <= K`` (the blended law plans with its own, smaller
allowance ``K_sigma = K1 - gamma F_R`` of Sec. IV, so it slows down near the
person it sees); a braking curve ``sqrt(2 a_b |qf - q|)`` with the
torque capacity at the law's softest stiffness; and a cascade on the VSA: a
link-torque command ``J_l k_v (v_ref - qdot)``, realised through the spring
by a fast rotor position loop, the rotor torque clipped to the McKibben
capacity ``c sigma`` and to ``torque_max``. The stiffness applied is the law's
``sigma(qdot, F_R)`` at every control step (1 kHz, zero-order hold); the joint
is integrated with RK4 at ``physics_dt``.

*The vision fails*: the camera drops out after the plan was made, so the law
sees ``F_R = 0`` while the motion follows the plan made with the vision
(:func:`simulate_law` with ``vision=False``). CF-VST then stays at 100 % where
the plan is fast (the paper, Section IV: "safety is not guaranteed if the
C-Obstacle is not correctly evaluated"); the blended law falls back to V-VST.

Measured per law (:class:`LawRun`): ``T``, the time to come within
``reach_tol`` of ``qf`` at a speed below ``reach_speed``; ``T / T*``; the
largest injury ratio along the motion, and along its part within
``near_distance`` of the person; and the RMS distance (N m/rad) of its
stiffness from the optimum's ``sigma*`` on normalised time ``t / T``. The
optimum (:class:`~safe_brachistochrone.ocp.problem.SafeBrachistochrone`, IPOPT) has
the same joint, bound and rotor torque limit ``torque_max``, but not the
McKibben coupling ``|u| <= c sigma``, so every safe law's motion is feasible
for it and ``T / T* >= 1`` for the safe laws. What the laws lose is mostly
their floor: the optimum goes down to the actuator's 10 % to move fast
("fast and soft"), the laws stop at 68 % or 30 %.

What ``gamma`` buys (:func:`compare_laws`' sweep): with the vision working,
a margin below the bound near the person, paid with a slightly longer
motion; with the vision failed, the blended law is V-VST and still keeps the
bound, where CF-VST exceeds it several times.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from safe_brachistochrone.hardware.arm import Arm, load_arm
from safe_brachistochrone.errors import InvalidInputError, SolverError
from safe_brachistochrone.control.laws import (
    BlendedVST,
    CForceVST,
    MaxStiffness,
    MinStiffness,
    StiffnessLaw,
    StiffnessRange,
    VelocityVST,
)
from safe_brachistochrone.hardware.vsa import VSAJoint


@dataclass(frozen=True)
class CompareScenario:
    """The one-joint comparison (module docstring). Units: rad, rad/s, s, N m, N m/s.

    Attributes:
        joint_index: which joint of the arm (0 = base yaw: no gravity).
        q0, qf: start and goal, rad.
        K: the linear injury bound ``sigma |qdot| <= K``, N m/s. With the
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
    """

    joint_index: int = 0
    q0: float = 0.0
    qf: float = 1.2
    K: float = 6.0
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


@dataclass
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

    def figures(self) -> dict:
        """The JSON figures of the run."""
        return {
            "T": self.T,
            "T_ratio": self.T_ratio,
            "max_injury_ratio": self.max_injury_ratio,
            "sigma_rms_dev": self.sigma_rms_dev,
            "max_injury_ratio_near_person": self.max_injury_ratio_near,
        }


@dataclass
class Comparison:
    """The optimum and every law's run (:func:`compare_laws`)."""

    scenario: CompareScenario
    joint: VSAJoint
    T_opt: float
    optimum: object
    runs: dict[str, LawRun]
    gamma_sweep: list[dict] = field(default_factory=list)
    t_opt: np.ndarray | None = None
    sigma_opt: np.ndarray | None = None

    def to_json(self) -> dict:
        """The JSON of ``safe-brachistochrone compare``.

        ``{"T_opt": ..., "laws": {NAME: {"T", "T_ratio", "max_injury_ratio",
        "sigma_rms_dev", ...}}, "optimum": ..., "gamma_sweep": [...], "scenario": ...}``.
        """
        s = self.scenario
        sol = self.optimum
        return {
            "T_opt": self.T_opt,
            "laws": {name: run.figures() for name, run in self.runs.items()},
            "optimum": {
                "T": self.T_opt,
                "max_injury_ratio": float(
                    np.max(np.asarray(sol.sigma) * np.abs(np.asarray(sol.qdot))) / s.K
                ),
                "success": bool(sol.success),
                "status": sol.status,
                "violations": dict(sol.violations),
                "N": s.N,
            },
            "gamma_sweep": self.gamma_sweep,
            "scenario": {
                "joint": s.joint_index,
                "q0_rad": s.q0,
                "qf_rad": s.qf,
                "K_Nm_per_s": s.K,
                "sigma_range_Nm_per_rad": [self.joint.sigma_min, self.joint.sigma_max],
                "torque_max_Nm": self.joint.torque_max,
                "link_inertia_kgm2": self.joint.link_inertia,
                "rotor_inertia_kgm2": self.joint.rotor_inertia,
                "person_c_obstacle_rad": [s.obstacle_lo, s.obstacle_hi],
                "c_force": {"K_S": s.K_S, "radius_rad": s.radius},
                "laws": {
                    "V-VST and blended": "68-100 %, K1 = K / stiffness_per_pressure",
                    "CF-VST": f"{s.cf_lo:.0%}-100 %, softens beyond |F_R| = {s.F_soften} N m",
                    "blended gamma": f"{s.gamma_fraction} K1 / max |F_R| along the path",
                },
            },
        }


class OneJointSetup:
    """The joint, its stiffness range, the C-force along the path and the laws of a scenario."""

    def __init__(self, scenario: CompareScenario, arm: Arm | None = None) -> None:
        from cforce.forces import StaticCForce
        from cforce.grid import CGrid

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
        if s.K <= 0:
            raise InvalidInputError(f"K must be positive (N m/s), got {s.K}")
        self.actuator = act = arm.actuators[j]
        inertia = pin.crba(arm.model, arm.model.createData(), np.zeros(arm.nq))[j, j]
        self.joint = act.to_vsa_joint(link_inertia=float(inertia))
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

    def F_R(self, q: float) -> float:
        """The vision's C-force on the joint at ``q``, N m."""
        return float(self.cforce.force(np.array([q]))[0])

    def laws(self) -> dict[str, StiffnessLaw]:
        """The five laws of the comparison, tuned to the scenario's bound (module docstring)."""
        s, rng = self.scenario, self.range
        kp = rng.stiffness_per_pressure[0]
        K1 = s.K / kp  # V-VST meets sigma |qdot| = K exactly while unsaturated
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
        v_top = s.K / self.joint.sigma_min
        speeds = np.linspace(0.0, v_top, int(v_top / 1e-3) + 1)
        out = np.empty(len(q))
        for i, qi in enumerate(q):
            F = self.F_R(qi) if vision else 0.0
            allowed = s.K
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


def simulate_law(setup: OneJointSetup, law: StiffnessLaw, name: str, vision: bool = True) -> LawRun:
    """Drive ``law`` on the scenario's joint as fast as its stiffness allows (module docstring).

    ``vision=False``: the plan is made with the vision's C-force, but during
    the motion the law sees ``F_R = 0``.
    """
    s, joint = setup.scenario, setup.joint
    direction = 1.0 if s.qf >= s.q0 else -1.0
    grid_q = np.linspace(min(s.q0, s.qf), max(s.q0, s.qf), 241)
    plan = setup.speed_plan(law, grid_q, vision=True)
    c = setup.capacity_per_sigma
    a_brake = 0.8 * min(joint.torque_max, c * float(law.sigma_lo[0])) / joint.total_inertia
    wb = s.rotor_bandwidth
    steps = int(round(s.duration / s.control_dt))
    sub = max(1, int(round(s.control_dt / s.physics_dt)))
    h = s.control_dt / sub
    x = np.array([s.q0, 0.0, s.q0, 0.0])
    log = np.zeros((steps + 1, 7))
    for k in range(steps + 1):
        q, qd, th, thd = x
        F = setup.F_R(q) if vision else 0.0
        sigma = float(law.stiffness(np.array([qd]), np.array([F]))[0])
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
        tau_link = joint.link_inertia * s.speed_gain * (v_ref - qd)
        limit = min(joint.torque_max, c * sigma)
        tau_link = float(np.clip(tau_link, -limit, limit))
        theta_ref = q + tau_link / sigma
        u = joint.rotor_inertia * (wb * wb * (theta_ref - th) + 2 * wb * (qd - thd)) + sigma * (
            th - q
        )
        u = float(np.clip(u, -limit, limit))
        log[k] = (k * s.control_dt, q, qd, sigma, u, F, th)
        if k == steps:
            break
        for _ in range(sub):
            k1 = _vsa_rhs(x, u, sigma, joint)
            k2 = _vsa_rhs(x + 0.5 * h * k1, u, sigma, joint)
            k3 = _vsa_rhs(x + 0.5 * h * k2, u, sigma, joint)
            k4 = _vsa_rhs(x + h * k3, u, sigma, joint)
            x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(x)):
            raise SolverError(
                f"{name}: the simulated joint diverged at t = {k * s.control_dt:.3f} s"
            )
    t, q, qd, sigma, u, F = (log[:, i] for i in range(6))
    reached = (np.abs(q - s.qf) <= s.reach_tol) & (np.abs(qd) <= s.reach_speed)
    T = float(t[np.argmax(reached)]) if reached.any() else float("nan")
    upto = t <= (T if np.isfinite(T) else t[-1])
    injury = sigma * np.abs(qd) / s.K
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
    )


def sigma_rms_deviation(
    run: LawRun, t_opt: np.ndarray, sigma_opt: np.ndarray, samples: int = 201
) -> float:
    """RMS of ``sigma_law(s T) - sigma*(s T*)`` over normalised time ``s`` in [0, 1], N m/rad."""
    if not np.isfinite(run.T) or run.T <= 0:
        return float("nan")
    grid = np.linspace(0.0, 1.0, samples)
    law = np.interp(grid * run.T, run.t, run.sigma)
    opt = np.interp(grid * t_opt[-1], t_opt, sigma_opt)
    return float(np.sqrt(np.mean((law - opt) ** 2)))


def solve_optimum(setup: OneJointSetup):
    """The safe brachistochrone of the scenario: ``(T*, t, sigma*(t), solution)``."""
    from safe_brachistochrone.ocp.problem import SafeBrachistochrone
    from safe_brachistochrone.injury.safety import LinearSafety

    s = setup.scenario
    sol = SafeBrachistochrone(setup.joint, LinearSafety(s.K), s.q0, s.qf, N=s.N).solve()
    # IPOPT must have converged; the re-check between nodes may then find the
    # bound exceeded by a hair: accepted up to 0.1 % of K (reported in the JSON).
    converged = sol.success or sol.status == "Solve_Succeeded"
    if (
        not converged
        or sol.violations.get("injury", 0.0) > 1e-3 * s.K
        or sol.violations.get("dynamics", 0.0) > 1e-3
    ):
        raise SolverError(
            f"the safe brachistochrone did not converge: status {sol.status!r}, violations "
            f"{sol.violations}"
        )
    t = np.asarray(sol.t, dtype=float)
    sigma = np.asarray(sol.sigma, dtype=float).reshape(-1)
    if sigma.shape[0] == t.shape[0] - 1:  # piecewise-constant control: hold the last value
        sigma = np.r_[sigma, sigma[-1]]
    return float(sol.T), t, sigma, sol


def compare_laws(
    scenario: CompareScenario | None = None,
    arm: Arm | None = None,
    gamma_sweep: bool = True,
    progress: bool = False,
) -> Comparison:
    """Solve the optimum and drive every law (module docstring); laws named as the JSON's keys.

    ``progress`` shows a tqdm bar over the runs (on stderr).
    """
    scenario = CompareScenario() if scenario is None else scenario
    setup = OneJointSetup(scenario, arm)
    T_opt, t_opt, sigma_opt, sol = solve_optimum(setup)
    laws = setup.laws()
    jobs = [(name, law, True) for name, law in laws.items()]
    jobs += [
        ("CF-VST vision failed", laws["CF-VST"], False),
        ("blended vision failed", laws["blended"], False),
    ]
    if progress:
        from tqdm import tqdm

        jobs = tqdm(jobs, desc="laws", unit="run")
    runs = {name: simulate_law(setup, law, name, vision=vision) for name, law, vision in jobs}
    for run in runs.values():
        run.T_ratio = run.T / T_opt
        run.sigma_rms_dev = sigma_rms_deviation(run, t_opt, sigma_opt)
    sweep = []
    if gamma_sweep:
        base = laws["blended"]
        for fraction in (0.0, 0.25, 0.5, 0.75):
            gamma = fraction * base.K1 / setup.F_R_max
            if fraction == 0.0:  # gamma = 0 is V-VST
                law = laws["V-VST"]
            else:
                law = BlendedVST(
                    K1=base.K1, gamma=gamma, lo=base.lo, hi=base.hi, actuators=setup.range
                )
            seen = simulate_law(setup, law, "blended")
            failed = simulate_law(setup, law, "blended vision failed", vision=False)
            sweep.append(
                {
                    "gamma": float(gamma[0]),
                    "gamma_fraction": fraction,
                    "T": seen.T,
                    "T_ratio": seen.T / T_opt,
                    "max_injury_ratio": seen.max_injury_ratio,
                    "max_injury_ratio_near_person": seen.max_injury_ratio_near,
                    "max_injury_ratio_vision_failed": failed.max_injury_ratio,
                    "max_injury_ratio_near_person_vision_failed": failed.max_injury_ratio_near,
                }
            )
    return Comparison(
        scenario=scenario,
        joint=setup.joint,
        T_opt=T_opt,
        optimum=sol,
        runs=runs,
        gamma_sweep=sweep,
        t_opt=t_opt,
        sigma_opt=sigma_opt,
    )


def plot_comparison(comparison: Comparison, directory) -> list:
    """Save stiffness, speed and injury ratio of every law beside the optimum, in ``directory``.

    Time is normalised by each motion's own duration (``t / T``). Returns the paths written.
    """
    import matplotlib

    matplotlib.use("Agg")
    from pathlib import Path

    import matplotlib.pyplot as plt

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    K = comparison.scenario.K
    sol = comparison.optimum
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    s_opt = comparison.t_opt / comparison.T_opt
    axes[0].plot(
        s_opt, comparison.sigma_opt, "k", lw=2, label=f"optimum (T* = {comparison.T_opt:.3f} s)"
    )
    axes[1].plot(s_opt, np.asarray(sol.qdot), "k", lw=2)
    axes[2].plot(s_opt, comparison.sigma_opt * np.abs(np.asarray(sol.qdot)) / K, "k", lw=2)
    for name, run in comparison.runs.items():
        T = run.T if np.isfinite(run.T) else run.t[-1]
        keep = run.t <= T
        s = run.t[keep] / T
        style = "--" if "failed" in name else "-"
        axes[0].plot(s, run.sigma[keep], style, label=f"{name} (T/T* = {run.T_ratio:.2f})")
        axes[1].plot(s, run.qdot[keep], style)
        axes[2].plot(s, run.sigma[keep] * np.abs(run.qdot[keep]) / K, style)
    axes[2].axhline(1.0, color="r", lw=0.8)
    axes[0].set_ylabel("stiffness (N m/rad)")
    axes[1].set_ylabel("speed (rad/s)")
    axes[2].set_ylabel("injury ratio sigma|qdot|/K")
    axes[2].set_xlabel("normalised time t / T")
    axes[0].set_title(
        "Stiffness laws against the safe brachistochrone (one joint, linear injury bound)"
    )
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    path = directory / "compare_laws.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return [path]
