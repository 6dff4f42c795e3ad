"""Depth-space clearance: the windowed search against brute force and Coal; torques as J^T f."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from cforce import InvalidInputError, PinholeCamera, render_depth
from cforce.cobstacle.depth_space import (
    ControlPoint,
    DepthSpaceClearance,
    ObservedPoints,
    control_points_along,
)
from cforce.cobstacle.exact import shadow_volume
from cforce.testing.depth_space import depth_space_distances_brute_force

CAM = PinholeCamera.look_at(
    [1.6, -1.4, 1.2], [0.3, 0.0, 0.35], width=80, height=60, fx=75.0, fy=75.0, cx=39.5, cy=29.5
)
OBSTACLES = [
    (coal.Box(0.2, 0.3, 0.4), pin.SE3(np.eye(3), np.array([0.45, 0.25, 0.25]))),
    (
        coal.Capsule(0.05, 0.4),
        pin.SE3(pin.utils.rpyToMatrix(1.0, 0.3, 0.0), np.array([0.3, -0.3, 0.6])),
    ),
]


@pytest.fixture(scope="module")
def clearance(softarm) -> DepthSpaceClearance:
    model, _ = softarm
    return DepthSpaceClearance(
        model, CAM, control_points_along(model, 16, tip=(0.05, 0, 0)), rho=0.4
    )


def configurations(model: pin.Model, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, (n, model.nq))


def test_control_points_lie_on_the_chain_and_end_at_the_tip(softarm) -> None:
    model, _ = softarm
    points = control_points_along(model, 16, tip=(0.05, 0.0, 0.0))
    assert len(points) == 16 and {p.joint for p in points} <= set(range(1, model.njoints))
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    tip = data.oMi[model.njoints - 1].act(np.array([0.05, 0.0, 0.0]))
    last = points[-1]
    world = data.oMi[last.joint].act(np.asarray(last.offset))
    np.testing.assert_allclose(world, tip, atol=1e-12)  # float round-off of one lerp


@pytest.mark.parametrize("invalid_pixels", [0, 40])
def test_windowed_search_equals_brute_force(clearance, invalid_pixels) -> None:
    depth = render_depth(CAM, OBSTACLES)
    rng = np.random.default_rng(invalid_pixels)
    depth.reshape(-1)[rng.choice(depth.size, invalid_pixels, replace=False)] = np.nan
    for q in configurations(clearance.model, 20):
        c = clearance.clearance(depth, q)
        ref, ref_nearest = depth_space_distances_brute_force(CAM, depth, c.points, clearance.rho)
        np.testing.assert_array_equal(np.isfinite(c.distance), np.isfinite(ref))
        seen = np.isfinite(ref)
        # Same formula on the same pixels, evaluated in another order: round-off only.
        np.testing.assert_allclose(c.distance[seen], ref[seen], rtol=0, atol=1e-12)
        np.testing.assert_allclose(c.nearest[seen], ref_nearest[seen], rtol=0, atol=1e-9)


def test_points_behind_the_camera_and_empty_frames() -> None:
    depth = render_depth(CAM, OBSTACLES)
    frame = ObservedPoints(CAM, depth)
    box_centre = CAM.camera_T_world.act(np.array([0.45, 0.25, 0.25]))  # inside the box
    points = np.array([[0.0, 0.0, -0.5], box_centre, [0.0, 0.0, 30.0]])  # camera frame
    distance, _ = frame.search(points, 0.4)
    world = np.array([CAM.pose.act(p) for p in points])
    ref, _ = depth_space_distances_brute_force(CAM, depth, world, 0.4)
    np.testing.assert_allclose(distance, ref, atol=1e-12)  # round-off only
    assert np.isfinite(distance[1]) and np.isinf(distance[2])
    empty, _ = ObservedPoints(CAM, np.full(CAM.shape, np.inf)).search(points, 0.4)
    assert np.all(np.isinf(empty))


def coal_distances(points: np.ndarray) -> np.ndarray:
    """Coal's signed distance of each world point to the nearest obstacle shadow, m."""
    volumes = [shadow_volume(CAM, s, p, far=6.0) for s, p in OBSTACLES]
    out = []
    request = coal.DistanceRequest()
    for p in points:
        tp = coal.Transform3s(np.eye(3), p)
        dist = [
            coal.distance(
                coal.Sphere(1e-9), tp, v.convex, coal.Transform3s(), request, coal.DistanceResult()
            )
            for v in volumes
        ]
        out.append(min(dist))
    return np.array(out)


def test_clearance_is_never_below_coal_and_within_two_pixels_above(clearance) -> None:
    depth = render_depth(CAM, OBSTACLES)
    checked = 0
    for q in configurations(clearance.model, 12, seed=3):
        c = clearance.clearance(depth, q)
        exact = coal_distances(c.points)
        # Every candidate point lies in a shadow, and Coal's polytopes contain
        # the shadows: never below Coal, up to its 1e-6 m GJK tolerance.
        assert np.all(c.distance >= exact - 1e-6)
        z = (c.points @ np.asarray(CAM.camera_T_world.rotation).T + CAM.camera_T_world.translation)[
            :, 2
        ]
        # Above it by the pixel grid: the nearest shadow point lies within half a
        # diagonal pixel (0.71 footprint) of a sampled ray at depth <= z + rho;
        # the worst case of the hidden points at the control point's own depth
        # adds about as much again. Two footprints bound both.
        band = 2.0 * CAM.pixel_footprint(z + clearance.rho)
        outside = (exact > 0.0) & (exact < clearance.rho - band)
        assert np.all(c.distance[outside] <= exact[outside] + band[outside])
        inside = exact <= 0.0  # in a shadow: the clearance is the gap to a pixel ray
        assert np.all(c.distance[inside] <= band[inside])
        checked += int(outside.sum() + inside.sum())
    assert checked > 50


def test_torques_are_the_jacobian_transpose_of_the_repulsive_forces(clearance) -> None:
    depth = render_depth(CAM, OBSTACLES)
    rng = np.random.default_rng(5)
    h = 1e-6  # rad: central difference of the points, error O(h^2) ~ 1e-12 m
    checked = 0
    for q in configurations(clearance.model, 12, seed=4):
        tau, c = clearance.torques(depth, q, F_max=20.0, alpha=6.0)
        if not np.any(np.isfinite(c.distance)):
            continue
        magnitude = 20.0 / (1.0 + np.exp((2.0 * c.distance / clearance.rho - 1.0) * 6.0))
        forces = c.directions() * np.where(np.isfinite(c.distance), magnitude, 0.0)[:, None]
        dq = rng.normal(size=clearance.model.nv)
        velocity = (clearance.points_world(q + h * dq) - clearance.points_world(q - h * dq)) / (
            2 * h
        )
        # Power balance tau . qdot = sum f . v; the difference tolerance is the
        # finite-difference error (h^2 times the curvature, << 1e-6) times |f|.
        assert tau @ dq == pytest.approx(np.sum(forces * velocity), abs=1e-6)
        checked += int(np.any(forces))
    assert checked >= 3


def test_bad_arguments_are_named(softarm) -> None:
    model, _ = softarm
    points = [ControlPoint(1, (0.0, 0.0, 0.1))]
    with pytest.raises(InvalidInputError, match="rho"):
        DepthSpaceClearance(model, CAM, points, rho=0.0)
    with pytest.raises(InvalidInputError, match="joint 9"):
        DepthSpaceClearance(model, CAM, [ControlPoint(9, (0.0, 0.0, 0.0))])
    with pytest.raises(InvalidInputError, match=r"shape \(2, 2\)"):
        ObservedPoints(CAM, np.zeros((2, 2)))
    with pytest.raises(InvalidInputError, match="n must be at least 1"):
        control_points_along(model, 0)
