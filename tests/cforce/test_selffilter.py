"""The self-filter: a camera that sees the arm still gives the human's C-obstacle."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.cobstacle.depth_map import c_obstacle
from cforce.errors import InvalidInputError
from cforce.geometry.armdepth import ArmDepth
from cforce.geometry.camera import PinholeCamera
from cforce.geometry.render import render_depth
from cforce.grid import CGrid
from cforce.robot import load_robot
from cforce.scene.scene_file import load_scene
from cforce.scene.self_filtering import explained_pixels, self_filter


@pytest.fixture(scope="module")
def setup():
    model, geometry = load_robot("softarm")
    scene = load_scene("default")
    big = scene.camera
    cam = PinholeCamera(64, 48, 60.0, 60.0, 31.5, 23.5, pose=big.pose)
    grid = CGrid(model.lowerPositionLimit, model.upperPositionLimit, (6, 6, 6))
    atlas = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=False)
    return model, geometry, scene, cam, grid, atlas


def arm_primitives(model, geometry, q):
    """The arm's collision shapes placed at ``q``, as obstacles for the renderer."""
    data = model.createData()
    gdata = pin.GeometryData(geometry)
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    pin.updateGeometryPlacements(model, data, geometry, gdata)
    return [(obj.geometry, pin.SE3(gdata.oMg[i])) for i, obj in enumerate(geometry.geometryObjects)]


@pytest.mark.parametrize(
    "q",
    [
        [-1.0, -0.6, 0.9],
        [0.83, 0.31, -1.12],
        [0.2, -0.9, 1.3],
        [-0.18, 0.9, 0.0],
        [-0.26, 0.58, 0.38],
    ],
)
def test_filtered_view_gives_the_human_c_obstacle(setup, q) -> None:
    model, geometry, scene, cam, grid, atlas = setup
    human = render_depth(cam, scene.obstacles, scene.time)
    arm = render_depth(cam, arm_primitives(model, geometry, q))
    both = np.minimum(human, arm)
    overlap = np.isfinite(human) & np.isfinite(arm)
    filtered = self_filter(atlas, both, q, margin=0.005)
    # where the arm hides nothing, the filtered image is the human-only image
    np.testing.assert_array_equal(filtered[~overlap], human[~overlap])
    assert np.isfinite(arm).sum() > 50  # the camera does see the arm
    # unfiltered, the arm's own image occupies the cell the arm is in
    cell = grid.index_of(q)
    assert c_obstacle(atlas, both, 0.02)[cell]
    if not overlap.any():
        np.testing.assert_array_equal(
            c_obstacle(atlas, filtered, 0.02), c_obstacle(atlas, human, 0.02)
        )
    else:
        # pixels where the arm hides the human become free: a subset of the human's C-obstacle
        assert not (c_obstacle(atlas, filtered, 0.02) & ~c_obstacle(atlas, human, 0.02)).any()


def test_at_least_one_case_has_no_overlap(setup) -> None:
    """Keep the equality branch of the test above exercised."""
    model, geometry, scene, cam, grid, atlas = setup
    human = render_depth(cam, scene.obstacles, scene.time)
    arm = render_depth(cam, arm_primitives(model, geometry, [-1.0, -0.6, 0.9]))
    assert not (np.isfinite(human) & np.isfinite(arm)).any()
    assert c_obstacle(atlas, human, 0.02).any()


def test_off_grid_configuration_uses_exact_casting(setup) -> None:
    """The measured q is between cell centres: the nearest cell's atlas entry would not do."""
    model, geometry, scene, cam, grid, atlas = setup
    q = grid.centers[grid.n_cells // 3] + 0.4 * grid.cell_size
    arm = render_depth(cam, arm_primitives(model, geometry, q))
    mask = explained_pixels(ArmDepth(model, geometry, cam), arm, q, margin=0.0)
    np.testing.assert_array_equal(mask, np.isfinite(arm))
    assert np.all(np.isposinf(self_filter(atlas, arm, q, margin=1e-6)))


def test_something_in_front_of_the_arm_is_kept(setup) -> None:
    model, geometry, scene, cam, grid, atlas = setup
    q = [0.2, -0.9, 1.3]
    arm = render_depth(cam, arm_primitives(model, geometry, q))
    hand = np.where(np.isfinite(arm), arm - 0.05, np.inf)  # 5 cm in front of the arm surface
    np.testing.assert_array_equal(self_filter(atlas, hand, q, margin=0.01), hand)
    # NaN and 0 (invalid) stay invalid
    invalid = np.where(np.isfinite(arm), np.nan, np.inf)
    invalid[0, 0] = 0.0
    out = self_filter(atlas, invalid, q)
    assert np.isnan(out[np.isfinite(arm)]).all() and out[0, 0] == 0.0


def test_dilation_absorbs_a_small_joint_error(setup) -> None:
    model, geometry, scene, cam, grid, atlas = setup
    q = np.array([0.2, -0.9, 1.3])
    seen = render_depth(cam, arm_primitives(model, geometry, q + 0.02))
    plain = self_filter(atlas, seen, q, margin=0.02)
    grown = self_filter(atlas, seen, q, margin=0.02, dilate=2)
    assert np.isfinite(plain).sum() > np.isfinite(grown).sum()
    assert np.isfinite(grown).sum() <= 0.1 * np.isfinite(seen).sum()


def test_bad_arguments(setup) -> None:
    model, geometry, scene, cam, grid, atlas = setup
    depth = np.full(cam.shape, np.inf)
    with pytest.raises(InvalidInputError, match=r"\(47, 64\).*\(48, 64\)"):
        self_filter(atlas, depth[1:], [0, 0, 0])
    with pytest.raises(InvalidInputError, match="margin"):
        self_filter(atlas, depth, [0, 0, 0], margin=-1.0)
    with pytest.raises(InvalidInputError, match="dilate"):
        self_filter(atlas, depth, [0, 0, 0], dilate=1.5)
    loaded = ManipulatorDepthAtlas(
        atlas.grid, atlas.image_shape, atlas.layers, atlas.base, atlas.unit, atlas.key
    )
    with pytest.raises(InvalidInputError, match="ArmDepth"):
        self_filter(loaded, depth, [0, 0, 0])


def test_threads_sharing_an_atlas_filter_consistently(setup) -> None:
    """Workers of one process (Dask threads) share the atlas and its ArmDepth."""
    from concurrent.futures import ThreadPoolExecutor

    model, geometry, scene, cam, grid, atlas = setup
    qs = np.random.default_rng(3).uniform(
        model.lowerPositionLimit, model.upperPositionLimit, (24, 3)
    )
    images = [render_depth(cam, arm_primitives(model, geometry, q)) for q in qs]
    with ThreadPoolExecutor(4) as pool:
        out = list(pool.map(lambda k: self_filter(atlas, images[k], qs[k], 1e-6), range(len(qs))))
    for filtered in out:
        assert np.all(np.isposinf(filtered))
