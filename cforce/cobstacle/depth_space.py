"""Depth-space clearance of the whole arm and its repulsive joint torques.

After Flacco, Kroger, De Luca and Khatib, "A depth space approach to
human-robot collision avoidance" (ICRA 2012), the method for many-joint arms
that followed the C-obstacle of this paper: instead of a grid over the joints,
the distance between a few *control points* on the arm and the obstacle points
of the depth image is computed in the image itself.

Depth-space distance. A control point ``P`` (camera frame, depth ``z_P``) and
an observed pixel with depth ``d`` give the obstacle point on that pixel's ray
at depth ``max(d, z_P)``: an obstacle point in front of ``P`` (``d < z_P``)
hides the space behind it, which may be occupied, so the paper takes the
worst case, the hidden point at the depth of ``P`` itself (the occluded
"shadow"); a point behind ``P`` counts as seen. Pixels with no valid return
(NaN, 0) are an obstacle at the camera (every hidden point is candidate), as in
:mod:`cforce.cobstacle.depth_map`; ``inf`` is free. The clearance of ``P`` is
the smallest distance to these points within the *region of surveillance*
``rho`` (m); beyond it, nothing is reported (``inf``).

Search window. Every candidate point has a depth ``z' >= z_P``; one within
``rho`` of ``P`` has ``z' <= z_P + rho`` and lateral coordinates within
``rho`` of ``P``'s, so its pixel lies in the image of that box, whose bounds
are attained at its corners: only those pixels are searched (the paper
projects the cube of side ``2 rho`` around ``P``; this box is its half behind
``P``'s depth and exact). A point behind the camera plane searches the whole image.
The window is first narrowed to the distance of the nearest candidate among
the 3 x 3 pixels around ``P``'s image (a nearer point must lie within that
distance too), so that a point close to a surface searches a few pixels only.

Every candidate point lies in the obstacles' shadow volume (the obstacle and
the space it hides), so the clearance is never smaller than the exact distance
from ``P`` to the shadows (:func:`cforce.cobstacle.exact.shadow_volume`).

Repulsion (paper, Sec. IV): the repulsive vector of ``P`` points from its
nearest obstacle point to it with magnitude ``F_max / (1 + exp((2 d / rho - 1)
alpha))`` (N; ``d`` the clearance, m), and the joint torques are
``sum_P J_P^T f_P`` with ``J_P`` the linear Jacobian of ``P`` (N m per joint).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from cforce.checks import configuration
from cforce.cobstacle.depth_map import INVALID_POLICIES
from cforce.errors import InvalidInputError, ModelError
from cforce.geometry.camera import PinholeCamera


@dataclass(frozen=True)
class ControlPoint:
    """A point fixed on the arm: joint index ``joint`` and ``offset`` in that joint's frame (m)."""

    joint: int
    offset: tuple[float, float, float]


def control_points_along(
    model: pin.Model, n: int, tip: ArrayLike = (0.0, 0.0, 0.0)
) -> list[ControlPoint]:
    """``n`` control points spaced evenly along the chain of joint origins to the last joint.

    The chain runs from the first moving joint's origin through every joint
    origin to the last joint's origin plus ``tip`` (m, in its frame), at the
    neutral configuration; each point is fixed to the joint whose segment holds it.

    Raises:
        InvalidInputError: ``n < 1``.
        ModelError: the chain has no length (a single joint and a zero tip).
    """
    if int(n) < 1:
        raise InvalidInputError(f"n must be at least 1, got {n!r}", name="n", value=n)
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    last = model.njoints - 1
    chain = list(model.supports[last])[1:]
    origins = [np.asarray(data.oMi[j].translation) for j in chain]
    origins.append(np.asarray(data.oMi[last].act(np.asarray(tip, dtype=float))))
    lengths = np.array(
        [np.linalg.norm(b - a) for a, b in zip(origins[:-1], origins[1:], strict=True)]
    )
    total = float(lengths.sum())
    if total <= 0.0:
        raise ModelError(
            "the arm's chain of joint origins has no length: give a tip", name=model.name
        )
    cumulative = np.concatenate([[0.0], np.cumsum(lengths)])
    points = []
    for s in (np.arange(int(n)) + 1.0) * total / int(n):
        k = min(int(np.searchsorted(cumulative, s, side="left")) - 1, len(lengths) - 1)
        k = max(k, 0)
        while lengths[k] == 0.0 and k > 0:
            k -= 1
        frac = (s - cumulative[k]) / lengths[k] if lengths[k] > 0 else 0.0
        world = origins[k] + frac * (origins[k + 1] - origins[k])
        local = data.oMi[chain[k]].actInv(world)
        points.append(ControlPoint(int(chain[k]), tuple(float(x) for x in local)))
    return points


@dataclass(frozen=True)
class Clearance:
    """Depth-space distances of the control points to the observed obstacle points.

    Attributes:
        distance: ``(N,)`` clearance of each point (m); ``inf`` when nothing lies within ``rho``.
        points: ``(N, 3)`` the control points, world frame (m).
        nearest: ``(N, 3)`` their nearest obstacle points, world frame (m; NaN where none).
        rho: the region of surveillance (m).
    """

    distance: NDArray[np.float64]
    points: NDArray[np.float64]
    nearest: NDArray[np.float64]
    rho: float

    @property
    def minimum(self) -> float:
        """The arm's clearance: the smallest over its control points (m)."""
        return float(self.distance.min()) if self.distance.size else float("inf")

    def directions(self) -> NDArray[np.float64]:
        """``(N, 3)`` unit vectors from each nearest obstacle point to its point (0 where none)."""
        delta = self.points - self.nearest
        norm = np.linalg.norm(delta, axis=1, keepdims=True)
        ok = np.isfinite(self.distance)[:, None] & (norm > 0.0)
        return np.where(ok, delta / np.where(norm > 0.0, norm, 1.0), 0.0)


class ObservedPoints:
    """One depth frame prepared for the search: its obstacle pixels row by row.

    Args:
        cam: the camera of the frame.
        depth: ``(H, W)`` depth image (m, camera z).
        invalid: ``"occupied"`` (NaN and 0 are an obstacle at the camera) or ``"free"``.
    """

    def __init__(self, cam: PinholeCamera, depth: ArrayLike, invalid: str = "occupied") -> None:
        if invalid not in INVALID_POLICIES:
            raise InvalidInputError(f"invalid must be one of {INVALID_POLICIES}, got {invalid!r}")
        d = np.asarray(depth, dtype=float)
        if d.shape != cam.shape:
            raise InvalidInputError(f"depth image has shape {d.shape}, the camera's is {cam.shape}")
        flat = d.reshape(-1)
        if np.any(flat < 0):
            raise InvalidInputError("depth image holds negative depths", name="depth")
        unknown = np.isnan(flat) | (flat == 0.0)
        flat = np.where(unknown, 0.0 if invalid == "occupied" else np.inf, flat)
        index = np.flatnonzero(np.isfinite(flat))
        self.cam = cam
        self.depth = flat[index]
        self.column = (index % cam.width).astype(np.int64)
        self.x = (self.column - cam.cx) / cam.fx
        self.y = (index // cam.width - cam.cy) / cam.fy
        self.index = index
        self._image = flat  # the whole frame, for the first look around each point

    def _bound(self, p: NDArray[np.float64], rho: float) -> NDArray[np.float64]:
        """Per camera-frame point, ``min(rho, distance to the candidates of the 3 x 3
        pixels around its image)`` (m); ``rho`` for points at or behind the camera plane."""
        cam = self.cam
        front = p[:, 2] > 0.0
        z = np.where(front, p[:, 2], 1.0)
        col = np.rint(cam.fx * p[:, 0] / z + cam.cx)[:, None] + np.array([-1, 0, 1] * 3)
        row = np.rint(cam.fy * p[:, 1] / z + cam.cy)[:, None] + np.repeat([-1, 0, 1], 3)
        inside = (col >= 0) & (col < cam.width) & (row >= 0) & (row < cam.height) & front[:, None]
        index = np.where(inside, row * cam.width + col, 0).astype(np.int64)
        depth = np.where(inside, self._image[index], np.inf)
        depth = np.maximum(depth, p[:, 2:3])
        x = (col - cam.cx) / cam.fx * depth
        y = (row - cam.cy) / cam.fy * depth
        with np.errstate(invalid="ignore"):
            d2 = (x - p[:, :1]) ** 2 + (y - p[:, 1:2]) ** 2 + (depth - p[:, 2:3]) ** 2
        d2 = np.where(np.isfinite(depth), d2, np.inf)
        return np.minimum(np.sqrt(d2.min(axis=1)), rho)

    def search(
        self, points: NDArray[np.float64], rho: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Clearance (m, ``(N,)``) of camera-frame ``points`` ``(N, 3)`` and their nearest
        obstacle points (camera frame, ``(N, 3)``); ``inf`` and NaN where none is within ``rho``.

        A first look at the 3 x 3 pixels around each point's image bounds its
        clearance (the nearest of those candidates, at most ``rho``), and only
        the window of that bound is searched: every nearer point lies in it.
        The obstacle pixels of every point's window are gathered in one pass
        (a window's row is a contiguous run of the row-major pixel list) and
        reduced per point.
        """
        cam = self.cam
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        n = p.shape[0]
        reach = self._bound(p, rho)
        lo_c, hi_c = _windows(p[:, 0], p[:, 2], reach, cam.fx, cam.cx, cam.width)
        lo_r, hi_r = _windows(p[:, 1], p[:, 2], reach, cam.fy, cam.cy, cam.height)
        # One (point, row) pair per window row; within a row the obstacle pixels
        # are sorted by column, so the window's are one contiguous run.
        rows = np.maximum(hi_r - lo_r + 1, 0) * (hi_c >= lo_c)
        pair_point = np.repeat(np.arange(n), rows)
        pair_row = np.arange(pair_point.size) - np.repeat(np.cumsum(rows) - rows, rows)
        pair_row += lo_r[pair_point]
        start = np.searchsorted(self.index, pair_row * cam.width + lo_c[pair_point])
        stop = np.searchsorted(self.index, pair_row * cam.width + hi_c[pair_point] + 1)
        count = stop - start
        owner = np.repeat(pair_point, count)
        entry = np.arange(owner.size) - np.repeat(np.cumsum(count) - count, count)
        entry += np.repeat(start, count)
        q = p[owner]
        depth = np.maximum(self.depth[entry], q[:, 2])
        x = self.x[entry] * depth
        y = self.y[entry] * depth
        d2 = (x - q[:, 0]) ** 2 + (y - q[:, 1]) ** 2 + (depth - q[:, 2]) ** 2
        distance = np.full(n, np.inf)
        nearest = np.full((n, 3), np.nan)
        if d2.size == 0:
            return distance, nearest
        # ``owner`` ascends: one contiguous segment per point; its first smallest entry wins.
        seg = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
        smallest = np.minimum.reduceat(d2, seg)
        hit = np.flatnonzero(d2 == np.repeat(smallest, np.diff(np.r_[seg, d2.size])))
        first = hit[np.r_[True, owner[hit][1:] != owner[hit][:-1]]]
        close = d2[first] <= rho * rho
        first = first[close]
        distance[owner[first]] = np.sqrt(d2[first])
        nearest[owner[first]] = np.column_stack([x[first], y[first], depth[first]])
        return distance, nearest


def _windows(
    coord: NDArray[np.float64],
    z: NDArray[np.float64],
    rho: NDArray[np.float64],
    f: float,
    c: float,
    size: int,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Pixel ranges (inclusive) of the images of ``[coord -+ rho] x [z, z + rho]`` along one
    axis; the whole axis for a point at or behind the camera plane (``z <= 0``)."""
    front = z > 0.0
    zz = np.where(front, z, 1.0)
    ratios = np.stack(
        [(coord + s * rho) / depth for s in (-1.0, 1.0) for depth in (zz, zz + rho)], axis=1
    )
    lo = np.ceil(f * ratios.min(axis=1) + c - 1e-9)
    hi = np.floor(f * ratios.max(axis=1) + c + 1e-9)
    lo = np.where(front, np.clip(lo, 0, size), 0).astype(np.int64)
    hi = np.where(front, np.clip(hi, -1, size - 1), size - 1).astype(np.int64)
    return lo, hi


class DepthSpaceClearance:
    """The arm's control points, their depth-space clearance and the repulsive torques.

    Args:
        model: Pinocchio model of the arm (any ``nq``, ``nv``).
        cam: the depth camera.
        points: the control points (:func:`control_points_along`).
        rho: region of surveillance (m), positive.
    """

    def __init__(
        self, model: pin.Model, cam: PinholeCamera, points: Sequence[ControlPoint], rho: float = 0.4
    ) -> None:
        if not (np.isfinite(rho) and rho > 0):
            raise InvalidInputError(
                f"rho must be positive and finite (m), got {rho!r}", name="rho", value=rho
            )
        if not points:
            raise InvalidInputError("give at least one control point", name="points")
        for p in points:
            if not 0 < int(p.joint) < model.njoints:
                raise InvalidInputError(
                    f"control point on joint {p.joint}: the model's joints are "
                    f"1..{model.njoints - 1}",
                    name="points",
                    value=p,
                )
        self.model = model
        self.cam = cam
        self.points = list(points)
        self.rho = float(rho)
        self._data = model.createData()
        self._joint = np.array([p.joint for p in self.points])
        self._offset = np.array([p.offset for p in self.points], dtype=float)
        self._camera_T_world = cam.camera_T_world

    def points_world(self, q: ArrayLike) -> NDArray[np.float64]:
        """``(N, 3)`` control points in the world frame at configuration ``q`` (m)."""
        pin.forwardKinematics(self.model, self._data, self._configuration(q))
        return self._placed()

    def _configuration(self, q: ArrayLike) -> NDArray[np.float64]:
        return configuration(self.model.nq, q)

    def _placed(self) -> NDArray[np.float64]:
        out = np.empty((len(self.points), 3))
        for i, (j, off) in enumerate(zip(self._joint, self._offset, strict=True)):
            M = self._data.oMi[int(j)]
            out[i] = M.rotation @ off + M.translation
        return out

    def clearance(
        self, depth: ArrayLike | ObservedPoints, q: ArrayLike, invalid: str = "occupied"
    ) -> Clearance:
        """The control points' depth-space clearance in frame ``depth`` at configuration ``q``."""
        pin.forwardKinematics(self.model, self._data, self._configuration(q))
        return self._clearance(depth, invalid)

    def _clearance(self, depth: ArrayLike | ObservedPoints, invalid: str) -> Clearance:
        """The clearance with the joint placements already in ``self._data``."""
        frame = (
            depth if isinstance(depth, ObservedPoints) else ObservedPoints(self.cam, depth, invalid)
        )
        world = self._placed()
        T = self._camera_T_world
        R, t = np.asarray(T.rotation), np.asarray(T.translation)
        cam_points = world @ R.T + t
        distance, nearest = frame.search(cam_points, self.rho)
        nearest_world = (nearest - t) @ R  # camera -> world (NaN stays NaN)
        return Clearance(distance, world, nearest_world, self.rho)

    def torques(
        self,
        depth: ArrayLike | ObservedPoints,
        q: ArrayLike,
        F_max: float = 20.0,
        alpha: float = 6.0,
        invalid: str = "occupied",
    ) -> tuple[NDArray[np.float64], Clearance]:
        """Repulsive joint torques ``sum_P J_P^T f_P`` (N m, ``(nv,)``) and the clearance.

        ``f_P`` has magnitude ``F_max / (1 + exp((2 d / rho - 1) alpha))`` (N)
        along the direction from the nearest obstacle point to ``P``.
        """
        # The Jacobians' forward kinematics also places the control points.
        pin.computeJointJacobians(self.model, self._data, self._configuration(q))
        c = self._clearance(depth, invalid)
        magnitude = np.where(
            np.isfinite(c.distance),
            float(F_max)
            / (1.0 + np.exp((2.0 * np.minimum(c.distance, self.rho) / self.rho - 1.0) * alpha)),
            0.0,
        )
        forces = c.directions() * magnitude[:, None]
        tau = np.zeros(self.model.nv)
        jacobians: dict[int, NDArray[np.float64]] = {}
        for i, (j, f) in enumerate(zip(self._joint, forces, strict=True)):
            if not np.any(f):
                continue
            j = int(j)
            if j not in jacobians:  # one joint Jacobian per joint, shared by its points
                jacobians[j] = pin.getJointJacobian(
                    self.model, self._data, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
                )
            J = jacobians[j]
            r = c.points[i] - np.asarray(self._data.oMi[j].translation)
            # v_P = v_O + omega x r, so J_P^T f = J_v^T f + J_omega^T (r x f).
            tau += J[:3].T @ f + J[3:].T @ np.cross(r, f)
        return tau, c


__all__ = [
    "Clearance",
    "ControlPoint",
    "DepthSpaceClearance",
    "ObservedPoints",
    "control_points_along",
]
