"""The manipulator depth atlas: exact depths, layers, limits, the disk cache and its key."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.atlas.cache import content_checksum
from cforce.atlas.key import ATLAS_FORMAT, atlas_key
from cforce.errors import CacheError, InvalidInputError, ModelError
from cforce.geometry.armdepth import ArmDepth, geometry_axes
from cforce.geometry.camera import PinholeCamera
from cforce.grid import CGrid


@pytest.fixture(scope="module")
def robot(softarm):
    return softarm


@pytest.fixture(scope="module")
def cam(small_camera):
    return small_camera


@pytest.fixture(scope="module")
def grid(small_grid):
    return small_grid


@pytest.fixture(scope="module")
def atlas(small_atlas):
    return small_atlas


def test_layers_follow_the_kinematic_chain(robot, atlas) -> None:
    model, geometry = robot
    assert geometry_axes(model, geometry) == [(), (0,), (0, 1), (0, 1, 2)]
    assert [layer.axes for layer in atlas.layers] == [(), (0,), (0, 1), (0, 1, 2)]
    assert [layer.n_sub for layer in atlas.layers] == [1, 5, 20, 120]
    assert [layer.geometry for layer in atlas.layers] == [
        ("base_link_0",),
        ("turret_0",),
        ("upper_arm_0",),
        ("forearm_0",),
    ]


def test_far_and_near_maps_are_the_exact_depths_rounded_outwards(robot, cam, grid, atlas) -> None:
    """Each cell's merged maps equal ray casting at the cell centre, within one 0.1 mm level,
    far rounded up and near rounded down; the covered pixels are exactly the hit pixels."""
    model, geometry = robot
    arm = ArmDepth(model, geometry, cam)
    assert atlas.unit == pytest.approx(1e-4)
    covered_any = 0
    for cell in range(0, grid.n_cells, 7):
        near, far = arm.intervals(grid.centers[cell])
        got_far = atlas.far_map(cell)
        got_near = atlas.near_map(cell)
        hit = np.isfinite(far)
        np.testing.assert_array_equal(np.isfinite(got_far), hit)
        np.testing.assert_array_equal(np.isfinite(got_near), hit)
        assert np.all(got_far[hit] >= far[hit]) and np.all(got_far[hit] - far[hit] < atlas.unit)
        assert np.all(got_near[hit] <= near[hit]) and np.all(near[hit] - got_near[hit] < atlas.unit)
        covered_any += int(hit.sum())
    assert covered_any > 1000


def test_far_map_accepts_multi_index(atlas, grid) -> None:
    flat = 37
    multi = np.unravel_index(flat, grid.shape)
    np.testing.assert_array_equal(atlas.far_map(flat), atlas.far_map(multi))
    with pytest.raises(InvalidInputError, match="outside"):
        atlas.far_map(grid.n_cells)


def test_a_sphere_robot_is_cast_exactly() -> None:
    """A one-joint robot carrying a sphere: the far depth on the central pixel is known."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelPZ(), pin.SE3.Identity(), "lift")
    model.lowerPositionLimit[:] = -0.2
    model.upperPositionLimit[:] = 0.2
    geometry = pin.GeometryModel()
    geometry.addGeometryObject(
        pin.GeometryObject("ball", j, pin.SE3(np.eye(3), np.array([0, 0, 0.0])), coal.Sphere(0.1))
    )
    # camera 1 m in front of the ball, looking along +x (world); image centre on the ball's path
    cam = PinholeCamera.look_at(
        [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0], width=9, height=9, fx=20.0, fy=20.0, cx=4.0, cy=4.0
    )
    grid = CGrid([-0.2], [0.2], (4,))  # centres z = -0.15, -0.05, 0.05, 0.15: rows 7, 5, 3, 1
    atlas = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=False)
    for cell, z in enumerate(grid.axes[0]):
        row = int(round(4.0 - 20.0 * z))  # image y points down, world z up
        # the pixel's ray (0, -z, 1) passes through the ball's centre at depth 1 m
        half = 0.1 / np.sqrt(1.0 + z * z)
        far, near = atlas.far_map(cell)[row, 4], atlas.near_map(cell)[row, 4]
        assert 0.0 <= far - (1.0 + half) < atlas.unit
        assert 0.0 <= (1.0 - half) - near < atlas.unit
        assert np.isfinite(atlas.far_map(cell)).sum() > 1


def test_grid_outside_the_joint_limits_is_refused(robot, cam) -> None:
    model, geometry = robot
    lo = np.array(model.lowerPositionLimit)
    hi = np.array(model.upperPositionLimit).copy()
    hi[1] += 0.5
    with pytest.raises(
        InvalidInputError, match=r"axis 1 \(shoulder_pitch\).*1\.5.*limits \[-1\.3, 1\.0\]"
    ):
        ManipulatorDepthAtlas.build(model, geometry, cam, CGrid(lo, hi, (2, 2, 2)), cache_dir=False)
    with pytest.raises(InvalidInputError, match="2 axes"):
        ManipulatorDepthAtlas.build(
            model, geometry, cam, CGrid(lo[:2], hi[:2], (2, 2)), cache_dir=False
        )


def test_unsupported_shapes_are_refused(robot, cam, grid) -> None:
    model, geometry = robot
    other = pin.GeometryModel()
    other.addGeometryObject(
        pin.GeometryObject("egg", 1, pin.SE3.Identity(), coal.Ellipsoid(0.1, 0.2, 0.3))
    )
    with pytest.raises(ModelError, match=r"egg \(Ellipsoid\)"):
        ManipulatorDepthAtlas.build(model, other, cam, grid, cache_dir=False)


def test_save_load_round_trip_without_pickle(atlas, tmp_path) -> None:
    path = atlas.save(tmp_path / "a.npz")
    with np.load(path, allow_pickle=False) as npz:
        assert all(npz[name].dtype != object for name in npz.files)
        assert int(npz["format"]) == ATLAS_FORMAT
    back = ManipulatorDepthAtlas.load(path, expected_key=atlas.key)
    assert back.grid == atlas.grid and back.image_shape == atlas.image_shape
    assert back.key == atlas.key and back.nbytes == atlas.nbytes
    for a, b in zip(atlas.layers, back.layers, strict=True):
        assert a.axes == b.axes and a.geometry == b.geometry
        for name in ("indptr", "pixel", "far", "near"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_size_is_reported(atlas) -> None:
    entries = atlas.n_entries
    subcells = sum(layer.n_sub + 1 for layer in atlas.layers)
    assert atlas.nbytes == 6 * entries + 8 * subcells  # uint16 pixel, far, near + int64 indptr
    assert atlas.bytes_per_cell == pytest.approx(atlas.nbytes / atlas.grid.n_cells)


def test_cache_is_used_then_stale_and_corrupt_files_are_rebuilt(
    robot, cam, grid, atlas, tmp_path
) -> None:
    model, geometry = robot
    first = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=tmp_path)
    files = list(tmp_path.glob("atlas-*.npz"))
    assert len(files) == 1 and np.isfinite(first.build_time_s)
    second = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=tmp_path)
    assert np.isnan(second.build_time_s)  # read from disk, not rebuilt
    assert second.arm_depth is not None
    np.testing.assert_array_equal(second.layers[-1].far, atlas.layers[-1].far)

    # corrupt: a truncated file is refused on explicit load and rebuilt by build()
    data = files[0].read_bytes()
    files[0].write_bytes(data[: len(data) // 2])
    with pytest.raises(CacheError, match="not a readable atlas"):
        ManipulatorDepthAtlas.load(files[0])
    with pytest.warns(UserWarning, match="rebuilding"):
        third = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=tmp_path)
    assert np.isfinite(third.build_time_s)
    ManipulatorDepthAtlas.load(files[0], expected_key=atlas.key)  # the rebuild replaced it

    # stale: a valid atlas of another key under this file name
    wrong = ManipulatorDepthAtlas(
        atlas.grid, atlas.image_shape, atlas.layers, atlas.base, atlas.unit, "0" * 64
    )
    wrong.save(files[0])
    with pytest.raises(CacheError, match="stale"):
        ManipulatorDepthAtlas.load(files[0], expected_key=atlas.key)
    with pytest.warns(UserWarning, match="stale"):
        fourth = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=tmp_path)
    assert fourth.key == atlas.key and np.isfinite(fourth.build_time_s)


def test_bad_arrays_are_detected(atlas, tmp_path) -> None:
    """Arrays inconsistent with each other are refused even under a matching checksum
    (recomputed here, as a buggy writer would), so the structural checks stay tested."""
    path = atlas.save(tmp_path / "a.npz")
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    cases = {
        "pixel index": ("l3_pixel", lambda a: np.full_like(a, 65535)),
        "indptr": ("l3_indptr", lambda a: a[::-1].copy()),
        "near depth exceeds": ("l2_near", lambda a: np.full_like(a, 65535)),
        "expected uint16": ("l1_far", lambda a: a.astype(np.float32)),
        "format": ("format", lambda a: np.array(99)),
    }
    for message, (name, change) in cases.items():
        broken = dict(arrays)
        broken[name] = change(arrays[name])
        broken["checksum"] = np.array(content_checksum(broken))
        bad = tmp_path / f"bad-{name}.npz"
        np.savez(bad, **broken)
        with pytest.raises(CacheError, match=message):
            ManipulatorDepthAtlas.load(bad)
    missing = dict(arrays)
    del missing["l0_far"]
    missing["checksum"] = np.array(content_checksum(missing))
    np.savez(tmp_path / "missing.npz", **missing)
    with pytest.raises(CacheError, match="l0_far"):
        ManipulatorDepthAtlas.load(tmp_path / "missing.npz")
    with pytest.raises(CacheError, match="not a readable"):
        ManipulatorDepthAtlas.load(tmp_path / "absent.npz")


def test_key_tracks_model_geometry_camera_and_grid(robot, cam, grid) -> None:
    model, geometry = robot
    base = atlas_key(model, geometry, cam, grid)
    assert atlas_key(model, geometry, cam, grid) == base
    moved = PinholeCamera.look_at(
        [0.56, -1.75, 1.15],
        [0.45, 0.05, 0.35],
        width=64,
        height=48,
        fx=60.0,
        fy=60.0,
        cx=31.5,
        cy=23.5,
    )
    assert atlas_key(model, geometry, moved, grid) != base
    assert atlas_key(model, geometry, cam, CGrid(grid.lower, grid.upper, (5, 4, 5))) != base
    fatter = geometry.copy()
    fatter.geometryObjects[3].geometry = coal.Capsule(0.05, 0.30)
    assert atlas_key(model, fatter, cam, grid) != base
    longer = model.copy()
    longer.jointPlacements[3] = pin.SE3(np.eye(3), np.array([0.36, 0.0, 0.0]))
    assert atlas_key(longer, geometry, cam, grid) != base
    narrower = model.copy()
    narrower.upperPositionLimit[0] = 1.4
    assert atlas_key(narrower, geometry, cam, grid) != base


def test_joint_without_a_grid_coordinate_is_refused(cam) -> None:
    # An unbounded revolute joint has one (its angle, tests/cforce/test_continuous.py);
    # a spherical joint (nq = 4, nv = 3) has none.
    model = pin.Model()
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(ModelError, match="'ball'.*no grid coordinate"):
        ManipulatorDepthAtlas.build(
            model, pin.GeometryModel(), cam, CGrid([0.0] * 3, [1.0] * 3, (2, 2, 2)), cache_dir=False
        )


def test_arm_without_geometry_never_collides(cam) -> None:
    from cforce.cobstacle.depth_map import c_obstacle, depth_clearance
    from cforce.cobstacle.local import local_cells

    model = pin.Model()
    model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "yaw")
    model.lowerPositionLimit[:] = -1.0
    model.upperPositionLimit[:] = 1.0
    grid = CGrid([-1.0], [1.0], (4,))
    atlas = ManipulatorDepthAtlas.build(model, pin.GeometryModel(), cam, grid, cache_dir=False)
    depth = np.full(cam.shape, 0.5)
    assert atlas.n_entries == 0 and not c_obstacle(atlas, depth, 0.1).any()
    assert np.all(np.isposinf(depth_clearance(atlas, depth)))
    assert len(local_cells(atlas, depth, [0.0], 0.5).indices) == 0


def test_unwritable_cache_warns_and_still_builds(robot, cam, grid, tmp_path) -> None:
    model, geometry = robot
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.warns(UserWarning, match="could not cache"):
        atlas = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=blocker)
    assert atlas.n_entries > 0


def test_wrong_argument_types_are_refused(robot, grid) -> None:
    model, geometry = robot
    with pytest.raises(InvalidInputError, match="PinholeCamera"):
        ManipulatorDepthAtlas.build(model, geometry, object(), grid, cache_dir=False)


def test_far_camera_enlarges_the_depth_unit() -> None:
    """A camera 9 m away: depths beyond 6.5 m still fit in uint16 with a coarser unit."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelPZ(), pin.SE3.Identity(), "lift")
    model.lowerPositionLimit[:] = -0.2
    model.upperPositionLimit[:] = 0.2
    geometry = pin.GeometryModel()
    geometry.addGeometryObject(pin.GeometryObject("ball", j, pin.SE3.Identity(), coal.Sphere(0.3)))
    cam = PinholeCamera.look_at(
        [-9.0, 0.0, 0.0], [0.0, 0.0, 0.0], width=9, height=9, fx=100.0, fy=100.0, cx=4.0, cy=4.0
    )
    atlas = ManipulatorDepthAtlas.build(
        model, geometry, cam, CGrid([-0.2], [0.2], (2,)), cache_dir=False
    )
    assert atlas.unit > 1e-4
    far = atlas.far_map(0)
    exact_near, exact_far = ArmDepth(model, geometry, cam).intervals(
        CGrid([-0.2], [0.2], (2,)).centers[0]
    )
    hit = np.isfinite(exact_far)
    assert hit.sum() > 5
    assert np.all(far[hit] >= exact_far[hit]) and np.all(far[hit] - exact_far[hit] < atlas.unit)
