"""The main job: ``safe-brachistochrone reproduce --quick`` writes a complete report."""

import json

import pytest

from safe_brachistochrone.cli import main
from safe_brachistochrone.experiments.reproduce import SECTIONS


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    cache = tmp_path_factory.mktemp("atlas_cache")
    assert main(["reproduce", "--out", str(out), "--quick", "--cache-dir", str(cache)]) == 0
    return out


def test_report_lists_every_part_with_its_figures(report):
    results = json.loads((report / "results.json").read_text())
    assert list(results["sections"]) == list(SECTIONS)
    text = (report / "report.md").read_text()
    for key, figures in results["figures"].items():
        assert figures, f"part {key} has no figure"
        for name in figures:
            assert (report / name).stat().st_size > 1000
            assert f"]({name})" in text


def test_report_numbers_show_the_papers_findings(report):
    s = json.loads((report / "results.json").read_text())["sections"]
    assert s["cobstacle"]["agreement"]["misses_outside_band"] == 0
    assert s["cobstacle"]["agreement"]["false_alarms_outside_band"] == 0
    moving = s["sim2d"]["moving"]
    assert moving["static"]["collided"] and moving["md"]["reached"] and moving["pd"]["reached"]
    t1 = s["table1"]
    assert max(t1["peak_force_N"], key=t1["peak_force_N"].get) == "MAX"
    assert min(t1["impulse_3s_Ns"], key=t1["impulse_3s_Ns"].get) == "CF-VSTb"
    # The paper's laws unfiltered: V-VST hits softer than MAX (measured 0.80 of it;
    # the filter on every column made it 1.00), asserted below 0.9.
    assert t1["peak_force_N"]["V-VST"] < 0.9 * t1["peak_force_N"]["MAX"]
    assert not any(r["enabled"] for runs in t1["safety_filter"].values() for r in runs.values())
    assert s["compare"]["laws"]["CF-VST vision failed"]["max_injury_ratio"] > 1.0
    joint = s["brachistochrone"]["joint"]
    assert joint["success"] and joint["T"] >= joint["rigid_bang_bang_T"]
    assert joint["sigma_start"] > 4 * joint["sigma_at_speed_peak"]  # stiff and slow, fast and soft
    again = s["brachistochrone"]["resolve"]  # the principle of optimality, by both solvers
    assert again["sqp"]["success"] and again["ipopt"]["success"]
    for solver in ("sqp", "ipopt"):
        assert abs(again[solver]["T"] / again["T_rest_of_plan"] - 1) < 1e-5
    run = s["closed_loop"]["run"]
    assert run["outcome"] == "reached" and run["min_distance"] > 0.0
    assert s["closed_loop"]["campaign"]["n"] == 4


def test_the_closed_loop_has_a_3d_replay_linked_from_the_report(report):
    pytest.importorskip("meshcat", reason="the 3-D replay needs the extra 'viewer' (meshcat)")
    replay = json.loads((report / "results.json").read_text())["sections"]["closed_loop"]["replay"]
    assert replay["written"] and (report / replay["html"]).stat().st_size == replay["bytes"]
    assert f"]({replay['html']})" in (report / "report.md").read_text()
    assert (report / replay["npz"]).is_file()


def test_unknown_part_is_a_usage_error(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "x"), "--only", "nope"]) == 2
    assert "nope" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_report_records_its_provenance_and_explains_the_campaign(report):
    results = json.loads((report / "results.json").read_text())
    prov = results["provenance"]
    assert prov["package_version"] and prov["python"]
    for name in ("pin", "coal", "casadi", "osqp", "numpy"):
        assert prov["versions"][name], name
    text = (report / "report.md").read_text()
    assert "## Provenance" in text and f"casadi {prov['versions']['casadi']}" in text
    campaign = results["sections"]["closed_loop"]["campaign"]
    margin = campaign["collisions_explained"]["margin"]
    assert margin["blind_time_s"] > 0 and margin["margin_m"] > 0
    assert f"blind time is {1000 * margin['blind_time_s']:.1f} ms" in text
    for group in campaign["results"].values():
        for row in group["collision_rate_by_speed"]:
            assert row["ci_low"] <= row["rate"] <= row["ci_high"]
