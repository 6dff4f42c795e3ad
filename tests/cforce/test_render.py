"""render_depth against analytic depth images and against full-image ray casting."""

import coal
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cforce import HumanArm, InvalidInputError, PinholeCamera, render_depth
from cforce.geometry import ray_intervals
from cforce.geometry.render import Obstacle, as_primitives, in_view


def _cam(pose=None, w=64, h=48, f=60.0):
    return PinholeCamera(
        w, h, f, f * 1.1, (w - 1) / 2 + 0.3, (h - 1) / 2 - 0.2, pose=pose or pin.SE3.Identity()
    )


def _pose(seed):
    rng = np.random.default_rng(seed)
    return pin.SE3(pin.exp3(rng.normal(scale=0.3, size=3)), rng.normal(scale=0.2, size=3))


def _sphere_depth(cam, centre, r):
    """Analytic z-depth image of a sphere: world-frame ray-sphere intersection per pixel."""
    H, W = cam.shape
    out = np.full((H, W), np.inf)
    R, c = cam.pose.rotation, cam.pose.translation
    for v in range(H):
        for u in range(W):
            d = R @ np.array([(u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0])
            oc = c - centre
            a, b, cc = d @ d, 2 * d @ oc, oc @ oc - r * r
            disc = b * b - 4 * a * cc
            if disc >= 0:
                t = (-b - np.sqrt(disc)) / (2 * a)
                if t > 0:
                    out[v, u] = t  # d has camera z = 1, so t is the depth
    return out


def test_sphere_against_analytic_image():
    cam = _cam(_pose(3))
    centre = cam.pose.act(np.array([0.1, -0.05, 1.5]))
    depth = render_depth(cam, [(coal.Sphere(0.3), pin.SE3(np.eye(3), centre))])
    ref = _sphere_depth(cam, centre, 0.3)
    assert np.array_equal(np.isinf(depth), np.isinf(ref))
    assert np.isfinite(depth).sum() > 200
    seen = np.isfinite(ref)
    assert depth[seen] == pytest.approx(ref[seen], abs=1e-12)


def test_box_face_on():
    # Box of edges (0.4, 0.2, 0.1) at depth 2 m, face-on: its near face is at 2 - 0.05.
    cam = _cam()
    depth = render_depth(
        cam, [(coal.Box(0.4, 0.2, 0.1), pin.SE3(np.eye(3), np.array([0, 0, 2.0])))]
    )
    u = np.arange(cam.width)
    v = np.arange(cam.height)
    x = (u - cam.cx) / cam.fx * 1.95
    y = (v - cam.cy) / cam.fy * 1.95
    face = (np.abs(y)[:, None] <= 0.1) & (np.abs(x)[None, :] <= 0.2)
    assert face.sum() > 50
    assert np.all(depth[face] == pytest.approx(1.95))
    # Off the face, a ray can still clip the box's sides (behind the face): deeper or none.
    assert np.all(depth[~face] > 1.95)


def test_nearest_surface_wins_and_camera_inside_gives_zero():
    cam = _cam()
    near = (coal.Sphere(0.1), pin.SE3(np.eye(3), np.array([0, 0, 1.0])))
    far = (coal.Box(3, 3, 0.1), pin.SE3(np.eye(3), np.array([0, 0, 3.0])))
    depth = render_depth(cam, [far, near])
    assert depth[24, 32] == pytest.approx(0.9, abs=2e-3)
    assert np.nanmax(depth[np.isfinite(depth)]) == pytest.approx(2.95)
    inside = render_depth(cam, [(coal.Sphere(0.5), pin.SE3.Identity())])
    assert np.all(inside == 0.0)
    behind = render_depth(cam, [(coal.Sphere(0.5), pin.SE3(np.eye(3), np.array([0, 0, -2.0])))])
    assert np.all(np.isinf(behind))


_SHAPES = {
    "sphere": lambda a, b, c: coal.Sphere(a),
    "capsule": lambda a, b, c: coal.Capsule(a, 2 * b),
    "cylinder": lambda a, b, c: coal.Cylinder(a, 2 * b),
    "box": lambda a, b, c: coal.Box(2 * a, 2 * b, 2 * c),
}


@settings(max_examples=30, deadline=None)
@given(
    prims=st.lists(
        st.tuples(
            st.sampled_from(sorted(_SHAPES)),
            st.tuples(*[st.floats(0.02, 0.5)] * 3),
            st.tuples(st.floats(-1.5, 1.5), st.floats(-1.0, 1.0), st.floats(-0.5, 4.0)),
            st.tuples(*[st.floats(-3.2, 3.2)] * 3),
        ),
        min_size=1,
        max_size=4,
    ),
    seed=st.integers(0, 1000),
)
def test_windowed_render_equals_full_image_ray_casting(prims, seed):
    """The projected-bounding-box culling never drops a pixel: same image as casting every ray."""
    cam = _cam(_pose(seed), w=40, h=30, f=35.0)
    obstacles = []
    for kind, dims, centre, rotvec in prims:
        world = cam.pose * pin.SE3(pin.exp3(np.array(rotvec)), np.array(centre))
        obstacles.append((_SHAPES[kind](*dims), world))
    depth = render_depth(cam, obstacles)
    full = np.full(cam.shape, np.inf)
    for shape, world in obstacles:
        near, _ = ray_intervals(shape, cam.camera_T_world * world, cam.rays().reshape(-1, 3))
        full = np.minimum(full, near.reshape(cam.shape))
    assert np.array_equal(depth, full)


@settings(max_examples=20, deadline=None)
@given(
    centre=st.tuples(st.floats(-1.0, 1.0), st.floats(-0.8, 0.8), st.floats(0.6, 3.0)),
    r=st.floats(0.03, 0.5),
)
def test_random_spheres_against_analytic_images(centre, r):
    cam = _cam(_pose(7), w=24, h=18, f=20.0)
    c = cam.pose.act(np.array(centre))
    depth = render_depth(cam, [(coal.Sphere(r), pin.SE3(np.eye(3), c))])
    ref = _sphere_depth(cam, c, r)
    both = np.isfinite(depth) & np.isfinite(ref)
    assert np.all(np.isfinite(depth) == np.isfinite(ref))
    assert depth[both] == pytest.approx(ref[both], abs=1e-9)


def test_moving_obstacle_protocol():
    arm = HumanArm.reaching([0.4, 0.0, 1.2], [0.0, 0.0, 1.2], speed=0.4, shoulder=[0.7, 0.1, 1.3])
    assert isinstance(arm, Obstacle)
    cam = PinholeCamera.look_at(
        [0.2, -1.5, 1.2], [0.2, 0.0, 1.2], width=64, height=48, fx=50, fy=50, cx=31.5, cy=23.5
    )
    d0 = render_depth(cam, [arm], t=0.0)
    d1 = render_depth(cam, [arm], t=1.0)
    assert np.isfinite(d0).sum() > 30 and not np.array_equal(d0, d1)
    # Same as rendering the primitives posed at that time.
    assert np.array_equal(d1, render_depth(cam, arm.primitives(1.0)))


def test_bad_obstacles():
    cam = _cam()
    pair = (coal.Sphere(0.1), pin.SE3(np.eye(3), np.array([0, 0, 1.0])))
    with pytest.raises(InvalidInputError, match="wrap a single pair"):
        render_depth(cam, pair)
    with pytest.raises(InvalidInputError, match="SE3"):
        render_depth(cam, [(coal.Sphere(0.1), np.eye(4))])
    with pytest.raises(InvalidInputError, match="Coal shape"):
        render_depth(cam, [("sphere", pin.SE3.Identity())])
    with pytest.raises(InvalidInputError, match="pair"):
        render_depth(cam, [42])
    with pytest.raises(InvalidInputError, match="Ellipsoid"):
        render_depth(cam, [(coal.Ellipsoid(0.1, 0.1, 0.1), pair[1])])
    with pytest.raises(InvalidInputError, match="PinholeCamera"):
        render_depth("cam", [pair])
    assert len(as_primitives([pair, pair])) == 2


def test_in_view():
    cam = _cam()
    sphere = coal.Sphere(0.1)
    assert in_view(cam, sphere, pin.SE3(np.eye(3), np.array([0, 0, 2.0])))
    # Its image reaches past the right edge (u = fx x / z + cx > W - 0.5).
    x_edge = (cam.width - 0.5 - cam.cx) / cam.fx * 2.0
    assert not in_view(cam, sphere, pin.SE3(np.eye(3), np.array([x_edge, 0, 2.0])))
    assert not in_view(cam, sphere, pin.SE3(np.eye(3), np.array([0, 0, 0.05])))
    assert not in_view(cam, sphere, pin.SE3(np.eye(3), np.array([0, 0, -2.0])))
