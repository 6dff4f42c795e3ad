"""The arm's safe brachistochrone on motions nobody tuned: seeded random rest-to-rest
motions inside the joint limits, each solve re-checked against a finer integration.

The reference is the re-check itself (a 16 times finer RK4 of the plant's ODE on each
interval, independent of the collocation) and, for the mesh, a solve on a twice finer
collocation mesh: Hermite-Simpson's error falls as ``h^4``, so the two must agree on
``T`` to the re-check's tolerance.
"""

from dataclasses import replace

import numpy as np
import pytest

from safe_brachistochrone import HICSafety, ISO15066Safety, LinearSafety, SafeBrachistochrone
from safe_brachistochrone.errors import InfeasibleProblem, InvalidInputError
from safe_brachistochrone.ocp import solve as solve_module
from safe_brachistochrone.ocp.modes import StartKind
from safe_brachistochrone.ocp.recheck import CHECK_TOLERANCES
from safe_brachistochrone.ocp.solution import WarmStart
from safe_brachistochrone.ocp.solve import SLOWER_STARTS, _finer_segments, at_rest

SAFETIES = {
    "linear": lambda: LinearSafety(K_sigma=6.0),
    "hic": lambda: HICSafety(HIC_max=100.0),
    "iso": lambda: ISO15066Safety("chest"),
}


def random_motions(arm, count: int, seed: int = 2026):
    """``count`` rest-to-rest motions, both ends uniform in the middle 80 % of the limits."""
    lo, hi = arm.model.lowerPositionLimit, arm.model.upperPositionLimit
    rng = np.random.default_rng(seed)
    inner = lambda: lo + (hi - lo) * (0.1 + 0.8 * rng.random(lo.size))  # noqa: E731
    return [(inner(), inner()) for _ in range(count)]


def test_one_segment_is_the_plain_hermite_simpson_and_segments_are_checked(arm):
    q0, qf = random_motions(arm, 1)[0]
    one = SafeBrachistochrone.for_arm(arm, LinearSafety(K_sigma=6.0), q0, qf, N=10, segments=1)
    three = SafeBrachistochrone.for_arm(arm, LinearSafety(K_sigma=6.0), q0, qf, N=10, segments=3)
    n, N = arm.nq, 10
    # Decision vector: T, X, S, U, A at the nodes, and 2M - 1 inner points per interval.
    base = 1 + 4 * n * (N + 1) + n * (N + 1) + n * N + n * (N + 1)
    assert one.nlp("rest").layout.size == base + 5 * n * N
    assert three.nlp("rest").layout.size == base + 5 * n * N * 5
    for bad in (0, -2, 1.5, True):
        with pytest.raises(InvalidInputError, match="segments"):
            SafeBrachistochrone.for_arm(arm, LinearSafety(K_sigma=6.0), q0, qf, N=10, segments=bad)


def test_finer_segments_follow_the_error_orders():
    tol = {"dynamics": 1e-3, "injury": 1e-2}
    # 16 times the dynamics tolerance: (2 * 16) ** 0.25 = 2.38 times the segments.
    assert _finer_segments(2, {"dynamics": 16 * tol["dynamics"], "injury": 0.0}) == 5
    # The injury excess falls as h^2: 8 % over -> (2 * 8) ** 0.5 = 4 times (the cap).
    assert _finer_segments(3, {"dynamics": 0.0, "injury": 0.08}) == 12
    # Always at least one more; never more than four times as many.
    assert _finer_segments(4, {"dynamics": 1.01e-3, "injury": 0.0}) == 5
    assert _finer_segments(1, {"dynamics": 1e3, "injury": 0.0}) == 4


def test_a_random_motion_that_failed_at_one_segment_succeeds_and_is_converged(arm):
    # The first seeded motion at full stiffness: with one Hermite-Simpson segment per
    # interval its node states were 3.4 % off the finer integration at N = 100 (the
    # rotors' 61 rad/s oscillation, about one collocation point per 0.6 rad of phase).
    q0, qf = random_motions(arm, 1)[0]
    problem = SafeBrachistochrone.for_arm(
        arm, LinearSafety(K_sigma=6.0), q0, qf, N=100, sigma_floor=1.0
    )
    sol = problem.solve()
    assert sol.success, sol.failure
    assert problem.segments >= 2
    # A mesh twice as fine moves T by less than the dynamics tolerance (1e-3, relative):
    # the solve is converged in the mesh, not only consistent with the re-check.
    finer = SafeBrachistochrone.for_arm(
        arm, LinearSafety(K_sigma=6.0), q0, qf, N=100, sigma_floor=1.0,
        segments=2 * problem.segments,
    ).solve()  # fmt: skip
    assert finer.success, finer.failure
    assert abs(sol.T - finer.T) <= 1e-3 * finer.T


def test_a_random_motion_under_iso_with_variable_stiffness_keeps_its_bound(arm):
    # The first seeded motion under ISO/TS 15066 (chest) with the stiffness free: its
    # re-check (a 16 times finer RK4, the bound at every fine substep) passes, so the
    # motion keeps the impact points below the standard's speed within 1 %.
    q0, qf = random_motions(arm, 1)[0]
    problem = SafeBrachistochrone.for_arm(arm, ISO15066Safety("chest"), q0, qf, N=100)
    sol = problem.solve()
    assert sol.success, (sol.failure, sol.guard)
    assert sol.violations["injury"] <= CHECK_TOLERANCES["injury"]


@pytest.mark.slow
@pytest.mark.parametrize("floor", [1.0, None], ids=["fixed", "variable"])
@pytest.mark.parametrize("bound", sorted(SAFETIES))
def test_nine_of_ten_random_motions_succeed(arm, bound, floor):
    motions = random_motions(arm, 10)
    outcomes = []
    for q0, qf in motions:
        problem = SafeBrachistochrone.for_arm(
            arm, SAFETIES[bound](), q0, qf, N=100, sigma_floor=floor
        )
        try:
            sol = problem.solve()
        except InfeasibleProblem as exc:  # reported after every start: counts as a failure
            outcomes.append((False, str(exc)))
            continue
        outcomes.append((sol.success, sol.failure))
    # Nine of ten with the re-check: a solve may fail, but not more than one of ten.
    assert sum(ok for ok, _ in outcomes) >= 9, outcomes


class _ScriptedSolver:
    """Stands in for ``run_solver``: each call records the final time of its start (s)
    and plays the next outcome: an infeasibility report, a solution with a status, or
    the rest solution (a success)."""

    def __init__(self, problem, outcomes):
        self.problem, self.outcomes, self.start_T = problem, list(outcomes), []

    def __call__(self, problem, start, profile, expand, z0, *args, **kwargs):
        self.start_T.append(float(z0[0] * problem.nlp(start).scale[0]))
        outcome = self.outcomes.pop(0)
        if outcome == "infeasible":
            raise InfeasibleProblem("ipopt reports the problem infeasible (scripted)")
        if outcome == "unresolved":  # converged, its nodes 2e-3 off the finer integration
            rest = at_rest(problem)
            warm = WarmStart(StartKind.REST, problem.initial_guess(), np.zeros(1), 0, None, None)
            violations = {**rest.violations, "dynamics": 2e-3}
            return replace(
                rest, status="Solve_Succeeded", success=False, violations=violations,
                failure="dynamics: 0.2 % over", warm=warm,
            )  # fmt: skip
        return replace(at_rest(problem), status=outcome)


def _linear_problem(arm):
    q0, qf = random_motions(arm, 1)[0]
    return SafeBrachistochrone.for_arm(arm, LinearSafety(K_sigma=6.0), q0, qf, N=10, segments=1)


def test_a_local_infeasibility_is_retried_from_slower_guesses(arm, monkeypatch):
    problem = _linear_problem(arm)
    T_guess = problem.guess_profile(problem.q0, problem.qf)[0]
    scripted = _ScriptedSolver(problem, ["infeasible", "Restoration_Failed", "Solve_Succeeded"])
    monkeypatch.setattr(solve_module, "run_solver", scripted)
    sol = problem.solve()
    assert sol.success
    # The guess, then the guess slowed to T x 1.5 and x 2 (the same path, slower);
    # 1e-12 relative: the scaling and unscaling of T in floating point.
    assert scripted.start_T == pytest.approx(
        [T_guess, *(f * T_guess for f in SLOWER_STARTS)], rel=1e-12
    )
    assert "slowed to T x 2" in sol.guard
    assert "infeasible (scripted)" in sol.guard and "Restoration_Failed" in sol.guard


def test_infeasible_only_after_every_start_and_naming_them(arm, monkeypatch):
    problem = _linear_problem(arm)
    scripted = _ScriptedSolver(problem, ["infeasible"] * (1 + len(SLOWER_STARTS)))
    monkeypatch.setattr(solve_module, "run_solver", scripted)
    with pytest.raises(InfeasibleProblem, match="3 starts") as info:
        problem.solve()
    assert len(scripted.start_T) == 3
    for label in ("from the guess:", "T x 1.5", "T x 2"):
        assert label in str(info.value)


def test_a_first_solve_that_stops_converged_is_not_retried(arm, monkeypatch):
    problem = _linear_problem(arm)
    scripted = _ScriptedSolver(problem, ["Solve_Succeeded"])
    monkeypatch.setattr(solve_module, "run_solver", scripted)
    sol = problem.solve()
    assert len(scripted.start_T) == 1 and sol.guard == ""


def test_a_refinement_reported_infeasible_keeps_the_coarser_solve(arm, monkeypatch):
    problem = _linear_problem(arm)
    scripted = _ScriptedSolver(problem, ["unresolved", "infeasible"])
    monkeypatch.setattr(solve_module, "run_solver", scripted)
    sol = problem.solve()
    assert not sol.success and len(scripted.start_T) == 2
    assert "on 2 segments: ipopt reports the problem infeasible" in sol.failure
    assert problem.segments == 1  # back on the mesh of the solution returned


def test_the_slowed_guess_is_the_same_path_in_more_time(arm):
    problem = _linear_problem(arm)
    lay = problem.nlp("rest").layout
    T1, X1, S1, U1 = lay.split(problem.initial_guess())
    T2, X2, S2, U2 = lay.split(problem.initial_guess(slowdown=2.0))
    n = arm.nq
    # 1e-12: floating-point rounding of the same products.
    assert T2 == pytest.approx(2 * T1, rel=1e-12)
    assert np.allclose(X2[:n], X1[:n], rtol=0, atol=1e-12)  # the same angles
    assert np.allclose(X2[n : 2 * n], X1[n : 2 * n] / 2, rtol=0, atol=1e-12)  # half the speeds
    for bad in (0.5, float("nan"), float("inf")):
        with pytest.raises(InvalidInputError, match="slowdown"):
            problem.initial_guess(slowdown=bad)


@pytest.mark.slow
def test_the_motion_once_reported_infeasible_is_solved(arm):
    # ISO/TS 15066 at full stiffness, the ninth seeded motion: IPOPT reported local
    # infeasibility from the straight-line guess on a problem that has a solution.
    q0, qf = random_motions(arm, 10)[8]
    problem = SafeBrachistochrone.for_arm(
        arm, ISO15066Safety("chest"), q0, qf, N=100, sigma_floor=1.0
    )
    sol = problem.solve()
    assert sol.success, (sol.failure, sol.guard)


def _hermite_simpson_midpoints(problem, z):
    """The midpoint of each one-segment interval that the collocation enforces,
    ``(x_L + x_R) / 2 + h / 8 (f_L - f_R)``, written out from the plant's equations."""
    n, N = problem.plant.n, problem.N
    lay = problem.nlp("rest").layout
    T, X, S, U = lay.split(z)
    A = lay.extras(z)[0]
    q, qd, th, thd = (X[i * n : (i + 1) * n] for i in range(4))
    f = np.concatenate(
        [
            qd,
            A,
            thd,
            (np.hstack([U, U[:, -1:]]) - S * (th - q)) / problem.plant.rotor_inertia[:, None],
        ]
    )
    f_left = f[:, :-1]
    # The right node's spring acts with the interval's torque, not the next one's.
    f_right = f[:, 1:].copy()
    f_right[3 * n :] = (U - S[:, 1:] * (th[:, 1:] - q[:, 1:])) / problem.plant.rotor_inertia[
        :, None
    ]
    return 0.5 * (X[:, :-1] + X[:, 1:]) + T / N / 8 * (f_left - f_right)


def test_remesh_keeps_the_nodes_and_follows_the_collocation_polynomial(arm):
    problem = _linear_problem(arm)  # one segment per interval
    coarse = problem.nlp("rest").layout
    z = problem.initial_guess()
    A, XM, AM = coarse.extras(z)
    # A coarse motion whose midpoints satisfy the collocation (from its nodes).
    XC = _hermite_simpson_midpoints(problem, z)
    z = coarse.join(*coarse.split(z), A, XC, AM)
    # On the same mesh the midpoints come back (1e-12: rounding of the same sums).
    assert np.allclose(problem.remesh(coarse, z), z, rtol=0, atol=1e-12)
    problem.set_segments(2)
    fine = problem.nlp("rest").layout
    z_fine = problem.remesh(coarse, z)
    T, X, S, U = fine.split(z_fine)
    for a, b in zip((T, X, S, U), coarse.split(z), strict=True):
        assert np.array_equal(a, b)  # the nodes, stiffnesses and torques are kept
    # Two segments: inner points at 1/4, 1/2, 3/4 of each interval; the middle one is
    # the coarse midpoint (1e-12 as above).
    XM_fine = fine.extras(z_fine)[1]
    rows = 4 * arm.nq
    assert np.allclose(XM_fine[rows : 2 * rows], XC, rtol=0, atol=1e-12)
