"""Each law's own optimum: the safe brachistochrone under the law's stiffness range.

An :class:`OptimumProblem` is the safe brachistochrone of the scenario's joint (same
start, goal, injury bound and stiffness-rate bound) with the stiffness held in a range
``[lo, hi]`` of 100 % and either the McKibben pair's capacity ``|u| <= c sigma`` or the
ideal actuator's ``|u| <= c sigma_max``. :func:`solve_problem` solves it on ``N / 2``
and ``N`` intervals (:meth:`~safe_brachistochrone.ocp.problem.SafeBrachistochrone.refine`,
so that each optimum carries its discretisation error estimate ``T_error_s``) and keeps
the answer for the rest of the process: a problem that two laws share (V-VST and the
blended law) or that two comparisons share is solved once. :class:`OpenLoopController`
replays a solution's torque and stiffness through the comparison's simulator
(:func:`~safe_brachistochrone.experiments.one_joint.simulate_controller`), then holds
the goal with the cascade; :func:`gap_breakdown` splits a law's time against the ideal
actuator's optimum into its three factors.
"""

from __future__ import annotations

from dataclasses import astuple, dataclass, replace

import numpy as np

from safe_brachistochrone.errors import SolverError
from safe_brachistochrone.experiments.cascade import (
    Approach,
    braking_deceleration,
    rotor_torque,
    speed_reference,
)
from safe_brachistochrone.experiments.one_joint import OneJointSetup
from safe_brachistochrone.hardware.vsa import VSAJoint
from safe_brachistochrone.injury.safety import LinearSafety
from safe_brachistochrone.ocp.problem import SafeBrachistochrone
from safe_brachistochrone.ocp.solution import Solution

_SOLVED: dict[tuple, Solution] = {}

INJURY_RECHECK = 5e-3
"""Largest relative excess of the injury bound that the re-check between the nodes may
find in an accepted optimum (measured: 0.15 % at most on the default scenario's problems;
the laws' cascade tracks its plan to about 1 %)."""


@dataclass(frozen=True)
class OptimumProblem:
    """A stiffness range ``[lo, hi]`` (fractions of 100 %) and the actuator's torque bound.

    ``ideal=False``: the McKibben capacity ``|u| <= c sigma``; ``ideal=True``: the ideal
    actuator, ``|u| <= c sigma_max`` at any stiffness.
    """

    lo: float
    hi: float
    ideal: bool = False

    @property
    def label(self) -> str:
        """The problem by name, as the JSON and the plot name its ``T*``."""
        lo, hi = 100 * self.lo, 100 * self.hi
        span = f"fixed {lo:.0f} %" if self.lo == self.hi else f"{lo:.0f}-{hi:.0f} %"
        return f"{span}, {'ideal actuator' if self.ideal else 'McKibben capacity'}"


def full_range(setup: OneJointSetup, ideal: bool) -> OptimumProblem:
    """The actuator's whole range (its softest setting to 100 %)."""
    return OptimumProblem(float(setup.range.floor_fraction[0]), 1.0, ideal)


def problem_joint(setup: OneJointSetup, problem: OptimumProblem) -> VSAJoint:
    """The scenario's joint restricted to the problem's range and torque bound."""
    j = setup.arm.vsa_joint(setup.scenario.joint_index, ideal=problem.ideal)
    top = j.sigma_max
    return replace(j, sigma_min=problem.lo * top, sigma_max=problem.hi * top)


def solve_problem(setup: OneJointSetup, problem: OptimumProblem) -> Solution:
    """The problem's optimum on ``N`` intervals with its ``T_error_s`` (kept, module docstring).

    Raises:
        SolverError: a solve failed, or the re-check finds the injury bound exceeded by
            more than :data:`INJURY_RECHECK` or a dynamics defect above 1e-3 (the message
            says which).
    """
    s = setup.scenario
    joint = problem_joint(setup, problem)
    key = (astuple(joint), s.K_sigma, s.q0, s.qf, s.N)
    if key not in _SOLVED:
        ocp = SafeBrachistochrone(joint, LinearSafety(s.K_sigma), s.q0, s.qf, N=s.N)
        sol = ocp.refine(rtol=0.01, N_max=s.N)
        if (
            sol.violations.get("injury", 0.0) > INJURY_RECHECK
            or sol.violations.get("dynamics", 0.0) > 1e-3
        ):
            raise SolverError(
                f"the optimum of {problem.label} fails its re-check: violations {sol.violations}"
            )
        _SOLVED[key] = sol
    return _SOLVED[key]


class OpenLoopController:
    """A solution's torque and stiffness, open loop; after its ``T`` the cascade holds the goal.

    Each control step applies the mean of the piecewise-constant optimal torque over the
    step and the stiffness sampled at the step's start (linear between nodes); from ``T`` on,
    the stiffness stays at its last value and the cascade's PTOS approach
    (:mod:`~safe_brachistochrone.experiments.cascade`) corrects what the replay left.
    """

    def __init__(self, setup: OneJointSetup, sol: Solution, joint: VSAJoint) -> None:
        self.setup, self.joint, self.T = setup, joint, float(sol.T)
        self.t_nodes = np.asarray(sol.t, dtype=float)
        self.sigma_nodes = np.asarray(sol.sigma, dtype=float).reshape(-1)
        u = np.asarray(sol.u, dtype=float).reshape(-1)
        self.U = np.r_[0.0, np.cumsum(u * np.diff(self.t_nodes))]  # integral of u, N m s
        self.a_hold = braking_deceleration(joint, float(self.sigma_nodes[-1]))

    def stiffness(self, t: float, x: np.ndarray, F_R: float) -> float:
        """The optimum's stiffness at ``t``, N m/rad (its last value after ``T``)."""
        return float(np.interp(min(t, self.T), self.t_nodes, self.sigma_nodes))

    def torque(self, t: float, x: np.ndarray, sigma: float) -> float:
        """The optimum's mean torque over the step, N m; the cascade's after ``T``."""
        s = self.setup.scenario
        if t < self.T:
            end = min(t + s.control_dt, self.T)
            area = np.interp(end, self.t_nodes, self.U) - np.interp(t, self.t_nodes, self.U)
            return float(area / s.control_dt)
        direction = 1.0 if s.qf >= s.q0 else -1.0
        e = direction * (s.qf - x[0])
        v = speed_reference(
            Approach.PTOS, e, np.inf, self.a_hold, s.speed_gain, s.brake_fraction, 0.0
        )
        return rotor_torque(self.joint, x, sigma, direction * v, s.speed_gain, s.rotor_bandwidth)


def gap_breakdown(T: float, T_own: float, T_capacity: float, T_ideal: float) -> dict:
    """The factors of ``T / T_ideal``: ``torque_capacity = T_capacity / T_ideal`` (the
    McKibben capacity over the whole range against the ideal actuator),
    ``stiffness_floor = T_own / T_capacity`` (the law's range against the whole range,
    both with the capacity) and ``controller = T / T_own`` (the law and its cascade
    against its own optimum); ``product`` is their product, ``T / T_ideal``. Times in s."""
    parts = {
        "torque_capacity": T_capacity / T_ideal,
        "stiffness_floor": T_own / T_capacity,
        "controller": T / T_own,
    }
    parts["product"] = parts["torque_capacity"] * parts["stiffness_floor"] * parts["controller"]
    return parts
