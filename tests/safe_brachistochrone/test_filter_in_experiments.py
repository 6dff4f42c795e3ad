"""The safety filter between the law and the actuators in every experiment, and its record.

Each experiment runs the filter by default and records how often and by how
much it acted; MAX (100 % at any speed) breaks the injury bound wherever the
joint is fast, so the filter must act there and the bound then holds, while
a law that already meets the bound leaves it idle.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from safe_brachistochrone.closed_loop import ClosedLoopConfig, default_intrusion
from safe_brachistochrone.closed_loop.faults import named_fault
from safe_brachistochrone.closed_loop.run import TrialSpec, _controller
from safe_brachistochrone.control.filter_activity import FilterSettings
from safe_brachistochrone.experiments.one_joint import CompareScenario, OneJointSetup, simulate_law
from safe_brachistochrone.experiments.table_i import LawController, Table1Setup, make_laws

# sigma |qdot| <= K holds to one rounding of the product (the filter caps sigma at K / |qdot|).
ROUNDING = 1e-12

RECORD_KEYS = {
    "enabled",
    "steps",
    "active_steps",
    "active_fraction",
    "torque_change_max_Nm",
    "torque_change_mean_Nm",
    "stiffness_change_max_Nm_per_rad",
    "stiffness_change_mean_Nm_per_rad",
}


def _consistent(record: dict, steps: int) -> None:
    assert RECORD_KEYS <= set(record)
    assert record["steps"] == steps
    assert record["active_fraction"] == pytest.approx(record["active_steps"] / steps, rel=1e-12)
    assert 0.0 <= record["torque_change_mean_Nm"] <= record["torque_change_max_Nm"]
    assert 0.0 <= record["stiffness_change_mean_Nm_per_rad"]
    assert record["stiffness_change_mean_Nm_per_rad"] <= record["stiffness_change_max_Nm_per_rad"]


def _closed_loop_controller(law: str, settings: FilterSettings):
    """The closed loop's controller of a run with ``law`` (its atlas cached per process)."""
    config = replace(ClosedLoopConfig().quick(), safety_filter=settings)
    spec = TrialSpec(config, default_intrusion(0.2), "md", law, "none", True, seed=1)
    return _controller(spec, named_fault("none"))


def test_closed_loop_controller_filters_max_and_leaves_blended():
    K = np.asarray(ClosedLoopConfig().law.K_sigma)
    q0 = np.asarray(ClosedLoopConfig().task.q0)
    fast = np.array([1.5, 0.0, 0.0])  # rad/s: 100 % of the base yaw gives 8.9 N m/s > 5
    for law, acts in (("MAX", True), ("blended", False)):
        control = _closed_loop_controller(law, FilterSettings())
        command = control(0.0, q0, fast)
        assert np.all(np.abs(command.sigma * fast) <= K * (1 + ROUNDING)), law
        record = control.safety.activity.as_dict()
        _consistent(record, 1)
        assert (record["active_steps"] == 1) is acts, law
        # The log holds the command sent to the actuators, after the filter.
        np.testing.assert_array_equal(control.logged()["sigma"][0], command.sigma)
    off = _closed_loop_controller("MAX", FilterSettings(enabled=False))
    sigma = off(0.0, q0, fast).sigma
    assert sigma[0] * fast[0] > 1.5 * K[0]  # MAX alone breaks the bound
    assert not off.safety.activity.as_dict()["enabled"]


def test_table_i_controller_filters_max_and_leaves_min(arm):
    setup = Table1Setup(safety_filter=FilterSettings())  # the ablation: filter on
    laws = make_laws(arm, setup)
    K = np.full(3, setup.K_sigma)  # V-VST's bound, the filter's
    # A speed at which MIN (68 %) keeps the bound with 10 % to spare and MAX breaks it.
    fast = np.array([0.9 * K[0] / (0.68 * arm.sigma_max[0]), 0.0, 0.0])
    q = np.zeros(3)
    for name, acts in (("MAX", True), ("MIN", False)):
        control = LawController(arm, setup, laws[name])
        command = control(0.0, q, fast)
        assert np.all(np.abs(command.sigma * fast) <= K * (1 + ROUNDING))
        np.testing.assert_array_equal(command.tau, control.arimoto(0.0, q, fast).tau)
        record = control.activity
        _consistent(record, 1)
        assert (record["active_steps"] == 1) is acts, name
        if not acts:  # MIN (68 %) is safe at this speed: passed through
            np.testing.assert_array_equal(command.sigma, laws[name].stiffness(fast, np.zeros(3)))
    # With the torque row on, the step's torque (more than any stiffness gives) is clipped.
    limited = replace(setup, safety_filter=FilterSettings(limit_torque=True))
    command = LawController(arm, limited, laws["MIN"])(0.0, q, fast)
    cap = arm.torque_per_stiffness * command.sigma
    assert np.all(np.abs(command.tau) <= cap)
    assert abs(command.tau[0]) == pytest.approx(cap[0], rel=1e-12)
    unfiltered = replace(setup, safety_filter=FilterSettings(enabled=False))
    off = LawController(arm, unfiltered, laws["MAX"])
    assert np.all(off(0.0, q, fast).sigma == arm.sigma_max)
    assert not off.activity["enabled"]


@pytest.fixture(scope="module")
def one_joint():
    return OneJointSetup(CompareScenario(duration=1.5))


@pytest.mark.parametrize("name", ["MAX", "V-VST"])
def test_compare_filter_idles_when_the_law_meets_the_bound(one_joint, name):
    # Each law is driven at the speed its own stiffness keeps safe: nothing to filter.
    run = simulate_law(one_joint, one_joint.laws()[name], name)
    record = run.figures()["safety_filter"]
    _consistent(record, run.t.size)
    assert record["enabled"] and record["active_steps"] == 0
    assert record["stiffness_change_max_Nm_per_rad"] == 0.0
    assert run.max_injury_ratio <= 1 + ROUNDING


def test_compare_filter_holds_the_bound_when_the_vision_fails(one_joint):
    # Planned with the person seen, run with F_R = 0: CF-VST stays stiff where the plan
    # is fast (near the person), so it breaks the bound unless the filter softens it.
    law = one_joint.laws()["CF-VST"]
    run = simulate_law(one_joint, law, "CF-VST", vision=False)
    record = run.filter_activity
    _consistent(record, run.t.size)
    assert record["active_steps"] > 0 and record["stiffness_change_max_Nm_per_rad"] > 0.0
    assert run.max_injury_ratio <= 1 + ROUNDING
    scenario = replace(one_joint.scenario, safety_filter=FilterSettings(enabled=False))
    setup = OneJointSetup(scenario, one_joint.arm)
    bare = simulate_law(setup, setup.laws()["CF-VST"], "CF-VST", vision=False)
    assert bare.max_injury_ratio > 1.2
    assert not bare.filter_activity["enabled"] and bare.filter_activity["active_steps"] == 0


def test_campaign_summary_reports_the_filter():
    from safe_brachistochrone.closed_loop.result import TrialSummary
    from safe_brachistochrone.experiments.campaign import summarize

    def trial(index, enabled, fraction, dsigma):
        return TrialSummary(
            index=index, method="md", law="MAX", fault="none", fallback=True, speed=0.2,
            outcome="reached", collided=False, min_distance=0.1, peak_force=0.0, impulse=0.0,
            hic=0.0, reached=True, time_to_target=2.0, sim_time=3.0, wall_time_s=1.0,
            filter_enabled=enabled, filter_active_fraction=fraction,
            filter_torque_change_max=0.0, filter_torque_change_mean=0.0,
            filter_stiffness_change_max=dsigma,
        )  # fmt: skip

    figures = summarize([trial(0, True, 0.1, 2.0), trial(1, True, 0.3, 1.0)])["safety_filter"]
    assert figures["runs_with_filter"] == 2
    assert figures["active_fraction_mean"] == pytest.approx(0.2, rel=1e-12)
    assert figures["active_fraction_max"] == 0.3
    assert figures["stiffness_change_max_Nm_per_rad"] == 2.0
    off = summarize([trial(0, False, 0.0, 0.0)])["safety_filter"]
    assert off["runs_with_filter"] == 0 and off["active_fraction_mean"] is None
