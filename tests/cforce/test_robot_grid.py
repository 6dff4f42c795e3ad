"""The atlas of a 6-dof arm: batched casting, bounding primitives, and the check against Coal.

UR5 of example-robot-data with its six joints free; skipped without the ``robots`` extra.
The full 8^6 grid (build time, memory) is ``cforce bench robot_grid``; here a 3^6 grid
with the bounding applied from the second layer on, so that every kind of bound is used.
"""

from __future__ import annotations

from itertools import product

import coal
import numpy as np
import pinocchio as pin
import pytest

from cforce import (
    CGrid,
    ManipulatorDepthAtlas,
    PinholeCamera,
    bounding_geometry,
    c_obstacle,
    exact_c_obstacle,
    load_robot,
    render_depth,
)
from cforce.benchmarks import robot_grid
from cforce.cobstacle.validation import compare_with_exact
from cforce.errors import InvalidInputError, ModelError
from cforce.geometry import batchcast
from cforce.geometry.armdepth import ArmDepth, geometry_axes, merge_hits
from cforce.geometry.mesh import is_mesh, mesh_triangles
from cforce.robot import example_robot_data

try:
    SHARE = example_robot_data()
except ModelError:
    pytest.skip("example-robot-data is not installed", allow_module_level=True)

UR5 = SHARE / "example-robot-data" / "robots" / "ur_description" / "urdf" / "ur5_robot.urdf"
SHAPE = (3,) * 6
OBSTACLES = [
    (coal.Box(0.2, 0.2, 0.3), pin.SE3(np.eye(3), np.array([0.5, 0.3, 0.15]))),
    (coal.Sphere(0.12), pin.SE3(np.eye(3), np.array([-0.3, 0.5, 0.7]))),
]
ROUND_OFF = 1e-12  # m: two orders of matrix products on depths of a few metres (1e-16 relative)


@pytest.fixture(scope="module")
def ur5():
    model, meshes = load_robot(UR5, package_dirs=[SHARE])
    return model, meshes, bounding_geometry(model, meshes, SHAPE, max_mesh_cells=3)


def camera() -> PinholeCamera:
    return PinholeCamera.look_at(
        [1.6, -1.8, 1.2], [0.0, 0.0, 0.35], width=80, height=60, fx=75.0, fy=75.0,
        cx=39.5, cy=29.5,
    )  # fmt: skip


def test_deep_layers_are_bounded_and_lose_their_round_joint(ur5) -> None:
    model, meshes, bounded = ur5
    kinds = {g.name: type(g.geometry).__name__ for g in bounded.geometryObjects}
    assert kinds["base_link_0"] == kinds["shoulder_link_0"] == "BVHModelOBBRSS"  # <= 3 sub-cells
    # The flange is round about the last joint: its cylinder hangs on wrist_2, one axis fewer.
    assert kinds["wrist_3_link_0/revolved"] == "Cylinder"
    axes = dict(zip(kinds, geometry_axes(model, bounded), strict=True))
    assert axes["wrist_3_link_0/revolved"] == (0, 1, 2, 3, 4)
    assert any(name.startswith("upper_arm_link_0/box") for name in kinds)  # off-axis: boxes


def _inside(shape, placement: pin.SE3, points: np.ndarray) -> np.ndarray:
    local = (points - placement.translation) @ placement.rotation
    slack = 1e-9  # m: round-off of the placements (the bounds are padded by 1e-9 m)
    if isinstance(shape, coal.Cylinder):
        return (np.hypot(local[:, 0], local[:, 1]) <= shape.radius + slack) & (
            np.abs(local[:, 2]) <= shape.halfLength + slack
        )
    return np.all(np.abs(local) <= np.asarray(shape.halfSide) + slack, axis=1)


def test_bounds_contain_every_triangle_at_random_configurations(ur5) -> None:
    """Each mesh triangle lies (its three vertices, so the whole triangle) in one bound;
    the end box (its eight corners) in its cylinder."""
    model, meshes, bounded = ur5
    data, gm, gb = model.createData(), pin.GeometryData(meshes), pin.GeometryData(bounded)
    rng = np.random.default_rng(3)
    for q in rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, (5, 6)):
        pin.updateGeometryPlacements(model, data, meshes, gm, q)
        pin.updateGeometryPlacements(model, data, bounded, gb, q)
        for i, obj in enumerate(meshes.geometryObjects):
            if bounded.existGeometryName(obj.name):
                continue  # kept as it is
            if is_mesh(obj.geometry):
                pts = mesh_triangles(obj.geometry).reshape(-1, 3)  # triangles
            else:  # a box: its 8 corners as one group
                half = np.asarray(obj.geometry.halfSide)
                pts = np.array(list(product(*zip(-half, half, strict=True))))
            world = (pts @ gm.oMg[i].rotation.T + gm.oMg[i].translation).reshape(
                len(pts) // 3 if is_mesh(obj.geometry) else 1, -1, 3
            )
            inside = np.zeros(len(world), dtype=bool)
            for k, b in enumerate(bounded.geometryObjects):
                if b.name.startswith(obj.name + "/"):
                    ok = _inside(b.geometry, gb.oMg[k], world.reshape(-1, 3))
                    ok = ok.reshape(world.shape[:2])
                    inside |= ok.all(axis=1)
            assert inside.all(), obj.name


def test_batched_casting_equals_one_configuration_at_a_time(ur5) -> None:
    model, _, bounded = ur5
    arm = ArmDepth(model, bounded, camera())
    rng = np.random.default_rng(4)
    qs = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, (6, 6))
    prims = [i for i in range(len(arm.shapes)) if arm.triangle_count(i) == 0]
    for q, (pix, near, far) in zip(qs, arm.hits_batch(qs, prims), strict=True):
        placements = arm.camera_placements(q)
        ref = merge_hits([arm.shape_hits(i, placements[i]) for i in prims])
        np.testing.assert_array_equal(pix, ref[0])
        np.testing.assert_allclose(near, ref[1], rtol=0, atol=ROUND_OFF)
        np.testing.assert_allclose(far, ref[2], rtol=0, atol=ROUND_OFF)
    assert sum(h[0].size for h in arm.hits_batch(qs, prims)) > 0


def test_six_dof_grid_agrees_with_coal_on_the_real_meshes_and_the_bounds(ur5, tmp_path) -> None:
    """The safety claim on a subsample: no miss and no false alarm outside the 2-pixel band
    against Coal's exact distances to the real meshes (the bounds only ever add), nor
    against those to the bounds themselves (deep penetrations: a miss there is seen)."""
    model, meshes, bounded = ur5
    cam = camera()
    grid = CGrid(-np.pi * np.ones(6), np.pi * np.ones(6), SHAPE)
    atlas = ManipulatorDepthAtlas.build(model, bounded, cam, grid, cache_dir=tmp_path)
    occupied = c_obstacle(atlas, render_depth(cam, OBSTACLES), eps=0.0)
    cells = np.random.default_rng(5).choice(grid.n_cells, 40, replace=False)
    for geometry in (meshes, bounded):
        _, distance = exact_c_obstacle(
            model, geometry, cam, OBSTACLES, grid, return_distance=True, cells=cells
        )
        assert np.isinf(np.delete(distance.reshape(-1), cells)).all()  # the others: unchecked
        report = compare_with_exact(atlas, cam, occupied, distance, cells=cells)
        assert 0.0 < report.exact_fraction < 1.0  # the obstacles do reach the arm, not everywhere
        assert report.misses_outside_band == 0
        assert report.false_alarms_outside_band == 0
    assert report.band_fraction < report.exact_fraction  # some occupied cells are judged


def test_bad_options_are_named(ur5) -> None:
    model, meshes, _ = ur5
    with pytest.raises(InvalidInputError, match="grid_shape"):
        bounding_geometry(model, meshes, (8, 8))
    with pytest.raises(InvalidInputError, match="pieces=0"):
        bounding_geometry(model, meshes, SHAPE, pieces=0)
    with pytest.raises(InvalidInputError, match="cells must be flat indices"):
        exact_c_obstacle(
            model, meshes, camera(), OBSTACLES, CGrid(-np.ones(6), np.ones(6), SHAPE), cells=[729]
        )


@pytest.mark.slow
def test_the_8_to_the_6_benchmark_meets_its_goals() -> None:
    """``cforce bench robot_grid``: UR5 at 8^6 cells builds in <= 60 s of CPU, fits in
    <= 100 MB, and no checked cell is wrong outside the band (minutes: the exact check)."""
    figures = robot_grid.run()
    assert figures["goals_met"] == {key: True for key in figures["goals_met"]}
    assert figures["n_cells"] == 8**6 and 0.0 < figures["exact_fraction"] < 1.0
    assert figures["local_query_cells_checked"] > 0


@pytest.mark.parametrize("pairs", [1 << 20, 500])  # one pass; many groups of placements
def test_cast_placements_across_and_behind_the_camera_plane(monkeypatch, pairs) -> None:
    """Placements in front of, across (whole image) and behind the camera, against
    ``ArmDepth.shape_hits`` one placement at a time."""
    monkeypatch.setattr(batchcast, "_PAIRS", pairs)
    cam = camera()
    model = pin.Model()
    geometry = pin.GeometryModel()
    shapes = [coal.Box(0.2, 0.3, 0.1), coal.Cylinder(0.05, 0.3), coal.Capsule(0.04, 0.2)]
    for k, shape in enumerate(shapes):
        geometry.addGeometryObject(pin.GeometryObject(f"s{k}", 0, 0, pin.SE3.Identity(), shape))
    arm = ArmDepth(model, geometry, cam)
    rng = np.random.default_rng(6)
    z = np.r_[rng.uniform(0.5, 2.0, 6), 0.02, -0.01, -1.0]  # in front, across, behind
    for k, shape in enumerate(shapes):
        R = np.array([pin.utils.rpyToMatrix(*rng.uniform(-3, 3, 3)) for _ in z])
        p = np.c_[rng.uniform(-0.2, 0.2, (len(z), 2)), z]
        p[-3, :2] = 0.0  # the camera centre inside the shape: every ray hits it
        box, pix, near, far = batchcast.cast_placements(
            shape, R, p, arm._corners[k], arm._rays, arm._K, cam.width, cam.height
        )
        for b in range(len(z)):
            ref = arm.shape_hits(k, pin.SE3(R[b], p[b]))
            mine = box == b
            np.testing.assert_array_equal(pix[mine], ref[0])
            np.testing.assert_allclose(near[mine], ref[1], rtol=0, atol=ROUND_OFF)
            np.testing.assert_allclose(far[mine], ref[2], rtol=0, atol=ROUND_OFF)
        assert np.sum(box == len(z) - 3) == cam.width * cam.height  # around the camera: all
        assert not np.any(box == len(z) - 1)  # wholly behind: nothing
