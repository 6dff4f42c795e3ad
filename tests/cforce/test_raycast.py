"""Ray intervals against analytic cases and a brute-force membership reference.

The brute-force reference samples each ray densely (step 1 mm) and tests
membership of every sample with an independent point-in-shape formula; Coal's
own signed distance confirms that the returned entry and exit points lie on
the shape's surface to 1e-7 m (which also pins the meaning of ``halfLength`` /
``halfSide``).
"""

import coal
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cforce import InvalidInputError
from cforce.geometry import ray_intervals

Z = np.array([[0.0, 0.0, 1.0]])


def _at(x, y, z, R=None):
    return pin.SE3(np.eye(3) if R is None else R, np.array([x, y, z], dtype=float))


def test_sphere_analytic():
    near, far = ray_intervals(coal.Sphere(0.5), _at(0, 0, 2), Z)
    assert near == pytest.approx([1.5]) and far == pytest.approx([2.5])
    # Ray (x, 0, 1) at lateral offset: |t d - c|^2 = r^2.
    d = np.array([[0.1, 0.0, 1.0]])
    near, far = ray_intervals(coal.Sphere(0.5), _at(0, 0, 2), d)
    a, b, c = d[0] @ d[0], -2 * 2.0, 4.0 - 0.25
    roots = np.sort(np.roots([a, b, c]))
    assert [near[0], far[0]] == pytest.approx(roots, rel=1e-12)


def test_camera_inside_and_shape_behind():
    near, far = ray_intervals(coal.Sphere(1.0), _at(0, 0, 0.2), Z)
    assert near[0] == 0.0 and far[0] == pytest.approx(1.2)
    near, far = ray_intervals(coal.Sphere(0.5), _at(0, 0, -2), Z)
    assert near[0] == np.inf and far[0] == -np.inf


def test_box_and_cylinder_and_capsule_along_the_optical_axis():
    near, far = ray_intervals(coal.Box(0.2, 0.4, 0.6), _at(0, 0, 3), Z)
    assert near == pytest.approx([2.7]) and far == pytest.approx([3.3])
    # Cylinder axis along camera z: the caps are hit.
    near, far = ray_intervals(coal.Cylinder(0.1, 0.4), _at(0, 0, 3), Z)
    assert near == pytest.approx([2.8]) and far == pytest.approx([3.2])
    near, far = ray_intervals(coal.Capsule(0.1, 0.4), _at(0, 0, 3), Z)
    assert near == pytest.approx([2.7]) and far == pytest.approx([3.3])
    # Axis along camera x: the ray crosses the lateral surface.
    Ry = pin.utils.rotate("y", np.pi / 2)
    near, far = ray_intervals(coal.Cylinder(0.1, 0.4), _at(0, 0, 3, Ry), Z)
    assert near == pytest.approx([2.9]) and far == pytest.approx([3.1])
    # A ray parallel to the axis outside the radius misses; inside it hits the caps.
    d = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    near, far = ray_intervals(coal.Cylinder(0.1, 0.4), _at(0.2, 0, 3), d)
    assert np.all(near == np.inf)
    near, far = ray_intervals(coal.Cylinder(0.3, 0.4), _at(0.2, 0, 3), d)
    assert near == pytest.approx([2.8, 2.8])


def test_many_rays_shape_and_miss_convention():
    rays = np.random.default_rng(0).normal(size=(7, 11, 3))
    near, far = ray_intervals(coal.Box(1, 1, 1), _at(0, 0, 5), rays)
    assert near.shape == far.shape == (77,)
    assert np.all((near == np.inf) == (far == -np.inf))


def test_bad_input():
    with pytest.raises(InvalidInputError, match="Ellipsoid"):
        ray_intervals(coal.Ellipsoid(1, 1, 1), _at(0, 0, 2), Z)
    with pytest.raises(InvalidInputError, match="SE3"):
        ray_intervals(coal.Sphere(1.0), np.eye(4), Z)
    with pytest.raises(InvalidInputError, match=r"\(M, 3\)"):
        ray_intervals(coal.Sphere(1.0), _at(0, 0, 2), np.ones((4, 2)))


# --------------------------------------------------------------- brute force
def _inside(shape, p):
    """Independent membership test of shape-frame points p (K, 3)."""
    if isinstance(shape, coal.Sphere):
        return np.linalg.norm(p, axis=1) <= shape.radius
    if isinstance(shape, coal.Capsule):
        zc = np.clip(p[:, 2], -shape.halfLength, shape.halfLength)
        return np.linalg.norm(p - np.c_[0 * zc, 0 * zc, zc], axis=1) <= shape.radius
    if isinstance(shape, coal.Cylinder):
        return (np.hypot(p[:, 0], p[:, 1]) <= shape.radius) & (np.abs(p[:, 2]) <= shape.halfLength)
    return np.all(np.abs(p) <= np.asarray(shape.halfSide), axis=1)


_POINT = coal.Sphere(1e-12)


def _coal_distance(shape, camera_T_shape, p_cam):
    T1 = coal.Transform3s(camera_T_shape.rotation, camera_T_shape.translation)
    T2 = coal.Transform3s(np.eye(3), np.asarray(p_cam, dtype=float))
    return coal.distance(shape, T1, _POINT, T2, coal.DistanceRequest(), coal.DistanceResult())


def _make_shape(kind, a, b, c):
    return {
        "sphere": lambda: coal.Sphere(a),
        "capsule": lambda: coal.Capsule(a, 2 * b),
        "cylinder": lambda: coal.Cylinder(a, 2 * b),
        "box": lambda: coal.Box(2 * a, 2 * b, 2 * c),
    }[kind]()


def _check_against_brute_force(shape, camera_T_shape, rays, n_samples=4000, t_max=4.0):
    near, far = ray_intervals(shape, camera_T_shape, rays)
    t = (np.arange(n_samples) + 0.5) * (t_max / n_samples)
    step = t_max / n_samples
    inv = camera_T_shape.inverse()
    for k, d in enumerate(rays):
        p_shape = (inv.rotation @ (t[:, None] * d).T).T + inv.translation
        inside = _inside(shape, p_shape)
        predicted = (t >= near[k]) & (t <= far[k])
        # Samples closer than one step to an end point may fall either way.
        edge = (np.abs(t - near[k]) < step) | (np.abs(t - far[k]) < step)
        assert np.array_equal(inside[~edge], predicted[~edge]), (k, near[k], far[k])
        if np.isfinite(near[k]) and far[k] - near[k] > 1e-4:
            # Just outside the entry (unless clipped at the camera) and exit, Coal's signed
            # distance is positive and at most the offset; just inside it is negative.
            # (Only signs inside: Coal 3.0.3 reports the lateral depth for a point inside a
            # Cylinder even next to a cap, so inside magnitudes are not compared.)
            dt, dn = 1e-7, np.linalg.norm(d)
            ends = [(far[k], +1)] + ([(near[k], -1)] if near[k] > 0 else [])
            for t_end, side in ends:
                out = _coal_distance(shape, camera_T_shape, (t_end + side * dt) * d)
                assert 0 < out <= dt * dn * (1 + 1e-6) + 1e-12, (k, side, out)
                assert _coal_distance(shape, camera_T_shape, (t_end - side * dt) * d) < 0
            assert _coal_distance(shape, camera_T_shape, 0.5 * (near[k] + far[k]) * d) < 0


@settings(max_examples=40, deadline=None)
@given(
    kind=st.sampled_from(["sphere", "capsule", "cylinder", "box"]),
    dims=st.tuples(*[st.floats(0.02, 0.4)] * 3),
    centre=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.3, 2.5)),
    rotvec=st.tuples(*[st.floats(-3.2, 3.2)] * 3),
    seed=st.integers(0, 2**31),
)
def test_random_primitives_match_brute_force(kind, dims, centre, rotvec, seed):
    shape = _make_shape(kind, *dims)
    placement = pin.SE3(pin.exp3(np.array(rotvec)), np.array(centre))
    rng = np.random.default_rng(seed)
    # Rays aimed near the shape (so most of them hit) and a few at random.
    aim = np.array(centre) + rng.normal(scale=0.3, size=(12, 3))
    rays = np.vstack([aim, rng.normal(size=(4, 3))])
    rays = rays / np.where(np.abs(rays[:, 2:]) > 1e-3, rays[:, 2:], 1.0)  # z = 1 where possible
    _check_against_brute_force(shape, placement, rays)
