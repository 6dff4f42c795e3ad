"""The safe brachistochrone of one joint against independent formulations and analytic limits."""

import json
import math
from dataclasses import asdict, replace

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import linprog

from safe_brachistochrone import InfeasibleProblem, InvalidInputError, SolverError, VSAJoint
from safe_brachistochrone.injury.safety import HICSafety, ISO15066Safety, LinearSafety
from safe_brachistochrone.ocp import CHECK_TOLERANCES, SafeBrachistochrone
from safe_brachistochrone.plotting.solution import plot_solution

DESIGN = VSAJoint(
    link_inertia=0.05, rotor_inertia=0.05, torque_max=10.0, sigma_min=5.0, sigma_max=200.0
)


@pytest.fixture(scope="module")
def design_solution():
    problem = SafeBrachistochrone(DESIGN, LinearSafety(K_sigma=60.0), q0=0.0, qf=1.0, N=60)
    return problem, problem.solve()


def test_design_example_solves_and_rechecks(design_solution):
    problem, sol = design_solution
    assert sol.success, (sol.status, sol.violations)
    assert sol.t.shape == sol.q.shape == sol.sigma.shape == (61,) and sol.u.shape == (60,)
    assert (
        sol.q[0] == 0.0
        and sol.q[-1] == pytest.approx(1.0)
        and sol.qdot[-1] == pytest.approx(0.0, abs=1e-12)
    )
    assert np.all(np.abs(sol.u) <= 10.0 * (1 + 1e-7))
    assert np.all((sol.sigma >= 5.0 * (1 - 1e-7)) & (sol.sigma <= 200.0 * (1 + 1e-7)))
    # The bound binds: slower than the rigid bang-bang time 2 sqrt(qf (J_l + J_r) / u_max) = 0.2 s.
    assert 0.2 < sol.T < 0.4
    assert sol.max_violation == max(sol.violations.values())
    assert all(sol.violations[k] <= tol for k, tol in CHECK_TOLERANCES.items())


def test_fast_and_soft_on_the_active_arc(design_solution):
    _, sol = design_solution
    speed = np.abs(sol.qdot)
    peak = int(np.argmax(speed))
    # At the speed peak the bound is active: sigma |qdot| = K (0.5 %: node vs constraint points).
    assert sol.sigma[peak] * speed[peak] == pytest.approx(60.0, rel=5e-3)
    active = sol.sigma * speed > 0.99 * 60.0
    order = np.argsort(speed[active])
    # Along the active arc, the faster the softer: sigma = K / |qdot| is decreasing in speed.
    assert np.all(np.diff(sol.sigma[active][order]) <= 1e-6 * 200)
    assert sol.sigma[peak] == pytest.approx(60.0 / speed.max(), rel=5e-3)


def test_stiff_and_slow_fast_and_soft_with_a_rate_bound():
    # With a stiffness-rate bound the "catapult" (wind the spring soft, stiffen it abruptly:
    # stiffening a loaded spring adds energy in this model) is limited, and the profile is the
    # paper's: stiff while slow at both ends, softest at the speed peak.
    joint = VSAJoint(0.05, 0.05, 10.0, 5.0, 200.0, sigma_rate_max=1000.0)
    sol = SafeBrachistochrone(joint, LinearSafety(K_sigma=60.0), 0.0, 1.0, N=60).solve()
    assert sol.success
    peak, softest = int(np.argmax(np.abs(sol.qdot))), int(np.argmin(sol.sigma))
    assert abs(peak - softest) <= 2
    assert min(sol.sigma[0], sol.sigma[-1]) > 4 * sol.sigma[softest]
    assert np.all(np.abs(np.diff(sol.sigma)) <= 1000.0 * sol.T / 60 * (1 + 1e-6))


def test_inactive_bound_gives_the_rigid_bang_bang_time():
    # T >= 2 sqrt(qf (J_l + J_r) / u_max) holds for any stiffness (the centre of inertia obeys
    # (J_l + J_r) a = u). With the stiffness free in [5, 200] N m/rad the optimiser attains it:
    # modulating sigma cancels the residual rotor-link oscillation. The tolerance 1e-6 is the
    # effect of the regularisation (rho = 1e-4 times terms below 1e-2 at this optimum).
    sol = SafeBrachistochrone(DESIGN, LinearSafety(K_sigma=1e6), 0.0, 1.0, N=40).solve()
    T_rigid = 2 * math.sqrt(1.0 * 0.1 / 10.0)
    assert sol.success
    assert sol.T == pytest.approx(T_rigid, rel=1e-6)
    # A fixed finite stiffness cannot do it: the stiff limit is approached from above.
    times = []
    for sigma in (200.0, 2000.0):
        joint = VSAJoint(0.05, 0.05, 10.0, sigma, sigma)
        times.append(
            SafeBrachistochrone(joint, LinearSafety(K_sigma=1e9), 0.0, 1.0, N=40, substeps=8)
            .solve()
            .T
        )
    assert times[0] > times[1] > T_rigid
    # Sigma = 2000 N m/rad: the period 2 pi / 283 rad/s is 0.11 T, the excess is a few per cent.
    assert times[1] == pytest.approx(T_rigid, rel=0.03)


def _fixed_stiffness_time_by_lp(joint, K, qf, N, substeps, lo, hi):
    """Independent: exact zero-order-hold discretisation, feasibility LP in u, bisection on T."""
    s, Jl, Jr = joint.sigma_min, joint.link_inertia, joint.rotor_inertia
    A = np.array(
        [[0, 1, 0, 0], [-s / Jl, 0, s / Jl, 0], [0, 0, 0, 1], [s / Jr, 0, -s / Jr, 0]], float
    )
    B = np.array([0, 0, 0, 1 / Jr])

    def feasible(T):
        h = T / substeps / N
        big = expm(np.block([[A, B[:, None]], [np.zeros((1, 5))]]) * h)
        Phi, Gam = big[:4, :4], big[:4, 4]
        # State (4) as an affine map of u (N): x = c + D u, stepped substep by substep.
        c, D = np.zeros(4), np.zeros((4, N))
        speed_rows = []
        for k in range(N):
            for _ in range(substeps):
                c, D = Phi @ c, Phi @ D
                D[:, k] += Gam
                speed_rows.append(D[1].copy())
        rows = np.array(speed_rows)
        A_ub = np.vstack([rows, -rows])
        b_ub = np.full(A_ub.shape[0], K / s)
        target = np.array([qf, 0.0, qf, 0.0])
        r = linprog(
            np.zeros(N),
            A_ub=A_ub,
            b_ub=b_ub,
            A_eq=D,
            b_eq=target - c,
            bounds=[(-joint.torque_max, joint.torque_max)] * N,
            method="highs",
        )
        return r.status == 0

    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    return hi


@pytest.mark.parametrize("sigma,K", [(20.0, 60.0), (100.0, 200.0)])
def test_fixed_stiffness_matches_an_independent_lp(sigma, K):
    joint = VSAJoint(0.05, 0.05, 10.0, sigma, sigma)
    N = 40
    sol = SafeBrachistochrone(joint, LinearSafety(K_sigma=K), 0.0, 1.0, N=N).solve()
    assert sol.success
    T_lp = _fixed_stiffness_time_by_lp(joint, K, 1.0, N, 4, 0.5 * sol.T, 2.0 * sol.T)
    # Same grid, same constraint points; the OCP's RK4 (4 substeps) against the exact
    # discretisation: 1e-6 relative covers the RK4 error (1e-7) and the bisection (1e-12).
    assert sol.T == pytest.approx(T_lp, rel=1e-5)


def test_time_converges_as_N_doubles():
    times = [
        SafeBrachistochrone(DESIGN, LinearSafety(K_sigma=60.0), 0.0, 1.0, N=N).solve().T
        for N in (25, 50, 100)
    ]
    d1, d2 = abs(times[1] - times[0]), abs(times[2] - times[1])
    # Measured: T = 0.267505 (N = 25), 0.266930 (50), 0.266746 (100), 0.266720 (200):
    # differences 5.7e-4, 1.8e-4, 2.6e-5 shrink.
    assert d2 < d1 and d2 < 1e-3 * times[2]


def test_resimulation_reaches_the_target_within_the_bound(design_solution):
    problem, sol = design_solution
    t, x, sigma = problem.simulate(sol)
    # DOP853 at rtol 1e-10 against the transcription's RK4: the end state agrees to 1e-6.
    assert x[0, -1] == pytest.approx(1.0, abs=1e-6)
    assert np.abs(x[1, -1]) < 1e-5 and np.abs(x[3, -1]) < 1e-5
    assert x[2, -1] == pytest.approx(1.0, abs=1e-6)
    # Between the constraint points the bound holds to the stated discretisation tolerance.
    assert np.max(sigma[0] * np.abs(x[1]) / 60.0 - 1) < CHECK_TOLERANCES["injury"]


@pytest.mark.parametrize("k", [1, 3, 6, 12, 30, 45])
def test_sqp_resolve_agrees_with_ipopt(design_solution, k):
    problem, sol = design_solution
    state = sol.state_at(k)
    by_sqp = problem.resolve(state, warm_start=sol, solver="sqpmethod")
    by_ipopt = problem.resolve(state, warm_start=sol, solver="ipopt")
    assert by_ipopt.success and by_sqp.success and by_sqp.status == "Solve_Succeeded"
    # IPOPT at tol 1e-9; sqpmethod from the rest of the previous optimum and its multipliers
    # (measured: 2e-8 to 1e-7 relative). The bound is 1e-4.
    assert by_sqp.T == pytest.approx(by_ipopt.T, rel=1e-6)
    # The principle of optimality: on the previous grid the rest of the motion takes the
    # rest of the time (the previous solve's tolerance and the regularisation aside).
    assert by_ipopt.T == pytest.approx(sol.T - state.t, rel=1e-6)
    # The re-solve keeps the 60 - k intervals ahead; the collapsed ones are left out.
    assert by_sqp.N == 60 - k
    np.testing.assert_allclose(by_sqp.t, sol.t[k:] - sol.t[k], rtol=1e-6, atol=1e-12)
    assert by_sqp.q[0] == pytest.approx(state.q[0])
    assert by_sqp.violations["dynamics"] < CHECK_TOLERANCES["dynamics"]


def test_resolve_chains_and_takes_a_state_between_nodes(design_solution):
    problem, sol = design_solution
    first = problem.resolve(sol.state_at(10), warm_start=sol)
    second = problem.resolve(first.state_at(20), warm_start=first)
    assert first.success and second.success and second.N == 30
    assert second.T == pytest.approx(sol.T - sol.t[30], rel=1e-6)
    # Halfway along an interval (the state re-simulated there from node 10): the first
    # interval is the rest of that one, the others are the previous ones.
    half = 0.5 * (sol.t[10] + sol.t[11])
    t, x, sigma = problem.simulate(sol)
    i = int(np.argmin(np.abs(t - half)))
    state = {
        "t": t[i],
        "q": x[0, i],
        "qdot": x[1, i],
        "theta": x[2, i],
        "theta_dot": x[3, i],
        "sigma": sigma[0, i],
    }
    mid = problem.resolve(state, warm_start=sol)
    by_ipopt = problem.resolve(state, warm_start=sol, solver="ipopt")
    assert mid.success and by_ipopt.success and mid.N == 50
    assert mid.t[1] == pytest.approx(sol.t[11] - t[i], rel=1e-3)
    assert mid.T == pytest.approx(by_ipopt.T, rel=1e-4)


@pytest.mark.parametrize("k", [1, 12, 30])
def test_resolve_from_a_perturbed_state(design_solution, k):
    # 1 % slower link and rotor than planned: off the previous solution the SQP starts from
    # its states with zero multipliers (the robust path). Measured: 1e-8 to 3e-6 against IPOPT.
    problem, sol = design_solution
    state = sol.state_at(k)
    state = replace(state, qdot=0.99 * state.qdot, theta_dot=0.99 * state.theta_dot)
    by_sqp = problem.resolve(state, warm_start=sol, solver="sqpmethod")
    by_ipopt = problem.resolve(state, warm_start=sol, solver="ipopt")
    assert by_sqp.success and by_ipopt.success and not by_sqp.warm_multipliers
    assert by_sqp.T == pytest.approx(by_ipopt.T, rel=1e-4)
    assert by_ipopt.T > sol.T - state.t  # slower now: the rest takes longer
    assert by_sqp.qdot[0] == pytest.approx(state.qdot[0])


def test_cold_sqp_resolve_and_bad_states_raise_clear_errors(design_solution):
    problem, sol = design_solution
    state = sol.state_at(6)
    # From the straight-line guess with zero multipliers the SQP diverges: either OSQP
    # refuses a QP (a SolverError naming the way out) or the SQP stops unconverged (a
    # failure that says so); never a success, never CasADi's RuntimeError.
    try:
        cold = problem.resolve(state, warm_start=None, solver="sqpmethod")
    except SolverError as exc:
        assert "solver='ipopt'" in str(exc)
    else:
        assert not cold.success and "did not converge" in cold.failure
    with pytest.raises(InvalidInputError, match="finite time"):
        problem.resolve(replace(state, t=float("nan")), warm_start=sol)
    with pytest.raises(InvalidInputError, match="missing 'sigma'"):
        problem.resolve({k: v for k, v in asdict(state).items() if k != "sigma"}, warm_start=sol)
    with pytest.raises(InvalidInputError, match="solver must be"):
        problem.resolve(state, warm_start=sol, solver="snopt")
    with pytest.raises(InvalidInputError, match="warm_start must be a Solution"):
        problem.resolve(state, warm_start=sol.to_dict())


@pytest.fixture(scope="module")
def benchmark_problem():
    problem = SafeBrachistochrone(DESIGN, LinearSafety(K_sigma=60.0), q0=0.0, qf=1.0, N=200)
    return problem, problem.solve()


@pytest.mark.parametrize("k", [1, 5, 20, 100, 160])
def test_warm_sqp_path_at_the_benchmark_size(benchmark_problem, k):
    # N = 200 as in the benchmark: from a node of the previous solution the fast path
    # (the rest of it, its multipliers) passes sqpmethod's convergence test in at most two
    # steps (measured: none), and T agrees with IPOPT from the same state (measured 3e-7).
    problem, sol = benchmark_problem
    state = sol.state_at(k)
    by_sqp = problem.resolve(state, warm_start=sol, solver="sqpmethod")
    assert by_sqp.warm_multipliers and by_sqp.iterations <= 2
    by_ipopt = problem.resolve(state, warm_start=sol, solver="ipopt")
    assert by_sqp.success and by_ipopt.success
    assert by_sqp.T == pytest.approx(by_ipopt.T, rel=1e-6)


@pytest.mark.parametrize("k", [5, 20, 100, 160])
def test_resolve_near_the_previous_solution_keeps_its_multipliers(benchmark_problem, k):
    # Speeds 1e-4 off the plan (ON_PATH): the fast path with the shifted multipliers takes
    # 0-2 SQP steps (measured), T within 3e-5 of IPOPT from the same state.
    problem, sol = benchmark_problem
    state = sol.state_at(k)
    state = replace(state, qdot=(1 - 1e-4) * state.qdot, theta_dot=(1 - 1e-4) * state.theta_dot)
    by_sqp = problem.resolve(state, warm_start=sol, solver="sqpmethod")
    assert by_sqp.warm_multipliers and by_sqp.iterations <= 3
    by_ipopt = problem.resolve(state, warm_start=sol, solver="ipopt")
    assert by_sqp.success and by_ipopt.success
    assert by_sqp.T == pytest.approx(by_ipopt.T, rel=1e-4)


def test_resolve_at_the_benchmark_size_from_a_perturbed_state(benchmark_problem):
    problem, sol = benchmark_problem
    state = sol.state_at(20)
    state = replace(state, qdot=0.99 * state.qdot, theta_dot=0.99 * state.theta_dot)
    by_sqp = problem.resolve(state, warm_start=sol, solver="sqpmethod")
    by_ipopt = problem.resolve(state, warm_start=sol, solver="ipopt")
    assert by_sqp.success and by_ipopt.success
    assert by_sqp.T == pytest.approx(by_ipopt.T, rel=1e-4)  # measured 3.5e-5


@pytest.mark.parametrize("bound", ["hic", "iso15066"])
def test_resolve_under_the_other_injury_bounds(bound):
    # On the plan (0-1 SQP steps) and 1e-4 off it (measured at node 15 of 60: T within
    # 2e-5 of IPOPT; from 1 % off, 4e-4 under the HIC bound: see resolve()).
    safety = HICSafety(0.05, lever=0.1, n_table=9) if bound == "hic" else ISO15066Safety("chest")
    problem = SafeBrachistochrone(DESIGN, safety, 0.0, 1.0, N=60)
    plan = problem.solve()
    for eps in (0.0, 1e-4):
        state = plan.state_at(15)
        state = replace(state, qdot=(1 - eps) * state.qdot, theta_dot=(1 - eps) * state.theta_dot)
        by_sqp = problem.resolve(state, warm_start=plan)
        by_ipopt = problem.resolve(state, warm_start=plan, solver="ipopt")
        assert by_sqp.success and by_ipopt.success
        assert by_sqp.T == pytest.approx(by_ipopt.T, rel=1e-4)
        if eps == 0.0:
            # On the plan: at most two SQP steps with the plan's multipliers (measured: 0
            # under the ISO bound, 2 under the HIC table, whose interpolation the QP
            # linearises).
            assert by_sqp.warm_multipliers and by_sqp.iterations <= 2


def test_hic_bound_solves():
    # Impact point 0.1 m from the axis: 5 kg link and rotor masses on a 0.5-20 kN/m transmission.
    sol = SafeBrachistochrone(DESIGN, HICSafety(0.05, lever=0.1, n_table=9), 0.0, 1.0, N=30).solve()
    assert sol.success
    assert sol.violations["injury"] < CHECK_TOLERANCES["injury"]


def test_infeasible_request_names_the_binding_bound():
    problem = SafeBrachistochrone(DESIGN, LinearSafety(K_sigma=1e-3), 0.0, 1.0, N=20)
    with pytest.raises(InfeasibleProblem, match="injury bound.*sigma_min = 5"):
        problem.solve()


def test_infeasibility_reported_by_ipopt_names_T_max():
    # The analytic lower bound (0.2 s) is below T_max = 0.25 s, but the bound makes T* = 0.267 s.
    problem = SafeBrachistochrone(DESIGN, LinearSafety(K_sigma=60.0), 0.0, 1.0, N=40, T_max=0.25)
    with pytest.raises(InfeasibleProblem, match="T_max = 0.25"):
        problem.solve()


def test_bad_arguments():
    with pytest.raises(InvalidInputError, match="N must be"):
        SafeBrachistochrone(DESIGN, LinearSafety(K_sigma=60.0), N=2)
    with pytest.raises(InvalidInputError, match="qf"):
        SafeBrachistochrone(DESIGN, LinearSafety(K_sigma=60.0), qf=math.nan)
    with pytest.raises(InvalidInputError, match="safety"):
        SafeBrachistochrone(DESIGN, "linear", qf=1.0)


def test_json_and_plot(design_solution, tmp_path):
    _, sol = design_solution
    data = json.loads(sol.to_json())
    for key in (
        "T",
        "success",
        "iterations",
        "solve_time_s",
        "max_violation",
        "t",
        "sigma",
        "qdot",
    ):
        assert key in data
    assert len(data["t"]) == 61 and "solver_data" not in data
    plot_solution(sol, tmp_path / "p.png")
    assert (tmp_path / "p.png").stat().st_size > 1000
