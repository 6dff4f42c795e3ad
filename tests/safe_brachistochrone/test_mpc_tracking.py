"""MPC-VST's plans tracked by the controllers: the ``set_point_at`` hook and its torque.

A map plans no motion (``None``: the controllers' torque is theirs, bit for bit, which
test_closed_loop_fast_path.py and test_law_step.py hold); MPC-VST gives each planned
joint's angle, speed and link torque on its plan while no person is perceived, and
:class:`~safe_brachistochrone.control.laws.SetPoint` puts them in place of the
controller's reference.
"""

from dataclasses import replace

import numpy as np
import pytest

from safe_brachistochrone.closed_loop.config import LawConfig
from safe_brachistochrone.closed_loop.factories import make_law
from safe_brachistochrone.control.laws import SetPoint
from safe_brachistochrone.control.mpc_arm import MPCArmLaw, MPCArmSettings
from safe_brachistochrone.experiments.table_i import LawController, Table1Setup, sensor_c_obstacle
from safe_brachistochrone.sim.simulator import ArmSimulator
from tests.law_cases import GOAL, MAPS, Q0, K


@pytest.mark.parametrize("name", MAPS)
def test_a_map_plans_no_motion(arm, name):
    law = make_law(name, arm, LawConfig())
    assert all(law.set_point_at(t) is None for t in (0.0, 0.5, 3.0))


def test_the_set_points_torque_is_the_pd_on_the_plan_plus_its_feed_forward():
    """Against the obvious formula ``Kp (q_p - q) + Kd (qdot_p - qdot) + tau_p + g``; the
    joint without a plan (NaN) keeps the cascade's torque exactly. The tolerance: the
    rearranged sum of a few products of numbers of order 10 differs by rounding, a few
    ulps of the largest term (1e-12 N m is well above that, far below any torque)."""
    rng = np.random.default_rng(7)
    for _ in range(100):
        Kp, Kd = rng.uniform(1, 80, 3), rng.uniform(0.1, 8, 3)
        q, qdot, q_ref, g = (rng.normal(size=3) for _ in range(4))
        plan = SetPoint(rng.normal(size=3), rng.normal(size=3), rng.normal(size=3))
        plan.q[1] = np.nan
        cascade = Kp * (q_ref - q) - Kd * qdot + g
        tau = plan.torque(cascade, q_ref, Kp, Kd)
        obvious = Kp * (plan.q - q) + Kd * (plan.qdot - qdot) + plan.tau + g
        np.testing.assert_allclose(tau[[0, 2]], obvious[[0, 2]], rtol=0, atol=1e-12)
        assert tau[1] == cascade[1]


def test_mpc_vsts_set_point_is_its_plan_and_none_near_a_person_or_untracked(arm):
    """At the plan's nodes the set point is the plan's state (exactly: the interpolation's
    weight is 0 there, up to the rounding of the node's time, hence 1e-9) and the link
    torque the link inertia times the interval's acceleration; the joints at their goal
    have no plan (NaN); past the plan's end, rest at the goal with no torque."""
    law = MPCArmLaw(arm, Q0, GOAL, K)
    law.stiffness_at(0.0, Q0, np.zeros(3))  # the start-up solve
    plan = law.joints[0].plan
    assert plan is not None and plan.success
    inertia = law.joints[0].joint.link_inertia
    for k in range(0, plan.N, 4):
        t = plan.t0 + (k + 0.5e-9) * plan.T / plan.N  # just inside interval k
        sp = law.set_point_at(t)
        np.testing.assert_allclose([sp.q[0], sp.qdot[0]], plan.x[:2, k], rtol=0, atol=1e-6)
        accel = (plan.x[1, k + 1] - plan.x[1, k]) / (plan.T / plan.N)
        assert sp.tau[0] == pytest.approx(inertia * accel, rel=1e-12)
        assert np.all(np.isnan(sp.q[1:]))
    end = law.set_point_at(plan.t0 + plan.T + 0.1)
    assert (end.q[0], end.qdot[0], end.tau[0]) == (GOAL[0], 0.0, 0.0)
    # at its plan's end, in the band but fast: re-solved only untracked (the plan's end
    # and the feedback bring a tracked joint to rest)
    yaw, st, t_end = law.joints[0], law.settings, plan.t0 + plan.T + 0.1
    assert not yaw.needs_solve(t_end, GOAL[0], 2 * st.v_band, tracked=True)
    assert yaw.needs_solve(t_end, GOAL[0], 2 * st.v_band, tracked=False)
    assert yaw.needs_solve(t_end, GOAL[0] + 2 * st.band, 0.0, tracked=True)
    occupied, grid = sensor_c_obstacle(arm.name, Table1Setup())
    seen = MPCArmLaw(arm, Q0, GOAL, K, grid=grid)
    seen.stiffness_at(0.0, Q0, np.zeros(3), occupied=occupied)  # Table I's force sensor
    assert seen.joints[0].plan is not None and seen.set_point_at(0.1) is None
    untracked = MPCArmLaw(arm, Q0, GOAL, K, MPCArmSettings(track=False))
    untracked.stiffness_at(0.0, Q0, np.zeros(3))
    assert untracked.set_point_at(0.1) is None


def _free_step(arm, track: bool) -> dict:
    """Table I's free step of MPC-VST (1.5 s: the re-solves of the motion, which ends by
    about 1 s) through Table I's controller; the law's figures."""
    setup = replace(Table1Setup(), free_duration=1.5)
    law = MPCArmLaw(arm, np.zeros(arm.nq), setup.q_ref, setup.K_sigma, MPCArmSettings(track=track))
    control = LawController(arm, setup, law, None)
    ArmSimulator(arm, joint_model="mckibben", physics_dt=setup.physics_dt).run(
        np.zeros(arm.nq), setup.free_duration, control
    )
    return control.law.figures()


def test_tracked_the_free_step_has_no_failed_resolve_and_keeps_the_bound(arm):
    """Measured: tracked, none of the free step's re-solves fails and the stiffness never
    has to exceed ``K / |qdot|``; with the cascade's torque (untracked) the joint outruns
    its plans, re-solves fail and the bound is broken at the softest stiffness."""
    tracked, untracked = _free_step(arm, True), _free_step(arm, False)
    assert tracked["resolves"] > 10
    assert tracked["failed_resolves"] == 0 and tracked["floor_violations"] == 0
    assert untracked["failed_resolves"] > 0 and untracked["floor_violations"] > 0
