"""The filter's production path, its closed form, against OSQP and the active-set enumeration.

Property tests (hypothesis, derandomised) over random finite inputs. The
closed form (:func:`closed_form_joint`) and the enumeration of active sets
(:func:`closed_form_solution`) are two exact solutions and agree to rounding;
OSQP (warm-started, the filter's reference path) agrees to its tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safe_brachistochrone.control import FilterSolver, SafetyFilter, closed_form_solution
from safe_brachistochrone.control.filter_activity import FilterActivity, FilterSettings, FilterStage
from safe_brachistochrone.control.filter_qp import closed_form_joint

K_SIGMA = [4.0, 6.0, 4.0]  # N m/s per joint


def _floats(lo, hi):
    return st.lists(st.floats(min_value=lo, max_value=hi, allow_nan=False), min_size=3, max_size=3)


@pytest.fixture(scope="module")
def pair(arm):
    """The production filter and its OSQP reference at tight tolerances, same problem."""
    fast = SafetyFilter.from_arm(arm, K_sigma=K_SIGMA, lo=0.3)
    osqp = SafetyFilter.from_arm(
        arm, K_sigma=K_SIGMA, lo=0.3, solver=FilterSolver.OSQP, eps_abs=1e-9, eps_rel=1e-9
    )
    return fast, osqp


# Physical sizes: torques to +-200 N m (14 times the largest capacity), C-forces
# to +-50 N m, the law's stiffness in [0, 2] x 100 % (N m/rad), speeds to 20 rad/s.
@settings(max_examples=200, deadline=None, derandomize=True)
@given(_floats(-200, 200), _floats(-50, 50), _floats(0, 2), _floats(-20, 20))
def test_closed_form_equals_osqp(pair, arm, tau_C, F_R, fraction, qdot):
    fast, osqp = pair
    sigma_law = np.asarray(fraction) * arm.sigma_max
    a = fast.filter(tau_C, F_R, sigma_law, qdot)
    b = osqp.filter(tau_C, F_R, sigma_law, qdot)
    assert a.status == "closed form" and not b.fallback, b.status
    np.testing.assert_array_equal(a.bound_met, b.bound_met)
    # Normalised by the ranges c sigma_hi and sigma_hi: OSQP's eps 1e-9 on
    # variables of order one, with room for ADMM's relative tolerance on
    # targets up to 14 times the range (measured below 1e-7).
    tau_scale = fast.capacity * fast.sigma_hi
    np.testing.assert_allclose(a.tau / tau_scale, b.tau / tau_scale, atol=1e-6)
    np.testing.assert_allclose(a.sigma / fast.sigma_hi, b.sigma / fast.sigma_hi, atol=1e-6)


finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e12, max_value=1e12)


def _cost(t, s, td, sd, w_t, w_s):
    return w_t * (t - td) ** 2 + w_s * (s - sd) ** 2


@settings(max_examples=100, deadline=None, derandomize=True)
@given(
    finite,
    finite,
    st.floats(min_value=1e-3, max_value=1e3),
    st.floats(min_value=1.0, max_value=10.0),
    st.floats(min_value=1e-2, max_value=1e2),
    st.floats(min_value=1e-6, max_value=1e6),
)
def test_closed_form_equals_the_active_set_enumeration(td, sd, lo, spread, c, ratio):
    up = lo * spread
    w_t, w_s = 1.0 / (c * up) ** 2, ratio / up**2
    t, s = closed_form_joint(td, sd, lo, up, c, w_t, w_s)
    T, S = closed_form_solution([td], [sd], [lo], [up], [c], [w_t], [w_s])
    assert lo <= s <= up and abs(t) <= c * s  # exact: both are clipped or passed through
    # Never costlier than the best enumerated candidate, to the rounding of the costs.
    best = _cost(T[0], S[0], td, sd, w_t, w_s)
    assert _cost(t, s, td, sd, w_t, w_s) <= best * (1 + 1e-12) + 1e-300
    if abs(td) <= 1e3 * c * up and abs(sd) <= 1e3 * up:
        # Targets within 1e3 times the range: the enumeration's cost comparison
        # resolves its candidates, and the two minimisers agree to rounding.
        assert abs(t - T[0]) <= 1e-9 * max(abs(td), c * up)
        assert abs(s - S[0]) <= 1e-9 * max(abs(sd), up)


def test_a_feasible_request_passes_through_unchanged(arm):
    filt = SafetyFilter.from_arm(arm, K_sigma=6.0, lo=0.3)
    tau = np.array([1.0, -5.0, 2.0])  # N m, inside 0.8 x the capacity
    r = filt.filter(tau, np.zeros(3), 0.8 * arm.sigma_max, np.zeros(3))
    np.testing.assert_array_equal(r.tau, tau)  # exactly: the closed form returns the target
    np.testing.assert_array_equal(r.sigma, 0.8 * arm.sigma_max)
    assert not r.active and r.tau_change == 0.0 and r.sigma_change == 0.0
    assert r.status == "closed form" and r.iterations == 0


def test_a_violation_is_corrected_and_reported(arm):
    filt = SafetyFilter.from_arm(arm, K_sigma=6.0, lo=0.3)
    qdot = np.array([2.0, 0.0, 0.0])  # rad/s: 100 % of joint 0 gives 11.9 N m/s > 6
    r = filt.filter(np.zeros(3), np.zeros(3), arm.sigma_max, qdot)
    assert r.active
    assert r.sigma[0] == pytest.approx(6.0 / 2.0, rel=1e-12)  # the bound, K / |qdot|
    assert r.sigma_change == pytest.approx(arm.sigma_max[0] - 3.0, rel=1e-12)


def test_stage_records_activity_only_when_the_law_breaks_the_bound(arm):
    stage = FilterStage.for_arm(arm, K_SIGMA, FilterSettings(limit_torque=True))
    half = 0.5 * arm.sigma_max
    for v in np.linspace(0.0, 0.5, 20):  # rad/s: 50 % is safe below 1.35 rad/s on every joint
        tau, sigma = stage(np.full(3, 0.5), half, np.full(3, v))
        np.testing.assert_array_equal(sigma, half)
    record = stage.activity.as_dict()
    assert record["steps"] == 20 and record["active_steps"] == 0
    assert (
        record["torque_change_max_Nm"] == 0.0 and record["stiffness_change_max_Nm_per_rad"] == 0.0
    )
    tau, sigma = stage(np.array([20.0, 0.0, 0.0]), arm.sigma_max, np.array([3.0, 0.0, 0.0]))
    assert sigma[0] * 3.0 <= K_SIGMA[0] * (1 + 1e-15)
    assert sigma[1] == arm.sigma_max[1]  # the law's stiffness kept where it is safe
    assert tau[0] == pytest.approx(arm.torque_per_stiffness[0] * sigma[0], rel=1e-12)
    record = stage.activity.as_dict()
    assert record["active_steps"] == 1 and record["active_fraction"] == pytest.approx(1 / 21)
    assert record["stiffness_change_max_Nm_per_rad"] == pytest.approx(
        arm.sigma_max[0] - K_SIGMA[0] / 3.0, rel=1e-9
    )
    assert record["torque_change_max_Nm"] == pytest.approx(20.0 - tau[0], rel=1e-12)


def test_stage_leaves_the_torque_to_the_actuator_by_default(arm):
    stage = FilterStage.for_arm(arm, K_SIGMA)
    tau, sigma = stage(np.array([20.0, 0.0, 0.0]), arm.sigma_max, np.array([3.0, 0.0, 0.0]))
    assert tau[0] == 20.0  # past c sigma, but the actuator saturates it in its own way
    assert sigma[0] == K_SIGMA[0] / 3.0 and sigma[1] == arm.sigma_max[1]
    record = stage.activity.as_dict()
    assert record["active_steps"] == 1 and record["torque_change_max_Nm"] == 0.0


def test_stage_switched_off_passes_the_command_through(arm):
    stage = FilterStage.for_arm(arm, K_SIGMA, FilterSettings(enabled=False))
    tau, sigma = stage(np.full(3, 50.0), arm.sigma_max, np.full(3, 10.0))
    np.testing.assert_array_equal(tau, 50.0)
    record = stage.activity.as_dict()
    assert not record["enabled"] and record["steps"] == 1 and record["active_steps"] == 0


def test_activity_of_no_steps_is_zero():
    record = FilterActivity(None).as_dict()
    assert record["steps"] == 0 and record["active_fraction"] == 0.0
