"""The obvious depth-space clearance: every control point against every observed pixel.

For each point and each pixel with a depth (invalid returns as an obstacle at
the camera) it forms the pixel's obstacle point at depth ``max(d, z_P)`` (the
hidden point at the control point's depth when the obstacle is in front of it)
and keeps the nearest within ``rho``. No search window, no compaction of the
image: the reference that :class:`cforce.cobstacle.depth_space.DepthSpaceClearance`
is tested and benchmarked against.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.geometry.camera import PinholeCamera


def depth_space_distances_brute_force(
    cam: PinholeCamera, depth: ArrayLike, points_world: ArrayLike, rho: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(distance (N,), nearest (N, 3))`` of world points to the frame's obstacle points, m.

    ``inf`` and NaN rows where nothing lies within ``rho`` (m). NaN and 0
    depths are an obstacle at the camera; ``inf`` is free.
    """
    d = np.asarray(depth, dtype=float).reshape(-1)
    d = np.where(np.isnan(d) | (d == 0.0), 0.0, d)
    seen = np.isfinite(d)
    rays = np.asarray(cam.rays(), dtype=float).reshape(-1, 3)[seen]
    d = d[seen]
    T = cam.camera_T_world
    R, t = np.asarray(T.rotation), np.asarray(T.translation)
    pts = np.asarray(points_world, dtype=float).reshape(-1, 3)
    distance = np.full(len(pts), np.inf)
    nearest = np.full((len(pts), 3), np.nan)
    for i, p_world in enumerate(pts):
        p = R @ p_world + t
        obstacle = rays * np.maximum(d, p[2])[:, None]
        dist = np.linalg.norm(obstacle - p, axis=1)
        if dist.size and dist.min() <= rho:
            k = int(np.argmin(dist))
            distance[i] = dist[k]
            nearest[i] = R.T @ (obstacle[k] - t)
    return distance, nearest


__all__ = ["depth_space_distances_brute_force"]
