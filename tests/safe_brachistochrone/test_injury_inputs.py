"""Bad inputs of the injury models are refused, named; HIC's invariants hold for any signal.

A NaN in a measured acceleration is a gap in the data, not "no injury": HIC
refuses it rather than return 0. Property tests (hypothesis, derandomised so CI
sees the same examples) check that HIC is non-negative, grows with speed as
``v^2.5`` and refuses any non-finite sample.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safe_brachistochrone import InvalidInputError
from safe_brachistochrone.injury import (
    HICSafety,
    ISO15066Safety,
    hic,
    hic_brute_force,
    hic_rigid,
    impact,
    injury_table,
    iso15066_effective_mass,
    iso15066_max_speed,
    peak_force_rigid,
)

PROPERTY = settings(max_examples=40, deadline=None, derandomize=True)


def _pulse(n: int = 301):
    t = np.linspace(0.0, 0.03, n)
    return t, 80.0 * np.sin(math.pi * t / 0.03)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("where", ["t", "acceleration_g"])
@pytest.mark.parametrize("fn", [hic, hic_brute_force], ids=["hic", "brute_force"])
def test_a_non_finite_sample_is_refused_and_named(fn, where, bad):
    t, a = _pulse()
    (t if where == "t" else a)[17] = bad
    with pytest.raises(InvalidInputError, match=rf"{where}\[17\] is"):
        fn(t, a)


@pytest.mark.parametrize("window", [0.0, -0.015, math.nan, math.inf, True])
def test_hic_window_must_be_positive(window):
    t, a = _pulse()
    with pytest.raises(InvalidInputError, match="window"):
        hic(t, a, window=window)
    with pytest.raises(InvalidInputError, match="window"):
        hic_rigid(4.0, 4.0, 25e3, 1.0, window=window)


def test_hic_rigid_without_window_limit_still_works():
    assert hic_rigid(4.0, 4.0, 25e3, 1.0, window=None) == pytest.approx(0.904, abs=5e-4)


@pytest.mark.parametrize(
    "call",
    [
        lambda table: table.hic(sigma=1e4, v=-1.0),
        lambda table: table.hic(sigma=-1e4, v=1.0),
        lambda table: table.hic(sigma=1e4, v=math.nan),
    ],
    ids=["v=-1", "sigma=-1e4", "v=nan"],
)
def test_injury_table_refuses_bad_points(call):
    table = injury_table(np.geomspace(1e3, 1e5, 3), 1.0, 1.0, 4.0, 25e3)
    with pytest.raises(InvalidInputError, match="sigma|v"):
        call(table)
    assert table.hic(1e4, 0.0) == 0.0


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: iso15066_effective_mass(10.0, payload=-10.0), "payload"),
        (lambda: iso15066_effective_mass(10.0, payload=math.nan), "payload"),
        (lambda: iso15066_effective_mass(True), "moving_mass"),
        (lambda: iso15066_max_speed("hand", 3.0, transient="yes"), "transient"),
        (lambda: peak_force_rigid(1.0, 4.0, 25e3, -1.0), "v"),
        (lambda: injury_table([-1.0, 1e3], 1.0, 1.0, 4.0, 25e3), "sigmas"),
        (lambda: impact(1e4, 1.0, 1.0, 1.0, 4.0, 25e3, samples_per_period=10**9), "limit"),
        (lambda: impact(1e4, 1.0, 1.0, 1.0, 4.0, 25e3, samples_per_period=8.5), "integer"),
        (lambda: impact(1e4, 1.0, 1.0, 1.0, 4.0, 25e3, t_max=-1.0), "t_max"),
        (lambda: HICSafety(HIC_max=1.0, n_table=10**7), "n_table"),
        (lambda: ISO15066Safety("hand", transient=1), "transient"),
    ],
)
def test_sister_functions_refuse_and_name(call, name):
    with pytest.raises(InvalidInputError, match=name):
        call()


def test_effective_mass_with_payload():
    assert iso15066_effective_mass(10.0, payload=2.0) == 7.0


signals = st.lists(st.floats(-500.0, 500.0), min_size=2, max_size=40)


@PROPERTY
@given(signals, st.floats(1e-4, 2e-3))
def test_property_hic_is_non_negative_and_matches_brute_force(values, h):
    """Any finite signal: HIC >= 0, equal to the double loop on sample-aligned windows."""
    t = h * np.arange(len(values))
    a = np.array(values)
    value, _ = hic(t, a, refine=False)
    assert value >= 0.0
    # both sum the same trapezoids, in a different order: a few roundings of the largest value
    assert value == pytest.approx(hic_brute_force(t, a), rel=1e-9, abs=1e-12)


@PROPERTY
@given(signals, st.floats(1.0, 10.0))
def test_property_hic_is_monotone_in_speed(values, factor):
    """Scaling the acceleration by ``k >= 1`` (a faster impact) scales HIC by ``k^2.5 >= 1``."""
    t = 1e-3 * np.arange(len(values))
    a = np.array(values)
    base, _ = hic(t, a)
    scaled, _ = hic(t, factor * a)
    assert scaled >= base
    # the same windows win; the ratio is exact up to rounding of the power
    assert scaled == pytest.approx(factor**2.5 * base, rel=1e-9, abs=1e-12)


@PROPERTY
@given(st.floats(0.05, 5.0), st.floats(1.0, 3.0))
def test_property_rigid_hic_is_monotone_in_speed(v, factor):
    assert hic_rigid(4.0, 4.0, 25e3, factor * v) >= hic_rigid(4.0, 4.0, 25e3, v)


@PROPERTY
@given(signals, st.integers(0, 39), st.sampled_from([math.nan, math.inf, -math.inf]))
def test_property_non_finite_in_means_error_out(values, k, bad):
    a = np.array(values)
    a[k % a.size] = bad
    with pytest.raises(InvalidInputError, match="acceleration_g"):
        hic(1e-3 * np.arange(a.size), a)
