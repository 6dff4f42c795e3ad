"""The fixed-stiffness certificate on a grid of times (``safe_brachistochrone.ocp.certificate``).

The grid and its scan against obvious computations, and the issue's joint at ``N = 50``
(issue 13: 3.76252 s returned "certified" where motions of the same discretisation exist
below it) against the independent LP of ``tests/reference_ocp.py``.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from safe_brachistochrone import LinearSafety, SafeBrachistochrone, VSAJoint
from safe_brachistochrone.ocp.certificate import (
    BISECT_TOL,
    GRID_POINTS_MAX,
    GRID_SPACING,
    fastest_on_grid,
    grid_times,
    spacing,
)
from safe_brachistochrone.ocp.solve import CERTIFICATE_MARGIN
from tests.reference_ocp import (
    fixed_stiffness_time,
    from_project,
    inner_points,
    max_distance,
    time_lower_bound,
)

ROUND = 1e-12  # relative rounding of exp/log on the grid's times


def test_the_grid_is_geometric_from_the_lower_bound_to_the_top():
    grid = grid_times(3.0, 3.5)
    assert grid[0] == 3.0 and grid[-1] == pytest.approx(3.5, rel=ROUND)
    assert np.all(np.diff(grid) > 0)
    assert spacing(grid) <= GRID_SPACING * (1 + 1e-9)  # 1e-9: rounding of the ratio
    # the obvious grid: every 3 (1 + s) ** k below 3.5, then 3.5
    k = math.floor(math.log(3.5 / 3.0) / math.log1p(GRID_SPACING))
    obvious = np.append(3.0 * (1 + GRID_SPACING) ** np.arange(k + 1), 3.5)
    np.testing.assert_allclose(grid, obvious, rtol=ROUND)
    # anchored: a lower top gives a prefix of the same times
    lower = grid_times(3.0, 3.3)
    np.testing.assert_array_equal(lower[:-1], grid[: lower.size - 1])


def test_a_wide_range_widens_the_spacing_and_an_empty_one_has_no_times():
    grid = grid_times(1.0, 100.0)
    assert grid.size == GRID_POINTS_MAX and grid[-1] == pytest.approx(100.0, rel=ROUND)
    assert spacing(grid) == pytest.approx(100.0 ** (1 / (GRID_POINTS_MAX - 1)) - 1, rel=1e-9)
    assert grid_times(2.0, 2.0).size == 0 and grid_times(2.0, 1.0).size == 0


def _islands(*intervals):
    """An LP stand-in: a 'motion' (the time itself) inside the union of ``intervals``."""
    return lambda T: np.array([T]) if any(a <= T <= b for a, b in intervals) else None


def test_the_scan_finds_the_fastest_island_and_bisects_to_its_edge():
    # Feasible on [1.05, 1.06] and from 1.2 up; the grid from 1 to 1.3.
    grid, known = grid_times(1.0, 1.3), {}
    T, z = fastest_on_grid(_islands((1.05, 1.06), (1.2, math.inf)), grid, known)
    assert z[0] == T and 1.05 <= T <= 1.05 * (1 + BISECT_TOL)
    # the obvious answer: the first feasible grid time, and every time asked below it is not
    first = min(t for t in grid if 1.05 <= t <= 1.06)
    assert T <= first and all(known[t][1] is None for t in grid if t < first)
    assert fastest_on_grid(_islands((1.4, 2.0)), grid, {}) is None


def test_an_island_narrower_than_the_spacing_can_be_missed():
    # What the certificate does not prove: an island between two grid times is not seen.
    grid = grid_times(1.0, 1.3)
    a = grid[1] * (1 + 0.2 * GRID_SPACING)
    T, _ = fastest_on_grid(_islands((a, a * (1 + 0.2 * GRID_SPACING)), (1.2, 9.0)), grid, {})
    assert T >= 1.2 * (1 - BISECT_TOL)


JOINT = VSAJoint(
    link_inertia=0.05, rotor_inertia=0.05, torque_max=10.0, sigma_min=200.0, sigma_max=200.0
)
SAFETY = LinearSafety(K_sigma=60.0)
SAME_MODEL = 1e-3  # relative, between the project's transcription (RK4 substeps) and the
# reference LP (exact flow, speed at 24 points an interval); the judge's 1 % / 10.
REST = 1e-5  # rad, rad/s: the end state of the simulated motion off rest at qf (measured
# 2.7e-7: the LP's feasibility tolerance 1e-7 through the flow)
SPEED = 1e-6  # relative excess over the speed limit on the simulated motion (measured 8e-12)


def _simulate(sol, sigma):
    """The exact elastic joint driven by the solution's piecewise-constant torques
    (DOP853 at 1e-12): the end state and the largest |qdot| on 200 points an interval."""
    u, t, x, fastest = np.asarray(sol.u).ravel(), np.asarray(sol.t), np.zeros(4), 0.0
    J_l, J_r = JOINT.link_inertia, JOINT.rotor_inertia
    for k, u_k in enumerate(u):
        f = lambda _, x, u_k=u_k: [  # noqa: E731
            x[1], sigma * (x[2] - x[0]) / J_l, x[3], (u_k - sigma * (x[2] - x[0])) / J_r
        ]  # fmt: skip
        span = (t[k], t[k + 1])
        run = solve_ivp(f, span, x, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
        fastest = max(fastest, float(np.max(np.abs(run.sol(np.linspace(*span, 200))[1]))))
        x = run.y[:, -1]
    return x, fastest


def test_the_issues_joint_is_not_certified_at_a_local_minimum():
    # At N = 50 the reference LP's D_N(T) (distance reachable at rest-to-rest time T) has
    # islands of feasible T (measured on 200 times from 3.45 to 3.78 s: >= dq near 3.512,
    # 3.581-3.586, 3.651-3.660, 3.718-3.739 and above 3.761 s). IPOPT stops at 3.76252 s;
    # the grid certificate finds the island at omega h = 2 pi (3.5115 s), where both LPs
    # are ill-conditioned (the reference's D_N jumps between 1e-4 and 1.03 within 0.01 %),
    # so the motion is checked by simulating it. fixed_stiffness_time's Brent search
    # returns one crossing (3.71891 s), not the smallest: an upper bound here.
    problem = SafeBrachistochrone(JOINT, SAFETY, 0.0, 1.0, N=50)
    sol = problem.solve()
    assert sol.success, sol.failure
    assert "at any of" in sol.guard and "local minima at 3.76252" in sol.guard
    ref = from_project(JOINT, SAFETY, 0.0, 1.0, 50)
    assert sol.T <= fixed_stiffness_time(ref).T * (1 + SAME_MODEL)
    x, fastest = _simulate(sol, JOINT.sigma_max)
    np.testing.assert_allclose(x, [1.0, 0.0, 1.0, 0.0], atol=REST)
    assert fastest <= float(ref.v_max(JOINT.sigma_max)) * (1 + SPEED)
    # and the reference LP finds no motion at the certificate's grid times either
    m = inner_points(ref, JOINT.sigma_max, time_lower_bound(ref))
    grid = grid_times(problem.T_lower, (1 - CERTIFICATE_MARGIN) * sol.T)
    reach = [max_distance(ref, JOINT.sigma_max, T, m)[0] for T in grid]
    assert max(reach) < ref.dq * (1 - SAME_MODEL), max(reach)
