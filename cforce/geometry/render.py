"""Synthetic depth images: exact ray casting of Coal primitives (the obstacle depth map ``O_dm``).

The paper obtains ``O_dm`` from a depth sensor (Section II-A: "using ... PMD
cameras ... the object depth map (O_dm) can be obtained in real time"). Here
it is rendered exactly: on every pixel, the nearest entry depth over all
primitives of :func:`cforce.geometry.raycast.ray_intervals`.

Conventions: the value is the camera-frame z in metres; ``np.inf``
means nothing is seen on the pixel (free). A pixel whose ray starts inside an
obstacle (the camera centre is inside it) gets depth ``0``, which the
C-obstacle reads as "no valid return" (unknown), like ``NaN`` from a sensor.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Protocol, runtime_checkable

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from cforce.errors import InvalidInputError
from cforce.geometry.camera import PinholeCamera
from cforce.geometry.raycast import ray_intervals

Primitive = tuple[coal.ShapeBase, pin.SE3]
"""A Coal shape with its placement in the world frame (``world_T_shape``)."""


@runtime_checkable
class Obstacle(Protocol):
    """Anything that can list its Coal primitives at a time ``t`` (s).

    ``primitives(t)`` returns ``(shape, world_T_shape)`` pairs; the shapes
    must stay alive (and should be reused) across calls. :class:`HumanArm`
    is one.
    """

    def primitives(self, t: float = 0.0) -> list[Primitive]: ...


ObstacleLike = Primitive | Obstacle


def as_primitives(obstacles: Iterable[ObstacleLike], t: float = 0.0) -> list[Primitive]:
    """Flatten ``obstacles`` (pairs and :class:`Obstacle` objects) into ``(shape, SE3)`` pairs.

    Raises :class:`InvalidInputError` naming the position of a bad entry.
    """
    if isinstance(obstacles, tuple) and len(obstacles) == 2 and isinstance(obstacles[1], pin.SE3):
        raise InvalidInputError(
            "obstacles must be a sequence of (shape, SE3) pairs or obstacle objects; "
            "wrap a single pair in a list"
        )
    out: list[Primitive] = []
    for k, item in enumerate(obstacles):
        if hasattr(item, "primitives"):
            pairs = list(item.primitives(t))
            label = f"obstacles[{k}] ({type(item).__name__}).primitives({t})"
        else:
            pairs = [item]
            label = f"obstacles[{k}]"
        for j, pair in enumerate(pairs):
            if not (isinstance(pair, tuple | list) and len(pair) == 2):
                raise InvalidInputError(
                    f"{label}[{j}] must be a (coal shape, pinocchio.SE3) pair, got {pair!r}"
                )
            shape, placement = pair
            if not isinstance(shape, coal.ShapeBase):
                raise InvalidInputError(
                    f"{label}[{j}]: shape must be a Coal shape, got {type(shape).__name__}"
                )
            if not isinstance(placement, pin.SE3):
                raise InvalidInputError(
                    f"{label}[{j}]: placement must be a pinocchio.SE3, got "
                    f"{type(placement).__name__}"
                )
            out.append((shape, placement))
    return out


def local_half_extents(shape: coal.ShapeBase) -> NDArray[np.float64]:
    """Half extents (m) of the shape's bounding box in its own frame."""
    if isinstance(shape, coal.Sphere):
        return np.full(3, float(shape.radius))
    if isinstance(shape, coal.Capsule):
        r = float(shape.radius)
        return np.array([r, r, float(shape.halfLength) + r])
    if isinstance(shape, coal.Cylinder):
        r = float(shape.radius)
        return np.array([r, r, float(shape.halfLength)])
    if isinstance(shape, coal.Box):
        return np.asarray(shape.halfSide, dtype=float).copy()
    # Let ray_intervals name the unsupported type.
    ray_intervals(shape, pin.SE3.Identity(), np.zeros((0, 3)))
    raise AssertionError("unreachable")  # pragma: no cover


def pixel_window(
    cam: PinholeCamera, shape: coal.ShapeBase, camera_T_shape: pin.SE3
) -> tuple[slice, slice] | None:
    """Rows and columns of the pixels whose rays can meet the shape, or ``None``.

    The shape lies inside its local bounding box; when the box is wholly in
    front of the camera its image is the convex hull of the images of its 8
    corners (a perspective projection maps segments in front of the camera to
    segments), so the corners' pixel bounding box, widened to whole pixels,
    contains every pixel centre whose ray meets the shape. A box reaching
    behind the camera plane gets the whole image; a box wholly behind it, none.
    """
    e = local_half_extents(shape)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * e
    pc = corners @ np.asarray(camera_T_shape.rotation).T + np.asarray(camera_T_shape.translation)
    z = pc[:, 2]
    if np.all(z <= 0.0):
        return None
    if np.any(z <= 0.0):
        return slice(0, cam.height), slice(0, cam.width)
    u = cam.fx * pc[:, 0] / z + cam.cx
    v = cam.fy * pc[:, 1] / z + cam.cy
    u0, u1 = max(int(np.floor(u.min())), 0), min(int(np.ceil(u.max())) + 1, cam.width)
    v0, v1 = max(int(np.floor(v.min())), 0), min(int(np.ceil(v.max())) + 1, cam.height)
    if u0 >= u1 or v0 >= v1:
        return None
    return slice(v0, v1), slice(u0, u1)


def in_view(cam: PinholeCamera, shape: coal.ShapeBase, world_T_shape: pin.SE3) -> bool:
    """Whether the whole primitive lies inside the camera's field of view.

    Conservative: true when the image of the shape's local bounding box (the
    hull of its 8 projected corners) lies in front of the camera and inside
    the image area ``[-0.5, W - 0.5] x [-0.5, H - 0.5]`` (pixels). An obstacle
    reaching out of the view is only partly seen, so its depth-map C-obstacle
    covers only the seen part, while :func:`cforce.exact_c_obstacle` uses the
    whole obstacle.
    """
    e = local_half_extents(shape)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * e
    pw = corners @ np.asarray(world_T_shape.rotation).T + np.asarray(world_T_shape.translation)
    uv, z = cam.project(pw)
    if np.any(z <= 0.0):
        return False
    return bool(
        np.all(uv[:, 0] >= -0.5)
        and np.all(uv[:, 0] <= cam.width - 0.5)
        and np.all(uv[:, 1] >= -0.5)
        and np.all(uv[:, 1] <= cam.height - 0.5)
    )


def render_depth(
    cam: PinholeCamera, obstacles: Sequence[ObstacleLike], t: float = 0.0
) -> NDArray[np.float64]:
    """Render the obstacle depth map ``O_dm`` seen by ``cam`` at time ``t`` (s).

    Args:
        cam: the camera.
        obstacles: ``(coal_shape, world_T_shape)`` pairs and/or :class:`Obstacle`
            objects (such as :class:`cforce.HumanArm`); shapes as accepted by
            :func:`cforce.geometry.raycast.ray_intervals` (sphere, capsule, cylinder, box).
        t: time (s) at which moving obstacles are posed.

    Returns:
        ``(H, W)`` float64 depth image: on each pixel the smallest camera z (m)
        at which its ray enters an obstacle, ``np.inf`` where no obstacle is
        seen, ``0`` where the camera centre lies inside one. Only the pixels of
        each primitive's projected bounding box (:func:`pixel_window`) are cast.
    """
    if not isinstance(cam, PinholeCamera):
        raise InvalidInputError(f"cam must be a PinholeCamera, got {type(cam).__name__}")
    depth = np.full(cam.shape, np.inf)
    rays = cam.rays()
    camera_T_world = cam.camera_T_world
    for shape, placement in as_primitives(obstacles, t):
        camera_T_shape = camera_T_world * placement
        window = pixel_window(cam, shape, camera_T_shape)
        if window is None:
            continue
        sub = rays[window]
        near, _ = ray_intervals(shape, camera_T_shape, sub.reshape(-1, 3))
        view = depth[window]
        np.minimum(view, near.reshape(sub.shape[:2]), out=view)
    return depth


__all__ = [
    "Obstacle",
    "ObstacleLike",
    "Primitive",
    "as_primitives",
    "in_view",
    "local_half_extents",
    "pixel_window",
    "render_depth",
]
