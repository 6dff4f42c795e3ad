"""MPC-VST on the arm: in the closed loop with the person, in the campaign and the faults."""

from __future__ import annotations

import concurrent.futures as cf
from dataclasses import replace

import numpy as np
import pytest

from safe_brachistochrone.cli.campaign import methods_and_laws
from safe_brachistochrone.closed_loop import ClosedLoopConfig, default_intrusion, run_closed_loop
from safe_brachistochrone.closed_loop.factories import make_law
from safe_brachistochrone.closed_loop.intrusion import Intrusion
from safe_brachistochrone.closed_loop.outcome import Outcome
from safe_brachistochrone.control.filter_activity import FilterSettings
from safe_brachistochrone.control.laws import Law
from safe_brachistochrone.control.mpc_arm import MPCArmLaw, MPCArmSettings
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments.campaign import run_campaign, run_fault_study
from safe_brachistochrone.hardware.arm import load_arm

# sigma |qdot| <= K holds to the rounding of one division and one product: the law caps
# sigma at K / |qdot| of the very state the log records.
ROUNDING = 1e-9

# Short runs (the arm sets off, the first plans are re-solved): about 3 s of CPU each.
SHORT = ClosedLoopConfig().quick(max_duration=0.8)


def _far_person() -> Intrusion:
    """A person who stays 2 m away from the arm: the free run."""
    return Intrusion(start=(2.5, 2.0, 0.5), target=(2.4, 2.0, 0.5), speed=0.1, t_arrive=0.5)


def _check_counts(figures: dict, duration: float) -> None:
    """The base yaw is off its goal the whole run, so it is re-solved every period but
    those of at most one wait for a cold retry (``cold_retry``) and the start-up solve."""
    st = MPCArmSettings()
    assert figures["resolves"] >= round((duration - st.cold_retry) / st.period) - 1
    assert figures["late_resolves"] == 0 and figures["busy_periods"] == 0  # no clock
    assert figures["resolve_ms_median"] > 0


def _bounds(run, config) -> np.ndarray:
    """``K_j(q)`` (``MPCArmLaw.bound``) at each logged step, its frame's C-obstacle perceived."""
    law = MPCArmLaw(load_arm(), run.q[0], config.task.q_target, config.law.K_sigma, grid=run.grid)
    K = np.empty_like(run.q)
    stamps = [s for s, _ in run.occupied_snapshots] + [np.inf]
    start = np.searchsorted(run.t, stamps[0] - 1e-12)
    law.perceive(None)
    K[:start] = law.bound(run.q[:start])
    for k, stamp in enumerate(stamps[:-1]):
        rows = slice(start, np.searchsorted(run.t, stamps[k + 1] - 1e-12))
        law.perceive(run.occupied_at(stamp))
        K[rows] = law.bound(run.q[rows])
        start = rows.stop
    return K


def _check_bound(run, config) -> None:
    """``sigma |qdot| <= K_j(q)`` (the tightened bound) at every step, but at the counted
    steps where the softest stiffness lifted sigma above it (``floor_violations``)."""
    over = np.abs(run.sigma * run.qdot) > _bounds(run, config) * (1 + ROUNDING)
    floor = load_arm().levels["min"] * np.asarray(load_arm().sigma_max)
    assert np.all(np.isclose(run.sigma[over], np.broadcast_to(floor, over.shape)[over]))
    assert np.count_nonzero(over) <= run.mpc["floor_violations"]


def test_mpc_vst_alone_keeps_the_injury_bound_at_every_step_of_a_free_run():
    """Without the safety filter behind it, MPC-VST's own stiffness keeps ``sigma |qdot| <=
    K`` at every control step of the simulator's state, and the plans were re-solved."""
    config = replace(SHORT, safety_filter=FilterSettings(enabled=False))
    run = run_closed_loop(config, _far_person(), "md", "MPC-VST", seed=0)
    assert run.law is Law.MPC_VST and run.filter_activity["active_steps"] == 0
    _check_bound(run, config)
    # the base yaw did set off: at rest it logs 0 rad/s; 0.05 rad/s (3 deg/s) is a motion
    assert np.max(np.abs(run.qdot[:, 0])) > 0.05
    _check_counts(run.mpc, SHORT.task.max_duration)
    summary = run.summary()
    assert summary.mpc_resolves == run.mpc["resolves"]
    assert summary.mpc_fallbacks == run.mpc["fallbacks"]
    assert summary.mpc_resolve_ms_p99 == run.mpc["resolve_ms_p99"]


@pytest.mark.slow  # about 15 s of CPU: 1.6 s of closed loop with the person perceived
def test_mpc_vst_with_a_person_reaching_in_reports_its_contact_and_fallbacks():
    """A hand comes into the arm's path at 0.2 m/s (arriving at 1 s): the run ends without
    contact, and its outcome, clearance and MPC figures agree with its log."""
    config = ClosedLoopConfig().quick(max_duration=1.6)
    run = run_closed_loop(config, default_intrusion(0.2), "md", "MPC-VST", seed=1)
    _check_bound(run, config)
    assert not run.collided and run.outcome is not Outcome.COLLIDED
    assert run.min_distance > 0 and run.peak_force == 0.0
    _check_counts(run.mpc, 1.6)
    assert run.t[-1] > 1.0  # the hand had arrived


def test_late_resolves_fall_back_to_v_vst_and_are_counted():
    """The measured deadline with a budget no re-solve meets (1 ns of CPU): each one is a
    fallback, and the stiffness applied is V-VST's on the same bound, ``K / |qdot|``
    within V-VST's range (68 % to 100 %)."""
    arm = load_arm()
    q0, goal, K = np.array([-0.9, -0.3, 0.9]), np.array([0.9, -0.3, 0.9]), [5.0, 8.0, 5.0]
    law = MPCArmLaw(arm, q0, goal, K, MPCArmSettings(deadline="measured", budget=1e-9))
    qdot = np.array([0.5, 0.0, 0.0])
    for k in range(101):
        t = 1e-3 * k
        sigma = law.stiffness_at(t, q0 + t * qdot, qdot)
    figures = law.figures()
    # the periods at 20, 40, 60, 80, 100 ms: each re-solves (and falls back) or is still
    # paying for an overrun (the measured mode depends on the machine, by design)
    assert figures["resolves"] + figures["busy_periods"] == 5
    assert figures["fallbacks"] == figures["resolves"] == figures["over_budget"] >= 1
    v_vst = make_law(Law.V_VST, arm, ClosedLoopConfig().law)
    expected = v_vst.stiffness(qdot)[0]  # the package's V-VST at the same speed and bound
    assert law.sigma_min[0] == pytest.approx(arm.levels["min"] * law.sigma_max[0], rel=ROUNDING)
    assert sigma[0] == pytest.approx(expected, rel=ROUNDING)


def test_mpc_vst_needs_the_task_and_is_a_law_of_the_command_line():
    with pytest.raises(InvalidInputError, match="MPC-VST needs the task"):
        make_law("MPC-VST", load_arm(), ClosedLoopConfig().law)
    assert methods_and_laws(["md"], ["MPC-VST"])[1] == [Law.MPC_VST]


@pytest.mark.slow  # about 7 s of CPU: two closed-loop trials
def test_one_campaign_trial_and_one_fault_run_with_mpc_vst():
    """``campaign`` and ``faults`` take MPC-VST; its re-solves reach their figures."""
    with cf.ThreadPoolExecutor(1) as pool:
        result = run_campaign(1, seed=3, laws=["MPC-VST"], config=SHORT, executor=pool)
        study = run_fault_study(
            1, seed=3, faults=["blackout"], law="MPC-VST", config=SHORT, executor=pool,
            fallbacks=(True,),
        )  # fmt: skip
    assert not result.failures and result.summary["laws"] == ["MPC-VST"]
    assert result.summary["mpc"]["runs"] == 1 and result.summary["mpc"]["resolves"] > 10
    (trial,) = study["trials"]
    assert not study["failures"] and trial["law"] == "MPC-VST" and trial["mpc_resolves"] > 0


LOGS = ("t", "q", "qdot", "tau", "sigma", "distance", "fallback", "contact_force")


def test_the_default_closed_loop_is_deterministic_whatever_the_load():
    """By default no re-solve is made late by the clock and every joint has its own qpOASES
    memory: two runs of the same seeded trial log the same numbers, bit for bit."""
    config = ClosedLoopConfig().quick(max_duration=0.3)
    a, b = (run_closed_loop(config, _far_person(), "md", "MPC-VST", seed=4) for _ in range(2))
    for name in LOGS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.mpc["resolves"] == b.mpc["resolves"] > 0 and a.mpc["late_resolves"] == 0


def _drive(law: MPCArmLaw, q0: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """The stiffness over 100 ms of a joint moving at ``qdot`` (five re-solves)."""
    return np.array([law.stiffness_at(1e-3 * k, q0 + 1e-3 * k * qdot, qdot) for k in range(101)])


def test_two_laws_on_the_same_horizon_do_not_share_its_solver_memory():
    """Two MPCArmLaws whose joint 0 has the same horizon (same joint, same goal): each gives
    the same stiffness whichever runs first (no hot start from the other's working set)."""
    arm = load_arm()
    q0, goal = np.array([-0.9, -0.3, 0.9]), np.array([0.9, -0.3, 0.9])
    qdot = np.array([0.5, 0.0, 0.0])

    def law(K: float) -> MPCArmLaw:
        return MPCArmLaw(arm, q0, goal, [K, 8.0, 5.0])

    a, b = law(5.0), law(3.0)
    first_a, then_b = _drive(a, q0, qdot), _drive(b, q0, qdot)
    first_b, then_a = _drive(law(3.0), q0, qdot), _drive(law(5.0), q0, qdot)
    np.testing.assert_array_equal(first_a, then_a)
    np.testing.assert_array_equal(first_b, then_b)
    # the built functions are shared, the QP (its working set) is each joint's own
    pa, pb = a.joints[0].problem, b.joints[0].problem
    assert pa is not pb and pa._sqp._qp is not pb._sqp._qp and pa._sqp._data is pb._sqp._data


def test_a_plan_older_than_a_period_does_not_take_over():
    """A plan re-solved before a stretch without the law (the loop's perception fallback
    does not call it) is dropped, counted, and its joint is on V-VST until a new one."""
    arm = load_arm()
    q0, goal = np.array([-0.9, -0.3, 0.9]), np.array([0.9, -0.3, 0.9])
    law = MPCArmLaw(arm, q0, goal, [5.0, 8.0, 5.0])
    qdot = np.array([0.5, 0.0, 0.0])
    law.stiffness_at(0.0, q0, qdot)
    law.stiffness_at(0.02, q0 + 0.01, qdot)  # re-solved: pending for 40 ms
    assert law.joints[0].pending is not None and law.figures()["stale_plans"] == 0
    sigma = law.stiffness_at(0.2, q0 + 0.1, qdot)  # 180 ms later
    assert law.figures()["stale_plans"] == 1 and law.joints[0].fallback
    v_vst = make_law(Law.V_VST, arm, ClosedLoopConfig().law)
    assert sigma[0] == pytest.approx(v_vst.stiffness(qdot)[0], rel=ROUNDING)


@pytest.mark.parametrize(
    ("settings", "law", "named"),
    [
        ({"cold_after": 0}, {}, "cold_after"),
        ({"N": 2.5}, {}, "N"),
        ({"N": 1}, {}, "N"),
        ({"substeps": 0}, {}, "substeps"),
        ({"sqp_iterations": -1}, {}, "sqp_iterations"),
        ({"budget": 0.0}, {}, "budget"),
        ({"period": 0.0}, {}, "0.0 s"),
        ({"cold_retry": -0.1}, {}, "cold_retry"),
        ({"stop_horizon": -0.1}, {}, "stop_horizon"),
        ({"deadline": "clock"}, {}, "clock"),
        ({}, {"K_sigma": [5.0, 8.0]}, "K_sigma"),
        ({}, {"K_sigma": [5.0, np.nan, 5.0]}, "K_sigma"),
        ({}, {"K_sigma": [5.0, 0.0, 5.0]}, "K_sigma"),
        ({}, {"q_goal": [0.9, np.inf, 0.9]}, "q_goal"),
        ({}, {"q_goal": 0.9}, "q_goal"),
    ],
)
def test_bad_mpc_settings_and_inputs_are_refused_by_name(settings, law, named):
    """Refused at construction (not mid-run) with an InvalidInputError naming the value."""
    args = {"q0": [-0.9, -0.3, 0.9], "q_goal": [0.9, -0.3, 0.9], "K_sigma": [5.0, 8.0, 5.0]}
    with pytest.raises(InvalidInputError, match=named):
        MPCArmLaw(load_arm(), **(args | law), settings=MPCArmSettings(**settings))


def test_a_joint_in_its_goal_band_is_at_rest_only_when_slow():
    """The rest check takes the speed too: within ``band`` of its goal but faster than
    ``v_band`` a joint is re-solved."""
    law = MPCArmLaw(load_arm(), [-0.9, -0.3, 0.9], [0.9, -0.3, 0.9], [5.0, 8.0, 5.0])
    rest, st = law.joints[1], law.settings
    assert not rest.needs_solve(0.0, -0.3, 0.0)
    assert rest.needs_solve(0.0, -0.3, 2 * st.v_band)
    assert rest.needs_solve(0.0, -0.3 + 2 * st.band, 0.0)
