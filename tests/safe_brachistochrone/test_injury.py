"""Injury models: the impact chain against closed forms, HIC against brute force, homogeneity."""

import math

import numpy as np
import pytest

from safe_brachistochrone import InvalidInputError
from safe_brachistochrone.injury import (
    BODY_REGIONS,
    HALF_SINE_BEST_HALF_WIDTH,
    HALF_SINE_BEST_WINDOW_FACTOR,
    STANDARD_GRAVITY,
    body_region,
    hic,
    hic_brute_force,
    hic_rigid,
    impact,
    injury_table,
    iso15066_effective_mass,
    iso15066_max_speed,
    peak_force_rigid,
)


def test_best_window_factor_numerically():
    # The factor by a plain grid search over all windows of a unit half sine, no symmetry assumed.
    w = 1.0
    t = np.linspace(0.0, math.pi, 2001)
    a = np.sin(t)
    best = hic_brute_force(t[::4], a[::4], window=10.0)  # every window, on a coarser grid
    whole = 2.0 * (2.0 / math.pi) ** 1.5 / w
    # Grid of 500 intervals: the sample-pair maximum is within O(h^2) ~ 1e-5 of the continuum.
    assert best / whole == pytest.approx(HALF_SINE_BEST_WINDOW_FACTOR, rel=1e-4)
    assert HALF_SINE_BEST_WINDOW_FACTOR == pytest.approx(1.2823, abs=1e-4)
    x = HALF_SINE_BEST_HALF_WIDTH
    assert math.tan(x) == pytest.approx(5.0 / 3.0 * x, rel=1e-12)


def test_hic_rigid_reference_example():
    # The HIC literature: head 4 kg, M_r 4 kg, K_cov 25 kN/m, 1 m/s, "HIC about 0.90": that is the
    # value without the 15 ms limit; the best window is 2 x* / omega = 18.8 ms, so HIC15 is lower.
    pulse = 2 * (2 / math.pi) ** 1.5 * (25e3 / 4) ** 0.75 * 0.5**1.75 / STANDARD_GRAVITY**2.5
    assert hic_rigid(4.0, 4.0, 25e3, 1.0, window=None) == pytest.approx(pulse * 1.28226, rel=1e-5)
    assert hic_rigid(4.0, 4.0, 25e3, 1.0, window=None) == pytest.approx(0.90, abs=0.01)
    omega = math.sqrt(25e3 / 2.0)
    assert 2 * HALF_SINE_BEST_HALF_WIDTH / omega == pytest.approx(0.0188, abs=1e-4)
    assert hic_rigid(4.0, 4.0, 25e3, 1.0) == pytest.approx(0.862, abs=1e-3)


@pytest.mark.parametrize(
    "m_r,m_h,k,v", [(4.0, 4.0, 25e3, 1.0), (10.0, 4.4, 150e3, 0.7), (1.0, 40.0, 10e3, 2.0)]
)
def test_rigid_impact_matches_closed_form(m_r, m_h, k, v):
    r = impact(math.inf, v, 0.3 * m_r, 0.7 * m_r, m_h, k)
    # 400 samples per period: HIC converges as h^2 (1e-4 measured), force and impulse too.
    assert r.hic == pytest.approx(hic_rigid(m_r, m_h, k, v), rel=5e-4)
    assert r.peak_force == pytest.approx(peak_force_rigid(m_r, m_h, k, v), rel=1e-6)
    # Elastic impact of two masses: the body part leaves at 2 M_r v / (M_r + M_h).
    assert r.impulse == pytest.approx(m_h * 2 * m_r * v / (m_r + m_h), rel=1e-4)
    assert r.contacts == 1
    assert np.all(r.force >= 0)


def test_elastic_chain_limits_and_monotone():
    m_r, m_l, m_h, k = 2.0, 2.0, 4.0, 25e3
    soft = impact(1e-3, 1.0, m_r, m_l, m_h, k)
    stiff = impact(1e7, 1.0, m_r, m_l, m_h, k)
    # sigma -> 0: the link alone hits; sigma -> inf: rotor and link together.
    assert soft.hic == pytest.approx(hic_rigid(m_l, m_h, k, 1.0), rel=1e-3)
    assert stiff.hic == pytest.approx(hic_rigid(m_r + m_l, m_h, k, 1.0), rel=1e-3)
    table = injury_table(np.geomspace(1e2, 1e6, 9), m_r, m_l, m_h, k)
    assert np.all(np.diff(table.h) > 0) and np.all(np.diff(table.g) > 0)


def test_homogeneity_in_speed():
    for sigma in (300.0, 3e4, math.inf):
        a = impact(sigma, 0.3, 1.0, 2.0, 4.0, 25e3)
        b = impact(sigma, 2.0, 1.0, 2.0, 4.0, 25e3)
        # Same time grid and switch times (root finding to 1e-15 relative): rounding only.
        assert b.hic / a.hic == pytest.approx((2.0 / 0.3) ** 2.5, rel=1e-9)
        assert b.peak_force / a.peak_force == pytest.approx(2.0 / 0.3, rel=1e-9)
        assert b.impulse / a.impulse == pytest.approx(2.0 / 0.3, rel=1e-9)


def test_recontact_is_simulated():
    # A heavy rotor behind a light link on a soft spring drives the link into the body again.
    r = impact(2e3, 1.0, 5.0, 0.2, 4.0, 25e3)
    assert r.contacts >= 2
    # The body's momentum is the impulse; the chain is lossless, so its kinetic energy
    # cannot exceed the robot's initial kinetic energy.
    assert r.impulse**2 / (2 * 4.0) <= 0.5 * 5.2 * 1.0**2
    # Each contact phase starts and ends at zero force.
    starts = np.flatnonzero((r.force[1:] > 0) & (r.force[:-1] == 0))
    assert starts.size == r.contacts


def test_hic_matches_brute_force_on_random_signals():
    rng = np.random.default_rng(3)
    for _ in range(5):
        t = np.cumsum(rng.uniform(0.5e-3, 2e-3, 60))
        a = np.abs(rng.normal(size=60)) * 50
        value, (t1, t2) = hic(t, a, refine=False)
        assert value == pytest.approx(hic_brute_force(t, a), rel=1e-12)
        assert 0 < t2 - t1 <= 0.015 + 1e-12
        refined, _ = hic(t, a)
        assert refined >= value


def test_hic_refined_is_exact_for_a_constant_pulse():
    # A constant 10 g for 30 ms: HIC15 = 0.015 * 10^2.5 whatever the sampling.
    t = np.concatenate(([0.0], np.sort(np.random.default_rng(0).uniform(0, 0.03, 37)), [0.03]))
    value, (t1, t2) = hic(t, np.full(t.size, 10.0))
    assert value == pytest.approx(0.015 * 10**2.5, rel=1e-12)
    assert t2 - t1 == pytest.approx(0.015)


def test_iso15066_regions_and_speed():
    assert len(BODY_REGIONS) == 12
    chest = body_region("chest")
    assert (chest.stiffness, chest.mass, chest.force_quasi_static) == (25e3, 40.0, 140.0)
    assert chest.max_force() == 280.0 and chest.max_force(transient=False) == 140.0
    m = iso15066_effective_mass(8.0, payload=1.0)
    assert m == 5.0
    mu = 1 / (1 / 40.0 + 1 / 5.0)
    assert iso15066_max_speed("chest", m) == pytest.approx(280 / math.sqrt(mu * 25e3))
    # The ISO formula is the rigid limit of the simulated chain's peak force.
    r = impact(math.inf, iso15066_max_speed("hand", 3.0), 1.0, 2.0, 0.6, 75e3)
    assert r.peak_force == pytest.approx(body_region("hand").max_force(), rel=1e-6)
    with pytest.raises(InvalidInputError, match="knee"):
        body_region("knee")


@pytest.mark.parametrize(
    "bad", [dict(v=0.0), dict(sigma=-1.0), dict(body_mass=math.nan), dict(K_cov="x")]
)
def test_bad_input_names_the_value(bad):
    args = dict(sigma=100.0, v=1.0, rotor_mass=1.0, link_mass=1.0, body_mass=4.0, K_cov=25e3) | bad
    with pytest.raises(InvalidInputError, match=next(iter(bad))):
        impact(**args)
