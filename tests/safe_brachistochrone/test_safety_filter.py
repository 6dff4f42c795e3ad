"""The safety filter: never past a bound; its closed form, its OSQP reference and scipy agree."""

import numpy as np
import pytest
from scipy.optimize import minimize

from safe_brachistochrone import InvalidInputError
from safe_brachistochrone.control import FilterSolver, SafetyFilter, closed_form_solution


def _random_step(rng, arm):
    return (
        rng.normal(scale=15.0, size=3),  # tau_C, N m: often past the 100 % capacity (13.8, 26 N m)
        rng.normal(scale=5.0, size=3),  # F_R, N m
        arm.sigma_max * rng.uniform(0.1, 1.0, size=3),  # the law's sigma, N m/rad
        rng.normal(scale=1.5, size=3),  # qdot, rad/s: up to ~5 rad/s, often too fast for 30 %
    )


def test_never_violates_a_bound_and_matches_the_closed_form(arm):
    K_sigma = np.array([4.0, 6.0, 4.0])  # N m/s
    # Tight OSQP tolerances and polishing: the raw answer must be the QP's
    # minimiser to about eps, so the projection onto the bounds only shaves rounding.
    filt = SafetyFilter.from_arm(
        arm,
        K_sigma=K_sigma,
        lo=0.3,
        eps_abs=1e-9,
        eps_rel=1e-9,
        polishing=True,
        solver=FilterSolver.OSQP,
    )
    rng = np.random.default_rng(20260612)
    unmeetable = 0
    for _ in range(2000):
        tau_C, F_R, sigma_law, qdot = _random_step(rng, arm)
        r = filt.filter(tau_C, F_R, sigma_law, qdot)
        assert not r.fallback, r.status
        speed = np.abs(qdot)
        # Exact, no tolerance: the output is projected onto the constraints.
        assert np.all(r.sigma >= filt.sigma_lo) and np.all(r.sigma <= filt.sigma_hi)
        assert np.all(np.abs(r.tau) <= filt.capacity * r.sigma)
        assert np.all(
            r.sigma[r.bound_met] * speed[r.bound_met] <= K_sigma[r.bound_met] * (1 + 1e-15)
        )
        # Where no stiffness is safe at this speed the filter takes the softest.
        np.testing.assert_array_equal(r.sigma[~r.bound_met], filt.sigma_lo[~r.bound_met])
        assert np.array_equal(~r.bound_met, filt.sigma_lo * speed > K_sigma)
        unmeetable += int((~r.bound_met).sum())
        # OSQP's raw answer is inside the bounds to within its tolerance (normalised
        # variables of order one, eps_abs 1e-9; 1e-7 N m leaves room for the scale).
        assert r.raw_violation <= 1e-7
        tau_ref, sigma_ref = filt.reference(tau_C, F_R, sigma_law, qdot)
        np.testing.assert_allclose(r.tau, tau_ref, atol=1e-6)  # N m
        np.testing.assert_allclose(r.sigma, sigma_ref, atol=1e-6)  # N m/rad
    assert unmeetable > 0  # the random states did reach the too-fast case


def test_closed_form_against_scipy(arm):
    rng = np.random.default_rng(3)
    c = arm.torque_per_stiffness
    wt, ws = 1.0 / (c * arm.sigma_max) ** 2, 1.0 / arm.sigma_max**2
    for _ in range(60):
        td = rng.normal(scale=20, size=3)
        sd = arm.sigma_max * rng.uniform(0.1, 1.2, size=3)
        lo = 0.3 * arm.sigma_max
        up = arm.sigma_max * rng.uniform(0.3, 1.0, size=3)
        t, s = closed_form_solution(td, sd, lo, up, c, wt, ws)
        for j in range(3):
            # Normalised variables (tau / (c sigma_max), sigma / sigma_max): order one for SLSQP.
            ts, ss = c[j] * arm.sigma_max[j], arm.sigma_max[j]
            res = minimize(
                lambda x, a=wt[j] * ts**2, b=td[j] / ts, e=ws[j] * ss**2, d=sd[j] / ss: (
                    a * (x[0] - b) ** 2 + e * (x[1] - d) ** 2
                ),
                x0=[0.0, lo[j] / ss],
                bounds=[(None, None), (lo[j] / ss, up[j] / ss)],
                constraints=[
                    {"type": "ineq", "fun": lambda x: x[1] - x[0]},
                    {"type": "ineq", "fun": lambda x: x[1] + x[0]},
                ],
                method="SLSQP",
                options={"ftol": 1e-13, "maxiter": 500},
            )
            assert res.success, res.message
            # SLSQP stops at ftol 1e-13 on a cost of order one: x to about 1e-6 relative.
            np.testing.assert_allclose([t[j] / ts, s[j] / ss], res.x, atol=1e-5)


def test_warm_started_filter_equals_a_fresh_solve(arm):
    filt = SafetyFilter.from_arm(
        arm, K_sigma=5.0, lo=0.68, eps_abs=1e-9, eps_rel=1e-9, solver=FilterSolver.OSQP
    )
    rng = np.random.default_rng(7)
    for _ in range(50):
        step = _random_step(rng, arm)
        r = filt.filter(*step)
        tau_f, sigma_f = filt.fresh_solve(*step)
        np.testing.assert_allclose(r.tau, tau_f, atol=1e-6)
        np.testing.assert_allclose(r.sigma, sigma_f, atol=1e-6)


def test_other_injury_model_as_a_stiffness_bound(arm):
    # A quadratic model sigma v^2 <= 3 (N m rad/s^2): sigma_bound(v) = 3 / v^2.
    def bound(speed):
        with np.errstate(divide="ignore"):
            return np.where(speed > 0, 3.0 / np.maximum(speed, 1e-300) ** 2, np.inf)

    filt = SafetyFilter.from_arm(
        arm, sigma_bound=bound, lo=0.3, eps_abs=1e-9, eps_rel=1e-9, solver=FilterSolver.OSQP
    )
    rng = np.random.default_rng(11)
    for _ in range(300):
        tau_C, F_R, sigma_law, qdot = _random_step(rng, arm)
        r = filt.filter(tau_C, F_R, sigma_law, qdot)
        ok = r.bound_met
        assert np.all(r.sigma[ok] <= bound(np.abs(qdot))[ok])
        np.testing.assert_allclose(
            r.sigma, filt.reference(tau_C, F_R, sigma_law, qdot)[1], atol=1e-6
        )


def test_at_rest_and_within_capacity_the_filter_passes_the_request_through(arm):
    filt = SafetyFilter.from_arm(
        arm, K_sigma=6.0, lo=0.3, eps_abs=1e-9, eps_rel=1e-9, solver=FilterSolver.OSQP
    )
    sigma_law = 0.8 * arm.sigma_max
    tau = np.array([1.0, -5.0, 2.0])  # well inside 0.8 * capacity
    r = filt.filter(tau, np.zeros(3), sigma_law, np.zeros(3))
    np.testing.assert_allclose(r.tau, tau, atol=1e-7)
    np.testing.assert_allclose(r.sigma, sigma_law, atol=1e-7)
    assert r.bound_met.all() and r.status == "solved"


def test_fallback_when_osqp_stops_early(arm):
    # One iteration cannot converge: the closed form takes over and says so.
    filt = SafetyFilter.from_arm(arm, K_sigma=6.0, lo=0.3, max_iter=1, solver="osqp")
    step = (np.array([40.0, -30.0, 20.0]), np.zeros(3), arm.sigma_max, np.array([3.0, 2.0, 1.0]))
    r = filt.filter(*step)
    assert r.fallback and "fallback" in r.status
    tau_ref, sigma_ref = filt.reference(*step)
    np.testing.assert_array_equal(r.tau, tau_ref)
    np.testing.assert_array_equal(r.sigma, sigma_ref)


def test_bad_input(arm):
    with pytest.raises(InvalidInputError, match="exactly one"):
        SafetyFilter.from_arm(arm)
    with pytest.raises(InvalidInputError, match="K_sigma"):
        SafetyFilter.from_arm(arm, K_sigma=-1.0)
    with pytest.raises(InvalidInputError, match="softest"):
        SafetyFilter.from_arm(arm, K_sigma=1.0, lo=0.05)
    with pytest.raises(InvalidInputError, match="K_sigma"):
        SafetyFilter.from_arm(arm, K_sigma=[1.0, 2.0])
    with pytest.raises(InvalidInputError, match="Safety"):
        SafetyFilter.from_safety(arm, 6.0)
    filt = SafetyFilter.from_arm(arm, K_sigma=6.0)
    with pytest.raises(InvalidInputError, match="qdot"):
        filt.filter(np.zeros(3), np.zeros(3), arm.sigma_max, np.zeros(2))
    with pytest.raises(InvalidInputError, match="finite"):
        filt.filter(np.full(3, np.nan), np.zeros(3), arm.sigma_max, np.zeros(3))


def test_public_osqp_path_gives_the_same_answer(arm):
    fast = SafetyFilter.from_arm(arm, K_sigma=6.0, lo=0.3, solver=FilterSolver.OSQP)
    public = SafetyFilter.from_arm(arm, K_sigma=6.0, lo=0.3, solver=FilterSolver.OSQP)
    public.osqp._core = None  # what runs when OSQP's compiled solver object is not reachable
    rng = np.random.default_rng(5)
    for _ in range(100):
        step = _random_step(rng, arm)
        a, b = fast.filter(*step), public.filter(*step)
        np.testing.assert_array_equal(a.tau, b.tau)
        np.testing.assert_array_equal(a.sigma, b.sigma)
        assert a.iterations == b.iterations


def test_benchmark_runs_and_reports_a_baseline():
    from safe_brachistochrone.benchmarks import filter as bench

    out = bench.run(quick=True)
    for stream in ("smooth", "random"):
        figures = out[stream]
        assert figures["fallbacks"] == 0
        assert figures["filter_us_per_step"] > 0 and figures["ratio"] > 0
        # Normalised by c sigma_hi and sigma_hi; OSQP's default eps 1e-6 (measured 5e-6).
        assert figures["max_difference_vs_osqp"] < 1e-4


def test_from_safety_models(arm):
    from safe_brachistochrone.injury.safety import HICSafety, LinearSafety

    linear = SafetyFilter.from_safety(arm, LinearSafety(6.0))
    np.testing.assert_array_equal(linear.K_sigma, 6.0)
    # A coarse injury table (4 points per joint) keeps the test short; the inversion is tested.
    hic = SafetyFilter.from_safety(
        arm, HICSafety(HIC_max=1.0, n_table=4), eps_abs=1e-9, eps_rel=1e-9, solver="osqp"
    )
    rng = np.random.default_rng(2)
    for _ in range(100):
        tau_C, F_R, sigma_law, qdot = _random_step(rng, arm)
        r = hic.filter(tau_C, F_R, sigma_law, qdot)
        bound = hic.sigma_bound(np.abs(qdot))
        assert np.all(r.sigma[r.bound_met] <= bound[r.bound_met])
        np.testing.assert_array_equal(r.bound_met, bound >= hic.sigma_lo)
    # The HIC bound: faster allows less stiffness.
    slow, fast = hic.sigma_bound(np.full(3, 0.5)), hic.sigma_bound(np.full(3, 3.0))
    assert np.all(fast <= slow)


def test_default_tolerances_over_a_wide_range_of_states(arm):
    # Default OSQP settings (eps 1e-6 on variables normalised by the range):
    # torques to +-200 N m (up to 14 times the 100 % capacity), speeds to
    # 20 rad/s, C-forces to 50 N m, the law's stiffness anywhere in [0, 2] x 100 %.
    filt = SafetyFilter.from_arm(arm, K_sigma=[4.0, 6.0, 4.0], lo=0.3, solver=FilterSolver.OSQP)
    rng = np.random.default_rng(17)
    for _ in range(1000):
        step = (
            rng.uniform(-200, 200, 3),
            rng.uniform(-50, 50, 3),
            arm.sigma_max * rng.uniform(0, 2, 3),
            rng.uniform(-20, 20, 3),
        )
        r = filt.filter(*step)
        assert not r.fallback
        assert np.all(np.abs(r.tau) <= filt.capacity * r.sigma)
        tau_ref, sigma_ref = filt.reference(*step)
        # Relative to the ranges c sigma_hi and sigma_hi: 1e-4 (measured 1.4e-5).
        np.testing.assert_allclose(
            r.tau / (filt.capacity * filt.sigma_hi),
            tau_ref / (filt.capacity * filt.sigma_hi),
            atol=1e-4,
        )
        np.testing.assert_allclose(r.sigma / filt.sigma_hi, sigma_ref / filt.sigma_hi, atol=1e-4)
