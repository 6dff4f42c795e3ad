"""Stiffness laws of Section IV against their formulas, written out per joint in plain Python."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safe_brachistochrone import (
    BlendedVST,
    CForceVST,
    InvalidInputError,
    MaxStiffness,
    MinStiffness,
    VelocityVST,
    load_arm,
)
from safe_brachistochrone.control.laws import StiffnessRange


def _reference(kind, gains, qdot, F_R, arm, lo, hi):
    """The paper's formula for one joint at a time, saturated; no vectorisation, no tricks."""
    out = []
    for j, act in enumerate(arm.actuators):
        v, f = abs(qdot[j]), abs(F_R[j])
        if kind == "V":
            P_t = math.inf if v == 0 else gains["K1"] / v
        elif kind == "CF":
            P_t = math.inf if f == 0 else gains["K2"] / f
        else:
            allowance = gains["K1"] - gains["gamma"] * f
            if allowance <= 0:
                P_t = 0.0
            else:
                P_t = math.inf if v == 0 else allowance / v
        sigma = act.stiffness_per_pressure * P_t
        out.append(min(max(sigma, lo * act.sigma_max), hi * act.sigma_max))
    return np.array(out)


speeds = st.lists(st.floats(-20, 20, allow_subnormal=False), min_size=3, max_size=3)
forces = st.lists(st.floats(-500, 500, allow_subnormal=False), min_size=3, max_size=3)


@settings(max_examples=150, deadline=None)
@given(
    qdot=speeds,
    F_R=forces,
    K1=st.floats(1e3, 1e6),
    K2=st.floats(1e3, 1e7),
    gamma=st.floats(1.0, 1e4),
)
def test_laws_match_the_formulas_joint_by_joint(qdot, F_R, K1, K2, gamma):
    arm = load_arm()
    cases = [
        (VelocityVST(K1=K1, actuators=arm), "V", 0.68),
        (CForceVST.variant_a(K2=K2, actuators=arm), "CF", 0.68),
        (CForceVST.variant_b(K2=K2, actuators=arm), "CF", 0.30),
        (BlendedVST(K1=K1, gamma=gamma, lo=0.68, hi=1.0, actuators=arm), "B", 0.68),
    ]
    for law, kind, lo in cases:
        got = law.stiffness(qdot, F_R)
        want = _reference(kind, {"K1": K1, "K2": K2, "gamma": gamma}, qdot, F_R, arm, lo, 1.0)
        # Both are one division and one clip in float64: a few ulps apart.
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)


def test_constant_laws_are_the_table_levels(arm):
    np.testing.assert_allclose(
        MaxStiffness(arm).stiffness([0.0, 3.0, -1.0], [9.0, 0, 0]), arm.sigma_max
    )
    np.testing.assert_allclose(MinStiffness(arm).stiffness(np.zeros(3)), 0.68 * arm.sigma_max)
    # Shoulder: 11.2 N m/rad at 100 % (README of models/softarm).
    assert MaxStiffness(arm).stiffness(np.zeros(3))[1] == pytest.approx(11.208, abs=1e-3)


def test_limits_at_zero_speed_and_zero_force_are_finite(arm):
    v = VelocityVST(K1=2e5, actuators=arm)
    c = CForceVST.variant_b(K2=2e5, actuators=arm)
    b = BlendedVST(K1=2e5, gamma=1e3, actuators=arm)
    with np.errstate(all="raise"):
        np.testing.assert_allclose(v.stiffness(np.zeros(3)), arm.sigma_max)  # stops -> stiff
        np.testing.assert_allclose(
            c.stiffness(np.ones(3), np.zeros(3)), arm.sigma_max
        )  # nothing seen -> stiff
        np.testing.assert_allclose(b.stiffness(np.zeros(3), np.zeros(3)), arm.sigma_max)
        # Allowance used up at rest: the softest the range allows, not 0/0.
        np.testing.assert_allclose(
            b.stiffness(np.zeros(3), np.full(3, 500.0)), 0.68 * arm.sigma_max
        )
    # Continuity as qdot -> 0+: the law reaches hi and stays there.
    tiny = v.stiffness(np.full(3, 1e-300))
    np.testing.assert_allclose(tiny, arm.sigma_max)


def test_v_vst_is_the_linear_injury_rule_while_unsaturated(arm):
    K_sigma = 6.0  # N m/s
    law = VelocityVST.from_injury_bound(arm, K_sigma=K_sigma)
    qdot = np.array([1.2, 0.7, -1.3])
    sigma = law.stiffness(qdot)
    inside = (sigma > law.sigma_lo) & (sigma < law.sigma_hi)
    assert inside.all()
    np.testing.assert_allclose(sigma * np.abs(qdot), K_sigma, rtol=1e-13)


def test_blended_without_c_force_is_v_vst_and_gamma_softens(arm):
    qdot = np.array([0.5, 1.0, 2.0])
    v = VelocityVST(K1=3e5, actuators=arm)
    b = BlendedVST(K1=3e5, gamma=2e3, actuators=arm)
    np.testing.assert_array_equal(b.stiffness(qdot, np.zeros(3)), v.stiffness(qdot))
    softer = b.stiffness(qdot, np.full(3, 40.0))
    assert np.all(softer <= v.stiffness(qdot)) and np.any(softer < v.stiffness(qdot))


def test_vectorised_over_leading_axes(arm):
    law = BlendedVST(K1=3e5, gamma=2e3, actuators=arm)
    rng = np.random.default_rng(0)
    qdot = rng.normal(size=(4, 5, 3))
    F = rng.normal(scale=50, size=(4, 5, 3))
    got = law.stiffness(qdot, F)
    assert got.shape == (4, 5, 3)
    for i in range(4):
        for k in range(5):
            np.testing.assert_array_equal(got[i, k], law.stiffness(qdot[i, k], F[i, k]))


def test_given_sigma_ranges_instead_of_an_arm():
    rng = StiffnessRange(sigma_max=[10.0], sigma_min=[1.0], stiffness_per_pressure=[2e-5])
    law = VelocityVST(K1=2.5e5, lo=0.3, hi=1.0, actuators=rng)
    # sigma = 2e-5 * 2.5e5 / 1 = 5 N m/rad at 1 rad/s.
    assert law.stiffness([1.0])[0] == pytest.approx(5.0)
    assert law.stiffness([100.0])[0] == pytest.approx(3.0)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda a: VelocityVST(K1=0.0, actuators=a), "K1"),
        (lambda a: VelocityVST(K1=-1.0, actuators=a), "K1"),
        (lambda a: CForceVST(K2=[1.0, -2.0, 3.0], actuators=a), "K2"),
        (lambda a: BlendedVST(K1=1e5, gamma=0.0, actuators=a), "gamma"),
        (lambda a: BlendedVST(K1=1e5, gamma=[1.0, 2.0], actuators=a), "gamma"),
        (lambda a: VelocityVST(K1=1e5, lo=0.05, actuators=a), "range"),  # below the 10 % floor
        (lambda a: VelocityVST(K1=1e5, hi=1.2, actuators=a), "range"),
        (lambda a: CForceVST(K2=1e5, lo=0.9, hi=0.8, actuators=a), "range"),
        (lambda a: MinStiffness(a, fraction=1.5), "range"),
    ],
)
def test_bad_parameters_raise(arm, make, match):
    with pytest.raises(InvalidInputError, match=match):
        make(arm)


def test_bad_inputs_raise(arm):
    law = VelocityVST(K1=1e5, actuators=arm)
    with pytest.raises(InvalidInputError, match="one entry per joint"):
        law.stiffness([1.0, 2.0])
    with pytest.raises(InvalidInputError, match="same shape"):
        law.stiffness(np.ones((2, 3)), np.ones((4, 3)))
    with pytest.raises(InvalidInputError, match="finite"):
        law.stiffness([np.nan, 0.0, 0.0])
