"""The 2-D C-space simulator of Section V: geometry, the paper's outcomes, the command."""

import json

import numpy as np
import pytest

from cforce import CGrid, InvalidInputError, ModelError
from cforce.cli import main
from cforce.sim2d import EllipseObstacle, load_scenario, simulate
from cforce.sim2d.ellipse import ellipse_signed_distance
from cforce.sim2d.scenario import scenario_from_dict
from cforce.sim2d.simulation import count_reversals
from cforce.sim2d.sweep import speed_threshold_sweep


def test_ellipse_distance_matches_sampling_and_refinement():
    from scipy.optimize import minimize_scalar

    axes = np.array([0.6, 0.25])
    s = np.linspace(0, 2 * np.pi, 4001)

    def point(u):
        return np.array([axes[0] * np.cos(u), axes[1] * np.sin(u)])

    boundary = point(s).T
    rng = np.random.default_rng(0)
    pts = np.vstack(
        [
            rng.uniform(-1, 1, (60, 2)),
            rng.uniform(-0.3, 0.3, (30, 2)),
            [[0, 0], [0.3, 0], [0, 0.1], [0.7, 0], [0, -0.5]],
        ]
    )
    d = ellipse_signed_distance(pts, axes)
    inside = ((pts / axes) ** 2).sum(axis=1) <= 1
    for p, di, ins in zip(pts, d, inside, strict=True):
        # Reference: the nearest of 4000 boundary samples, refined by a bounded scalar
        # search over the parameter (to 1e-12) between its neighbours; several near-ties
        # (points near the centre of curvature) are all refined.
        dist = np.linalg.norm(boundary - p, axis=1)
        ref = np.inf
        for k in np.argsort(dist)[:6]:
            res = minimize_scalar(
                lambda u, p=p: np.linalg.norm(point(u) - p),
                bounds=(s[k] - 2e-3, s[k] + 2e-3),
                method="bounded",
                options={"xatol": 1e-12},
            )
            ref = min(ref, res.fun)
        assert abs(abs(di) - ref) < 1e-9
        assert (di < 0) == ins or abs(di) < 1e-12
    # Swapped axes (minor first) give the rotated answer.
    np.testing.assert_allclose(ellipse_signed_distance(pts[:, ::-1], axes[::-1]), d, atol=1e-12)


def test_ellipse_pose_motion_and_raster():
    ob = EllipseObstacle(
        center=[0, 0],
        axes=[0.3, 0.2],
        velocity=[0.1, 0],
        waypoints=[[1, 0], [1, 1]],
        speed=0.5,
        t_ref=1.0,
    )
    assert ob.pose(0.0)[0] == pytest.approx([-0.1, 0.0])  # only the drift before t_ref
    assert ob.pose(3.0)[0] == pytest.approx([1.0 + 0.2, 0.0])
    assert ob.pose(4.0)[0] == pytest.approx([1.0 + 0.3, 0.5])
    assert ob.pose(100.0)[0] == pytest.approx([1.0 + 9.9, 1.0])  # holds at the last waypoint
    g = CGrid([-1, -1], [1, 1], (40, 40))
    frame = EllipseObstacle(center=[0.1, -0.2], axes=[0.5, 0.3], angle=0.4).rasterise(g, 0.0)
    inside = EllipseObstacle(center=[0.1, -0.2], axes=[0.5, 0.3], angle=0.4).contains(
        g.centers, 0.0
    )
    np.testing.assert_array_equal(frame.reshape(-1), inside)
    assert 0.9 < frame.sum() * 0.05**2 / (np.pi * 0.5 * 0.3) < 1.1
    with pytest.raises(InvalidInputError, match="positive"):
        EllipseObstacle(center=[0, 0], axes=[0.3, -0.1])


def test_static_scenario_every_method_reaches_and_idles_far_away():
    sc = load_scenario("static")
    far = sc.radius + 0.5 * float(np.linalg.norm(sc.grid.cell_size))
    for method in ["static", "cog", "md", "pd"]:
        r = simulate(sc, method)
        assert r.reached and not r.collided, method
        assert r.min_clearance > 0.02
        # No occupied cell centre can be within radius when the true ellipse is farther
        # than radius + half a cell diagonal: the repulsion is exactly zero there (Fig. 7,
        # start to A and B to target).
        idle = r.clearance > far
        assert idle[0] and idle[-1] and np.all(r.force[idle] == 0)
        assert np.any(np.linalg.norm(r.force, axis=1) > 0)
        # B to target is straight: heading of the last leg barely turns.
        tail = r.qdot[idle & (r.t > r.t[np.argmax(~idle)])]
        heading = np.arctan2(tail[:, 1], tail[:, 0])
        assert np.ptp(heading[len(heading) // 4 :]) < 0.05


def test_moving_scenario_reproduces_fig8():
    # The shipped tuning; the same pattern over the scenario's neighbourhood is
    # tested in test_sim2d_neighbourhood.py.
    sc = load_scenario("moving")
    runs = {m: simulate(sc, m) for m in ["static", "md", "pd"]}
    assert runs["static"].collided and not runs["static"].reached
    # Margin 0.02 rad: MD keeps 0.11 rad and PD 0.085 rad at the shipped tuning.
    for m in ["md", "pd"]:
        assert runs[m].reached and not runs[m].collided and runs[m].min_clearance >= 0.02
    # PD reaches sooner (4.345 s against 4.525 s): held to a 0.1 s margin, 20 control steps.
    assert runs["pd"].time_to_target < runs["md"].time_to_target - 0.1
    # PD's "fast changes of direction": 3 velocity reversals against MD's 1. (By the
    # integrated squared jerk MD is not the smoother at this tuning: its K = 10 term
    # jumps when the first cell enters the radius, see cforce.forces.md.)
    assert runs["md"].direction_changes < runs["pd"].direction_changes
    # The obstacle was told only every Delta t.
    np.testing.assert_allclose(np.diff(runs["md"].frame_times), sc.delta_t)


def test_through_collisions_measures_how_deep_the_static_force_goes():
    sc = load_scenario("moving")
    stopped = simulate(sc, "static")
    through = simulate(sc, "static", through_collisions=True)
    np.testing.assert_array_equal(through.q[: len(stopped.q)], stopped.q)  # same run up to contact
    assert through.collided and len(through.t) > len(stopped.t)
    # A collision, not a graze: 0.02 rad deep at least (it goes 0.066 rad in).
    assert through.min_clearance <= -0.02


def test_fresh_frames_save_the_static_force_on_a_slower_obstacle():
    # The static C-force avoids an obstacle slower than a threshold (paper, Section V-2):
    # at 0.05 rad/s it keeps 0.03 rad (margin 0.02 rad); from 0.3 rad/s it is caught.
    sc = load_scenario("moving")
    slow = simulate(sc.with_obstacle_speed(0.05), "static")
    assert not slow.collided and slow.min_clearance >= 0.02
    assert simulate(sc.with_obstacle_speed(0.3), "static").collided


def test_metrics_definitions():
    assert count_reversals(np.array([1.0, 0.5, 0.01, -0.01, 0.02, -0.5, -1.0, 0.6]), 0.05) == 2
    sc = load_scenario("static")
    r = simulate(sc, "static")
    assert r.path_length >= np.linalg.norm(sc.target - sc.start) - sc.tolerance
    manual = np.sum((np.diff(r.qddot[:-1], axis=0) / sc.dt) ** 2) * sc.dt
    assert r.smoothness == pytest.approx(manual)
    assert set(r.metrics()) == {
        "scenario",
        "method",
        "collided",
        "reached",
        "time_to_target",
        "min_clearance",
        "path_length",
        "smoothness",
        "direction_changes",
    }


def test_sweep_finds_the_threshold():
    sw = speed_threshold_sweep("moving", speeds=[0.05, 0.3], delta_ts=[0.1, 0.2])
    assert sw.collided.shape == (2, 2)
    assert not sw.collided[:, 0].any() and sw.collided[:, 1].all()
    np.testing.assert_allclose(sw.threshold, [0.3, 0.3])
    # The sweep scenario (stiff static gain, mobile point): the frame period sets the threshold.
    sw = speed_threshold_sweep("sweep", speeds=[1.2, 1.5, 2.0], delta_ts=[0.05, 0.5])
    np.testing.assert_allclose(sw.threshold, [2.0, 1.2])
    with pytest.raises(InvalidInputError, match="positive"):
        speed_threshold_sweep("moving", speeds=[-0.5], delta_ts=[0.1])
    with pytest.raises(InvalidInputError, match="static obstacle"):
        speed_threshold_sweep("static", speeds=[0.5], delta_ts=[0.1])


def test_command_json_and_plot(tmp_path, capsys):
    png = tmp_path / "run.png"
    assert (
        main(["sim2d", "--scenario", "moving", "--method", "pd", "--json", "--plot", str(png)]) == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert list(out) == [
        "scenario",
        "method",
        "collided",
        "reached",
        "time_to_target",
        "min_clearance",
        "path_length",
        "smoothness",
        "direction_changes",
    ]
    assert out["scenario"] == "moving" and out["method"] == "pd" and out["reached"] is True
    assert png.stat().st_size > 10_000
    assert main(["sim2d", "--scenario", "moving", "--method", "static", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["collided"] is True and out["time_to_target"] is None
    sweep_png = tmp_path / "sweep.png"
    assert (
        main(
            [
                "sim2d",
                "--sweep",
                "--scenario",
                "moving",
                "--speeds",
                "0.05,0.3",
                "--delta-ts",
                "0.2",
                "--json",
                "--plot",
                str(sweep_png),
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["threshold"] == [0.3] and sweep_png.is_file()


def test_command_takes_a_scenario_path(tmp_path, capsys):
    text = (load_scenario.__globals__["scenario_path"]("static")).read_text()
    path = tmp_path / "mine.toml"
    path.write_text(text.replace('name = "static"', 'name = "mine"'))
    assert main(["sim2d", "--scenario", str(path), "--method", "md", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["scenario"] == "mine"
    assert main(["sim2d", "--scenario", "nosuch"]) == 2
    assert "shipped" in capsys.readouterr().err


def test_bad_scenarios():
    base = {
        "task": {"start": [0, 0], "target": [1, 1]},
        "grid": {"lower": [-2, -2], "upper": [2, 2], "shape": [20, 20]},
        "obstacle": {"center": [0.5, 0.5], "axes": [0.2, 0.2]},
    }
    assert scenario_from_dict(base).K_S > 0
    with pytest.raises(ModelError, match="unknown key"):
        scenario_from_dict({**base, "sensing": {"delta_tt": 0.1}})
    with pytest.raises(ModelError, match="lacks"):
        scenario_from_dict({**base, "task": {"start": [0, 0]}})
    with pytest.raises(InvalidInputError, match="delta_t"):
        scenario_from_dict({**base, "sensing": {"delta_t": -0.1}})
    with pytest.raises(InvalidInputError, match="start"):
        scenario_from_dict({**base, "task": {"start": [0, np.nan], "target": [1, 1]}})
    with pytest.raises(InvalidInputError, match="unknown C-force method"):
        simulate(scenario_from_dict(base), "xyz")


def test_method_names_map_to_the_enum():
    from cforce.sim2d import Method, compare  # the method enum of cforce.forces, re-exported

    assert Method.parse("md") is Method.MD
    assert Method.parse_many("all") == tuple(Method)
    with pytest.raises(InvalidInputError, match="unknown C-force method 'MD'"):
        Method.parse("MD")
    with pytest.raises(InvalidInputError, match="unknown C-force method"):
        compare("static", ["static", "pdd"])
