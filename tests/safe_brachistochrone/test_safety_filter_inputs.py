"""The safety filter for any input: refuses non-finite ones, never breaks a bound for finite ones.

A torque target of 1e160 N m once came back unchanged with ``bound_met`` true:
the QP's data overflowed (its square is inf) and the fallback returned the
target. Targets are now clipped to where they stop changing the answer, and a
property test (hypothesis, derandomised) drives the filter with finite inputs
over 600 orders of magnitude.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safe_brachistochrone import InvalidInputError
from safe_brachistochrone.control import FilterSolver, SafetyFilter
from safe_brachistochrone.injury import HICSafety

K_SIGMA = 6.0  # N m/s, the linear injury bound of these tests


@pytest.fixture(scope="module", params=[FilterSolver.CLOSED_FORM, FilterSolver.OSQP])
def linear_filter(arm, request):
    """Both paths: the closed form (production) and OSQP (the reference)."""
    return SafetyFilter.from_arm(arm, K_sigma=K_SIGMA, lo=0.3, solver=request.param)


def _assert_within_bounds(filt, r, qdot, K_sigma=None):
    """Exact comparisons: the filter projects its answer onto the constraints."""
    assert np.all(np.isfinite(r.tau)) and np.all(np.isfinite(r.sigma))
    assert np.all(r.sigma >= filt.sigma_lo) and np.all(r.sigma <= filt.sigma_hi)
    assert np.all(np.abs(r.tau) <= filt.capacity * r.sigma)
    if K_sigma is not None:
        speed = np.abs(np.asarray(qdot, dtype=float))
        met = r.bound_met
        # one rounding of sigma * speed against K (the projection is onto K / speed)
        assert np.all(r.sigma[met] * speed[met] <= K_sigma * (1 + 1e-15))
        # where the bound cannot be met, the softest stiffness, and met says so
        assert np.all(r.sigma[~met] == filt.sigma_lo[~met])
        assert np.all(met == (K_sigma / np.maximum(speed, 1e-300) >= filt.sigma_lo))


@pytest.mark.parametrize("big", [1e160, -1e300, 1e20])
def test_a_huge_torque_target_meets_the_bound(linear_filter, arm, big):
    qdot = [0.1, 0.0, 0.0]
    r = linear_filter.filter([big, 0.0, 0.0], [0.0, 0.0, 0.0], 0.5 * arm.sigma_max, qdot)
    _assert_within_bounds(linear_filter, r, qdot, K_SIGMA)
    # the most torque the joint has, in the direction asked for
    assert math.copysign(1.0, r.tau[0]) == math.copysign(1.0, big)
    cap = linear_filter.capacity[0] * linear_filter.sigma_hi[0]
    assert (
        abs(r.tau[0]) > 0.99 * cap
    )  # the filter's answer is within OSQP's tolerance of c sigma_hi


def test_huge_stiffness_target_and_speed(linear_filter):
    qdot = [1e200, 0.0, -1e-300]
    r = linear_filter.filter([1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1e200, -1e200, 1.0], qdot)
    _assert_within_bounds(linear_filter, r, qdot, K_SIGMA)
    assert not r.bound_met[0]  # no stiffness is safe at 1e200 rad/s


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("which", ["tau_C", "F_R", "sigma_law", "qdot"])
def test_a_non_finite_input_is_refused_and_named(linear_filter, arm, which, bad):
    step = dict(tau_C=[0.0] * 3, F_R=[0.0] * 3, sigma_law=list(0.5 * arm.sigma_max), qdot=[0.0] * 3)
    step[which][1] = bad
    with pytest.raises(InvalidInputError, match=which):
        linear_filter.filter(**step)


finite = st.floats(allow_nan=False, allow_infinity=False)
joints = st.lists(finite, min_size=3, max_size=3)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(joints, joints, joints, joints)
def test_property_linear_filter_never_breaks_a_bound(linear_filter, tau_C, F_R, sigma_law, qdot):
    r = linear_filter.filter(tau_C, F_R, sigma_law, qdot)
    _assert_within_bounds(linear_filter, r, qdot, K_SIGMA)


@pytest.fixture(scope="module")
def hic_filter(arm):
    return SafetyFilter.from_safety(arm, HICSafety(HIC_max=1.0, n_table=6), lo=0.3, samples=50)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(joints, joints, joints, joints)
def test_property_tabulated_filter_never_breaks_a_bound(hic_filter, tau_C, F_R, sigma_law, qdot):
    r = hic_filter.filter(tau_C, F_R, sigma_law, qdot)
    _assert_within_bounds(hic_filter, r, qdot)
    limit, met = hic_filter.injury_limit(qdot)
    np.testing.assert_array_equal(r.bound_met, met)
    assert np.all(r.sigma <= np.minimum(limit, hic_filter.sigma_hi))
