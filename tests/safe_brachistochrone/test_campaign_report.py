"""A campaign that interprets itself: Wilson intervals, the collisions explained, the
torque mappings compared, the figures' labels and the report's provenance."""

import json
import math
import re

import numpy as np
import pytest

from safe_brachistochrone.cli import main
from safe_brachistochrone.closed_loop.config import ClosedLoopConfig
from safe_brachistochrone.closed_loop.perception import PerceptionConfig
from safe_brachistochrone.closed_loop.result import TrialSummary
from safe_brachistochrone.experiments.campaign import CampaignResult, summarize_by_group
from safe_brachistochrone.experiments.campaign_stats import (
    collision_rate_by_speed,
    collision_sentences,
    explain_collisions,
    perception_margin,
    wilson_interval,
)
from safe_brachistochrone.experiments.report import provenance, render_report
from safe_brachistochrone.experiments.torque_mapping import _paired, mapping_sentences
from safe_brachistochrone.plotting.campaign import collision_rate_figure

#: The shipped arm's cell footprint on the 24^3 grid is 0.0717 m; a round value keeps the
#: arithmetic below readable and is within 3 mm of it.
FOOTPRINT = 0.07


def _trial(k, speed, collided, method="md", law="blended", dist=0.05, peak=300.0):
    return TrialSummary(
        index=k, method=method, law=law, fault="none", fallback=True, speed=speed,
        outcome="collided" if collided else "reached", collided=collided,
        min_distance=-0.003 if collided else dist, peak_force=peak if collided else 0.0,
        impulse=0.0, hic=0.0, reached=not collided, time_to_target=2.0, sim_time=3.0,
        wall_time_s=1.0,
    )  # fmt: skip


def test_wilson_interval_matches_the_published_values():
    """Wilson (1927) at 95 %: 0/10 -> [0, 0.2775], 5/10 -> [0.2366, 0.7634], 10/10 ->
    [0.7225, 1] (as statsmodels' proportion_confint(method="wilson") gives them; 4 digits
    quoted, so 1e-4)."""
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_speed_bins_carry_counts_and_intervals_that_hold_the_rate():
    trials = [_trial(k, 0.1 + 0.4 * (k % 4), k % 3 == 0) for k in range(24)]
    for row in collision_rate_by_speed(trials):
        assert row["ci_low"] <= row["rate"] <= row["ci_high"]
        assert (row["ci_low"], row["ci_high"]) == wilson_interval(row["collisions"], row["n"])
        assert row["ci_high"] - row["ci_low"] > 0.1  # 6 trials a bin: a wide interval


def test_a_slow_hand_is_seen_long_before_it_crosses_the_margin():
    """The physics behind the no-contact target at <= 0.2 m/s, with its margin.

    Blind time 30 ms + 33.3 ms = 63.3 ms; margin eps 20 mm + footprint: at 0.2 m/s the hand
    moves 12.7 mm unseen, under a fifth of the margin (the test fails if the latency, the
    frame rate or eps change so that the hand's unseen travel exceeds 20 % of the margin)."""
    m = perception_margin(PerceptionConfig(), FOOTPRINT)
    assert m["blind_time_s"] == pytest.approx(0.03 + 1 / 30, rel=1e-12)
    assert m["margin_m"] == pytest.approx(0.02 + FOOTPRINT, rel=1e-12)
    assert 0.2 * m["blind_time_s"] < 0.2 * m["margin_m"]
    assert m["critical_speed_m_s"] == pytest.approx(0.09 / (0.03 + 1 / 30), rel=1e-12)
    assert 1.2 < m["critical_speed_m_s"] < 1.6  # 1.42 m/s: well above the 0.2 m/s target


def test_collisions_explained_by_trial_and_pair():
    m = perception_margin(PerceptionConfig(), FOOTPRINT)
    trials = []
    for method in ("static", "md"):
        trials += [_trial(0, 0.3, False, method), _trial(1, 2.0, True, method)]
        trials += [_trial(2, 0.5, method == "static", method)]
    out = explain_collisions(trials, m)
    assert out["pairs"] == ["md/blended", "static/blended"]
    assert [e["index"] for e in out["intrusions"]] == [1, 2]
    assert out["all_pairs_fail"] == [1]
    fast, slow = out["intrusions"]
    # 2 m/s x 63.3 ms = 126.7 mm > 90 mm: outruns the camera; 0.5 m/s -> 31.7 mm: it does not.
    assert fast["outruns_camera"] and fast["blind_travel_m"] == pytest.approx(0.12667, abs=1e-5)
    assert fast["travel_over_margin"] == pytest.approx(0.12667 / 0.09, abs=1e-4)
    assert fast["blind_time_needed_s"] == pytest.approx(0.045, rel=1e-12)
    assert fast["frame_rate_needed_hz"] == pytest.approx(1 / 0.015, rel=1e-9)
    assert not slow["outruns_camera"] and slow["pairs"] == ["static/blended"]
    # 0.5 m/s: (90 - 31.7) mm / 0.5 m/s = 116.7 ms left to the arm after the blind time
    assert slow["time_left_s"] == pytest.approx((0.09 - 0.5 * (0.03 + 1 / 30)) / 0.5, rel=1e-12)
    assert fast["time_left_s"] == 0.0
    text = "\n".join(collision_sentences(out))
    assert "1.42 m/s" in text and "intrusion 1 at 2.00 m/s touched under every pair" in text
    assert "a frame rate of 67 Hz" in text and "a margin of 127 mm" in text
    assert "leaves the arm 117 ms to get out of the way" in text
    assert "No intrusion touched" in collision_sentences(explain_collisions(trials[:1], m))[0]


def _campaign(trials):
    return CampaignResult(n=4, seed=0, trials=trials, wall_time_s=1.0, executor="thread",
                          summary={"results": summarize_by_group(trials)})  # fmt: skip


def test_collision_rate_figure_shows_every_pair_apart_with_intervals_and_counts():
    """Equal rates stay visible: each pair's points are offset; legend off the axes."""
    trials = [_trial(k, 0.5 + 0.5 * (k % 3), k % 2 == 0, m) for m in ("static", "md")
              for k in range(12)]  # fmt: skip
    fig = collision_rate_figure(_campaign(trials))
    ax = fig.axes[0]
    assert ax.get_xlabel().endswith("(m/s)") and "Wilson" in ax.get_ylabel()
    bars = {c.get_label(): c for c in ax.containers}
    assert set(bars) == {"md/blended", "static/blended"}
    x0, x1 = (np.asarray(bars[k].lines[0].get_xdata()) for k in sorted(bars))
    assert x0.size == x1.size == 3 and np.all(np.abs(x0 - x1) > 0.01)  # 0.03 m/s apart
    assert [t.get_text() for t in ax.texts] == ["2/4"] * 6  # one count label per point
    anchor = ax.get_legend().get_bbox_to_anchor().transformed(ax.transAxes.inverted())
    assert anchor.x0 >= 1.0  # right of the axes: covers no data


def test_the_paired_clearance_difference_and_the_verdict_sentences():
    a = _campaign([_trial(k, 0.5, False, dist=0.06 + 0.001 * k) for k in range(10)])
    b = _campaign([_trial(k, 0.5, False, dist=0.05 + 0.002 * k) for k in range(10)])
    d = _paired(a, b)
    diffs = 0.01 - 0.001 * np.arange(10)
    assert d["n"] == 10 and d["mean_m"] == pytest.approx(diffs.mean(), abs=1e-15)
    half = 1.959963984540054 * diffs.std(ddof=1) / math.sqrt(10)
    assert d["ci95_m"] == pytest.approx([diffs.mean() - half, diffs.mean() + half], abs=1e-15)
    assert (d["inertia_farther"], d["identity_farther"]) == (10, 0)
    metrics = {
        name: {"n_trials": 10, "collisions": c, "collision_rate_ci95": list(wilson_interval(c, 10)),
               "min_distance_m": {"q50": 0.05, "q05": 0.01},
               "peak_force_N": {"count": c, "q50": 200.0, "q100": 310.0}}
        for name, c in (("inertia", 1), ("identity", 3))
    }  # fmt: skip
    text = mapping_sentences({"metrics": metrics, "clearance_difference": d, "keep_inertia": True})
    assert "inertia (M(q) F_R / m_ref): 1 collisions in 10" in text[0]
    assert "identity (F_R (the paper's)): 3 collisions in 10" in text[1]
    assert "+5.5 mm on average" in text[2] and "fewer collisions or more clearance" in text[-1]
    cmp = {"metrics": metrics, "clearance_difference": d, "keep_inertia": False}
    assert "the paper's tau = tau_C + F_R is the default" in mapping_sentences(cmp)[-1]


def test_provenance_names_the_commit_and_the_dependencies():
    prov = provenance()
    assert re.fullmatch(
        r"[0-9a-f]{40}(\+dirty)?", prov["git_commit"]
    )  # the tests run in a checkout
    assert set(prov["versions"]) >= {"pin", "coal", "casadi", "osqp", "numpy"}
    assert all(prov["versions"][k] for k in ("pin", "coal", "casadi", "osqp", "numpy"))
    assert re.fullmatch(r"\d+\.\d+\.\d+.*", prov["package_version"])
    text = render_report([], quick=True, prov=prov)
    assert (
        "## Provenance" in text
        and prov["git_commit"] in text
        and f"osqp {prov['versions']['osqp']}" in text
    )


@pytest.mark.slow
def test_campaign_compares_the_two_torque_mappings_on_the_same_intrusions(capsys, tmp_path):
    """``campaign --force-metric both --json``: one trial per mapping, same intrusion.

    Slow: two closed-loop runs and the quick grid's atlas (measured 20 s alone, 150 s on a
    loaded machine)."""
    journal = tmp_path / "mapping.jsonl"
    argv = ["campaign", "--n", "1", "--seed", "5", "--quick", "--json", "--workers", "1",
            "--method", "md", "--law", "blended", "--force-metric", "both",
            "--journal", str(journal)]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["metrics"]) == {"inertia", "identity"} and out["n"] == 1
    for m in out["metrics"].values():
        assert (
            m["n_trials"] == 1 and 0 <= m["collision_rate_ci95"][0] <= m["collision_rate_ci95"][1]
        )
    assert out["clearance_difference"]["n"] in (0, 1)  # one pair: no interval
    assert isinstance(out["keep_inertia"], bool)
    assert (tmp_path / "mapping_inertia.jsonl").is_file()
    assert (tmp_path / "mapping_identity.jsonl").is_file()
    assert ClosedLoopConfig().force.metric.value == "identity"  # the paper's, by the campaign
