"""Eq. 2 against Coal's exact C-obstacle (shadow volumes), cell by cell.

With ``eps = 0``, on every cell whose exact signed distance lies outside a band
of two pixel footprints (at the arm's depth in that cell, see
:mod:`cforce.cobstacle.validation`) the depth-map C-obstacle must agree with
``exact_c_obstacle(shadow=True)``: no miss and no false alarm. Cameras and
grids are small (64 x 48 pixels, 6^3 to 8^3 cells) to keep the suite fast; the
band's fraction is printed (``pytest -s``).
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.cobstacle.depth_map import c_obstacle
from cforce.cobstacle.exact import exact_c_obstacle
from cforce.cobstacle.validation import compare_with_exact
from cforce.geometry.camera import PinholeCamera
from cforce.geometry.render import render_depth
from cforce.grid import CGrid
from cforce.robot import load_robot
from cforce.scene.human import HumanArm
from cforce.scene.scene_file import load_scene
from cforce.testing.cobstacle import c_obstacle_naive

CAMERA_POSE = dict(position=[0.55, -1.75, 1.15], target=[0.45, 0.05, 0.35])


@pytest.fixture(scope="module")
def rig():
    model, geometry = load_robot("softarm")
    cam = PinholeCamera.look_at(
        CAMERA_POSE["position"],
        CAMERA_POSE["target"],
        width=80,
        height=60,
        fx=75.0,
        fy=75.0,
        cx=39.5,
        cy=29.5,
    )
    grid = CGrid(model.lowerPositionLimit, model.upperPositionLimit, (8, 8, 8))
    atlas = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=False)
    return model, geometry, cam, grid, atlas


def placed(x, y, z, rpy=(0.0, 0.0, 0.0)) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array([x, y, z], dtype=float))


SCENES = {
    "spheres": [
        (coal.Sphere(0.08), placed(0.45, 0.25, 0.45)),
        (coal.Sphere(0.05), placed(0.3, -0.3, 0.6)),
    ],
    "capsules": [
        (coal.Capsule(0.05, 0.3), placed(0.5, 0.1, 0.5, (0.3, 1.2, 0.0))),
        (coal.Capsule(0.03, 0.2), placed(0.6, -0.3, 0.3, (1.5707963, 0.0, 0.0))),
    ],
    "boxes": [
        (coal.Box(0.16, 0.16, 0.12), placed(0.40, -0.35, 0.06, (0.0, 0.0, 0.3))),
        (coal.Box(0.1, 0.3, 0.05), placed(0.55, 0.2, 0.7, (0.2, 0.1, 0.0))),
    ],
    "cylinder": [(coal.Cylinder(0.06, 0.25), placed(0.45, -0.1, 0.55, (0.0, 1.0, 0.4)))],
}


def _default_scene_obstacles():
    scene = load_scene("default")
    return list(scene.obstacles), scene.time


def _check(rig, obstacles, t=0.0, label=""):
    model, geometry, cam, grid, atlas = rig
    depth = render_depth(cam, obstacles, t)
    assert np.isfinite(depth).any(), "the camera must see the obstacles"
    assert not (depth == 0).any(), "no obstacle may contain the camera"
    occupied = c_obstacle(atlas, depth, 0.0)
    _, distance = exact_c_obstacle(
        model, geometry, cam, obstacles, grid, eps=0.0, shadow=True, return_distance=True, t=t
    )
    report = compare_with_exact(atlas, cam, occupied, distance)
    print(f"{label}: {report.as_dict()}")
    assert report.misses_outside_band == 0
    assert report.false_alarms_outside_band == 0
    return report, occupied, depth


@pytest.mark.parametrize("name", ["spheres", "capsules", "boxes", "cylinder"])
def test_primitive_scenes_agree_outside_the_band(rig, name) -> None:
    report, occupied, depth = _check(rig, SCENES[name], label=name)
    assert 0.0 < report.exact_fraction < 1.0  # some cells collide, some do not
    # 80 x 60 pixels: a footprint is about 2.7 cm at the arm's 2 m, the band +-5 cm;
    # at the default 160 x 120 camera and 32^3 grid the band holds about 5 % of the cells
    assert report.band_fraction < 0.4
    np.testing.assert_array_equal(occupied, c_obstacle_naive(rig[4], depth, 0.0))


def test_default_scene_with_the_human_arm_agrees(rig) -> None:
    obstacles, t = _default_scene_obstacles()
    assert any(isinstance(o, HumanArm) for o in obstacles)
    report, occupied, depth = _check(rig, obstacles, t, label="default scene (human arm + box)")
    assert report.exact_fraction > 0.0 and report.band_fraction < 0.4
    np.testing.assert_array_equal(occupied, c_obstacle_naive(rig[4], depth, 0.0))


def test_human_arm_alone_over_its_reach(rig) -> None:
    """The human arm alone at three instants of its reach towards the robot."""
    human = [o for o in _default_scene_obstacles()[0] if isinstance(o, HumanArm)]
    for t in (0.0, 0.6, 1.2):
        _check(rig, human, t, label=f"human arm, t = {t} s")


def test_band_is_small_at_a_finer_grid(rig) -> None:
    """Report (and bound) the band's fraction on the default scene at 10^3 cells."""
    model, geometry, cam, _, _ = rig
    grid = CGrid(model.lowerPositionLimit, model.upperPositionLimit, (10, 10, 10))
    atlas = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=False)
    obstacles, t = _default_scene_obstacles()
    report, _, _ = _check((model, geometry, cam, grid, atlas), obstacles, t, label="10^3 grid")
    assert report.agreement_outside_band == 1.0
    assert report.band_fraction < 0.25


def in_view(cam: PinholeCamera, shape, placement: pin.SE3, margin: float = 1.0) -> bool:
    """Whether the shape's bounding box projects fully inside the image, in front of the camera."""
    shape.computeLocalAABB()
    lo, hi = np.asarray(shape.aabb_local.min_), np.asarray(shape.aabb_local.max_)
    corners = np.array(
        [[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for c in (lo[2], hi[2])]
    )
    world = corners @ np.asarray(placement.rotation).T + np.asarray(placement.translation)
    uv, z = cam.project(world)
    return bool(
        np.all(z > 0.2)
        and np.all(uv[:, 0] >= margin)
        and np.all(uv[:, 0] <= cam.width - 1 - margin)
        and np.all(uv[:, 1] >= margin)
        and np.all(uv[:, 1] <= cam.height - 1 - margin)
    )


primitive = st.tuples(
    st.sampled_from(["sphere", "capsule", "box", "cylinder"]),
    # at least 6 cm across: over two pixel footprints (2.7 cm at 2 m here); thinner
    # objects can fall between the pixel rays entirely, which no depth camera sees
    st.tuples(*[st.floats(0.03, 0.12)] * 3),
    # in reach of the arm, mostly beside or behind it as the camera sees it, so that
    # few obstacles hide the fixed base (which would put every cell in the C-obstacle)
    st.tuples(st.floats(0.2, 0.8), st.floats(-0.25, 0.6), st.floats(0.0, 0.9)),
    st.tuples(*[st.floats(-3.1, 3.1)] * 3),
)


def make(kind, size, position, rpy):
    if kind == "sphere":
        shape = coal.Sphere(size[0])
    elif kind == "capsule":
        shape = coal.Capsule(size[0], 4 * size[1])
    elif kind == "cylinder":
        shape = coal.Cylinder(size[0], 3 * size[1])
    else:
        shape = coal.Box(2 * size[0], 2 * size[1], 2 * size[2])
    return shape, placed(*position, rpy)


@settings(
    max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(primitive, min_size=1, max_size=3))
def test_property_random_scenes_agree_outside_the_band(rig, specs) -> None:
    cam = rig[2]
    obstacles = [make(*spec) for spec in specs]
    assume(all(in_view(cam, s, p) for s, p in obstacles))
    report, _, _ = _check(rig, obstacles, label="random")
    assert report.agreement_outside_band == 1.0


@pytest.mark.parametrize("wall", [0.5, 1.8, 2.0, 2.2, np.nan])
def test_walls_and_blind_images_match_the_naive_loop(rig, wall) -> None:
    """Images where much is near the camera take the per-cell path of c_obstacle."""
    atlas = rig[4]
    depth = np.full(atlas.image_shape, wall)
    depth[: atlas.image_shape[0] // 3] = np.inf  # the top third sees nothing
    occupied = c_obstacle(atlas, depth, 0.01)
    np.testing.assert_array_equal(occupied, c_obstacle_naive(atlas, depth, 0.01))
    assert occupied.any()


CAMERAS = [
    # position, target, (width, height, fx, fy, cx, cy): skewed intrinsics, other sides,
    # and one so close that the arm's reach passes behind its image plane
    ([0.4, 0.2, 2.3], [0.35, 0.0, 0.3], (72, 56, 50.0, 65.0, 30.0, 30.0)),
    ([-1.3, -1.1, 0.9], [0.3, 0.0, 0.4], (64, 64, 70.0, 70.0, 35.0, 28.0)),
    ([0.5, 0.35, 0.6], [0.0, -0.4, 0.3], (64, 48, 40.0, 40.0, 31.5, 23.5)),
]


@pytest.mark.parametrize("pose", CAMERAS, ids=["above", "behind-left", "close"])
def test_other_cameras_agree_outside_the_band(pose) -> None:
    model, geometry = load_robot("softarm")
    position, target, (w, h, fx, fy, cx, cy) = pose
    cam = PinholeCamera.look_at(position, target, width=w, height=h, fx=fx, fy=fy, cx=cx, cy=cy)
    grid = CGrid(model.lowerPositionLimit, model.upperPositionLimit, (6, 7, 6))
    atlas = ManipulatorDepthAtlas.build(model, geometry, cam, grid, cache_dir=False)
    rng = np.random.default_rng(w + h)
    checked = 0
    while checked < 3:
        obstacles = [make(*spec) for spec in _random_specs(rng)]
        if not all(in_view(cam, s, p) for s, p in obstacles):
            continue
        depth = render_depth(cam, obstacles)
        if (depth == 0).any():
            continue
        _check((model, geometry, cam, grid, atlas), obstacles, label=f"camera at {position}")
        np.testing.assert_array_equal(
            c_obstacle(atlas, depth, 0.0), c_obstacle_naive(atlas, depth, 0.0)
        )
        checked += 1


def _random_specs(rng):
    kinds = ["sphere", "capsule", "box", "cylinder"]
    return [
        (
            kinds[rng.integers(4)],
            tuple(rng.uniform(0.03, 0.12, 3)),
            tuple(rng.uniform([0.2, -0.25, 0.0], [0.8, 0.6, 0.9])),
            tuple(rng.uniform(-3.1, 3.1, 3)),
        )
        for _ in range(rng.integers(1, 4))
    ]
