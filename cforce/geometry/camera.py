"""The pinhole depth camera that sees the workspace (paper, Section II-A).

Conventions: OpenCV camera axes, x right, y down, z forward;
``pose`` is ``world_T_camera`` (the camera frame expressed in the world
frame, a :class:`pinocchio.SE3`); depth is the camera-frame z coordinate in
metres, not the range along the ray. Pixel ``(u, v)`` is (column, row) and
its centre sits at integer coordinates, so the ray of pixel ``(u, v)`` has
direction ``((u - cx) / fx, (v - cy) / fy, 1)`` in the camera frame.

"On the camera frame, the z-coordinate of a point represents its depth. Using
the intrinsic camera parameters the points can be projected in the IP" (paper,
Section II-A): :meth:`PinholeCamera.project` is that projection.
"""

from __future__ import annotations

import math
import struct
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from cforce.checks import at_most
from cforce.errors import InvalidInputError, ModelError

MAX_PIXELS = 4096 * 4096
"""Most pixels of a camera image: 16.8 megapixels, many times any depth camera's (about
one megapixel); a larger image is refused before a ray or a depth map is allocated."""

_INTRINSIC_KEYS = ("width", "height", "fx", "fy", "cx", "cy")
_POSE_KEYS = ("position", "look_at", "up", "rotation")


@dataclass(frozen=True, eq=False)
class PinholeCamera:
    """A pinhole camera with its intrinsics and its pose in the world.

    Args:
        width: image width in pixels (columns, ``u``), positive.
        height: image height in pixels (rows, ``v``), positive; ``width * height``
            at most :data:`MAX_PIXELS`.
        fx, fy: focal lengths in pixels, positive and finite.
        cx, cy: principal point in pixels (finite; any value, usually near
            the image centre ``(width - 1) / 2``, ``(height - 1) / 2``).
        pose: ``world_T_camera``, the camera frame in the world frame
            (OpenCV axes: x right, y down, z forward). Copied on construction.

    Two cameras are equal when :meth:`key` is equal (all parameters bit for bit).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    pose: pin.SE3 = field(default_factory=pin.SE3.Identity)

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not float(value).is_integer() or int(value) < 1:
                raise InvalidInputError(
                    f"camera {name} must be a positive integer, got {value!r}",
                    name=name,
                    value=value,
                )
            object.__setattr__(self, name, int(value))
        at_most(
            "camera width * height",
            self.width * self.height,
            MAX_PIXELS,
            f"{self.width} x {self.height} pixels; see cforce.geometry.camera.MAX_PIXELS",
        )
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            try:
                if isinstance(value, bool):
                    raise TypeError("a bool is not a number")
                f = float(value)
            except (TypeError, ValueError) as exc:
                raise InvalidInputError(
                    f"camera {name} must be a number, got {value!r}", name=name, value=value
                ) from exc
            if not math.isfinite(f):
                raise InvalidInputError(
                    f"camera {name} must be finite, got {value!r}", name=name, value=value
                )
            if name in ("fx", "fy") and f <= 0.0:
                raise InvalidInputError(
                    f"camera focal length {name} must be positive, got {f}", name=name, value=f
                )
            object.__setattr__(self, name, f)
        object.__setattr__(self, "pose", _check_pose(self.pose, "camera pose"))

    # ------------------------------------------------------------------ identity
    def key(self) -> bytes:
        """Stable bytes of every parameter (for cache keys): sizes, intrinsics, pose."""
        head = struct.pack("<2q4d", self.width, self.height, self.fx, self.fy, self.cx, self.cy)
        pose = np.ascontiguousarray(self.pose.homogeneous, dtype="<f8").tobytes()
        return b"PinholeCamera/1:" + head + pose

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, PinholeCamera):
            return NotImplemented
        return self.key() == other.key()

    def __hash__(self) -> int:
        return hash(self.key())

    def __repr__(self) -> str:
        t = np.round(self.pose.translation, 6).tolist()
        return (
            f"PinholeCamera(width={self.width}, height={self.height}, fx={self.fx}, fy={self.fy}, "
            f"cx={self.cx}, cy={self.cy}, position={t})"
        )

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        """Image shape ``(height, width)``, as numpy arrays of depth images have it."""
        return (self.height, self.width)

    @property
    def camera_T_world(self) -> pin.SE3:
        """The inverse of :attr:`pose`: maps world coordinates into the camera frame."""
        return self.pose.inverse()

    @property
    def center(self) -> NDArray[np.float64]:
        """The optical centre in world coordinates (m)."""
        return np.array(self.pose.translation, dtype=float)

    @cached_property
    def _rays(self) -> NDArray[np.float64]:
        u = (np.arange(self.width, dtype=float) - self.cx) / self.fx
        v = (np.arange(self.height, dtype=float) - self.cy) / self.fy
        out = np.empty((self.height, self.width, 3))
        out[..., 0] = u[None, :]
        out[..., 1] = v[:, None]
        out[..., 2] = 1.0
        out.setflags(write=False)
        return out

    def rays(self) -> NDArray[np.float64]:
        """Pixel ray directions in the camera frame, shape ``(H, W, 3)``, read-only.

        Entry ``[v, u]`` is ``((u - cx) / fx, (v - cy) / fy, 1)``: z is 1, so a
        ray parameter ``t`` equals the depth (camera z, m) of the point ``t d``.
        """
        return self._rays

    def to_camera(self, points_world: ArrayLike) -> NDArray[np.float64]:
        """World points ``(N, 3)`` (m) expressed in the camera frame, ``(N, 3)``."""
        p = _points(points_world)
        R = self.pose.rotation
        return (p - self.pose.translation) @ R  # R^T (p - t), row by row

    def project(self, points_world: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Project world points onto the image plane.

        Args:
            points_world: points in the world frame, shape ``(N, 3)`` (or ``(3,)``), m.

        Returns:
            ``(uv, depth)``: pixel coordinates ``(N, 2)`` as (column, row), and
            depth ``(N,)`` = camera-frame z (m). Points with ``depth <= 0`` (at
            or behind the camera plane) have no image: their ``uv`` is NaN.
            ``uv`` may fall outside the image; compare with ``width``/``height``.
        """
        pc = self.to_camera(points_world)
        z = pc[:, 2]
        uv = np.full((pc.shape[0], 2), np.nan)
        front = z > 0.0
        uv[front, 0] = self.fx * pc[front, 0] / z[front] + self.cx
        uv[front, 1] = self.fy * pc[front, 1] / z[front] + self.cy
        return uv, z.copy()

    def pixel_footprint(self, depth: ArrayLike) -> NDArray[np.float64] | float:
        """Lateral size (m) of one pixel at the given depth (m): ``depth / min(fx, fy)``."""
        d = np.asarray(depth, dtype=float)
        out = d / min(self.fx, self.fy)
        return float(out) if out.ndim == 0 else out

    # ------------------------------------------------------------------ construction
    @classmethod
    def look_at(
        cls,
        position: ArrayLike,
        target: ArrayLike,
        up: ArrayLike = (0.0, 0.0, 1.0),
        *,
        width: int,
        height: int,
        fx: float,
        fy: float,
        cx: float,
        cy: float,
    ) -> PinholeCamera:
        """A camera at ``position`` (m, world) whose optical axis points at ``target``.

        The image's "up" (minus the camera y axis) is the world direction ``up``
        projected onto the image plane; ``up`` must not be parallel to the view
        direction.
        """
        return cls(width, height, fx, fy, cx, cy, pose=look_at_pose(position, target, up))

    @classmethod
    def from_table(cls, table: Mapping[str, Any], *, source: str = "camera table") -> PinholeCamera:
        """A camera from a ``[camera]`` table of a scene TOML (already parsed).

        Keys: ``width``, ``height``, ``fx``, ``fy``, ``cx``, ``cy`` (required) and
        the pose, as ``position = [x, y, z]`` (m, world) together with either
        ``look_at = [x, y, z]`` (and optionally ``up``, default ``[0, 0, 1]``)
        or ``rotation`` (3 x 3 rows of ``world_R_camera``, whose columns are
        the camera axes in the world). Unknown keys are refused.

        Raises :class:`ModelError` naming ``source`` and the bad key.
        """
        if not isinstance(table, Mapping):
            raise ModelError(f"{source}: [camera] must be a table, got {type(table).__name__}")
        unknown = sorted(set(table) - set(_INTRINSIC_KEYS) - set(_POSE_KEYS))
        if unknown:
            raise ModelError(
                f"{source}: unknown camera key(s) {unknown}; accepted: "
                f"{list(_INTRINSIC_KEYS + _POSE_KEYS)}"
            )
        missing = [k for k in (*_INTRINSIC_KEYS, "position") if k not in table]
        if missing:
            raise ModelError(f"{source}: camera key(s) {missing} missing")
        try:
            position = _vector(table["position"], "position")
            if "rotation" in table:
                if "look_at" in table or "up" in table:
                    raise InvalidInputError(
                        "give either 'rotation' or 'look_at' (+ 'up'), not both"
                    )
                R = np.asarray(table["rotation"], dtype=float)
                if R.shape != (3, 3):
                    raise InvalidInputError(f"'rotation' must be 3 x 3, got shape {R.shape}")
                pose = pin.SE3(R, position)
            elif "look_at" in table:
                up = table.get("up", (0.0, 0.0, 1.0))
                pose = look_at_pose(
                    position, _vector(table["look_at"], "look_at"), _vector(up, "up")
                )
            else:
                raise InvalidInputError("the pose needs 'look_at' (+ optional 'up') or 'rotation'")
            return cls(*(table[k] for k in _INTRINSIC_KEYS), pose=pose)
        except (InvalidInputError, TypeError, ValueError) as exc:
            raise ModelError(f"{source}: bad [camera] table: {exc}") from exc

    @classmethod
    def from_toml(cls, path: str | Path, *, table: str = "camera") -> PinholeCamera:
        """A camera from the ``[camera]`` table (or another named table) of a TOML file."""
        path = Path(path)
        try:
            with path.open("rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError as exc:
            raise ModelError(f"camera file {path} not found", path=path) from exc
        except tomllib.TOMLDecodeError as exc:
            raise ModelError(f"{path}: malformed TOML: {exc}", path=path) from exc
        if table not in data:
            raise ModelError(
                f"{path}: no [{table}] table; tables present: {sorted(data)}", name=table, path=path
            )
        return cls.from_table(data[table], source=f"{path} [{table}]")


def look_at_pose(
    position: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)
) -> pin.SE3:
    """``world_T_camera`` of an OpenCV camera at ``position`` looking at ``target`` (m)."""
    c = _vector(position, "position")
    z = _vector(target, "target") - c
    n = np.linalg.norm(z)
    if n == 0.0:
        raise InvalidInputError(f"look-at target equals the camera position {c.tolist()}")
    z /= n
    upv = _vector(up, "up")
    down = -(upv - (upv @ z) * z)
    nd = np.linalg.norm(down)
    if nd < 1e-9 * max(np.linalg.norm(upv), 1e-300):
        raise InvalidInputError(
            f"'up' {upv.tolist()} is parallel to the view direction {z.tolist()}"
        )
    y = down / nd
    x = np.cross(y, z)
    return pin.SE3(np.column_stack([x, y, z]), c)


def _check_pose(pose: object, what: str) -> pin.SE3:
    if not isinstance(pose, pin.SE3):
        raise InvalidInputError(f"{what} must be a pinocchio.SE3, got {type(pose).__name__}")
    R = np.asarray(pose.rotation)
    t = np.asarray(pose.translation)
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):
        raise InvalidInputError(f"{what} must be finite")
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
        raise InvalidInputError(f"{what} rotation is not a proper rotation matrix: {R.tolist()}")
    return pin.SE3(R.copy(), t.copy())


def _vector(value: object, name: str) -> NDArray[np.float64]:
    v = np.asarray(value, dtype=float).reshape(-1) if not isinstance(value, str) else None
    if v is None or v.size != 3 or not np.all(np.isfinite(v)):
        raise InvalidInputError(
            f"'{name}' must be three finite numbers, got {value!r}", name=name, value=value
        )
    return v


def _points(points: ArrayLike) -> NDArray[np.float64]:
    p = np.asarray(points, dtype=float)
    if p.ndim == 1 and p.size == 3:
        p = p.reshape(1, 3)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InvalidInputError(f"points must have shape (N, 3), got {p.shape}")
    return p


__all__ = ["PinholeCamera", "look_at_pose"]
