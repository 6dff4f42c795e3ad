"""The arm's depth on each pixel at one configuration, by exact ray casting of its collision shapes.

For a configuration ``q`` Pinocchio places every collision object
(``forwardKinematics`` + ``updateGeometryPlacements``); each shape is then ray
cast exactly (:func:`cforce.geometry.raycast.ray_intervals`) along the rays of the
pixels inside the image box of its projected bounding box. Per pixel the arm's
near depth is the smallest entry depth over its shapes and its far depth the
largest exit depth (the paper's ``M_dm(q)``). Depths are the
camera-frame z, metres.

The bounding box is exact, not a heuristic: a shape lies inside the convex hull
of its local AABB's eight corners; when all corners are in front of the camera
the perspective image of that hull is the convex hull of the corners' images,
so every pixel ray that meets the shape passes through their 2-D bounding box.
A shape reaching behind the camera plane is cast over the whole image.
"""

from __future__ import annotations

import threading
from itertools import product

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from cforce.checks import configuration
from cforce.errors import InvalidInputError, ModelError
from cforce.geometry.batchcast import Keyed, cast_placements, merge_keyed
from cforce.geometry.mesh import is_mesh, mesh_triangles, rasterise_triangles
from cforce.geometry.raycast import ray_intervals

SUPPORTED_SHAPES = ("Sphere", "Capsule", "Cylinder", "Box", "BVHModel")
"""Coal shape types of the arm: primitives ray cast exactly, meshes (any ``BVHModel``)
rasterised conservatively (:mod:`cforce.geometry.mesh`)."""

_MIN_Z = 1e-6  # m: corners closer to the camera plane than this disable the box

_TRANSLATING = ("JointModelP", "JointModelFreeFlyer", "JointModelTranslation")

Hits = tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]
"""Sparse depth of an arm: covered pixels (flat, ascending), near and far depth (m)."""


def geometry_axes(model: pin.Model, collision_model: pin.GeometryModel) -> list[tuple[int, ...]]:
    """For each collision object, the grid axes (degrees of freedom) its placement depends on.

    The velocity indices (``idx_v``; the configuration indices when ``nq ==
    nv``) of every joint on the path from the universe to the object's parent
    joint (``model.supports``), ascending; ``()`` for a fixed object.
    """
    out = []
    for obj in collision_model.geometryObjects:
        joint = int(obj.parentJoint)
        axes: list[int] = []
        for j in model.supports[joint]:
            if j > 0:
                axes.extend(range(model.idx_vs[j], model.idx_vs[j] + model.nvs[j]))
        out.append(tuple(sorted(axes)))
    return out


class ArmDepth:
    """Exact near/far depth of an arm's collision shapes on a camera's pixels.

    Args:
        model: Pinocchio model of the arm.
        collision_model: its ``GeometryModel`` (Coal spheres, capsules, cylinders,
            boxes, triangle meshes).
        cam: a :class:`cforce.geometry.camera.PinholeCamera`.

    Raises:
        ModelError: a collision object has a shape type outside :data:`SUPPORTED_SHAPES`.
    """

    def __init__(self, model: pin.Model, collision_model: pin.GeometryModel, cam) -> None:
        self.model = model
        self.collision_model = collision_model
        self.cam = cam
        self.width = int(cam.width)
        self.height = int(cam.height)
        self._data = model.createData()
        self._gdata = pin.GeometryData(collision_model)
        self._lock = threading.Lock()
        self.names = [obj.name for obj in collision_model.geometryObjects]
        self.shapes = [obj.geometry for obj in collision_model.geometryObjects]
        bad = [
            f"{obj.name} ({type(obj.geometry).__name__})"
            for obj in collision_model.geometryObjects
            if type(obj.geometry).__name__ not in SUPPORTED_SHAPES[:-1]
            and not is_mesh(obj.geometry)
        ]
        if bad:
            raise ModelError(
                f"collision objects of unsupported shape type: {', '.join(bad)}; "
                f"supported: {', '.join(SUPPORTED_SHAPES)}",
                name=", ".join(bad),
            )
        self.axes = geometry_axes(model, collision_model)
        self._triangles = {
            i: mesh_triangles(shape) for i, shape in enumerate(self.shapes) if is_mesh(shape)
        }
        self._corners = []
        for shape in self.shapes:
            shape.computeLocalAABB()
            lo = np.asarray(shape.aabb_local.min_, dtype=float)
            hi = np.asarray(shape.aabb_local.max_, dtype=float)
            self._corners.append(np.array(list(product(*zip(lo, hi, strict=True)))))
        self._rays = np.ascontiguousarray(np.asarray(cam.rays(), dtype=float).reshape(-1, 3))
        self._camera_T_world = cam.camera_T_world
        self._K = (float(cam.fx), float(cam.fy), float(cam.cx), float(cam.cy))

    @property
    def n_pixels(self) -> int:
        """Number of pixels of the image."""
        return self.width * self.height

    def camera_placements(self, q: ArrayLike) -> list[pin.SE3]:
        """``camera_T_shape`` of every collision object at configuration ``q`` (rad)."""
        qq = configuration(self.model.nq, q)
        with self._lock:  # one Pinocchio Data, shared by the threads that share an atlas
            pin.forwardKinematics(self.model, self._data, qq)
            pin.updateGeometryPlacements(self.model, self._data, self.collision_model, self._gdata)
            return [self._camera_T_world * self._gdata.oMg[i] for i in range(len(self.shapes))]

    def box_pixels(self, index: int, camera_T_shape: pin.SE3) -> NDArray[np.int64]:
        """Flat indices of the pixels whose centres lie in the image box of shape ``index``."""
        pts = self._corners[index] @ camera_T_shape.rotation.T + camera_T_shape.translation
        z = pts[:, 2]
        if np.all(z <= 0.0):
            return np.zeros(0, dtype=np.int64)
        if np.any(z < _MIN_Z):
            return np.arange(self.n_pixels, dtype=np.int64)
        fx, fy, cx, cy = self._K
        u = fx * pts[:, 0] / z + cx
        v = fy * pts[:, 1] / z + cy
        c0 = max(int(np.ceil(u.min() - 1e-6)), 0)
        c1 = min(int(np.floor(u.max() + 1e-6)), self.width - 1)
        r0 = max(int(np.ceil(v.min() - 1e-6)), 0)
        r1 = min(int(np.floor(v.max() + 1e-6)), self.height - 1)
        if c1 < c0 or r1 < r0:
            return np.zeros(0, dtype=np.int64)
        return (np.arange(r0, r1 + 1)[:, None] * self.width + np.arange(c0, c1 + 1)).reshape(-1)

    def shape_hits(
        self, index: int, camera_T_shape: pin.SE3
    ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        """Pixels hit by shape ``index`` at ``camera_T_shape``: (pixel, near, far), depths in m.

        Pixels ascending; ``near`` clipped at 0 (a shape around the camera's
        centre); rays meeting the shape only behind the camera are dropped.
        A mesh covers the pixels its triangles touch, with depth bounds over
        each pixel (:func:`cforce.geometry.mesh.rasterise_triangles`).
        """
        if index in self._triangles:
            tri = self._posed_triangles(index, camera_T_shape)
            return rasterise_triangles(tri, self.width, self.height, self._K)
        pix = self.box_pixels(index, camera_T_shape)
        if pix.size == 0:
            empty = np.zeros(0)
            return pix, empty, empty
        near, far = ray_intervals(self.shapes[index], camera_T_shape, self._rays[pix])
        near = np.asarray(near, dtype=float)
        far = np.asarray(far, dtype=float)
        hit = np.isfinite(far) & (far >= near) & (far > 0.0)
        return pix[hit], np.maximum(near[hit], 0.0), far[hit]

    def hits(
        self, q: ArrayLike, objects: list[int] | None = None
    ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        """Sparse arm depth at ``q`` over ``objects`` (default all): unique ascending
        pixels with the min near and max far depth over the shapes, m.

        Primitives are cast with the same arithmetic as
        :func:`cforce.geometry.render.render_depth` (so that a rendered arm lies
        exactly within its own near and far depths).
        """
        chosen = list(range(len(self.shapes)) if objects is None else objects)
        placements = self.camera_placements(q)
        parts = [self.shape_hits(i, placements[i]) for i in chosen if i not in self._triangles]
        meshes = [self._posed_triangles(i, placements[i]) for i in chosen if i in self._triangles]
        if meshes:
            parts.append(
                rasterise_triangles(np.concatenate(meshes), self.width, self.height, self._K)
            )
        return merge_hits(parts)

    def hits_batch(self, qs: ArrayLike, objects: list[int] | None = None) -> list[Hits]:
        """:meth:`hits` at each configuration of ``qs`` (``(B, nq)``, rad), vectorised
        (:meth:`keyed_hits`; equal to :meth:`hits` up to round-off)."""
        configurations = np.asarray(qs, dtype=float).reshape(-1, self.model.nq)
        key, near, far = self.keyed_hits(configurations, objects)
        n = configurations.shape[0]
        bounds = np.searchsorted(key, np.arange(n + 1) * self.n_pixels)
        return [
            (key[lo:hi] - k * self.n_pixels, near[lo:hi], far[lo:hi])
            for k, (lo, hi) in enumerate(zip(bounds[:-1], bounds[1:], strict=True))
        ]

    def camera_placements_batch(
        self, qs: NDArray[np.float64], objects: list[int]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``camera_T_shape`` of ``objects`` at each configuration of ``qs`` (``(B, nq)``, rad):
        rotations ``(B, len(objects), 3, 3)`` and translations ``(B, len(objects), 3)``, m."""
        world = np.empty((len(qs), len(objects), 4, 4))
        with self._lock:
            for b, q in enumerate(qs):
                pin.forwardKinematics(self.model, self._data, configuration(self.model.nq, q))
                pin.updateGeometryPlacements(
                    self.model, self._data, self.collision_model, self._gdata
                )
                for k, i in enumerate(objects):
                    world[b, k] = self._gdata.oMg[i].homogeneous
        Rc = np.asarray(self._camera_T_world.rotation)
        pc = np.asarray(self._camera_T_world.translation)
        rotation = np.einsum("ij,bkjl->bkil", Rc, world[:, :, :3, :3])
        translation = world[:, :, :3, 3] @ Rc.T + pc
        return rotation, translation

    def keyed_hits(self, qs: ArrayLike, objects: list[int] | None = None) -> Keyed:
        """The arm over ``objects`` (default all) at every configuration of ``qs``
        (``(B, nq)``, rad), keyed ``configuration * n_pixels + pixel`` (ascending),
        with the min near and max far depth over the shapes, m.

        Each primitive is cast at all configurations in one vectorised pass
        (:func:`cforce.geometry.batchcast.cast_placements`); the meshes of all
        configurations are rasterised in one call.
        """
        chosen = list(range(len(self.shapes)) if objects is None else objects)
        configurations = np.asarray(qs, dtype=float).reshape(-1, self.model.nq)
        n = configurations.shape[0]
        rotation, translation = self.camera_placements_batch(configurations, chosen)
        parts: list[Keyed] = []
        posed, image = [], []
        for k, i in enumerate(chosen):
            if i in self._triangles:
                local = self._triangles[i].reshape(-1, 3)
                flat = np.einsum("tj,bij->bti", local, rotation[:, k]) + translation[:, k, None]
                posed.append(flat.reshape(-1, 3, 3))
                image.append(np.repeat(np.arange(n, dtype=np.int64), self._triangles[i].shape[0]))
                continue
            box, pix, near, far = cast_placements(
                self.shapes[i],
                rotation[:, k],
                translation[:, k],
                self._corners[i],
                self._rays,
                self._K,
                self.width,
                self.height,
            )
            parts.append((box * self.n_pixels + pix, near, far))
        if posed:
            parts.append(
                rasterise_triangles(
                    np.concatenate(posed),
                    self.width,
                    self.height,
                    self._K,
                    np.concatenate(image),
                    n,
                )
            )
        return merge_keyed(parts)

    def _posed_triangles(self, index: int, camera_T_shape: pin.SE3) -> NDArray[np.float64]:
        """The triangles of mesh ``index`` in the camera frame, ``(T, 3, 3)``, m."""
        local = self._triangles[index]
        R = np.asarray(camera_T_shape.rotation)
        flat = local.reshape(-1, 3) @ R.T + np.asarray(camera_T_shape.translation)
        return flat.reshape(local.shape)

    def triangle_count(self, index: int) -> int:
        """Number of triangles of collision object ``index`` (0 for a primitive)."""
        return int(self._triangles[index].shape[0]) if index in self._triangles else 0

    def intervals(self, q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Dense ``(near, far)`` depth images of the whole arm at ``q``, shape ``(H, W)``, m.

        ``near`` is ``+inf`` and ``far`` is ``-inf`` on pixels the arm does not cover.
        """
        pix, near, far = self.hits(q)
        near_img = np.full(self.n_pixels, np.inf)
        far_img = np.full(self.n_pixels, -np.inf)
        near_img[pix] = near
        far_img[pix] = far
        shape = (self.height, self.width)
        return near_img.reshape(shape), far_img.reshape(shape)


def merge_hits(
    parts: list[tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]],
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Union of sparse (pixel, near, far) hits: per pixel the min near and the max far."""
    parts = [p for p in parts if p[0].size]
    if not parts:
        return np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0)
    if len(parts) == 1:
        return parts[0]
    pix = np.concatenate([p[0] for p in parts])
    near = np.concatenate([p[1] for p in parts])
    far = np.concatenate([p[2] for p in parts])
    upix, inverse = np.unique(pix, return_inverse=True)
    out_near = np.full(upix.size, np.inf)
    out_far = np.full(upix.size, -np.inf)
    np.minimum.at(out_near, inverse, near)
    np.maximum.at(out_far, inverse, far)
    return upix, out_near, out_far


def arm_depth_bound(model: pin.Model, collision_model: pin.GeometryModel, cam) -> float:
    """An upper bound (m) on the camera depth of any point of the arm, in any configuration.

    ``cam`` is a :class:`cforce.geometry.camera.PinholeCamera` (its centre is used).

    Every point lies within ``sum |joint offsets| + max (|geometry offset| +
    geometry radius)`` of the world origin (rotations keep lengths; a
    prismatic joint adds its largest travel), hence within that plus
    ``|camera centre|`` of the camera centre.
    """
    reach = 0.0
    for j in range(1, model.njoints):
        reach += float(np.linalg.norm(model.jointPlacements[j].translation))
        joint = model.joints[j]
        if joint.shortname().startswith(_TRANSLATING):
            i, n = joint.idx_q, joint.nq
            lim = np.abs(
                np.r_[model.lowerPositionLimit[i : i + n], model.upperPositionLimit[i : i + n]]
            )
            if not np.all(np.isfinite(lim)):
                raise InvalidInputError(
                    f"joint {model.names[j]} translates without finite limits: "
                    "pass far= explicitly",
                    name=model.names[j],
                )
            reach += float(np.max(lim)) * np.sqrt(n)
    extent = 0.0
    for g in collision_model.geometryObjects:
        g.geometry.computeLocalAABB()
        r = float(g.geometry.aabb_radius) + float(np.linalg.norm(g.geometry.aabb_center))
        extent = max(extent, float(np.linalg.norm(g.placement.translation)) + r)
    return float(np.linalg.norm(cam.center)) + reach + extent
