"""Every stiffness law against its own safe brachistochrone, on one joint under one injury bound.

The scenario (all SI units;
:class:`~safe_brachistochrone.experiments.one_joint.CompareScenario` holds every
number):

* The joint is one joint of the shipped arm: its McKibben pair as the
  optimiser's rotor-spring-link :class:`~safe_brachistochrone.hardware.vsa.VSAJoint`
  (:meth:`~safe_brachistochrone.hardware.arm.Arm.vsa_joint`), with the link inertia
  of the arm about its axis at ``q = 0`` (Pinocchio's CRBA), the pair's torque
  capacity ``|u| <= c sigma`` and its stiffness-rate bound. It moves rest to rest
  from ``q0`` to ``qf``.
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

The rules of the comparison:

* **Like for like.** Each law is measured against its *own* optimum
  (:mod:`~safe_brachistochrone.experiments.optima`): the safe brachistochrone of the
  same joint, start, goal, injury bound, McKibben capacity and stiffness-rate bound,
  with the stiffness held in the law's own range (MAX: fixed 100 %, MIN: fixed 68 %,
  V-VST and the blended law: 68-100 %, CF-VST: 30-100 %). The ideal actuator's
  optimum over the actuator's whole range (10-100 %, ``|u| <= c sigma_max``) is the
  common yardstick, ``T_opt_ideal``.
* **One simulator, one clock.** The law (through its cascade,
  :class:`~safe_brachistochrone.experiments.one_joint.LawController`) and each optimum
  (its torque and stiffness open loop,
  :class:`~safe_brachistochrone.experiments.optima.OpenLoopController`) run through
  :func:`~safe_brachistochrone.experiments.one_joint.simulate_controller` and are timed
  by :func:`~safe_brachistochrone.experiments.one_joint.settling_time`: the first
  instant after which ``|q - qf| <= reach_tol`` (0.01 rad) holds to the end.
* **A fair controller.** The cascade's final approach is a proximate time-optimal
  servomechanism (:mod:`~safe_brachistochrone.experiments.cascade`), so that the time
  a law loses against its optimum is its stiffness's, not a slow approach's.
* **The gap, factor by factor** (:func:`~safe_brachistochrone.experiments.optima.gap_breakdown`):
  ``T / T_opt_ideal`` = (torque capacity: the McKibben optimum over the whole range
  against the ideal one) x (stiffness floor: the law's range against the whole range)
  x (controller: the law against its own optimum).

Each law is driven "as fast as its stiffness allows": a speed plan ``v_plan(q)``, the
largest speed at which the law's stiffness (with the C-force the vision reports) keeps
``sigma v <= K`` (the blended law plans with its own, smaller allowance ``K_sigma = K1 -
gamma F_R`` of Sec. IV, so it slows down near the person it sees), the cascade's
approach and its rotor torque within the capacity ``c sigma``. The stiffness applied is
the law's ``sigma(qdot, F_R)`` at every control step (1 kHz, zero-order hold).

*The vision fails*: the camera drops out after the plan was made, so the law
sees ``F_R = 0`` while the motion follows the plan made with the vision
(:func:`~safe_brachistochrone.experiments.one_joint.simulate_law` with
``vision=False``). CF-VST then stays at 100 % where
the plan is fast (the paper, Section IV: "safety is not guaranteed if the
C-Obstacle is not correctly evaluated"); the blended law falls back to V-VST.

Measured per law (:meth:`Comparison.record`): ``T``, ``T_opt`` (its own optimum, named by
its problem), ``T_ratio = T / T_opt``, ``T_ratio_ideal = T / T_opt_ideal``, the gap's
factors, the largest injury ratio along the motion and within ``near_distance`` of the
person, and the RMS distance (N m/rad) of its stiffness from its optimum's on normalised
time ``t / T``.

What ``gamma`` buys (:func:`compare_laws`' sweep): with the vision working,
a margin below the bound near the person, paid with a slightly longer
motion; with the vision failed, the blended law is V-VST and still keeps the
bound, where CF-VST exceeds it several times.
"""

from __future__ import annotations

from dataclasses import astuple, dataclass, field, replace

import numpy as np

from cforce.progress import track
from safe_brachistochrone.control.laws import BlendedVST, StiffnessLaw
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments.mpc_vst import mpc_compare_entry
from safe_brachistochrone.experiments.one_joint import (
    CompareScenario,
    Controller,
    LawRun,
    OneJointSetup,
    law_controller,
    simulate_controller,
    simulate_law,
)
from safe_brachistochrone.experiments.optima import (
    OpenLoopController,
    OptimumProblem,
    full_range,
    gap_breakdown,
    problem_joint,
    solve_problem,
)
from safe_brachistochrone.hardware.arm import Arm
from safe_brachistochrone.hardware.vsa import VSAJoint
from safe_brachistochrone.ocp.solution import Solution

__all__ = [
    "CompareScenario",
    "Comparison",
    "LawJob",
    "LawRun",
    "OneJointSetup",
    "OptimumRun",
    "compare_laws",
    "law_jobs",
    "sigma_rms_deviation",
    "simulate_law",
    "solve_optimum",
]


@dataclass(frozen=True)
class OptimumRun:
    """An optimum (:class:`~safe_brachistochrone.experiments.optima.OptimumProblem`), its
    solution and its open-loop run through the comparison's simulator."""

    problem: OptimumProblem
    solution: Solution
    run: LawRun

    @property
    def T(self) -> float:
        """The settling time of the simulated optimum, s (the laws' clock)."""
        return self.run.T

    def figures(self, K_sigma: float) -> dict:
        """The JSON figures: ``T`` (simulated, s), the solver's ``T_solver`` and
        ``T_error_s``, the largest injury ratio of the run, the solver's report."""
        sol = self.solution
        return {
            "problem": self.problem.label,
            "T": self.T,
            "T_solver": float(sol.T),
            "T_error_s": sol.T_error_s,
            "max_injury_ratio": self.run.max_injury_ratio,
            "max_injury_ratio_solver": float(
                np.max(np.asarray(sol.sigma) * np.abs(np.asarray(sol.qdot))) / K_sigma
            ),
            "success": bool(sol.success),
            "status": sol.status,
            "violations": dict(sol.violations),
            "N": sol.N,
        }


@dataclass(frozen=True)
class LawJob:
    """One controller to compare: its name, the controller, the problem of its own optimum
    and whether it sees the C-force."""

    name: str
    controller: Controller
    problem: OptimumProblem
    vision: bool = True


_RUNS: dict[tuple, OptimumRun] = {}


def solve_optimum(setup: OneJointSetup, problem: OptimumProblem) -> OptimumRun:
    """The problem's optimum (kept, :func:`~safe_brachistochrone.experiments.optima.solve_problem`)
    and its run through the comparison's simulator (kept for the same scenario)."""
    key = (setup.scenario, problem, astuple(setup.joint))
    if key not in _RUNS:
        sol = solve_problem(setup, problem)
        joint = problem_joint(setup, problem)
        run = simulate_controller(
            setup, OpenLoopController(setup, sol, joint), f"T* ({problem.label})", joint=joint
        )
        _RUNS[key] = OptimumRun(problem, sol, run)
    return _RUNS[key]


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


@dataclass(frozen=True)
class Comparison:
    """Every law's run beside its own optimum (:func:`compare_laws`).

    Its figure is drawn by :func:`safe_brachistochrone.plotting.compare.plot_comparison`.

    Attributes:
        scenario, joint: the scenario and its joint (McKibben capacity, whole range).
        runs: each controller's run, by name.
        problems: the problem of each run's own optimum, by run name.
        optima: the optima solved and simulated, by problem label.
        ideal, capacity: the ideal actuator's and the McKibben pair's problems over the
            whole range (the gap's yardsticks).
        gamma_sweep: the blended law's ``gamma`` sweep (module docstring).
        mpc: MPC-VST's figures
            (:func:`~safe_brachistochrone.experiments.mpc_vst.mpc_compare_entry`), or ``None``.
    """

    scenario: CompareScenario
    joint: VSAJoint
    runs: dict[str, LawRun]
    problems: dict[str, OptimumProblem]
    optima: dict[str, OptimumRun]
    ideal: OptimumProblem
    capacity: OptimumProblem
    gamma_sweep: list[dict] = field(default_factory=list)
    mpc: dict | None = None

    def own(self, name: str) -> OptimumRun:
        """The own optimum of the run ``name``."""
        return self.optima[self.problems[name].label]

    @property
    def T_opt_ideal(self) -> float:
        """The ideal actuator's optimum over the whole range, simulated and timed, s."""
        return self.optima[self.ideal.label].T

    def record(self, name: str) -> dict:
        """The JSON figures of one run against its own optimum (module docstring)."""
        run, own = self.runs[name], self.own(name)
        return {
            **run.figures(),
            "T_opt": own.T,
            "T_opt_problem": own.problem.label,
            "T_opt_solver": float(own.solution.T),
            "T_opt_error_s": own.solution.T_error_s,
            "T_ratio_ideal": run.T / self.T_opt_ideal,
            "gap": gap_breakdown(
                run.T, own.T, self.optima[self.capacity.label].T, self.T_opt_ideal
            ),
        }

    def to_json(self) -> dict:
        """The JSON of ``safe-brachistochrone compare``: ``{"T_opt_ideal", "laws": {NAME:
        record}, "optima": {PROBLEM: figures}, "gamma_sweep", "scenario"}``."""
        s = self.scenario
        return {
            "T_opt_ideal": self.T_opt_ideal,
            "T_opt_ideal_problem": self.ideal.label,
            "laws": {name: self.record(name) for name in self.runs}
            | ({"MPC-VST": self.mpc} if self.mpc is not None else {}),
            "optima": {k: o.figures(s.K_sigma) for k, o in self.optima.items()},
            "gamma_sweep": self.gamma_sweep,
            "scenario": _scenario_json(s, self.joint),
        }


def _scenario_json(s: CompareScenario, joint: VSAJoint) -> dict:
    return {
        "joint": s.joint_index,
        "q0_rad": s.q0,
        "qf_rad": s.qf,
        "K_Nm_per_s": s.K_sigma,
        "goal_band_rad": s.reach_tol,
        "timing": "settling time: first instant after which |q - qf| <= goal_band_rad "
        "holds to the run's end",
        "approach": str(s.approach),
        "sigma_range_Nm_per_rad": [joint.sigma_min, joint.sigma_max],
        "sigma_rate_max_Nm_per_rad_s": joint.sigma_rate_max,
        "torque_max_Nm": joint.torque_max,
        "torque_per_stiffness_rad": joint.torque_per_stiffness,
        "link_inertia_kgm2": joint.link_inertia,
        "rotor_inertia_kgm2": joint.rotor_inertia,
        "person_c_obstacle_rad": [s.obstacle_lo, s.obstacle_hi],
        "c_force": {"K_S": s.K_S, "radius_rad": s.radius},
        "laws": {
            "V-VST and blended": "68-100 %, K1 = K / stiffness_per_pressure",
            "CF-VST": f"{s.cf_lo:.0%}-100 %, softens beyond |F_R| = {s.F_soften} N m",
            "blended gamma": f"{s.gamma_fraction} K1 / max |F_R| along the path",
        },
    }


def _own_problem(law: StiffnessLaw) -> OptimumProblem:
    return OptimumProblem(float(law.lo), float(law.hi))


def law_jobs(setup: OneJointSetup, laws: dict[str, StiffnessLaw]) -> list[LawJob]:
    """The laws with the vision, and CF-VST and the blended law (those of ``laws``) with it
    failed."""
    jobs = [LawJob(n, law_controller(setup, law), _own_problem(law)) for n, law in laws.items()]
    for name in ("CF-VST", "blended"):
        if name not in laws:
            continue
        law = laws[name]
        jobs.append(
            LawJob(f"{name} vision failed", law_controller(setup, law), _own_problem(law), False)
        )
    return jobs


def _gamma_sweep(setup: OneJointSetup, laws: dict[str, StiffnessLaw], T_own: float) -> list[dict]:
    """The blended law for ``gamma`` at 0, 25, 50 and 75 % of ``K1 / max F_R``, vision seen
    and failed: time ratio (against the blended law's own optimum) and injury ratios of each
    (``gamma = 0`` is V-VST)."""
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
                "T_ratio": seen.T / T_own,
                "max_injury_ratio": seen.max_injury_ratio,
                "max_injury_ratio_near_person": seen.max_injury_ratio_near,
                "max_injury_ratio_vision_failed": failed.max_injury_ratio,
                "max_injury_ratio_near_person_vision_failed": failed.max_injury_ratio_near,
            }
        )
    return sweep


def _mpc_record(setup: OneJointSetup, optima: dict, capacity, ideal) -> dict:
    """MPC-VST's record against its like-for-like optimum (the whole range with the
    McKibben capacity, the comparison's own, timed by the same clock)."""
    own, T_ideal = optima[capacity.label], optima[ideal.label].T
    record = mpc_compare_entry(setup, optimum=(own.T, float(own.solution.T)))
    return record | {
        "T_opt_problem": capacity.label,
        "T_opt_solver": float(own.solution.T),
        "T_opt_error_s": own.solution.T_error_s,
        "T_ratio_ideal": record["T"] / T_ideal,
        "gap": gap_breakdown(record["T"], own.T, own.T, T_ideal),
    }


def compare_laws(
    scenario: CompareScenario | None = None,
    arm: Arm | None = None,
    gamma_sweep: bool = True,
    progress: bool = False,
    extra: tuple[LawJob, ...] = (),
    only: tuple[str, ...] | None = None,
    mpc: bool = True,
) -> Comparison:
    """Drive every law and solve its own optimum (module docstring); laws named as the JSON's
    keys. ``extra`` adds controllers (each with the problem of its own optimum); ``only``
    keeps the laws (and ``extra`` controllers) so named, with their runs with the vision
    failed; ``None`` keeps all.

    ``mpc`` also drives MPC-VST
    (:func:`~safe_brachistochrone.experiments.mpc_vst.mpc_compare_entry`, against its own
    like-for-like optimum) as ``laws["MPC-VST"]``.

    ``progress`` reports the runs on standard error (:mod:`cforce.progress`).

    Raises:
        InvalidInputError: ``only`` names no law of the comparison, or leaves out the
            blended law while ``gamma_sweep`` asks for its sweep.
    """
    scenario = CompareScenario() if scenario is None else scenario
    setup = OneJointSetup(scenario, arm)
    laws = all_laws = setup.laws()
    if only is not None:
        known = [*laws, *(job.name for job in extra)]
        unknown = [name for name in only if name not in known]
        if unknown or (gamma_sweep and "blended" not in only):
            raise InvalidInputError(
                f"only={only!r}: unknown {unknown}, known {known}"
                if unknown
                else f"only={only!r} leaves out the blended law that gamma_sweep sweeps"
            )
        laws = {name: law for name, law in laws.items() if name in only}
        extra = tuple(job for job in extra if job.name in only)
    jobs = law_jobs(setup, laws) + list(extra)
    ideal, capacity = full_range(setup, ideal=True), full_range(setup, ideal=False)
    problems = {job.name: job.problem for job in jobs}
    wanted = {p.label: p for p in (ideal, capacity, *problems.values())}
    steps = list(wanted.values())
    optima = {
        p.label: solve_optimum(setup, p)
        for p in (track(steps, "optima", "solve") if progress else steps)
    }
    runs = {}
    for job in track(jobs, "laws", "run") if progress else jobs:
        run = simulate_controller(
            setup, job.controller, job.name, vision=job.vision, safety=setup.safety_stage()
        )
        own = optima[job.problem.label]
        t_opt = np.asarray(own.solution.t, dtype=float)
        sigma_opt = np.asarray(own.solution.sigma, dtype=float).reshape(-1)
        runs[job.name] = replace(
            run,
            T_ratio=run.T / own.T,
            sigma_rms_dev=sigma_rms_deviation(run, t_opt, sigma_opt),
        )
    sweep = (
        _gamma_sweep(setup, all_laws, optima[problems["blended"].label].T) if gamma_sweep else []
    )
    figures_mpc = _mpc_record(setup, optima, capacity, ideal) if mpc else None
    return Comparison(
        scenario, setup.joint, runs, problems, optima, ideal, capacity, sweep, figures_mpc
    )
