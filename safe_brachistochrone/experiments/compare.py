"""Every stiffness law against the safe brachistochrone, on one joint under one injury bound.

The scenario (all SI units;
:class:`~safe_brachistochrone.experiments.one_joint.CompareScenario` holds every
number):

* The joint is one joint of the shipped arm: its McKibben pair as the
  optimiser's rotor-spring-link :class:`~safe_brachistochrone.hardware.vsa.VSAJoint`
  (:meth:`~safe_brachistochrone.hardware.arm.Arm.vsa_joint`), with the link inertia
  of the arm about its axis at ``q = 0`` (Pinocchio's CRBA), the pair's torque
  capacity ``|u| <= c sigma`` and its stiffness-rate bound, as the laws have them. It
  moves rest to rest from ``q0`` to ``qf``.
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
controller (:func:`~safe_brachistochrone.experiments.one_joint.simulate_law`):
a speed plan ``v_plan(q)``, the largest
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
(:func:`~safe_brachistochrone.experiments.one_joint.simulate_law` with
``vision=False``). CF-VST then stays at 100 % where
the plan is fast (the paper, Section IV: "safety is not guaranteed if the
C-Obstacle is not correctly evaluated"); the blended law falls back to V-VST.

Measured per law (:class:`~safe_brachistochrone.experiments.one_joint.LawRun`):
``T``, the time to come within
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

from dataclasses import dataclass, field, replace

import numpy as np

from cforce.progress import track
from safe_brachistochrone.control.laws import BlendedVST, StiffnessLaw
from safe_brachistochrone.errors import SolverError
from safe_brachistochrone.experiments.mpc_vst import mpc_figures
from safe_brachistochrone.experiments.one_joint import (
    CompareScenario,
    LawRun,
    OneJointSetup,
    simulate_law,
)
from safe_brachistochrone.hardware.arm import Arm
from safe_brachistochrone.hardware.vsa import VSAJoint
from safe_brachistochrone.injury.safety import LinearSafety
from safe_brachistochrone.ocp.problem import SafeBrachistochrone

__all__ = [
    "CompareScenario",
    "Comparison",
    "LawRun",
    "OneJointSetup",
    "compare_laws",
    "sigma_rms_deviation",
    "simulate_law",
    "solve_optimum",
]


@dataclass(frozen=True)
class Comparison:
    """The optimum and every law's run (:func:`compare_laws`).

    Its figure is drawn by :func:`safe_brachistochrone.plotting.compare.plot_comparison`.
    """

    scenario: CompareScenario
    joint: VSAJoint
    T_opt: float
    optimum: object
    runs: dict[str, LawRun]
    gamma_sweep: list[dict] = field(default_factory=list)
    t_opt: np.ndarray | None = None
    sigma_opt: np.ndarray | None = None
    mpc: dict | None = None

    def to_json(self) -> dict:
        """The JSON of ``safe-brachistochrone compare``.

        ``{"T_opt": ..., "laws": {NAME: {"T", "T_ratio", "max_injury_ratio",
        "sigma_rms_dev", ...}}, "optimum": ..., "gamma_sweep": [...], "scenario": ...}``.
        """
        s = self.scenario
        sol = self.optimum
        return {
            "T_opt": self.T_opt,
            "laws": {name: run.figures() for name, run in self.runs.items()}
            | ({"MPC-VST": self.mpc} if self.mpc is not None else {}),
            "optimum": {
                "T": self.T_opt,
                "max_injury_ratio": float(
                    np.max(np.asarray(sol.sigma) * np.abs(np.asarray(sol.qdot))) / s.K_sigma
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
                "K_Nm_per_s": s.K_sigma,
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
    s = setup.scenario
    sol = SafeBrachistochrone(setup.joint, LinearSafety(s.K_sigma), s.q0, s.qf, N=s.N).solve()
    # IPOPT must have converged; the re-check between nodes may then find the
    # bound exceeded by a hair: accepted up to 0.1 % of K (reported in the JSON).
    converged = sol.success or sol.status == "Solve_Succeeded"
    if (
        not converged
        or sol.violations.get("injury", 0.0) > 1e-3 * s.K_sigma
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


def _gamma_sweep(setup: OneJointSetup, laws: dict[str, StiffnessLaw], T_opt: float) -> list[dict]:
    """The blended law for ``gamma`` at 0, 25, 50 and 75 % of ``K1 / max F_R``, vision seen
    and failed: time ratio and injury ratios of each (``gamma = 0`` is V-VST)."""
    sweep = []
    base = laws["blended"]
    for fraction in (0.0, 0.25, 0.5, 0.75):
        gamma = fraction * base.K1 / setup.F_R_max
        if fraction == 0.0:  # gamma = 0 is V-VST
            law = laws["V-VST"]
        else:
            law = BlendedVST(K1=base.K1, gamma=gamma, lo=base.lo, hi=base.hi, actuators=setup.range)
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
    return sweep


def compare_laws(
    scenario: CompareScenario | None = None,
    arm: Arm | None = None,
    gamma_sweep: bool = True,
    progress: bool = False,
    mpc: bool = True,
) -> Comparison:
    """Solve the optimum and drive every law (module docstring); laws named as the JSON's keys.

    ``mpc`` also drives MPC-VST (:func:`~safe_brachistochrone.experiments.mpc_vst.mpc_figures`,
    against its own like-for-like optimum) as ``laws["MPC-VST"]``.

    ``progress`` reports the runs on standard error (:mod:`cforce.progress`).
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
        jobs = track(jobs, "laws", "run")
    runs = {name: simulate_law(setup, law, name, vision=vision) for name, law, vision in jobs}
    runs = {
        name: replace(
            run, T_ratio=run.T / T_opt, sigma_rms_dev=sigma_rms_deviation(run, t_opt, sigma_opt)
        )
        for name, run in runs.items()
    }
    return Comparison(
        scenario=scenario,
        joint=setup.joint,
        T_opt=T_opt,
        optimum=sol,
        runs=runs,
        gamma_sweep=_gamma_sweep(setup, laws, T_opt) if gamma_sweep else [],
        t_opt=t_opt,
        sigma_opt=sigma_opt,
        mpc=mpc_figures(setup) if mpc else None,
    )
