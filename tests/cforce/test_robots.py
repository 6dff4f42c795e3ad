"""Real arms of example-robot-data (meshes): the C-space of chosen joints, the atlas against Coal.

Skipped when example-robot-data (the ``robots`` extra) is not installed.
"""

from __future__ import annotations

import json

import coal
import numpy as np
import pinocchio as pin
import pytest

from cforce import (
    CGrid,
    ManipulatorDepthAtlas,
    PinholeCamera,
    c_obstacle,
    exact_c_obstacle,
    load_robot,
    render_depth,
)
from cforce.cobstacle.validation import compare_with_exact
from cforce.errors import InvalidInputError, ModelError
from cforce.geometry.render import in_view
from cforce.robot import example_robot_data

pytest.importorskip("importlib.metadata")
try:
    SHARE = example_robot_data()
except ModelError:
    pytest.skip("example-robot-data is not installed", allow_module_level=True)

ROBOTS = SHARE / "example-robot-data" / "robots"
UR5 = ROBOTS / "ur_description" / "urdf" / "ur5_robot.urdf"
ARM3 = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]


def ur5(**kwargs) -> tuple[pin.Model, pin.GeometryModel]:
    return load_robot(UR5, package_dirs=[SHARE], **kwargs)


def test_ur5_is_itself() -> None:
    """Identified by its link offsets (UR5: 0.425 m upper arm, 0.39225 m forearm)."""
    model, geometry = ur5()
    assert model.nq == 6
    assert model.jointPlacements[3].translation[2] == pytest.approx(0.425)
    assert model.jointPlacements[4].translation[2] == pytest.approx(0.39225)
    assert all(
        type(g.geometry).__name__ in ("BVHModelOBBRSS", "Box") for g in geometry.geometryObjects
    )


def test_free_joints_lock_the_rest_at_the_given_configuration() -> None:
    full, full_geometry = ur5()
    q_full = np.array([0.3, -1.2, 1.0, -1.57, 0.4, 0.2])
    model, geometry = ur5(free_joints=ARM3[::-1], q_locked=q_full)
    assert [model.names[j] for j in range(1, model.njoints)] == ARM3
    assert len(geometry.geometryObjects) == len(full_geometry.geometryObjects)
    # The wrist follows q_locked: every collision object sits where the full model puts it.
    data, full_data = model.createData(), full.createData()
    g, full_g = pin.GeometryData(geometry), pin.GeometryData(full_geometry)
    pin.updateGeometryPlacements(model, data, geometry, g, q_full[:3])
    pin.updateGeometryPlacements(full, full_data, full_geometry, full_g, q_full)
    for i, obj in enumerate(geometry.geometryObjects):
        k = full_geometry.getGeometryId(obj.name)
        np.testing.assert_allclose(g.oMg[i].homogeneous, full_g.oMg[k].homogeneous, atol=1e-12)
    by_name, _ = ur5(free_joints=ARM3, q_locked={"wrist_1_joint": -1.57, "wrist_2_joint": 0.4})
    assert by_name.nq == 3


def test_bad_joint_names_and_configurations_are_named() -> None:
    with pytest.raises(ModelError, match="no joint named 'elbow'"):
        ur5(free_joints=["elbow"])
    with pytest.raises(InvalidInputError, match="nq = 6"):
        ur5(free_joints=ARM3, q_locked=[0.0, 1.0])


def test_zero_joint_limits_are_refused_by_name_or_replaced() -> None:
    urdf = ROBOTS / "double_pendulum_description" / "urdf" / "double_pendulum_simple.urdf"
    with pytest.raises(ModelError, match=r"joint 'joint1' has the range \[0.0, 0.0\]"):
        load_robot(urdf)
    model, _ = load_robot(urdf, limits={"joint1": (-np.pi, np.pi), "joint2": (-np.pi, np.pi)})
    np.testing.assert_array_equal(model.upperPositionLimit, [np.pi, np.pi])
    with pytest.raises(InvalidInputError, match="lower < upper"):
        load_robot(urdf, limits={"joint1": (1.0, 1.0)})


SCENES = {
    "box_and_ball": [
        (coal.Box(0.2, 0.2, 0.3), pin.SE3(np.eye(3), np.array([0.5, 0.3, 0.15]))),
        (coal.Sphere(0.12), pin.SE3(np.eye(3), np.array([-0.3, 0.5, 0.7]))),
    ],
    "pole_overhead": [
        (
            coal.Capsule(0.06, 0.5),
            pin.SE3(pin.utils.rpyToMatrix(1.2, 0.0, 0.4), np.array([0.2, -0.4, 0.9])),
        ),
    ],
}
CAMERAS = {
    "front_left": ([1.6, -1.8, 1.2], [0.0, 0.0, 0.35]),
    "behind_high": ([-1.5, 1.2, 1.8], [0.1, 0.0, 0.4]),
}


def camera(name: str, size: tuple[int, int] = (80, 60)) -> PinholeCamera:
    position, target = CAMERAS[name]
    w, h = size
    f = 75.0 * w / 80
    return PinholeCamera.look_at(
        position, target, width=w, height=h, fx=f, fy=f, cx=(w - 1) / 2, cy=(h - 1) / 2
    )


def agreement(cells: int, scene: str, cam_name: str, tmp_path):
    model, geometry = ur5(free_joints=ARM3, q_locked={"wrist_1_joint": -1.57})
    cam = camera(cam_name)
    obstacles = SCENES[scene]
    assert all(in_view(cam, s, p) for s, p in obstacles)
    grid = CGrid(model.lowerPositionLimit, model.upperPositionLimit, (cells,) * 3)
    atlas = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=tmp_path)
    occupied = c_obstacle(atlas, render_depth(cam, obstacles), eps=0.0)
    _, distance = exact_c_obstacle(model, geometry, cam, obstacles, grid, return_distance=True)
    return compare_with_exact(atlas, cam, occupied, distance)


@pytest.mark.parametrize("scene", sorted(SCENES))
@pytest.mark.parametrize("cam_name", sorted(CAMERAS))
def test_ur5_meshes_agree_with_coal_outside_the_band(scene, cam_name, tmp_path) -> None:
    report = agreement(5, scene, cam_name, tmp_path)
    assert report.exact_fraction > 0.0  # the scene does reach the arm
    assert report.misses_outside_band == 0
    assert report.false_alarms_outside_band == 0


@pytest.mark.slow
@pytest.mark.parametrize("scene", sorted(SCENES))
@pytest.mark.parametrize("cam_name", sorted(CAMERAS))
def test_ur5_meshes_agree_with_coal_on_16_cubed(scene, cam_name, tmp_path) -> None:
    report = agreement(16, scene, cam_name, tmp_path)
    assert report.misses_outside_band == 0
    assert report.false_alarms_outside_band == 0


def test_map_command_takes_a_urdf_and_its_joints(tmp_path, capsys) -> None:
    from cforce.cli import main

    argv = ["map", "--robot", str(UR5), "--joints", *ARM3, "--grid", "4", "4", "4"]
    argv += ["--out", str(tmp_path / "ur5"), "--cache-dir", str(tmp_path / "cache"), "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["n_cells"] == 64 and summary["robot"] == str(UR5)
    assert main([*argv[:4], "elbow", *argv[7:]]) == 2
    assert "no joint named 'elbow'" in capsys.readouterr().err


def test_continuous_double_pendulum_atlas_and_dynamics(tmp_path) -> None:
    from cforce.configuration import grid_configuration, grid_limits
    from safe_brachistochrone.hardware.dynamics import CasadiDynamics

    urdf = ROBOTS / "double_pendulum_description" / "urdf" / "double_pendulum_continuous.urdf"
    model, geometry = load_robot(urdf, package_dirs=[SHARE])
    assert (model.nq, model.nv) == (4, 2)
    grid = CGrid(*grid_limits(model), (6, 6))
    cam = PinholeCamera.look_at(
        [2.0, -2.5, 2.0], [0.0, 0.0, 0.5], width=48, height=36, fx=45.0, fy=45.0, cx=23.5, cy=17.5
    )
    atlas = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=tmp_path)
    assert atlas.n_entries > 0
    dyn = CasadiDynamics(model)
    data = model.createData()
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = grid_configuration(model, rng.uniform(-np.pi, np.pi, 2))
        v, a = rng.normal(size=2), rng.normal(size=2)
        expected = pin.rnea(model, data, q, v, a)
        # Same equations, another operation order: round-off relative to the torques.
        np.testing.assert_allclose(
            np.asarray(dyn.rnea(q, v, a)).ravel(),
            expected,
            rtol=0,
            atol=1e-10 * max(1.0, np.abs(expected).max()),
        )
