"""Safety bounds: the smooth fits against the exact tables, casadi evaluation, monotonicity."""

import math

import casadi as ca
import numpy as np
import pytest

from safe_brachistochrone import InvalidInputError, VSAJoint
from safe_brachistochrone.injury import impact, iso15066_max_speed
from safe_brachistochrone.injury.safety import (
    HICSafety,
    ISO15066Safety,
    LinearSafety,
    fit_speed_limit,
)

# A joint whose stiffness range reaches the cover's stiffness (sigma / lever^2 up to 80 kN/m),
# so that the rotor's participation in the impact, and thus the bound, varies a lot.
WIDE = VSAJoint(link_inertia=0.05, rotor_inertia=0.2, torque_max=10.0, sigma_min=5.0, sigma_max=2e4)


def test_linear_is_exact():
    joint = VSAJoint(0.05, 0.05, 10.0, 5.0, 200.0)
    limit = LinearSafety(K_sigma=60.0).for_joint(joint)
    assert limit.v_max(20.0) == 3.0 and limit.fit_error == 0.0
    g = limit.constraints(ca.SX.sym("s"), ca.SX.sym("v"))
    assert len(g) == 2 and all(isinstance(e, ca.SX) for e in g)
    assert limit.violation(20.0, -3.5) == pytest.approx(0.5)


@pytest.mark.parametrize(
    "safety", [HICSafety(0.02), ISO15066Safety("chest"), ISO15066Safety("hand", lever=0.3)]
)
def test_fit_is_conservative_monotone_and_close(safety):
    limit = safety.for_joint(WIDE)
    sig = np.geomspace(WIDE.sigma_min, WIDE.sigma_max, 200)
    fitted = limit.v_max(sig)
    assert np.all(np.diff(fitted) <= 1e-12)  # softer joint, faster allowed
    # Never above the exact table; the stated error is the distance at independent check points.
    assert np.all(limit.v_max(limit.table_sigma) <= limit.table_v_max * (1 + 1e-12))
    # 25 table points over 3.6 decades: PCHIP errs by < 2 % at the midpoints (1.6 % measured for
    # HIC, where the curve has a sharp bend near sigma / lever^2 = K_cov).
    assert 0 <= limit.fit_error < 0.02
    assert np.all(limit.v_max(limit.check_sigma) <= limit.check_v_max * (1 + 1e-12))
    # Against fresh exact simulations at stiffnesses off the table (not used for fitting).
    lever = safety.lever
    for s in (7.0, 330.0, 9000.0):
        v = float(limit.v_max(s)) * lever
        r = impact(
            s / lever**2,
            v,
            WIDE.rotor_inertia / lever**2,
            WIDE.link_inertia / lever**2,
            *(
                (safety.body_mass, safety.K_cov)
                if isinstance(safety, HICSafety)
                else (safety.body.mass, safety.body.stiffness)
            ),
        )
        measure = (
            r.hic / safety.HIC_max
            if isinstance(safety, HICSafety)
            else r.peak_force / safety.body.max_force()
        )
        # At the fitted speed the injury is at most the bound (1e-3 for points between the check
        # points, where the fit is not verified), and at most 2.5 times the fit error below it.
        assert 1 - 2.5 * limit.fit_error - 1e-3 < measure <= 1 + 1e-3
    # The symbolic fit is the numeric one.
    s = ca.SX.sym("s")
    f = ca.Function("f", [s], [limit.v_max(s)])
    assert float(f(123.0)) == pytest.approx(float(limit.v_max(123.0)), rel=1e-14)
    # The bound does depend on stiffness over this range.
    assert fitted[0] > 1.05 * fitted[-1]


def test_iso_rigid_limit_is_the_iso_formula():
    joint = VSAJoint(0.05, 0.2, 10.0, 1e6, 1e6)  # sigma_min = sigma_max: a constant fit
    safety = ISO15066Safety("chest", lever=0.5)
    limit = safety.for_joint(joint)
    v_iso = iso15066_max_speed("chest", (0.05 + 0.2) / 0.25)
    # sigma / lever^2 = 4e6 N/m, 160 times the cover: the rotor lags the link by a relative
    # amount of order K_cov / k = 6e-3 (2e-3 measured).
    assert float(limit.v_max(1e6)) * 0.5 == pytest.approx(v_iso, rel=5e-3)
    assert float(limit.v_max(1e6)) * 0.5 > v_iso  # the elastic robot is never worse


def test_fit_of_an_analytic_curve():
    sigma = np.geomspace(1.0, 1e3, 21)
    exact = lambda s: 3.0 / np.sqrt(s)  # noqa: E731  a power law: log-log linear, fitted exactly
    mid = np.sqrt(sigma[1:] * sigma[:-1])
    limit = fit_speed_limit(sigma, exact(sigma), mid, exact(mid))
    assert limit.fit_error < 1e-12
    assert limit.v_max(17.0) == pytest.approx(3.0 / math.sqrt(17.0), rel=1e-10)
    # A curve with a bump: the fit is the running minimum, hence monotone and conservative.
    bumpy = 1.0 + 0.1 * np.sin(np.log(sigma))
    limit = fit_speed_limit(sigma, bumpy, mid, 1.0 + 0.1 * np.sin(np.log(mid)))
    dense = np.geomspace(1.0, 1e3, 500)
    assert np.all(np.diff(limit.v_max(dense)) <= 1e-15)
    assert np.all(limit.v_max(dense) <= 1.0 + 0.1 * np.sin(np.log(dense)) + 1e-3)


@pytest.mark.parametrize(
    "make,word",
    [
        (lambda: LinearSafety(K_sigma=-1.0), "K_sigma"),
        (lambda: HICSafety(0.0), "HIC_max"),
        (lambda: ISO15066Safety("knee"), "knee"),
        (lambda: HICSafety(1.0, lever=0.0), "lever"),
        (lambda: HICSafety(1.0, n_table=1), "n_table"),
    ],
)
def test_bad_parameters(make, word):
    with pytest.raises(InvalidInputError, match=word):
        make()
