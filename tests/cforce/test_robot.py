"""cforce's robot loader reads the same arm as safe_brachistochrone.load_arm."""

from __future__ import annotations

import numpy as np
import pytest

from cforce.errors import ModelError
from cforce.robot import load_robot


def test_same_geometry_and_kinematics_as_load_arm() -> None:
    from safe_brachistochrone.hardware.arm import load_arm

    arm = load_arm("softarm")
    model, geometry = load_robot("softarm")
    assert list(model.names) == list(arm.model.names)
    np.testing.assert_array_equal(model.lowerPositionLimit, arm.model.lowerPositionLimit)
    np.testing.assert_array_equal(model.upperPositionLimit, arm.model.upperPositionLimit)
    for j in range(model.njoints):
        np.testing.assert_array_equal(
            model.jointPlacements[j].homogeneous, arm.model.jointPlacements[j].homogeneous
        )
    ours = geometry.geometryObjects
    theirs = arm.collision_model.geometryObjects
    assert [type(o.geometry).__name__ for o in ours] == [
        "Cylinder",
        "Cylinder",
        "Capsule",
        "Capsule",
    ]
    for a, b in zip(ours, theirs, strict=True):
        assert a.name == b.name and a.parentJoint == b.parentJoint
        assert type(a.geometry) is type(b.geometry)
        assert a.geometry.radius == b.geometry.radius
        assert a.geometry.halfLength == b.geometry.halfLength
        np.testing.assert_array_equal(a.placement.homogeneous, b.placement.homogeneous)


def test_unknown_robot_names_the_shipped_ones() -> None:
    with pytest.raises(ModelError, match="softarm"):
        load_robot("nope")
