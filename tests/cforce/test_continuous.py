"""Unbounded revolute joints (URDF ``continuous``, ``q = (cos, sin)``): the grid over the angle."""

from __future__ import annotations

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
    render_depth,
)
from cforce.cobstacle.validation import compare_with_exact
from cforce.configuration import grid_configuration, grid_limits
from cforce.errors import ModelError

CAM = PinholeCamera.look_at(
    [1.0, -1.2, 1.0], [0.2, 0.0, 0.2], width=64, height=48, fx=60.0, fy=60.0, cx=31.5, cy=23.5
)
OBSTACLES = [(coal.Sphere(0.08), pin.SE3(np.eye(3), np.array([0.35, 0.25, 0.2])))]


def two_link(first: pin.JointModel) -> tuple[pin.Model, pin.GeometryModel]:
    """Two links of 0.3 m and 0.25 m (boxes); the first joint of the given type, the second RY."""
    model = pin.Model()
    j1 = model.addJoint(0, first, pin.SE3.Identity(), "base_yaw")
    j2 = model.addJoint(
        j1, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.3, 0, 0.1])), "elbow"
    )
    model.lowerPositionLimit[model.idx_qs[j2]] = -2.0
    model.upperPositionLimit[model.idx_qs[j2]] = 2.0
    if model.nqs[j1] == 1:
        model.lowerPositionLimit[0], model.upperPositionLimit[0] = -np.pi, np.pi
    geometry = pin.GeometryModel()
    for joint, length in ((j1, 0.3), (j2, 0.25)):
        placement = pin.SE3(np.eye(3), np.array([length / 2, 0.0, 0.05]))
        box = coal.Box(length, 0.06, 0.06)
        geometry.addGeometryObject(pin.GeometryObject(f"link{joint}", joint, placement, box))
    return model, geometry


def test_grid_coordinates_are_angles_and_limits_span_the_circle() -> None:
    model, _ = two_link(pin.JointModelRUBZ())
    assert (model.nq, model.nv) == (3, 2)
    lower, upper = grid_limits(model)
    np.testing.assert_array_equal(lower, [-np.pi, -2.0])
    np.testing.assert_array_equal(upper, [np.pi, 2.0])
    q = grid_configuration(model, [0.7, -0.3])
    np.testing.assert_allclose(q, [np.cos(0.7), np.sin(0.7), -0.3], rtol=0, atol=1e-15)


def test_atlas_of_an_unbounded_joint_equals_the_bounded_one_and_agrees_with_coal(tmp_path) -> None:
    unbounded = two_link(pin.JointModelRUBZ())
    bounded = two_link(pin.JointModelRZ())
    grid = CGrid(*grid_limits(unbounded[0]), (12, 10))
    atlas = ManipulatorDepthAtlas.build(*unbounded, CAM, grid, cache_dir=tmp_path)
    reference = ManipulatorDepthAtlas.build(*bounded, CAM, grid, cache_dir=tmp_path)
    depth = render_depth(CAM, OBSTACLES)
    occupied = c_obstacle(atlas, depth, eps=0.0)
    # The same placements up to round-off of (cos, sin) against the angle
    # (1e-16 m), so the same C-obstacle as the bounded joint on these cells.
    np.testing.assert_array_equal(occupied, c_obstacle(reference, depth, eps=0.0))
    for cell in (0, 37, grid.n_cells - 1):
        far, ref = atlas.far_map(cell), reference.far_map(cell)
        on = np.isfinite(ref)
        np.testing.assert_array_equal(np.isfinite(far), on)
        assert np.max(np.abs(far[on] - ref[on])) <= atlas.unit  # at most one depth level apart
    _, distance = exact_c_obstacle(*unbounded, CAM, OBSTACLES, grid, return_distance=True)
    report = compare_with_exact(atlas, CAM, occupied, distance)
    assert report.exact_fraction > 0
    assert report.misses_outside_band == 0 and report.false_alarms_outside_band == 0


def test_joints_without_a_grid_coordinate_are_named() -> None:
    model, geometry = two_link(pin.JointModelSpherical())
    with pytest.raises(ModelError, match="'base_yaw'.*Spherical"):
        grid_limits(model)
    with pytest.raises(ModelError, match="'base_yaw'"):
        ManipulatorDepthAtlas.build(model, geometry, CAM, CGrid([-1, -1], [1, 1], (2, 2)))
