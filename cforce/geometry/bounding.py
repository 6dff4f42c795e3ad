"""Conservative bounding primitives for the links of a deep chain (the atlas of a 6-dof arm).

The atlas renders each layer (the shapes moved by the same joints,
:mod:`cforce.atlas.atlas`) once per cell of the sub-grid of those joints, so
on a serial arm the last links cost the most: with 8 cells a joint the wrist
of a 6-dof arm is rendered 8^5 and 8^6 times, where the base is rendered once.
A triangle mesh costs milliseconds per rendering (:mod:`cforce.geometry.mesh`);
8^6 of them would take tens of minutes. :func:`bounding_geometry` gives the
links of such layers simpler shapes that contain them, so that the exact,
cheap ray casting of primitives applies (:mod:`cforce.geometry.raycast`),
and removes the last joint of the chain where the link is round about it:

* **revolution**: a shape carried by a revolute joint is contained, at every
  angle of that joint, in the cylinder about the joint's axis whose radius is
  the largest distance of the shape's points from the axis and whose length
  spans their positions along it. That cylinder does not move with the joint,
  so it is attached to the joint's parent: the layer loses one axis (a
  flange, round about the last joint, goes from 8^6 renderings to 8^5). It is
  used when its volume is at most ``revolve_ratio`` times the volume of the
  shape's boxes below (a shape far off the axis keeps its boxes);
* **boxes**: otherwise a mesh is cut across its longest local axis into
  ``pieces`` slabs of triangles (by centroid), and each slab is replaced by
  the box of its vertices in the mesh's frame. Every triangle lies in the box
  of its own vertices, so the boxes together contain the mesh.

The result is never thinner than the original geometry (no missed contact
follows from it); it is thicker by the gap between the shapes and their
bounds, which shows as false alarms next to the C-obstacle against Coal's
exact distances to the original meshes (``cforce bench robot_grid`` reports
their count). Layers with at most ``max_mesh_cells`` sub-cells keep their
shapes unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import product

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from cforce.errors import InvalidInputError
from cforce.geometry.armdepth import geometry_axes
from cforce.geometry.mesh import is_mesh, mesh_triangles

__all__ = ["bounding_geometry"]

_AXES = {
    "X": np.array([1.0, 0.0, 0.0]),
    "Y": np.array([0.0, 1.0, 0.0]),
    "Z": np.array([0.0, 0.0, 1.0]),
}
_PAD = 1e-9  # m: added to every bound, so that round-off cannot make a bound thinner


def _revolute_axis(model: pin.Model, joint: int) -> NDArray[np.float64] | None:
    """The unit axis of a revolute joint (bounded or not) in its own frame, else None."""
    if joint <= 0:
        return None
    name = model.joints[joint].shortname()
    for prefix in ("JointModelRUB", "JointModelR"):
        if name.startswith(prefix) and name[len(prefix) :] in _AXES:
            return _AXES[name[len(prefix) :]]
    if name.startswith("JointModelRevolute"):
        axis = np.asarray(model.joints[joint].extract().axis, dtype=float)
        return axis / np.linalg.norm(axis)
    return None


def _points(shape: object) -> NDArray[np.float64]:
    """Points whose convex hull contains ``shape``, in its frame: mesh vertices, AABB corners."""
    if is_mesh(shape):
        return mesh_triangles(shape).reshape(-1, 3)
    shape.computeLocalAABB()
    lo = np.asarray(shape.aabb_local.min_, dtype=float)
    hi = np.asarray(shape.aabb_local.max_, dtype=float)
    return np.array(list(product(*zip(lo, hi, strict=True))))


def _boxes(shape: object, pieces: int) -> list[tuple[coal.Box, pin.SE3]]:
    """Boxes containing ``shape`` in its frame: ``pieces`` slabs of a mesh, one for a primitive."""
    if not is_mesh(shape):
        pts = _points(shape)
        groups = [pts]
    else:
        tri = mesh_triangles(shape)
        centroid = tri.mean(axis=1)
        extent = tri.reshape(-1, 3).max(axis=0) - tri.reshape(-1, 3).min(axis=0)
        along = centroid[:, int(np.argmax(extent))]
        edges = np.linspace(along.min(), along.max(), pieces + 1)
        slab = np.clip(np.searchsorted(edges, along, side="right") - 1, 0, pieces - 1)
        groups = [tri[slab == k].reshape(-1, 3) for k in range(pieces) if np.any(slab == k)]
    out = []
    for pts in groups:
        lo, hi = pts.min(axis=0) - _PAD, pts.max(axis=0) + _PAD
        out.append((coal.Box(*(hi - lo)), pin.SE3(np.eye(3), (lo + hi) / 2)))
    return out


def _rotation_z_to(axis: NDArray[np.float64]) -> NDArray[np.float64]:
    """A rotation taking the z axis to ``axis`` (unit)."""
    z = np.array([0.0, 0.0, 1.0])
    if np.allclose(axis, z):
        return np.eye(3)
    if np.allclose(axis, -z):
        return np.diag([1.0, -1.0, -1.0])
    return pin.Quaternion.FromTwoVectors(z, axis).matrix()


def _revolved(
    model: pin.Model, obj: pin.GeometryObject, axis: NDArray[np.float64]
) -> tuple[coal.Cylinder, pin.SE3]:
    """The cylinder about joint ``obj.parentJoint``'s axis that contains ``obj`` at every
    angle, placed in the joint's parent frame."""
    pts = _points(obj.geometry) @ np.asarray(obj.placement.rotation).T + obj.placement.translation
    along = pts @ axis
    radius = float(np.max(np.linalg.norm(pts - np.outer(along, axis), axis=1))) + _PAD
    lo, hi = float(along.min()) - _PAD, float(along.max()) + _PAD
    local = pin.SE3(_rotation_z_to(axis), axis * (lo + hi) / 2)
    return coal.Cylinder(radius, hi - lo), model.jointPlacements[int(obj.parentJoint)] * local


def _add(
    out: pin.GeometryModel, model: pin.Model, name: str, joint: int, shape, placement: pin.SE3
) -> None:
    frame = model.getFrameId(model.names[joint], pin.FrameType.JOINT) if joint > 0 else 0
    out.addGeometryObject(pin.GeometryObject(name, joint, int(frame), placement, shape))


def bounding_geometry(
    model: pin.Model,
    collision_model: pin.GeometryModel,
    grid_shape: Sequence[int],
    max_mesh_cells: int = 1024,
    pieces: int = 2,
    revolve_ratio: float = 1.6,
) -> pin.GeometryModel:
    """A copy of ``collision_model`` whose deep layers are bounded by cylinders and boxes.

    See the module docstring for the construction and why it is conservative.

    Args:
        model: the Pinocchio model the geometry is attached to.
        collision_model: its collision geometry (Coal primitives and meshes).
        grid_shape: cells per grid axis (one per degree of freedom), as the atlas's ``CGrid``.
        max_mesh_cells: objects whose layer has at most this many sub-cells
            (the product of ``grid_shape`` over the axes moving them) are kept.
        pieces: boxes per bounded mesh (slabs across its longest axis), >= 1.
        revolve_ratio: an object on a revolute joint is replaced by its
            cylinder of revolution about the joint's axis when that cylinder's
            volume is at most this times the total volume of its boxes.

    Returns:
        A new ``GeometryModel`` (the input is not changed); the replaced objects
        keep their names with a suffix ``/revolved`` or ``/box0``, ``/box1``, ...

    Raises:
        InvalidInputError: ``grid_shape`` not of length ``model.nv``, or a bad option.
    """
    shape = tuple(int(n) for n in grid_shape)
    if len(shape) != model.nv or min(shape, default=1) < 1:
        raise InvalidInputError(
            f"grid_shape {tuple(grid_shape)} must give nv = {model.nv} positive cell counts",
            name="grid_shape",
            value=grid_shape,
        )
    if int(pieces) < 1 or not revolve_ratio >= 0.0 or int(max_mesh_cells) < 0:
        raise InvalidInputError(
            f"pieces={pieces} must be >= 1, revolve_ratio={revolve_ratio} and "
            f"max_mesh_cells={max_mesh_cells} >= 0",
            name="pieces",
            value=pieces,
        )
    out = pin.GeometryModel()
    for obj, axes in zip(
        collision_model.geometryObjects, geometry_axes(model, collision_model), strict=True
    ):
        joint = int(obj.parentJoint)
        if int(np.prod([shape[a] for a in axes], dtype=np.int64)) <= max_mesh_cells:
            _add(out, model, obj.name, joint, obj.geometry, obj.placement)
            continue
        boxes = _boxes(obj.geometry, int(pieces))
        axis = _revolute_axis(model, joint)
        if axis is not None:
            cylinder, placement = _revolved(model, obj, axis)
            box_volume = sum(float(np.prod(2.0 * b.halfSide)) for b, _ in boxes)
            cylinder_volume = np.pi * cylinder.radius**2 * 2.0 * cylinder.halfLength
            if cylinder_volume <= revolve_ratio * box_volume:
                _add(
                    out,
                    model,
                    f"{obj.name}/revolved",
                    int(model.parents[joint]),
                    cylinder,
                    placement,
                )
                continue
        for k, (box, local) in enumerate(boxes):
            _add(out, model, f"{obj.name}/box{k}", joint, box, obj.placement * local)
    return out
