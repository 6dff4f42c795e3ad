"""The atlas's cache key and its grid check: what an atlas depends on, and where it is valid.

The key is a SHA-256 over every input that changes the atlas's content: the
model's kinematics and limits, the collision geometry, the camera and the grid
(:func:`atlas_key`). A cached file whose stored key differs is stale.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pinocchio as pin

from cforce.configuration import axis_name, check_joints, grid_limits
from cforce.errors import InvalidInputError
from cforce.geometry.mesh import is_mesh, mesh_triangles
from cforce.grid import CGrid

ATLAS_FORMAT = 1
"""Version of the on-disk atlas format; files of another version are rebuilt."""

DEPTH_UNIT = 1e-4
"""Default depth quantum of the atlas, m (0.1 mm)."""


def check_grid_within_limits(model: pin.Model, grid: CGrid) -> None:
    """Refuse a grid of the wrong dimension or reaching outside the model's joint limits."""
    check_joints(model)
    if grid.ndim != model.nv:
        raise InvalidInputError(
            f"grid has {grid.ndim} axes, the model has {model.nv} degrees of freedom"
        )
    lo, hi = grid_limits(model)
    tol = 1e-9
    for k in range(grid.ndim):
        if grid.lower[k] < lo[k] - tol or grid.upper[k] > hi[k] + tol:
            raise InvalidInputError(
                f"grid axis {k} ({axis_name(model, k)}) spans "
                f"[{grid.lower[k]}, {grid.upper[k]}], "
                f"outside the joint limits [{lo[k]}, {hi[k]}]",
                name=axis_name(model, k),
                value=(float(grid.lower[k]), float(grid.upper[k])),
            )


def _shape_params(shape) -> list[float]:
    if is_mesh(shape):
        return mesh_triangles(shape).reshape(-1).tolist()
    params = []
    for attr in ("radius", "halfLength", "halfSide"):
        if hasattr(shape, attr):
            params.extend(np.atleast_1d(np.asarray(getattr(shape, attr), dtype=float)).tolist())
    return params


def atlas_key(model: pin.Model, collision_model: pin.GeometryModel, cam, grid: CGrid) -> str:
    """Hex SHA-256 of everything the atlas depends on.

    Hashes the atlas format and depth unit; each joint's type, axis (for
    unaligned joints), parent, placement and coordinate index; the position
    limits; each collision object's name, shape type, sizes, placement and
    parent joint (a mesh's triangles); the camera's :meth:`key`; and the grid's bounds and shape.
    """
    h = hashlib.sha256()

    def put(*items: object) -> None:
        for item in items:
            if isinstance(item, np.ndarray | list | tuple):
                h.update(np.asarray(item, dtype=np.float64).tobytes())
            elif isinstance(item, bytes):
                h.update(item)
            else:
                h.update(repr(item).encode())
            h.update(b"|")

    put("cforce-atlas", ATLAS_FORMAT, DEPTH_UNIT)
    for j in range(1, model.njoints):
        joint = model.joints[j]
        axis = getattr(joint.extract(), "axis", None)
        put(joint.shortname(), int(model.parents[j]), model.jointPlacements[j].homogeneous)
        put(int(joint.idx_q), int(joint.nq), [] if axis is None else np.asarray(axis))
    put(np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit))
    for obj in collision_model.geometryObjects:
        put(obj.name, type(obj.geometry).__name__, _shape_params(obj.geometry))
        put(obj.placement.homogeneous, int(obj.parentJoint))
    key = cam.key()
    put(key if isinstance(key, bytes) else repr(key).encode())
    put(grid.lower, grid.upper, list(grid.shape))
    return h.hexdigest()
