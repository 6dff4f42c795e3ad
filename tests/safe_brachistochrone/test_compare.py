"""Every law against the safe brachistochrone: safe laws are slower; the vision failing."""

import json

import numpy as np
import pytest

from safe_brachistochrone.cli import main
from safe_brachistochrone.experiments.compare import (
    CompareScenario,
    OneJointSetup,
    compare_laws,
    sigma_rms_deviation,
    simulate_law,
)
from safe_brachistochrone.plotting.compare import plot_comparison

LAWS = ["MAX", "MIN", "V-VST", "CF-VST", "blended", "CF-VST vision failed", "blended vision failed"]
# The cascade tracks the speed plan to within about 1 %: the injury ratio of a
# law that plans for ratio 1 may exceed it by that much.
TRACKING = 1.01


@pytest.fixture(scope="module")
def comparison():
    # Fewer optimiser intervals and a coarser RK4 step than the defaults: the
    # optimum's T changes by about 0.1 % (T = 0.3414 s at N = 60, 0.3416 at N = 40).
    return compare_laws(CompareScenario(N=40, duration=2.5, physics_dt=5e-4))


def test_json_shape(comparison):
    out = comparison.to_json()
    assert set(out["laws"]) == {*LAWS, "MPC-VST"}
    for name in LAWS:
        assert set(out["laws"][name]) >= {"T", "T_ratio", "max_injury_ratio", "sigma_rms_dev"}
    mpc = out["laws"]["MPC-VST"]
    assert set(mpc) >= {"T", "T_opt", "T_ratio", "max_injury_ratio", "fallbacks"}
    assert set(mpc) >= {"resolve_ms_median", "resolve_ms_p99"}
    # MPC-VST keeps the bound at every physics step, late or failed re-solves included
    assert mpc["max_injury_ratio"] <= 1.0 + 1e-9  # rounding of sigma |qdot| / K
    json.dumps(out)  # plain numbers only


def test_safe_laws_keep_the_bound_and_cannot_beat_the_optimum(comparison):
    T_opt = comparison.T_opt
    # Rigid bang-bang lower bound of the optimum (ocp module docstring): T >= 2 sqrt(d J / u_max).
    j = comparison.joint
    assert T_opt >= 2 * np.sqrt(1.2 * j.total_inertia / j.torque_max) * (1 - 1e-6)
    for name in ("MAX", "MIN", "V-VST", "CF-VST", "blended", "blended vision failed"):
        run = comparison.runs[name]
        assert run.max_injury_ratio <= TRACKING, name
        # The optimum's problem allows every safe motion of the laws (it has the
        # same bound, and a torque limit no tighter than the laws' capacity c sigma).
        assert run.T_ratio > 1.0, name
        assert np.isfinite(run.sigma_rms_dev) and run.sigma_rms_dev > 0


def test_vision_failure_and_what_gamma_buys(comparison):
    runs = comparison.runs
    # The vision fails: CF-VST stays at 100 % where its plan is fast.
    assert runs["CF-VST vision failed"].max_injury_ratio > 2.0
    assert np.max(runs["CF-VST vision failed"].sigma) == pytest.approx(comparison.joint.sigma_max)
    # The blended law falls back to V-VST and stays within the bound.
    assert runs["blended vision failed"].max_injury_ratio <= TRACKING
    # With the vision working, gamma buys a margin near the person, paid in time.
    sweep = comparison.gamma_sweep
    near = [row["max_injury_ratio_near_person"] for row in sweep]
    T = [row["T"] for row in sweep]
    assert sweep[0]["gamma"] == 0.0
    assert all(a > b for a, b in zip(near, near[1:], strict=False))
    assert all(a <= b for a, b in zip(T, T[1:], strict=False))
    assert all(row["max_injury_ratio_vision_failed"] <= TRACKING for row in sweep)


def test_laws_rank_as_their_stiffness_allows(comparison):
    runs = comparison.runs
    # V-VST is stiff (strong) when slow and soft (allowed fast) when fast: no slower than MIN, MAX.
    assert runs["V-VST"].T <= runs["MIN"].T <= runs["MAX"].T


def test_rms_deviation_of_the_optimum_from_itself_is_zero(comparison):
    from safe_brachistochrone.experiments.compare import LawRun

    t, sigma = comparison.t_opt, comparison.sigma_opt
    run = LawRun(
        "opt",
        t,
        t * 0,
        t * 0,
        sigma,
        t * 0,
        t * 0,
        T=float(t[-1]),
        max_injury_ratio=0,
        max_injury_ratio_near=0,
    )
    assert sigma_rms_deviation(run, t, sigma) == pytest.approx(0.0, abs=1e-12)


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


def test_simulated_law_reaches_the_goal():
    setup = OneJointSetup(CompareScenario(duration=2.5, physics_dt=5e-4))
    run = simulate_law(setup, setup.laws()["MAX"], "MAX")
    assert np.isfinite(run.T)
    assert abs(run.q[-1] - setup.scenario.qf) < setup.scenario.reach_tol


def test_plot(comparison, tmp_path):
    (path,) = plot_comparison(comparison, tmp_path)
    assert path.stat().st_size > 10_000


def test_command_json(capsys):
    code = main(
        [
            "compare",
            "--json",
            "--N",
            "20",
            "--no-sweep",
            "--no-mpc",
            "--duration",
            "2.0",
            "--physics-dt",
            "1e-3",
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["T_opt"] > 0
    assert set(out["laws"]) == set(LAWS)
    assert out["gamma_sweep"] == []
