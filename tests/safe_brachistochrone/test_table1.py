"""Table I in simulation shows the paper's pattern (docs, "Sources", "Table I"); its command prints the JSON."""

import json

import numpy as np
import pytest

from safe_brachistochrone import load_arm
from safe_brachistochrone.cli import main
from safe_brachistochrone.control.filter_activity import FilterSettings
from safe_brachistochrone.experiments.table_i import (
    COLUMNS,
    Table1Setup,
    make_laws,
    sensor_c_force,
    table1,
)
from safe_brachistochrone.plotting.table1 import plot_table1


@pytest.fixture(scope="module")
def result():
    # The default task and scenario, with a 2 s free run (the mean error is then
    # taken over 2 s instead of 3 s; the pattern does not depend on it). The
    # paper's laws as they are: without the safety filter, which would cap MAX
    # (and CF-VST in free motion) at V-VST's bound and so make them V-VST.
    return table1(Table1Setup(free_duration=2.0, safety_filter=FilterSettings(enabled=False)))


@pytest.fixture(scope="module")
def figures(result):
    return result.to_json()


def test_free_motion_pattern(figures):
    over, err = figures["overshoot_pct"], figures["mean_error_rad"]
    # MIN overshoots most and tracks worst; V-VST overshoots more than MAX.
    assert over["MIN"] == max(over.values())
    assert over["MIN"] > over["V-VST"] > over["MAX"]
    assert err["MIN"] == max(err.values())
    # Nothing is seen in free motion: F_R = 0 keeps CF-VST at 100 %, exactly MAX.
    for col in ("CF-VSTa", "CF-VSTb"):
        assert over[col] == over["MAX"] and err[col] == err["MAX"]


def test_clamped_collision_pattern(figures):
    peak, imp = figures["peak_force_N"], figures["impulse_3s_Ns"]
    assert peak["MAX"] == max(peak.values())
    assert peak["CF-VSTb"] == min(peak.values())
    # V-VST clamps as hard as MAX: the clamped joint stops and V-VST stiffens back to 100 %.
    assert imp["V-VST"] == pytest.approx(imp["MAX"], rel=0.02)
    # CF-VSTb by far the lowest impulse: well under the next lowest.
    others = [v for k, v in imp.items() if k != "CF-VSTb"]
    assert imp["CF-VSTb"] < 0.6 * min(others)
    assert imp["MIN"] < imp["MAX"] and imp["CF-VSTa"] < imp["MAX"]


def test_cf_vst_sees_the_sensor_and_softens(result):
    for name, floor in (("CF-VSTa", 0.68), ("CF-VSTb", 0.30)):
        col = result.columns[name]
        tr = col.clamped
        sigma_max = load_arm().sigma_max[0]
        clamped = tr.t > col.impact_time + 1.0
        # Pressed against the sensor, inside its C-obstacle: the yaw holds the law's floor.
        np.testing.assert_allclose(tr.sigma_cmd[clamped, 0], floor * sigma_max, rtol=1e-9)
    vvst = result.columns["V-VST"].clamped
    assert np.all(
        vvst.sigma_cmd[vvst.t > result.columns["V-VST"].impact_time + 1.0, 0]
        > 0.99 * load_arm().sigma_max[0]
    )


def test_sensor_c_force_points_away_from_the_sensor():
    arm, setup = load_arm(), Table1Setup()
    force = sensor_c_force(arm, setup)
    # Approaching the sensor along +yaw, the C-force pushes back (negative yaw torque).
    assert force.force(np.array([0.2, 0.0, 0.0]))[0] < 0
    # Far on the other side nothing is within the cut-off radius.
    np.testing.assert_array_equal(force.force(np.array([-1.0, 0.0, 0.0])), 0.0)


def test_laws_follow_the_setup():
    arm, setup = load_arm(), Table1Setup()
    laws = make_laws(arm, setup)
    assert list(laws) == list(COLUMNS)
    # V-VST reaches its 68 % floor exactly at v_design.
    np.testing.assert_allclose(laws["V-VST"].fraction(np.full(3, setup.v_design)), 0.68)
    np.testing.assert_allclose(laws["V-VST"].fraction(np.full(3, 0.9 * setup.v_design)), 0.68 / 0.9)


def test_plots(result, tmp_path):
    paths = plot_table1(result, tmp_path)
    assert [p.name for p in paths] == ["table1_free_motion.png", "table1_clamped_collision.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_command_json(capsys, tmp_path):
    # Small settings: a 1 s free run and a coarse 1 ms physics step (contact
    # frequency about 160 rad/s: w dt = 0.16, stable); figures are not checked here.
    code = main(
        [
            "table1",
            "--json",
            "--free-duration",
            "1.0",
            "--clamp-window",
            "0.5",
            "--physics-dt",
            "1e-3",
            "--plot",
            str(tmp_path),
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["columns"] == list(COLUMNS)
    for key in ("overshoot_pct", "mean_error_rad", "peak_force_N", "impulse_3s_Ns"):
        assert set(out[key]) == set(COLUMNS)
        assert all(np.isfinite(v) and v >= 0 for v in out[key].values())
    assert out["paper"]["peak_force_N"]["MAX"] == 175.67
    for column in COLUMNS:  # the filter sat in both runs of every column
        assert {r["enabled"] for r in out["safety_filter"][column].values()} == {True}
    assert len(out["plots"]) == 2


def test_bad_command_input(capsys):
    assert (
        main(["table1", "--json", "--physics-dt", "3e-4"]) == 2
    )  # 1 ms is not a multiple of 0.3 ms
