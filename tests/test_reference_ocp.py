"""The fixed-stiffness reference (:mod:`tests.reference_ocp`) checked on its own: the rigid
limit, convergence in ``N``, the independently published figure, and a brute-force
re-simulation of its optimal torque."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from safe_brachistochrone import LinearSafety, VSAJoint
from tests.reference_ocp import (
    Family,
    fixed_stiffness_time,
    from_project,
    inner_points,
    problem_family,
    rigid_time,
    system_matrices,
    time_lower_bound,
)

J_L = J_R = 0.05
U_MAX = 10.0
ISSUE_JOINT = VSAJoint(
    link_inertia=J_L, rotor_inertia=J_R, torque_max=U_MAX, sigma_min=200.0, sigma_max=200.0
)
ISSUE_SAFETY = LinearSafety(K_sigma=60.0)


def _problem(sigma: float, v: float, N: int):
    """The ``J_L, J_R, U_MAX`` joint at fixed ``sigma`` with the speed limit ``v`` rad/s over
    1 rad (``K_sigma = v sigma``)."""
    return from_project(VSAJoint(J_L, J_R, U_MAX, sigma, sigma), LinearSafety(v * sigma), 0, 1, N)


@pytest.mark.parametrize("v_fraction", [2.0, 0.6])
def test_stiffer_joints_tend_to_the_rigid_closed_form(v_fraction):
    """``T_N(sigma) -> `` the rigid bang-bang time (a speed limit twice its peak speed) or
    trapezoid time (``v`` = 0.6 of the bang-bang peak speed) as ``sigma`` grows.

    Tolerance, below: the discretised rigid optimum lies in ``[T_r, T_r / (1 - 2 / N)]``
    (round the acceleration and the braking phase up to whole intervals, one partial
    torque each: at most ``2 h`` more); the elastic joint adds a fraction of its natural
    period ``2 pi / omega`` (the rotor winds the spring up at each switch), measured
    below 0.02 periods on these joints and held to 0.05.
    """
    N = 100
    v_peak = math.sqrt(1.0 * U_MAX / (J_L + J_R))
    v = v_fraction * v_peak
    T_rigid = rigid_time(J_L + J_R, U_MAX, 1.0, v)
    gaps = []
    for sigma in (1e3, 1e4, 1e5):
        T = fixed_stiffness_time(_problem(sigma, v, N)).T
        period = 2 * math.pi / math.sqrt(sigma * (1 / J_L + 1 / J_R))
        grid = 0.0 if v >= v_peak else 2.0 / (N - 2)  # N even: bang-bang lies on the grid
        gap = T / T_rigid - 1.0
        # Below by no more than HiGHS's feasibility tolerance (1e-7) and Brent's rtol (1e-6).
        assert -2e-6 <= gap <= grid + 0.05 * period / T_rigid, (sigma, T, T_rigid)
        gaps.append(gap)
    assert gaps[-1] < gaps[0]


@pytest.fixture(scope="module")
def issue_times() -> dict[int, float]:
    """The issue's joint at ``N = 100, 200, 400, 800``, s."""
    return {
        N: fixed_stiffness_time(from_project(ISSUE_JOINT, ISSUE_SAFETY, 0.0, 1.0, N)).T
        for N in (100, 200, 400, 800)
    }


def test_the_minimum_time_converges_in_N(issue_times):
    """``N, 2N, 4N, 8N``: the time falls and the steps shrink. (A doubled grid has all the
    coarse grid's controls; it checks the speed at points at least as dense, which could
    cost a little time, but far less than the freedom it gains.)"""
    T = [issue_times[N] for N in (100, 200, 400, 800)]
    steps = np.diff(T)
    assert np.all(steps < 0), T
    assert np.all(np.abs(steps[1:]) < np.abs(steps[:-1])), T


def test_the_issue_figure_from_an_independent_multiple_shooting_solve(issue_times):
    """``T = 3.3565`` s at ``N = 800`` (direct multiple shooting, quoted to 4 decimals).

    Ours is 3.356496 s. Tolerance 1e-4 s: the quote's rounding (5e-5 s) and where the bound
    is checked (there at the nodes and RK4 substeps, here at the nodes and the exact
    state inside each interval; at ``N = 400`` the two checks differ by 2e-6 s in ``T``).
    """
    assert issue_times[800] == pytest.approx(3.3565, abs=1e-4)
    # The rigid trapezoid at 60 / 200 = 0.3 rad/s is a lower bound: 3.3363 s.
    assert issue_times[800] > rigid_time(J_L + J_R, U_MAX, 1.0, 0.3)


def test_its_optimal_torque_re_simulated_is_safe_and_arrives_at_rest():
    """Brute force: ``solve_ivp`` (DOP853) on the optimal ``u``, interval by interval.

    End state at rest at ``qf`` to 1e-6 (rad, rad/s; HiGHS's feasibility tolerance 1e-7
    on states of order 1, times the few-times growth over the motion); ``|u| <= u_max``
    exactly (scaled from ``|w| <= 1``); the speed at the checked points within
    ``v (1 + 1e-6)``, and between them within ``v + M delta / 2`` (``M`` the largest
    ``|qdd|``, ``delta`` the spacing of the checked points: a function with slope at most
    ``M`` that is at most ``v`` at both ends of a step of ``delta`` exceeds ``v`` by at
    most ``M delta / 2`` inside).
    """
    p = from_project(ISSUE_JOINT, ISSUE_SAFETY, 0.0, 1.0, 100)
    opt = fixed_stiffness_time(p)
    m = inner_points(p, p.sigma_max, time_lower_bound(p))
    A, B = system_matrices(p, p.sigma_max)
    v = 60.0 / p.sigma_max
    h = opt.T / p.N
    x, checked, dense, qdd = np.array([0.0, 0, 0, 0]), [], [], []
    for k in range(p.N):
        sol = solve_ivp(
            lambda t, y, k=k: A @ y + B * opt.u[k],
            (0, h),
            x,
            method="DOP853",
            rtol=1e-11,
            atol=1e-13,
            dense_output=True,
        )
        checked.append(sol.sol(np.arange(m) * h / m)[1])
        fine = sol.sol(np.linspace(0, h, 41))
        dense.append(fine[1])
        qdd.append((A @ fine + B[:, None] * opt.u[k])[1])
        x = sol.y[:, -1]
    assert np.allclose(x, [1.0, 0.0, 1.0, 0.0], atol=1e-6), x
    assert np.max(np.abs(opt.u)) <= U_MAX
    assert np.max(np.abs(checked)) <= v * (1 + 1e-6)
    M = np.max(np.abs(qdd))
    assert np.max(np.abs(dense)) <= v + M * h / m / 2
    # The node states of the reference are those of the simulation (same exact maps).
    assert np.allclose(opt.x[-1], x, atol=1e-6)


@pytest.mark.parametrize("kind", [Family.FIXED, Family.VARIABLE, Family.LONG])
def test_the_families_draw_what_they_say(kind):
    """Ranges, reproducibility, an injury bound that binds in some problems and not in
    others, and long motions many natural periods long: at least 5 periods of the softest
    stiffness within the lower bound on ``T``, 10 or more in half of them (the
    linear-bound kinds: no injury table to compute)."""
    family = problem_family(5, 30, kind)
    assert [p.label for p in family] == [p.label for p in problem_family(5, 30, kind)]
    assert [p.qf for p in family[:10]] == [p.qf for p in problem_family(5, 10, kind)]
    binds, periods = [], []
    for p in family:
        assert 0.01 <= p.J_l <= 0.2 and 0.01 <= p.J_r <= 0.2 and 2 <= p.u_max <= 20
        assert 20 <= p.sigma_max <= 2000 and 0.1 * p.sigma_max <= p.sigma_min <= p.sigma_max
        assert 0.2 <= p.dq <= 2 and 25 <= p.N <= 400
        assert p.fixed == (kind is Family.FIXED) or kind is Family.LONG
        v_peak = math.sqrt(p.dq * p.u_max / (p.J_l + p.J_r))  # rigid bang-bang peak speed
        binds.append(float(p.v_max(p.sigma_max)) < v_peak)
        omega = math.sqrt(p.sigma_min * (1 / p.J_l + 1 / p.J_r))  # the slowest oscillation
        periods.append(time_lower_bound(p) * omega / (2 * math.pi))
    if kind is Family.LONG:
        assert all(binds) and min(periods) >= 5 and np.median(periods) >= 10, periods
    else:
        assert 0 < sum(binds) < len(binds)
