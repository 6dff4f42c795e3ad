"""Two cameras: the fused C-obstacle keeps every collision and loses grey area."""

from __future__ import annotations

import numpy as np
import pytest

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.cobstacle.depth_map import c_obstacle
from cforce.cobstacle.exact import exact_c_obstacle
from cforce.cobstacle.fusion import fused_c_obstacle, grey_area_cells, grey_area_reduction
from cforce.cobstacle.validation import cell_max_depth
from cforce.errors import InvalidInputError
from cforce.geometry.camera import PinholeCamera
from cforce.geometry.render import render_depth
from cforce.grid import CGrid
from cforce.robot import load_robot
from cforce.scene.scene_file import load_scene


@pytest.fixture(scope="module")
def two_views():
    model, geometry = load_robot("softarm")
    scene = load_scene("two_cameras")
    assert len(scene.cameras) == 2
    grid = CGrid(model.lowerPositionLimit, model.upperPositionLimit, (8, 8, 8))
    views, cams = [], []
    for big in scene.cameras:  # the scene's poses, a quarter of the pixels
        cam = PinholeCamera(80, 60, big.fx / 2, big.fy / 2, 39.5, 29.5, pose=big.pose)
        atlas = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=False)
        views.append((atlas, render_depth(cam, scene.obstacles, scene.time)))
        cams.append(cam)
    _, distance = exact_c_obstacle(
        model,
        geometry,
        cams[0],
        scene.obstacles,
        grid,
        shadow=False,
        return_distance=True,
        t=scene.time,
    )
    # cells where the arm is deeper in an obstacle than two pixel footprints (at the
    # arm's depth) for both cameras: no camera can miss those (cforce.cobstacle.validation)
    band = np.maximum(
        *[
            2 * c.pixel_footprint(np.maximum(cell_max_depth(a), 0.0))
            for c, (a, _) in zip(cams, views, strict=True)
        ]
    )
    return views, distance <= 0.0, distance < -band


def test_fused_is_the_intersection(two_views) -> None:
    views, _, _ = two_views
    singles = [c_obstacle(a, d, 0.02) for a, d in views]
    fused = fused_c_obstacle(views, 0.02)
    np.testing.assert_array_equal(fused, singles[0] & singles[1])
    np.testing.assert_array_equal(fused_c_obstacle(views[:1], 0.02), singles[0])


def test_two_cameras_reduce_the_grey_area(two_views) -> None:
    views, touching, deep = two_views
    report = grey_area_reduction(views, touching, eps=0.0)
    print(f"grey-area cells, two_cameras scene (8^3 grid, 80 x 60 px): {report}")
    assert report["touching"] > 0 and deep.any()
    # the second camera sees behind what hides space from the first
    assert report["fused_grey"] <= report["best_single_grey"]
    assert report["reduction_vs_first"] > 0.5
    # fusing never loses a cell where the arm is clearly inside an obstacle
    fused = fused_c_obstacle(views, 0.0)
    assert not (deep & ~fused).any()
    per = report["per_camera_grey"]
    assert per == [int(grey_area_cells(c_obstacle(a, d, 0.0), touching).sum()) for a, d in views]


def test_views_must_share_the_grid(two_views) -> None:
    views, _, _ = two_views
    atlas, depth = views[0]
    other = ManipulatorDepthAtlas(
        CGrid(atlas.grid.lower, atlas.grid.upper, (8, 8, 4)),
        atlas.image_shape,
        [],
        atlas.base,
        atlas.unit,
        "x",
    )
    with pytest.raises(InvalidInputError, match="grid"):
        fused_c_obstacle([views[0], (other, depth)])
    with pytest.raises(InvalidInputError, match="at least one"):
        fused_c_obstacle([])
