"""The antagonistic McKibben pair: forces, torque, stiffness, the inverse, the simplified joint."""

from __future__ import annotations

import math

import numpy as np
import pytest

from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.hardware.mckibben import McKibbenBank
from safe_brachistochrone.hardware.vsa import VSAJoint

EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def pair(arm):
    return arm.actuators[1]  # the shoulder: the strongest muscles


def _random_pressures(pair, rng, n):
    """Pressures uniformly inside the polygon 0 <= P_i <= P_max, P_t_min <= P_t <= P_t_max."""
    out = []
    while len(out) < n:
        p = rng.uniform(0.0, pair.muscle_pressure_max, 2)
        if pair.total_pressure_min <= p.sum() <= pair.total_pressure_max:
            out.append(p)
    p = np.array(out)
    return p[:, 0], p[:, 1]


def test_muscle_force_is_tondu_lopez(pair):
    eps = 0.1
    expected = math.pi * pair.muscle_radius**2 * 3e5 * (pair.a * (1 - eps) ** 2 - pair.b)
    assert pair.muscle_force(3e5, eps) == pytest.approx(expected, rel=1e-14)
    # A pressurised muscle would pull with zero force at its free contraction (past the
    # model's range here, so checked on the bracket f(eps) = a (1 - eps)^2 - b).
    assert pair.a * (1 - pair.free_contraction) ** 2 - pair.b == pytest.approx(0.0, abs=1e-12)
    assert pair.a == pytest.approx(3 / math.tan(math.radians(23.0)) ** 2)


def test_muscle_force_refuses_out_of_range_and_clamps_on_request(pair):
    with pytest.raises(InvalidInputError, match=r"contraction .* outside \[0, 0.3\]"):
        pair.muscle_force(1e5, 0.35)
    with pytest.raises(InvalidInputError, match="pressure must be finite and >= 0"):
        pair.muscle_force(-1.0, 0.1)
    with pytest.raises(InvalidInputError, match="pressure"):
        pair.muscle_force(np.nan, 0.1)
    assert pair.muscle_force(1e5, 0.35, clip=True) == pair.muscle_force(1e5, 0.30)
    with pytest.raises(InvalidInputError, match=r"joint angle\(s\) \[2.0\] rad"):
        pair.torque(1e5, 1e5, 2.0)


def test_torque_signs(pair):
    assert pair.torque(2e5, 2e5, 0.0) == pytest.approx(0.0, abs=1e-12)
    assert pair.torque(3e5, 1e5, 0.0) > 0  # muscle 1 pulls towards +q
    assert pair.torque(2e5, 2e5, 0.3) < 0  # equal pressures: a spring back to q = 0
    # Largest torque at 100 %: one muscle full, the other empty; the documented 26 N m.
    assert pair.torque(pair.total_pressure_max, 0.0, 0.0) == pytest.approx(26.04, abs=0.01)


def test_stiffness_is_minus_the_torque_derivative(pair):
    # tau is quadratic in q, so the central difference has no truncation error, only
    # round-off: a few ulp of the two muscle terms c P_i f(eps_i) (which cancel in tau),
    # divided by 2h.
    rng = np.random.default_rng(3)
    h = 1e-5
    p1, p2 = _random_pressures(pair, rng, 200)
    q = rng.uniform(-1.5, 1.5, 200)
    e1, e2 = pair.contractions(q)
    term_scale = pair._c * (p1 * np.abs(pair._f(e1)) + p2 * np.abs(pair._f(e2)))
    fd = -(pair.torque(p1, p2, q + h) - pair.torque(p1, p2, q - h)) / (2 * h)
    tol = 8 * EPS * term_scale / h
    assert np.all(np.abs(fd - pair.stiffness(p1, p2, q)) <= tol)
    assert pair.stiffness(pair.total_pressure_max, 0.0, 0.0) == pytest.approx(pair.sigma_max)


def test_stiffness_with_clipping_is_still_the_derivative(pair):
    # Past the valid angle the contracted muscle is held at max_contraction: its force is
    # constant, so only the other muscle gives stiffness.
    q = pair.valid_angle + 0.1
    h = 1e-5
    fd = -(pair.torque(2e5, 1e5, q + h, clip=True) - pair.torque(2e5, 1e5, q - h, clip=True)) / (
        2 * h
    )
    assert pair.stiffness(2e5, 1e5, q, clip=True) == pytest.approx(fd, rel=1e-7)


def test_elastic_energy_is_the_torque_potential(pair):
    # V is cubic in q: central-difference truncation error h^2/6 |V'''| = h^2/6 |tau''|,
    # |tau''| = 2 c a (r/L0)^2 |P1 - P2|; on top, round-off of the terms
    # (c / (r/L0)) P_i F(eps), |F| <= a/3 + b, divided by 2h.
    rng = np.random.default_rng(4)
    h = 1e-4
    p1, p2 = _random_pressures(pair, rng, 200)
    q = rng.uniform(-1.5, 1.5, 200)
    fd = -(pair.elastic_energy(p1, p2, q + h) - pair.elastic_energy(p1, p2, q - h)) / (2 * h)
    tau2 = 2 * pair._c * pair.a * pair._rL**2 * np.abs(p1 - p2)
    term_scale = pair._c / pair._rL * (p1 + p2) * (pair.a / 3 + pair.b)
    tol = h**2 / 6 * tau2 + 8 * EPS * term_scale / h
    assert np.all(np.abs(fd - pair.torque(p1, p2, q)) <= tol)
    assert pair.elastic_energy(3e5, 1e5, 0.0) == 0.0


def test_pressures_for_inverts_torque_and_stiffness(pair):
    rng = np.random.default_rng(5)
    p1, p2 = _random_pressures(pair, rng, 500)
    q = rng.uniform(-1.5, 1.5, 500)
    tau = pair.torque(p1, p2, q)
    sigma = pair.stiffness(p1, p2, q)
    sol = pair.pressures_for(tau, sigma, q)
    assert not np.any(sol.saturated)
    assert np.allclose(sol.P1, p1, rtol=0, atol=1e-9 * pair.muscle_pressure_max)
    assert np.allclose(sol.P2, p2, rtol=0, atol=1e-9 * pair.muscle_pressure_max)
    assert np.allclose(sol.tau, tau, rtol=1e-12, atol=1e-12)
    assert np.allclose(sol.sigma, sigma, rtol=1e-12)


def test_pressures_for_refuses_non_finite_commands(pair):
    with pytest.raises(InvalidInputError, match="finite tau"):
        pair.pressures_for(np.nan, 5.0, 0.0)
    with pytest.raises(InvalidInputError, match="finite sigma"):
        pair.pressures_for(1.0, np.inf, 0.0)
    with pytest.raises(InvalidInputError, match="finite q"):
        pair.pressures_for(1.0, 5.0, np.array([0.0, np.nan]))


def test_saturation_is_reported(pair):
    cap = pair.torque_capacity(pair.sigma_max * 0.5)
    sol = pair.pressures_for(2 * cap, pair.sigma_max * 0.5, 0.0)
    assert sol.torque_saturated and not sol.stiffness_saturated
    assert sol.pressure_saturated  # the exact solution wanted a negative P2
    assert sol.tau == pytest.approx(cap, rel=1e-12)
    assert sol.sigma == pytest.approx(pair.sigma_max * 0.5, rel=1e-12)
    sol = pair.pressures_for(0.0, 2 * pair.sigma_max, 0.0)
    assert sol.stiffness_saturated and sol.total_pressure_saturated and not sol.torque_saturated
    assert sol.sigma == pytest.approx(pair.sigma_max, rel=1e-12)
    assert sol.tau == pytest.approx(0.0, abs=1e-9)
    sol = pair.pressures_for(-1.0, 0.0, 0.2)
    assert (
        sol.stiffness_saturated and sol.total_pressure_saturated
    )  # a zero stiffness is below P_t min
    assert sol.total_pressure >= pair.total_pressure_min * (1 - 1e-12)
    exact = pair.pressures_for(1.0, pair.sigma_max * 0.6, 0.1)
    assert not exact.saturated


def test_saturated_solution_matches_brute_force(pair):
    """Clamped commands against dense searches of the pressure polygon (slow, obvious)."""
    rng = np.random.default_rng(6)
    pm = pair.muscle_pressure_max
    grid = np.linspace(0.0, pm, 801)
    g1, g2 = np.meshgrid(grid, grid, indexing="ij")
    inside = (g1 + g2 >= pair.total_pressure_min) & (g1 + g2 <= pair.total_pressure_max)
    P1, P2 = g1[inside], g2[inside]
    step = grid[1] - grid[0]
    # Moving one grid step in one pressure changes sigma by at most k0 step and tau by
    # at most c max(f) step: the grid's extremes are that close to the true ones.
    sigma_cell = pair._k0 * step
    tau_cell = pair._c * pair._f(0.0) * step
    line_p1 = np.linspace(0.0, pm, 400001)
    for _ in range(25):
        q = rng.uniform(-1.5, 1.5)
        sigma_all = pair.stiffness(P1, P2, q)
        tau_all = pair.torque(P1, P2, q)
        lo, hi = pair.stiffness_range(q)
        assert lo - 1e-9 <= sigma_all.min() <= lo + 2 * sigma_cell
        assert hi - 2 * sigma_cell <= sigma_all.max() <= hi + 1e-9
        sigma = rng.uniform(0.5 * lo, 1.2 * hi)
        tau = rng.uniform(-40.0, 40.0)
        sigma_c = min(max(sigma, lo), hi)
        t_lo, t_hi = pair.torque_range(sigma_c, q)
        allowed = sigma_all <= sigma_c
        if allowed.sum() > 100:  # the region is not a sliver the grid misses
            assert t_hi - 2 * tau_cell <= tau_all[allowed].max() <= t_hi + 1e-9
            assert t_lo - 1e-9 <= tau_all[allowed].min() <= t_lo + 2 * tau_cell
        sol = pair.pressures_for(tau, sigma, q)
        assert sol.tau == pytest.approx(min(max(tau, t_lo), t_hi), abs=1e-9)
        assert sol.torque_saturated == (not t_lo <= tau <= t_hi)
        assert sol.sigma <= sigma_c * (1 + 1e-9)  # never stiffer than asked
        assert 0 <= sol.P1 <= pm and 0 <= sol.P2 <= pm
        assert (
            pair.total_pressure_min * (1 - 1e-9)
            <= sol.total_pressure
            <= pair.total_pressure_max * (1 + 1e-9)
        )
        # The stiffest pressures on the line of constant torque, not above sigma_c.
        e1, e2 = pair.contractions(q)
        f1, f2 = pair._f(e1), pair._f(e2)
        line_p2 = (line_p1 * f1 - sol.tau / pair._c) / f2
        ok = (line_p2 >= 0) & (line_p2 <= pm)
        ok &= (line_p1 + line_p2 >= pair.total_pressure_min) & (
            line_p1 + line_p2 <= pair.total_pressure_max
        )
        line_sigma = pair.stiffness(line_p1[ok], line_p2[ok], q)
        line_step = (line_p1[1] - line_p1[0]) * pair._k0 * 2
        # No admissible point on the line is stiffer than the solution (up to one sample step).
        assert not np.any((line_sigma > sol.sigma + line_step) & (line_sigma <= sigma_c))
        assert sol.stiffness_saturated == (abs(sol.sigma - sigma) > 1e-6 * (sigma + pair._k0 * pm))


def test_torque_capacity_softer_is_weaker(pair):
    sigma = np.linspace(pair.sigma_min, pair.sigma_max, 50)
    cap = pair.torque_capacity(sigma)
    assert np.allclose(cap, pair.torque_per_stiffness * sigma, rtol=1e-12)
    assert np.all(np.diff(cap) > 0)
    lo, hi = pair.torque_range(sigma, 0.0)
    assert np.allclose(lo, -hi, rtol=1e-12)
    # Asymmetric away from q = 0, mirrored by symmetry.
    assert np.allclose(
        pair.torque_range(sigma, 0.4)[0], -pair.torque_capacity(sigma, -0.4), rtol=1e-12
    )


def test_bank_matches_each_pair(arm):
    bank = McKibbenBank(arm.actuators)
    rng = np.random.default_rng(8)
    q = rng.uniform(-1.0, 1.0, (20, 3))
    tau = rng.uniform(-20.0, 20.0, (20, 3))
    sigma = rng.uniform(0.0, 12.0, (20, 3))
    sol = bank.pressures_for(tau, sigma, q)
    for j, pair in enumerate(arm.actuators):
        ref = pair.pressures_for(tau[:, j], sigma[:, j], q[:, j])
        for name in ("P1", "P2", "tau", "sigma", "torque_saturated", "stiffness_saturated"):
            assert np.array_equal(getattr(sol, name)[:, j], getattr(ref, name)), name
        assert np.array_equal(
            bank.torque(sol.P1, sol.P2, q)[:, j], pair.torque(sol.P1[:, j], sol.P2[:, j], q[:, j])
        )
    with pytest.raises(InvalidInputError):
        McKibbenBank([])


def test_simplified_joint_against_full_model(arm):
    """How far the optimiser's joint (sigma proportional to P_t, linear torque) is from the pair.

    Working range: each joint within its URDF limits, P_t in [total_pressure_min,
    total_pressure_max], every split of P_t between the muscles. The module
    docstring derives the bounds d / (1 - eps0) (stiffness, relative) and
    a d^2 / f(eps0) (torque, relative to the capacity at 100 %), d = r |q|max / L0;
    the measured maxima must reach them (they are attained with one muscle
    empty at a joint limit) and never exceed them.
    """
    model = arm.model
    report = []
    for j, pair in enumerate(arm.actuators):
        q = np.linspace(model.lowerPositionLimit[j], model.upperPositionLimit[j], 61)[:, None, None]
        pt = np.linspace(pair.total_pressure_min, pair.total_pressure_max, 31)[None, :, None]
        split = np.linspace(0.0, 1.0, 41)[None, None, :]
        p1, p2 = pt * split, pt * (1 - split)
        full_s = pair.stiffness(p1, p2, q)
        simple_s = pair.simplified_stiffness(p1, p2) + 0 * q
        stiff_err = float(np.max(np.abs(full_s - simple_s) / simple_s))
        capacity = pair.torque_capacity(pair.sigma_max)
        torque_err = (
            float(np.max(np.abs(pair.torque(p1, p2, q) - pair.simplified_torque(p1, p2, q))))
            / capacity
        )
        d = pair._rL * np.max(np.abs(q))
        stiff_bound = d / (1 - pair.rest_contraction)
        torque_bound = pair.a * d**2 / pair._f(pair.rest_contraction)
        report.append((arm.joint_names[j], stiff_err, stiff_bound, torque_err, torque_bound))
        assert stiff_bound * 0.999 <= stiff_err <= stiff_bound * (1 + 1e-9)
        assert torque_bound * 0.999 <= torque_err <= torque_bound * (1 + 1e-9)
    for name, se, sb, te, tb in report:
        print(
            f"{name}: stiffness error {se:.2%} (bound {sb:.2%}), "
            f"torque error {te:.2%} of capacity (bound {tb:.2%})"
        )
    # The shipped arm: at most 14.8 % in stiffness, 4.8 % of capacity in torque (|q| = 1.5 rad).
    assert max(r[1] for r in report) < 0.148 and max(r[3] for r in report) < 0.048


def test_to_vsa_joint(arm):
    pair = arm.actuators[1]
    joint = pair.to_vsa_joint(0.05)
    assert isinstance(joint, VSAJoint)
    assert joint.sigma_max == pytest.approx(pair.sigma_max)
    assert joint.sigma_min == pytest.approx(pair.sigma_min)
    assert joint.torque_max == pytest.approx(pair.torque_capacity(pair.sigma_max))
    assert joint.rotor_inertia == pair.rotor_inertia and joint.link_inertia == 0.05
    # Simplified torque is the VSA's sigma (theta - q).
    p1, p2, q = 3e5, 1e5, 0.2
    sigma_s = pair.simplified_stiffness(p1, p2)
    theta = pair._c * pair._f(pair.rest_contraction) * (p1 - p2) / sigma_s
    assert pair.simplified_torque(p1, p2, q) == pytest.approx(sigma_s * (theta - q), rel=1e-12)
