"""Every law against its own optimum: like-for-like time ratios, the gap's factors, the bound
kept over a neighbourhood of the scenario, the vision failing."""

import json
from dataclasses import replace

import numpy as np
import pytest

from safe_brachistochrone.cli import main
from safe_brachistochrone.control.filter_activity import FilterSettings
from safe_brachistochrone.experiments.cascade import (
    Approach,
    ptos_speed,
    rk4,
    speed_reference,
    vsa_rhs,
)
from safe_brachistochrone.experiments.compare import (
    CompareScenario,
    LawRun,
    OneJointSetup,
    compare_laws,
    sigma_rms_deviation,
    simulate_law,
    solve_optimum,
)
from safe_brachistochrone.experiments.one_joint import settling_time
from safe_brachistochrone.experiments.optima import OptimumProblem, gap_breakdown
from safe_brachistochrone.plotting.compare import plot_comparison

SAFE = ["MAX", "MIN", "V-VST", "CF-VST", "blended", "blended vision failed"]
LAWS = [*SAFE[:-1], "CF-VST vision failed", "blended vision failed"]
# The cascade tracks the speed plan to within about 1 % (measured: the largest injury
# ratio of a safe law is 1.0000 at the default scenario, with speed gain 25 1/s; a gain of
# 40 1/s overshoots the plan to 1.05): a law that plans for ratio 1 may exceed it by that.
TRACKING = 1.01
# The optima's open-loop replay through the simulator, sampled at 1 ms (see below).
REPLAY = 1.03
# A coarse RK4 step (1 ms, omega_max h = 0.055 at the stiffest setting): the laws' times
# change by at most one control step (1 ms) against the default 0.25 ms.
FAST = dict(physics_dt=1e-3)
# The scenario's neighbourhood: goal and injury bound each 10 % off the tuned point.
NEIGHBOURHOOD = [(1.08, 5.4), (1.08, 6.6), (1.32, 5.4), (1.32, 6.6)]


def ratio_tolerance(record: dict, scenario: CompareScenario) -> float:
    """How far below 1 a law's ``T / T_opt`` may honestly fall: the optimum's
    discretisation error estimate (relative), plus the simulator's clock (one control step
    on each of the two settling times) and the law's own excess over the injury bound
    (a law 1 % over the bound may be up to about 1 % faster)."""
    discretisation = record["T_opt_error_s"] / record["T_opt_solver"]
    clock = 2 * scenario.control_dt / record["T_opt"]
    excess = max(0.0, record["max_injury_ratio"] - 1.0)
    return discretisation + clock + excess


# --- fast: the parts, one cheap optimum, and the bound over the neighbourhood ----------------


def test_fast_rk4_is_the_reference_rk4():
    setup = OneJointSetup(CompareScenario())
    joint, x = setup.joint, np.array([0.3, 1.2, 0.35, -0.4])
    h, u, sigma = 2.5e-4, 3.0, 4.0
    ref = x.copy()
    for _ in range(4):  # classic RK4 on vsa_rhs: the slow, obvious version
        k1 = vsa_rhs(ref, u, sigma, joint)
        k2 = vsa_rhs(ref + 0.5 * h * k1, u, sigma, joint)
        k3 = vsa_rhs(ref + 0.5 * h * k2, u, sigma, joint)
        k4 = vsa_rhs(ref + h * k3, u, sigma, joint)
        ref = ref + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    # same arithmetic in another order: equal to a few ulps of the state (about 1 rad/s)
    np.testing.assert_allclose(rk4(x, u, sigma, joint, h, 4), ref, rtol=0, atol=1e-13)


def test_ptos_is_continuous_with_its_slope_at_the_linear_zone():
    a, k_v, alpha = 30.0, 25.0, 0.8
    k_p = alpha * k_v / 2
    y_l = a / (k_p * k_v)
    eps = 1e-7  # one-sided difference step, rad; slopes agree to O(eps / y_l)
    inside, outside = ptos_speed(y_l - eps, a, k_v, alpha), ptos_speed(y_l + eps, a, k_v, alpha)
    assert outside - inside == pytest.approx(2 * eps * k_p, rel=1e-3)
    assert ptos_speed(-0.5, a, k_v, alpha) == -ptos_speed(0.5, a, k_v, alpha)
    # far away, the braking curve sqrt(2 alpha a e) less the speed loop's lag a / k_v
    assert ptos_speed(1.0, a, k_v, alpha) == pytest.approx(np.sqrt(2 * alpha * a) - a / k_v)
    # the plan caps the reference towards the goal; past the goal PTOS pulls back
    assert speed_reference(Approach.PTOS, 1.0, 0.7, a, k_v, alpha, 6.0) == 0.7
    assert speed_reference(Approach.PTOS, -0.01, 0.7, a, k_v, alpha, 6.0) < 0


def test_settling_time_is_the_last_entry_into_the_band():
    s = CompareScenario()
    t = np.arange(6) * 0.1
    q = s.qf + np.array([0.5, 0.005, 0.02, 0.004, -0.009, 0.0])  # in, out, then in to the end
    assert settling_time(s, t, q) == pytest.approx(0.3)
    assert np.isnan(settling_time(s, t, np.r_[q[:-1], s.qf + 0.02]))


def test_gap_factors_multiply_out():
    parts = gap_breakdown(T=0.9, T_own=0.84, T_capacity=0.385, T_ideal=0.283)
    product = parts["torque_capacity"] * parts["stiffness_floor"] * parts["controller"]
    assert product == pytest.approx(0.9 / 0.283, rel=1e-12)  # rounding only
    assert parts["product"] == product


def test_min_against_its_own_optimum():
    # The cheapest own optimum (fixed stiffness): MIN through the same simulator and clock.
    setup = OneJointSetup(CompareScenario(N=40, **FAST))
    own = solve_optimum(setup, OptimumProblem(0.68, 0.68))
    sol = own.solution
    assert sol.success and sol.T_error_s is not None
    # The replay of the optimum ends at rest on the goal, within the band and at the
    # solver's time less the band's last 0.01 rad (at most 10 % of T here).
    assert abs(own.run.q[-1] - setup.scenario.qf) < setup.scenario.reach_tol
    assert 0.9 * sol.T <= own.T <= sol.T + setup.scenario.control_dt
    assert own.run.max_injury_ratio <= 1.005  # the optimum's re-check between nodes: 0.03 %
    run = simulate_law(setup, setup.laws()["MIN"], "MIN")
    record = {
        "T_opt": own.T,
        "T_opt_solver": sol.T,
        "T_opt_error_s": sol.T_error_s,
        "max_injury_ratio": run.max_injury_ratio,
    }
    assert run.T / own.T >= 1 - ratio_tolerance(record, setup.scenario)


@pytest.mark.parametrize("qf, K", NEIGHBOURHOOD)
def test_safe_laws_keep_the_bound_over_the_neighbourhood(qf, K):
    setup = OneJointSetup(CompareScenario(qf=qf, K_sigma=K, **FAST))
    laws = setup.laws()
    for name in ("MAX", "MIN", "V-VST", "CF-VST", "blended"):
        run = simulate_law(setup, laws[name], name)
        assert np.isfinite(run.T), name
        assert run.max_injury_ratio <= TRACKING, (name, run.max_injury_ratio)
    failed = simulate_law(setup, laws["blended"], "blended vision failed", vision=False)
    assert failed.max_injury_ratio <= TRACKING  # without the vision, the blended law is V-VST


def test_ptos_approach_is_faster_than_the_linear_one():
    fast = OneJointSetup(CompareScenario(**FAST))
    slow = OneJointSetup(CompareScenario(approach=Approach.LINEAR, **FAST))
    law = fast.laws()["V-VST"]
    ptos, linear = simulate_law(fast, law, "V-VST"), simulate_law(slow, law, "V-VST")
    # measured: 0.904 s against 1.083 s; the approach is worth more than 10 %
    assert ptos.T < 0.9 * linear.T
    assert ptos.max_injury_ratio <= TRACKING
    assert abs(ptos.q[-1] - fast.scenario.qf) <= fast.scenario.reach_tol


def test_speed_plan_meets_the_bound():
    setup = OneJointSetup(CompareScenario())
    laws = setup.laws()
    q = np.linspace(0.0, 1.2, 13)
    for name, law in laws.items():
        plan = setup.speed_plan(law, q)
        for qi, v in zip(q, plan, strict=True):
            sigma = law.stiffness([v], [setup.F_R(qi)])[0]
            assert sigma * v <= setup.scenario.K_sigma * (1 + 1e-9), name
            # And it is the largest such speed on the plan's 1e-3 rad/s grid.
            faster = law.stiffness([v + 1.1e-3], [setup.F_R(qi)])[0] * (v + 1.1e-3)
            cap = setup.scenario.K_sigma / setup.joint.sigma_min
            assert (
                faster > setup.scenario.K_sigma
                or v + 1.1e-3 > cap
                or (name == "blended" and faster > law.injury_allowance([setup.F_R(qi)])[0])
            ), name


def test_rms_deviation_of_a_profile_from_itself_is_zero():
    t = np.linspace(0.0, 0.9, 50)
    sigma = 4.0 + np.sin(7 * t)
    run = LawRun("opt", t, t * 0, t * 0, sigma, t * 0, t * 0, T=0.9, max_injury_ratio=0,
                 max_injury_ratio_near=0)  # fmt: skip
    assert sigma_rms_deviation(run, t, sigma) == pytest.approx(0.0, abs=1e-12)
    assert sigma_rms_deviation(run, t, sigma + 0.5) == pytest.approx(0.5, rel=1e-12)


# --- slow: the whole comparison at the tuned point and over the neighbourhood ---------------


@pytest.fixture(scope="module")
def comparison():
    # The laws as they are, without the safety filter (its effect: the command's test).
    return compare_laws(CompareScenario(safety_filter=FilterSettings(enabled=False)))


@pytest.mark.slow
def test_json_names_each_optimum_by_its_problem(comparison):
    out = comparison.to_json()
    assert set(out["laws"]) == {*LAWS, "MPC-VST"}
    assert out["T_opt_ideal_problem"] == "10-100 %, ideal actuator"
    problems = {
        "MAX": "fixed 100 %, McKibben capacity",
        "MIN": "fixed 68 %, McKibben capacity",
        "V-VST": "68-100 %, McKibben capacity",
        "blended": "68-100 %, McKibben capacity",
        "CF-VST": "30-100 %, McKibben capacity",
    }
    for name, problem in problems.items():
        assert out["laws"][name]["T_opt_problem"] == problem
        assert problem in out["optima"]
    json.dumps(out)  # plain numbers only


def _check_like_for_like(comparison):
    out = comparison.to_json()
    s = comparison.scenario
    for name in SAFE:
        f = out["laws"][name]
        assert f["max_injury_ratio"] <= TRACKING, name
        assert f["T_ratio"] == pytest.approx(f["T"] / f["T_opt"], rel=1e-12)
        assert f["T_ratio"] >= 1 - ratio_tolerance(f, s), (name, f["T_ratio"])
        # the ideal actuator over the whole range is a looser problem: strictly faster, by
        # more than the same tolerance
        assert f["T_ratio_ideal"] > f["T_ratio"] * (1 + ratio_tolerance(f, s)), name
        g = f["gap"]
        product = g["torque_capacity"] * g["stiffness_floor"] * g["controller"]
        assert product == pytest.approx(f["T"] / out["T_opt_ideal"], rel=1e-12), name
    for problem, o in out["optima"].items():
        assert o["success"], problem
        # The optimum keeps the bound to 0.1 % on a 16 times finer re-check; its replay
        # holds the stiffness over each 1 ms step while the optimum ramps it at the rate
        # bound (0.18 N m/rad a step): measured up to 1.9 % over the bound (30-100 %).
        assert o["max_injury_ratio_solver"] <= 1.001, problem
        assert o["max_injury_ratio"] <= REPLAY, problem


@pytest.mark.slow
def test_each_law_against_its_own_optimum(comparison):
    _check_like_for_like(comparison)
    runs = comparison.runs
    # V-VST is stiff (strong) when slow and soft when fast: no slower than MIN, MAX.
    assert runs["V-VST"].T <= runs["MIN"].T <= runs["MAX"].T
    # The vision fails: CF-VST stays at 100 % where its plan is fast (measured: 2.67).
    assert runs["CF-VST vision failed"].max_injury_ratio > 2.0
    assert np.max(runs["CF-VST vision failed"].sigma) == pytest.approx(comparison.joint.sigma_max)


@pytest.mark.slow
@pytest.mark.parametrize("qf, K", NEIGHBOURHOOD)
def test_each_law_against_its_own_optimum_over_the_neighbourhood(qf, K):
    _check_like_for_like(compare_laws(CompareScenario(qf=qf, K_sigma=K), gamma_sweep=False))


@pytest.mark.slow
def test_what_gamma_buys(comparison):
    sweep = comparison.gamma_sweep
    near = [row["max_injury_ratio_near_person"] for row in sweep]
    T = [row["T"] for row in sweep]
    assert sweep[0]["gamma"] == 0.0
    assert all(a > b for a, b in zip(near, near[1:], strict=False))
    assert all(a <= b for a, b in zip(T, T[1:], strict=False))
    assert all(row["max_injury_ratio_vision_failed"] <= TRACKING for row in sweep)


@pytest.mark.slow
def test_plot(comparison, tmp_path):
    (path,) = plot_comparison(comparison, tmp_path)
    assert path.stat().st_size > 10_000


@pytest.mark.slow
def test_command_json(capsys):
    code = main(["compare", "--json", "--quiet", "--no-sweep", "--no-mpc", "--physics-dt", "1e-3"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["T_opt_ideal"] > 0
    assert set(out["laws"]) == set(LAWS)
    assert out["gamma_sweep"] == []
    # The filter is on by default: it softens CF-VST where the failed vision leaves it stiff.
    failed = out["laws"]["CF-VST vision failed"]
    assert failed["safety_filter"]["active_steps"] > 0
    assert failed["max_injury_ratio"] <= TRACKING
    assert out["laws"]["V-VST"]["safety_filter"]["active_steps"] == 0
    assert out["scenario"]["approach"] == "ptos"


def test_scenario_refuses_an_unknown_approach():
    with pytest.raises(ValueError, match="unknown final approach 'bang'"):
        replace(CompareScenario(), approach="bang")


def test_only_refuses_a_law_it_does_not_know():
    with pytest.raises(ValueError, match="unknown \\['V-VTS'\\]"):
        compare_laws(CompareScenario(), only=("V-VTS",), gamma_sweep=False)
    with pytest.raises(ValueError, match="leaves out the blended law"):
        compare_laws(CompareScenario(), only=("MAX",))


@pytest.mark.slow
def test_mpc_vst_record(comparison):
    mpc = comparison.to_json()["laws"]["MPC-VST"]
    assert set(mpc) >= {"T", "T_opt", "T_ratio", "max_injury_ratio", "fallbacks"}
    assert set(mpc) >= {"resolve_ms_median", "resolve_ms_p99"}
    # MPC-VST keeps the bound at every physics step, late or failed re-solves included.
    assert mpc["max_injury_ratio"] <= 1.0 + 1e-9  # rounding of sigma |qdot| / K
