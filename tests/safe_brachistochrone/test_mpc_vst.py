"""MPC-VST: its injury bound, its fallbacks, and its SQP re-solve against a cold solve."""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import os
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from safe_brachistochrone.control import mpc_sqp
from safe_brachistochrone.control.mpc import FEASIBLE, MPCProblem, person_bound
from safe_brachistochrone.experiments.compare import full_range, solve_optimum
from safe_brachistochrone.experiments.mpc_vst import (
    MPCSettings,
    like_for_like_optimum,
    simulate_mpc,
    time_in_band,
)
from safe_brachistochrone.experiments.one_joint import CompareScenario, OneJointSetup
from safe_brachistochrone.hardware.arm import load_arm

# Injury ratios are sigma |qdot| / K from the simulator's state: the stiffness ceiling
# makes them 1 at most up to the rounding of one division and one product.
ROUNDING = 1e-9


@pytest.fixture(scope="module")
def arm():
    return load_arm()


def _setup(arm, qf: float, K: float) -> OneJointSetup:
    # A short, coarse run (physics at 0.5 ms): the bound is checked at every physics step.
    return OneJointSetup(CompareScenario(qf=qf, K_sigma=K, duration=0.8, physics_dt=5e-4), arm)


@pytest.mark.parametrize(("qf", "K"), [(1.1, 6.0), (1.25, 5.0)])
def test_mpc_keeps_the_injury_bound_near_the_comparison(arm, qf, K):
    """Goals and bounds around the comparison's (1.2 rad, 6 N m/s): the ratio stays <= 1
    at every physics step, and the motion ends in the goal band."""
    setup = _setup(arm, qf, K)
    run = simulate_mpc(setup, MPCSettings(N=10, deadline=1e9))
    assert run.max_injury_ratio <= 1.0 + ROUNDING
    assert np.max(run.injury) <= 1.0 + ROUNDING
    assert np.isfinite(run.T) and run.T < 0.8
    assert run.resolve_ms.size > 5


def test_the_bound_holds_within_the_step_where_the_spring_stretches_most(arm):
    """K = 9 N m/s with the controller's own horizon: in the third period the spring's
    stretching within one control step took the link 0.014 % past the bound under the
    speed estimate's cap alone; checked on the model's step, the ratio stays <= 1 (to the
    rounding)."""
    run = simulate_mpc(_setup(arm, 1.2, 9.0), MPCSettings(deadline=1e9))
    assert np.max(run.injury) <= 1.0 + ROUNDING


def test_the_ceiling_does_not_brake_the_joint_past_its_goal_band(arm):
    """K = 10 N m/s, the comparison's joint and clock: the speed estimate's cap lowered the
    stiffness while braking, the joint overshot the 0.01 rad band by 0.6 mrad and
    T / T_opt was 1.19; with the model's check it enters the band and stays (measured
    1.000; 1.05 is the goal)."""
    setup = OneJointSetup(CompareScenario(qf=1.2, K_sigma=10.0, duration=0.8), arm)
    run = simulate_mpc(setup, MPCSettings(deadline=1e9))
    assert run.T / like_for_like_optimum(setup)[0] <= 1.05
    assert np.max(run.q) - 1.2 <= setup.scenario.reach_tol
    assert type(run.ceiling_acts) is int  # compare --json writes it


def test_a_far_off_iterate_is_no_warm_start(arm):
    """K = 8 N m/s: one re-solve's iterate missed rest at the goal by 5.5 (scaled); taken
    as the next warm start it made 17 of the 18 re-solves fail. Dropped (the last accepted
    plan is the warm start instead), 2 fail (measured, no clock: the same on every run;
    one more allowed for another machine's floating point)."""
    run = simulate_mpc(_setup(arm, 1.2, 8.0), MPCSettings(deadline=1e9))
    assert run.failures <= 3 < run.resolve_ms.size
    assert np.max(run.injury) <= 1.0 + ROUNDING


def test_fallback_when_every_resolve_is_late_keeps_the_bound(arm):
    """A deadline no solve can meet: every re-solve counts as a fallback (V-VST on the last
    plan), and the bound still holds."""
    setup = _setup(arm, 1.2, 6.0)
    run = simulate_mpc(setup, MPCSettings(N=10, deadline=0.0))
    assert run.fallbacks == run.resolve_ms.size > 0
    assert run.late == run.fallbacks - run.failures
    assert run.max_injury_ratio <= 1.0 + ROUNDING


def test_person_bound_tightens_within_near_of_the_person():
    K = person_bound(np.array([0.0, 1.0, 1.175, 1.35, 1.4, 2.0]), 6.0, (1.35, 1.5), 0.35, 0.5)
    np.testing.assert_allclose(K, [6.0, 6.0, 4.5, 3.0, 3.0, 6.0])
    assert np.all(person_bound(np.array([1.4]), 6.0, None, 0.35, 0.5) == 6.0)


# The SQP re-solve against IPOPT's cold solve of the same problem from the same state: both
# stop at tolerance 1e-6 (IPOPT's tol, the SQP's step), but the cost is nearly flat in the
# stiffness where the injury bound is not active (its only pull is rho = 1e-3), so the
# first stiffness and torque are held to 1e-3 of their ranges and T to 1e-3 of itself
# (measured: below 1e-4 each).
AGREE = 1e-3


@pytest.mark.parametrize(("t0", "slower"), [(0.02, 0.0), (0.04, 0.01)])
def test_sqp_resolve_applies_the_first_controls_of_a_cold_solve(arm, t0, slower):
    """From the plan's state at ``t0`` (on it, and with link and rotor 1 % slower), the
    warm re-solve with the controller's budget of two SQP steps gives the first stiffness
    and torque of a full cold IPOPT solve from the same state, and meets the bound."""
    joint = arm.vsa_joint(0)
    st = MPCSettings()  # the controller's horizon and budget of SQP steps
    problem = MPCProblem(joint, 1.2, st.N, st.substeps, st.period, sqp_iterations=st.sqp_iterations)
    plan = problem.solve(np.zeros(4), joint.sigma_max, 0.0, 6.0)
    assert plan.success
    nodes = plan.t0 + np.linspace(0.0, plan.T, plan.N + 1)
    scale = np.array([1.0, 1.0 - slower, 1.0, 1.0 - slower])
    x = np.array([np.interp(t0, nodes, row) for row in plan.x]) * scale
    sigma = plan.controls_at(t0)[1]
    warm = problem.solve(x, sigma, t0, 6.0, warm=plan)
    cold = problem.solve(x, sigma, t0, 6.0)
    assert warm.success and cold.success
    assert warm.iterations <= 2
    assert abs(warm.T - cold.T) <= AGREE * cold.T
    assert abs(warm.sigma[0] - cold.sigma[0]) <= AGREE * joint.sigma_max
    assert abs(warm.u[0] - cold.u[0]) <= AGREE * joint.torque_max
    # the plan meets the injury bound at its nodes (K = 6 N m/s, to the solver's FEASIBLE)
    assert np.max(np.abs(warm.sigma * warm.x[1])) <= 6.0 * (1 + FEASIBLE)


class _FailingResolves(MPCProblem):
    """Every warm re-solve reports failure (a forced failure: the plan is kept, unused)."""

    def solve(self, x0, sigma0, t0=0.0, K=1.0, warm=None):
        plan = super().solve(x0, sigma0, t0, K, warm)
        return plan if warm is None else replace(plan, success=False, status="forced")


def test_forced_failures_fall_back_to_v_vst_keep_the_bound_and_are_counted(arm):
    setup = _setup(arm, 1.2, 6.0)
    st = MPCSettings(N=10, deadline=1e9)
    problem = _FailingResolves(setup.joint, 1.2, st.N, st.substeps, st.period)
    run = simulate_mpc(setup, st, problem)
    assert run.failures == run.fallbacks == run.resolve_ms.size > 0
    assert run.late == 0
    assert np.max(run.injury) <= 1.0 + ROUNDING


def test_time_in_band_is_the_entry_into_the_band_it_stays_in():
    s = CompareScenario()
    t = np.arange(6) * 0.1
    q = np.array([0.0, 1.195, 1.3, 1.199, 1.2, 1.2])
    qd = np.zeros(6)
    assert time_in_band(t, q, qd, 1.2, s) == pytest.approx(0.3)
    assert np.isnan(time_in_band(t, q[::-1], qd, 1.2, s))


@pytest.mark.slow  # about 10 s alone: the optimum's guarded solve at N = 80 and its run
def test_free_motion_is_within_5_percent_of_its_like_for_like_optimum(arm):
    """The comparison's motion (0 to 1.2 rad, K = 6 N m/s) against the optimum of the same
    joint, range, capacity, rate bound and K run through the same simulator and clock
    (``compare``'s own): T / T_opt <= 1.05, the goal. The deadline is lifted so that the
    figure does not depend on the machine's load (with it, the fallbacks of late
    re-solves are counted in ``compare``)."""
    setup = OneJointSetup(CompareScenario(), arm)
    own = solve_optimum(setup, full_range(setup, ideal=False))
    run = simulate_mpc(setup, MPCSettings(deadline=1e9))
    assert run.failures <= 2  # measured: 0-2 of 19-20 re-solves
    assert run.T / own.T <= 1.05  # measured: 1.039
    assert run.max_injury_ratio <= 1.0 + ROUNDING


def test_setting_up_and_resetting_the_qp_prints_nothing(capfd):
    """qpOASES prints its licence banner whenever a solver is set up; a reset (after
    each failed re-solve) must not print it again to standard output or error."""
    z, p = ca.SX.sym("z", 2), ca.SX.sym("p", 1)
    nlp = {"x": z, "p": p, "f": ca.sumsqr(z - p), "g": z[0] + z[1]}
    stepper = mpc_sqp.SQPStepper(nlp, [-5.0, -5.0], [5.0, 5.0], [-1.0], [1.0])
    stepper.reset()
    captured = capfd.readouterr()
    assert "qpOASES" not in captured.out + captured.err


def test_quiet_swaps_the_descriptor_one_thread_at_a_time_and_without_a_c_library(
    capfd, monkeypatch
):
    """The fd swap is serialised (threads printing at the C level at once all land in the
    sink, the process's standard output restored), and where the process cannot load its
    own C library (Windows) the flush degrades to a no-op."""

    def shout(k: int) -> int:
        os.write(1, f"quiet {k}\n".encode())
        return k

    with cf.ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda k: mpc_sqp._quiet(lambda: shout(k)), range(16)))
    assert got == list(range(16))
    captured = capfd.readouterr()
    assert "quiet" not in captured.out and captured.err.count("quiet") == 16
    mpc_sqp._c_flush.cache_clear()

    def no_library(_name):
        raise OSError("no C library")

    monkeypatch.setattr(ctypes, "CDLL", no_library)
    try:
        assert mpc_sqp._quiet(lambda: 7) == 7
    finally:
        mpc_sqp._c_flush.cache_clear()
