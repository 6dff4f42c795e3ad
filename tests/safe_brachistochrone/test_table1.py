"""Table I in simulation shows the paper's pattern, claim by claim with margins, and why.

The pattern's claims are judged by
:func:`safe_brachistochrone.experiments.table_i.table1_pattern`; each margin is
relative (the fraction by which the simulated gap could shrink and the claim
still hold). The margins asserted here are about half of those measured at the
shipped setting, so that a change of the model that halves a gap is caught
while round-off and small retunings are not.
"""

import json
from dataclasses import replace

import coal
import numpy as np
import pinocchio as pin
import pytest

from safe_brachistochrone import load_arm
from safe_brachistochrone.cli import main
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments.table_i import (
    COLUMNS,
    PAPER_TABLE_I,
    Table1Setup,
    clamped_column,
    make_laws,
    ratios_to_max,
    sensor_body,
    sensor_c_force,
    table1,
    table1_pattern,
)
from safe_brachistochrone.plotting.table1 import plot_table1


@pytest.fixture(scope="module")
def result():
    # The default task and scenario, with a 2 s free run (the mean error is then
    # taken over 2 s instead of 3 s; the clamped runs are the shipped ones). By
    # default the paper's laws as they are: without the safety filter, which would
    # cap MAX (and CF-VST in free motion) at V-VST's bound and so make them V-VST.
    return table1(Table1Setup(free_duration=2.0))


@pytest.fixture(scope="module")
def figures(result):
    return result.to_json()


@pytest.fixture(scope="module")
def claims(figures):
    return {c["claim"]: c for c in figures["pattern"]}


def test_default_table_is_the_papers_laws_unfiltered(figures):
    # The safety filter is the ablation (``--filter``): with it on by default every
    # column was capped at V-VST's bound and five of the eight claims failed.
    assert Table1Setup().safety_filter.enabled is False
    for column in COLUMNS:
        assert {r["enabled"] for r in figures["safety_filter"][column].values()} == {False}


def test_free_motion_pattern(figures, claims):
    # Measured margins at the shipped setting: 10 % (mean error) and about 460 %
    # (V-VST's overshoot over MAX's); asserted at about half.
    assert claims["MIN tracks worst"]["margin"] > 0.05
    assert claims["V-VST overshoots more than MAX"]["margin"] > 2.0
    # At the project's injury bound (K_sigma = 6 N m/s) V-VST starts stiff and is
    # faster than MIN when it must brake with MIN's 68 %: it overshoots slightly
    # more than MIN (documented in table_i's docstring). The paper's order needs
    # a bound about four times looser; if this claim starts to hold, the docs
    # must say so.
    assert not claims["MIN overshoots most"]["holds"]
    over, err = figures["overshoot_pct"], figures["mean_error_rad"]
    # Nothing is seen in free motion: F_R = 0 keeps CF-VST at 100 %, exactly MAX.
    for col in ("CF-VSTa", "CF-VSTb"):
        assert over[col] == over["MAX"] and err[col] == err["MAX"]


def test_clamped_collision_pattern(claims):
    # Measured margins at the shipped setting: 20 % (MAX highest: the next is 0.80
    # of it), 55 % (CF-VSTb lowest: 0.34 against MIN's 0.75), 89 % (V-VST's impulse
    # within 1.1 % of MAX's, against a 10 % tolerance), 39 % (CF-VSTb's impulse
    # 0.12 of the next lowest, against at most 0.2); asserted at about half.
    assert claims["MAX has the highest peak force"]["margin"] > 0.10
    assert claims["V-VST hits softer than MAX"]["margin"] > 0.10
    assert claims["CF-VSTb has the lowest peak force"]["margin"] > 0.25
    assert claims["V-VST clamps as hard as MAX"]["margin"] > 0.45
    assert claims["CF-VSTb's impulse is by far the lowest"]["margin"] > 0.15


def test_ratios_to_max_beside_the_papers(figures):
    ratio, paper = figures["ratio_to_MAX"], figures["paper_ratio_to_MAX"]
    np.testing.assert_allclose(
        ratio["peak_force_N"]["V-VST"],
        figures["peak_force_N"]["V-VST"] / figures["peak_force_N"]["MAX"],
        rtol=1e-12,  # the same division, to round-off
    )
    assert paper["peak_force_N"]["V-VST"] == pytest.approx(143.17 / 175.67, rel=1e-12)
    # V-VST at the project's bound: 0.80 of MAX's peak force, the paper's 0.82;
    # held to 0.1 of the paper's (the ratio moves by about 0.05 over the
    # neighbourhood of test_pattern_holds_over_a_neighbourhood).
    assert abs(ratio["peak_force_N"]["V-VST"] - paper["peak_force_N"]["V-VST"]) < 0.1
    # CF-VSTb's clamping impulse: 0.074 of MAX's (the paper's 0.048); MIN's and
    # CF-VSTa's 0.61 (the paper's 0.59 and 0.52). Held to 0.1 of the paper's.
    for col in ("MIN", "CF-VSTa", "CF-VSTb"):
        assert abs(ratio["impulse_3s_Ns"][col] - paper["impulse_3s_Ns"][col]) < 0.1


def _contact_torque_per_newton(arm, setup, q):
    """Generalized force (N m per N of contact force) of the sensor pushing the arm at ``q``.

    Coal's witness point and normal between the forearm and the sensor box
    (exact geometry), and Pinocchio's Jacobian of that point: independent of
    the simulator's penalty contact and its integration.
    """
    model, data = arm.model, arm.model.createData()
    geometry = arm.collision_model
    geom_data = geometry.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateGeometryPlacements(model, data, geometry, geom_data, q)
    _, (box, pose) = sensor_body(setup)
    best = None
    for gid, obj in enumerate(geometry.geometryObjects):
        if obj.parentJoint == 0:
            continue
        res = coal.DistanceResult()
        d = coal.distance(obj.geometry, geom_data.oMg[gid], box, pose, coal.DistanceRequest(), res)
        if best is None or d < best[0]:
            best = (d, obj.parentJoint, res.getNearestPoint1().copy(), res.normal.copy())
    _, joint, p, n = best
    jac = pin.getJointJacobian(model, data, joint, pin.LOCAL_WORLD_ALIGNED)
    r = p - data.oMi[joint].translation
    push = -n  # the body pushes the arm away from itself
    return jac[:3].T @ push + jac[3:].T @ np.cross(r, push)


def test_the_clamped_soft_arm_presses_with_what_gravity_leaves(result, arm):
    # The mechanism of CF-VSTb's small impulse, by an independent reference. At
    # rest against the sensor, the shoulder's statics read
    #     tau_act + (J_p^T F)_shoulder = g_shoulder(q),
    # and the actuator gives its whole torque capacity at the commanded
    # stiffness (the Arimoto error asks more): tau_act = torque_range(sigma, q)[0]
    # (the most negative torque lifts). So the steady clamping force is
    #     F = (g - tau_cap) / (J_p^T n)_shoulder.
    setup = result.setup
    j = setup.clamp_joint
    pair = arm.actuators[j]
    steady = {}
    for name in ("MAX", "MIN", "CF-VSTb"):
        tr = result.columns[name].clamped
        last = tr.t > tr.t[-1] - 0.5
        q = tr.q[-1]
        assert np.ptp(tr.q[last, j]) < 1e-6  # at rest: the statics apply
        sigma = float(tr.sigma_cmd[-1, j])
        tau_cap = float(pair.torque_range(sigma, q[j])[0])
        gravity = pin.computeGeneralizedGravity(arm.model, arm.model.createData(), q)[j]
        lever = _contact_torque_per_newton(arm, setup, q)[j]
        reference = (gravity - tau_cap) / lever
        simulated = float(np.mean(tr.contact_force[last, 0]))
        # Equal to 1 %: the reference takes the witness point at the final q and the
        # simulator's torque equals McKibbenPair's to round-off; what is left is the
        # penalty contact's small moment about the other joints.
        assert simulated == pytest.approx(reference, rel=0.01), name
        steady[name] = (simulated, tau_cap, gravity)
    # At the 30 % floor the shoulder's capacity barely exceeds the arm's weight:
    # it presses with under a tenth of MAX's force, whereas a joint free of
    # gravity would press with 30 % of it (capacity proportional to pressure).
    f_max, _, _ = steady["MAX"]
    f_b, cap_b, g_b = steady["CF-VSTb"]
    assert f_b / f_max < 0.1
    q_b = result.columns["CF-VSTb"].clamped.q[-1, j]
    cap_100 = float(pair.torque_range(arm.sigma_max[j], q_b)[0])
    # Capacity ratio = stiffness ratio at one angle, to 0.01 (the pair's contraction
    # terms make it depend slightly on the pressures at q != 0).
    assert cap_b / cap_100 == pytest.approx(0.30, abs=0.01)
    assert abs(cap_b) > abs(g_b)  # and yet it still holds the arm up


def test_impulse_pattern_over_the_window_neighbourhood(result):
    # The paper's 3 s window +-10 %: the clamped runs last approach_limit + 3 s, so
    # 3.3 s from impacts before 0.3 s fit; the impulse claims must hold for each.
    for window in (2.7, 3.0, 3.3):
        imp = {n: float(c.clamped.impulse(window)[0]) for n, c in result.columns.items()}
        assert max(c.impact_time for c in result.columns.values()) + window <= 3.6
        figs = {"impulse_3s_Ns": imp, "peak_force_N": result.figures()["peak_force_N"]}
        got = {c.claim: c for c in table1_pattern(figs)}
        assert got["V-VST clamps as hard as MAX"].margin > 0.3, window
        assert got["CF-VSTb's impulse is by far the lowest"].margin > 0.15, window


@pytest.mark.slow
@pytest.mark.parametrize(
    "change",
    [
        {"sensor_pitch": 0.405},
        {"sensor_pitch": 0.495},
        {"sensor_distance": 0.5},
        {"sensor_distance": 0.6},
        {"Kp": (72.0, 72.0, 13.5)},
        {"Kp": (88.0, 88.0, 16.5)},
    ],
    ids=lambda c: "-".join(f"{k}={v}" for k, v in c.items()),
)
def test_pattern_holds_over_a_neighbourhood(change):
    # The sensor's place (clamp timing and impact speed) and the gains +-10 %
    # around the shipped setting; clamped runs only (the free run does not move).
    setup = replace(Table1Setup(), **change)
    figures = table1(setup, free_run=False).to_json()
    for claim in figures["pattern"]:
        # Every clamped-run claim holds with at least 5 % to spare.
        assert claim["margin"] > 0.05, claim["sentence"]
    ratio = figures["ratio_to_MAX"]
    assert abs(ratio["peak_force_N"]["V-VST"] - 0.815) < 0.12
    assert ratio["impulse_3s_Ns"]["CF-VSTb"] < 0.15


def test_sensor_c_force_points_away_from_the_sensor():
    arm, setup = load_arm(), Table1Setup()
    force = sensor_c_force(arm, setup)
    # Lifting the shoulder (negative pitch) towards the sensor above, the C-force
    # pushes back down (positive shoulder torque).
    assert force.force(np.array([0.0, -0.2, 0.0]))[1] > 0
    # Far on the other side nothing is within the cut-off radius.
    np.testing.assert_array_equal(force.force(np.array([0.0, 0.9, 0.0])), 0.0)


def test_cf_vst_holds_its_floor_while_clamped(result, arm):
    j = result.setup.clamp_joint
    for name, floor in (("CF-VSTa", 0.68), ("CF-VSTb", 0.30)):
        col = result.columns[name]
        clamped = col.clamped.t > col.impact_time + 1.0
        # Pressed against the sensor, inside its C-obstacle: the law's floor.
        np.testing.assert_allclose(
            col.clamped.sigma_cmd[clamped, j], floor * arm.sigma_max[j], rtol=1e-9
        )
    vvst = result.columns["V-VST"]
    # V-VST stiffens back to 100 % once the clamped joint stops.
    stopped = vvst.clamped.t > vvst.impact_time + 1.0
    assert np.all(vvst.clamped.sigma_cmd[stopped, j] > 0.99 * arm.sigma_max[j])


def test_laws_follow_the_setup(arm):
    setup = Table1Setup()
    laws = make_laws(arm, setup)
    assert list(laws) == list(COLUMNS)
    # V-VST keeps sigma |qdot| = K_sigma (6 N m/s) where unsaturated, per joint.
    speed = np.array([1.2, 0.7, 1.2])  # rad/s: between the 100 % and 68 % speeds of each joint
    np.testing.assert_allclose(laws["V-VST"].stiffness(speed) * speed, setup.K_sigma, rtol=1e-12)


def test_ratios_to_max():
    ratios = ratios_to_max(PAPER_TABLE_I)
    assert ratios["impulse_3s_Ns"]["CF-VSTb"] == pytest.approx(0.99 / 20.54, rel=1e-12)
    assert ratios["peak_force_N"]["MAX"] == 1.0


def test_plots(result, tmp_path):
    paths = plot_table1(result, tmp_path)
    assert [p.name for p in paths] == ["table1_free_motion.png", "table1_clamped_collision.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_command_json(capsys, tmp_path):
    # Small settings: a 1 s free run, a 0.5 s window and a coarse 1 ms physics step
    # (contact frequency about 160 rad/s: w dt = 0.16, stable); figures are not
    # checked here, only the JSON's shape.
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
            "--filter",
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
    for key in ("peak_force_N", "impulse_3s_Ns"):
        assert out["ratio_to_MAX"][key]["MAX"] == 1.0
        assert set(out["paper_ratio_to_MAX"][key]) == set(COLUMNS)
    assert {"claim", "holds", "margin", "sentence"} <= set(out["pattern"][0])
    for column in COLUMNS:  # --filter: the filter sat in both runs of every column
        assert {r["enabled"] for r in out["safety_filter"][column].values()} == {True}
    assert len(out["plots"]) == 2


def test_bad_command_input(capsys):
    assert (
        main(["table1", "--json", "--physics-dt", "3e-4"]) == 2
    )  # 1 ms is not a multiple of 0.3 ms


def test_a_column_that_never_touches_the_sensor_is_refused(arm):
    # 20 ms is too short to reach the sensor (the stiffest column touches it at 0.1 s).
    setup = Table1Setup(approach_limit=0.02, clamp_window=0.05)
    with pytest.raises(InvalidInputError, match="MAX: the arm did not touch the force sensor"):
        clamped_column(arm, setup, "MAX", make_laws(arm, setup)["MAX"], None)
