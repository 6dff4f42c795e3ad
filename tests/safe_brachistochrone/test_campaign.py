"""The safety campaign: statistics, executors (process pool, Dask) and short real campaigns."""

import concurrent.futures as cf
import math

import numpy as np
import pytest

from safe_brachistochrone.experiments.campaign import (
    TrialSummary,
    collision_rate_by_speed,
    executor_name,
    map_on_executor,
    summarize,
    summarize_by_group,
    trial_seeds,
)


def _trial(k, speed, collided, reached=True, peak=0.0, dist=0.05, method="md", law="blended"):
    return TrialSummary(
        index=k,
        method=method,
        law=law,
        fault="none",
        fallback=True,
        speed=speed,
        outcome="collided" if collided else ("reached" if reached else "timeout"),
        collided=collided,
        min_distance=-0.002 if collided else dist,
        peak_force=peak if collided else 0.0,
        impulse=0.1 if collided else 0.0,
        hic=0.0,
        reached=reached,
        time_to_target=2.0 if reached else math.nan,
        sim_time=3.0,
        wall_time_s=1.0,
    )


def test_collision_rate_by_speed_counts_each_bin():
    trials = [
        _trial(0, 0.05, False),
        _trial(1, 0.15, False),
        _trial(2, 0.18, True, peak=50.0),
        _trial(3, 0.5, True, peak=120.0),
        _trial(4, 0.55, False),
        _trial(5, 2.0, True, peak=200.0),
    ]
    rows = collision_rate_by_speed(trials)
    assert [(r["lo"], r["n"], r["collisions"]) for r in rows] == [
        (0.0, 3, 1),
        (0.4, 2, 1),
        (2.0, 1, 1),
    ]
    assert rows[0]["rate"] == pytest.approx(1 / 3)
    assert rows[0]["speed"] == pytest.approx((0.05 + 0.15 + 0.18) / 3)
    assert rows[-1]["hi"] == math.inf
    custom = collision_rate_by_speed(trials, edges=(0.0, 0.1, 1.0))
    assert [(r["lo"], r["n"], r["collisions"]) for r in custom] == [
        (0.0, 1, 0),
        (0.1, 4, 2),
        (1.0, 1, 1),
    ]


def test_summary_quantiles_count_contacts_only():
    trials = [_trial(k, 0.1 * (k + 1), k % 2 == 1, peak=10.0 * k) for k in range(6)]
    s = summarize(trials)
    assert s["collisions"] == 3
    assert s["peak_force_N"]["count"] == 3
    assert s["peak_force_N"]["q00"] == pytest.approx(10.0)
    assert s["peak_force_N"]["q100"] == pytest.approx(50.0)
    assert s["peak_force_N"]["q50"] == pytest.approx(30.0)
    assert s["min_distance_m"]["q00"] == pytest.approx(-0.002)
    assert s["completed"] == 6
    assert s["slow_person"] == {"max_speed": 0.2, "n": 2, "collisions": 1}
    assert s["outcomes"] == {"reached": 3, "collided": 3}


def test_summary_of_no_contacts_has_empty_force_quantiles():
    s = summarize([_trial(0, 0.1, False)])
    assert s["peak_force_N"]["count"] == 0 and s["peak_force_N"]["q50"] is None


def test_groups_split_by_method_and_law():
    trials = [_trial(0, 0.1, False, method="md"), _trial(1, 0.1, True, method="pd", peak=5.0)]
    groups = summarize_by_group(trials)
    assert set(groups) == {"md/blended", "pd/blended"}
    assert groups["pd/blended"]["collisions"] == 1


def test_trial_seeds_are_reproducible_and_distinct():
    a = trial_seeds(7, 50)
    assert a == trial_seeds(7, 50)
    assert len(set(a)) == 50
    assert trial_seeds(7, 10) == a[:10]  # trial k's seed does not depend on n


@pytest.mark.parametrize("kind", ["process", "thread"])
def test_map_keeps_the_order_of_items(kind):
    items = list(range(12))
    executor = cf.ProcessPoolExecutor(2) if kind == "process" else cf.ThreadPoolExecutor(2)
    with executor:
        out = map_on_executor(math.factorial, items, executor)
        assert executor_name(executor) == kind
    assert out == [math.factorial(k) for k in items]


def test_map_default_executor_is_a_process_pool():
    assert map_on_executor(math.isqrt, [4, 9, 16]) == [2, 3, 4]


def test_map_names_the_failing_item():
    with pytest.raises(RuntimeError, match="work item 1"):
        map_on_executor(math.sqrt, [4.0, -1.0], cf.ThreadPoolExecutor(1))


def test_map_on_dask_executor():
    distributed = pytest.importorskip("distributed")
    with distributed.Client(
        processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None
    ) as client:
        executor = client.get_executor()
        assert executor_name(executor) == "dask"
        assert map_on_executor(math.factorial, list(range(8)), executor) == [
            math.factorial(k) for k in range(8)
        ]


def test_quantiles_match_numpy():
    rng = np.random.default_rng(0)
    d = rng.normal(0.05, 0.02, 40)
    trials = [_trial(k, 0.3, False, dist=float(x)) for k, x in enumerate(d)]
    s = summarize(trials)["min_distance_m"]
    assert s["q50"] == pytest.approx(float(np.median(d)))
    assert s["q05"] == pytest.approx(float(np.quantile(d, 0.05)))


# ---------------------------------------------------------------- real (short) campaigns
def _comparable(trials):
    """Trial summaries without wall times, NaN spelled out (NaN != NaN)."""
    out = []
    for t in trials:
        d = t.to_dict()
        d.pop("wall_time_s")
        out.append(
            {k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}
        )
    return out


@pytest.fixture(scope="module")
def quick_config():
    from safe_brachistochrone.closed_loop.run import ClosedLoopConfig

    return ClosedLoopConfig().quick(max_duration=3.0)


def test_campaign_on_a_local_dask_cluster_matches_the_process_pool(quick_config):
    """Dask's executor works, and the results do not depend on the executor (seeded per trial)."""
    from safe_brachistochrone.experiments.campaign import run_campaign

    distributed = pytest.importorskip("distributed")
    with distributed.Client(
        processes=False, n_workers=2, threads_per_worker=1, dashboard_address=None
    ) as client:
        on_dask = run_campaign(2, seed=11, config=quick_config, executor=client.get_executor())
    with cf.ProcessPoolExecutor(2) as pool:
        on_pool = run_campaign(2, seed=11, config=quick_config, executor=pool)
    assert on_dask.executor == "dask" and on_pool.executor == "process"
    assert _comparable(on_dask.trials) == _comparable(on_pool.trials)
    out = on_dask.to_json()
    for key in (
        "n",
        "collisions",
        "collision_rate_by_speed",
        "min_distance_m",
        "peak_force_N",
        "completed",
        "results",
    ):
        assert key in out, key
    assert out["n"] == 2
    assert all({"speed", "rate"} <= set(row) for row in out["collision_rate_by_speed"])
    assert set(out["results"]) == {"md/blended"}
    assert out["min_distance_m"]["count"] == 2


def test_campaign_and_faults_commands_print_json(quick_config, capsys):
    import json

    from safe_brachistochrone.cli import main

    argv = [
        "campaign",
        "--n",
        "1",
        "--seed",
        "4",
        "--quick",
        "--json",
        "--workers",
        "1",
        "--law",
        "MAX",
    ]
    assert main(argv + ["--method", "pd"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n"] == 1 and out["executor"] == "process"
    assert set(out["results"]) == {"pd/MAX"} and out["n_trials"] == 1
    assert isinstance(out["collision_rate_by_speed"], list)
    assert (
        main(["faults", "--n", "1", "--fault", "blackout", "--quick", "--json", "--workers", "1"])
        == 0
    )
    study = json.loads(capsys.readouterr().out)
    entry = study["faults"]["blackout"]
    assert set(entry) == {"fallback", "no_fallback"}
    assert entry["fallback"]["detection_delay_s"]["count"] == 1
    assert main(["campaign", "--n", "1", "--method", "magnet"]) == 2


# ---------------------------------------------------------------- the safety claims (long runs)
# Deselected from the default run with the slow tests; ``pytest -m safety_claim`` runs them
# alone (README), on two worker processes.
@pytest.mark.slow
@pytest.mark.safety_claim
def test_no_collision_with_a_person_at_or_below_0_2_m_s_over_200_intrusions():
    """Target: 200 intrusions at 0.05-0.2 m/s, each seen to its end (run-through), no contact."""
    from dataclasses import replace

    from safe_brachistochrone.closed_loop.run import ClosedLoopConfig
    from safe_brachistochrone.experiments.campaign import run_campaign

    config = ClosedLoopConfig()
    config = replace(config, monitor=replace(config.monitor, stop_on_failure=False))
    result = run_campaign(200, seed=2026, config=config, speed_range=(0.05, 0.2))
    summary = result.summary
    # The figures behind the claim, shown by ``pytest -rP`` (CI's log).
    print(
        f"{summary['n_trials']} intrusions, {summary['collisions']} collisions, "
        f"least clearance {summary['min_distance_m']['q00']:.4f} m, "
        f"outcomes {summary['outcomes']}, wall {result.wall_time_s:.0f} s"
    )
    assert summary["n_trials"] == 200
    assert summary["collisions"] == 0, summary["collision_rate_by_speed"]


@pytest.mark.slow
@pytest.mark.safety_claim
def test_blackout_contacts_stay_within_the_iso_hand_limit_over_50_intrusions():
    """Target: under a sensor blackout, every contact force within 2 x 140 N (ISO/TS 15066 hand).

    The claim is the fallback's: only the runs with the fallback are made (the
    study's ``no_fallback`` arm, the ablation, is not part of it).
    """
    from safe_brachistochrone.experiments.campaign import run_fault_study

    study = run_fault_study(50, seed=7, faults=["blackout", "blackout_invalid"], fallbacks=(True,))
    for fault in ("blackout", "blackout_invalid"):
        entry = study["faults"][fault]["fallback"]
        print(
            f"{fault}: {entry['n_trials']} intrusions, {entry['collisions']} contacts, "
            f"largest contact force {entry['max_peak_force_N']:.1f} N "
            f"(limit {study['iso_hand_limit_N']:.0f} N), wall {study['wall_time_s']:.0f} s"
        )
        assert entry["n_trials"] == 50, entry
        assert entry["within_hand_limit"], entry
