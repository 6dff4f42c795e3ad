"""The obvious, slow rasteriser of triangles: exact depth range of each triangle over each pixel.

For every pixel and every triangle it clips the triangle's image to the
pixel's square (Sutherland-Hodgman, in plain Python), and where anything is
left it intersects the rays through the clipped polygon's vertices with the
triangle's plane: the depth along the plane is monotone in ``1 / z``, an affine
function of the image point, so its extremes over the clipped polygon are at
its vertices. The result is the exact near and far depth of the triangles over
each pixel, the quantity :func:`cforce.geometry.mesh.rasterise_triangles`
bounds; it shares no code with it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def _clip(polygon: list[tuple[float, float]], axis: int, bound: float, keep_below: bool):
    """The part of ``polygon`` with coordinate ``axis`` <= ``bound`` (or >=)."""
    out: list[tuple[float, float]] = []
    n = len(polygon)
    for k in range(n):
        p, q = polygon[k], polygon[(k + 1) % n]
        p_in = p[axis] <= bound if keep_below else p[axis] >= bound
        q_in = q[axis] <= bound if keep_below else q[axis] >= bound
        if p_in:
            out.append(p)
        if p_in != q_in:
            s = (bound - p[axis]) / (q[axis] - p[axis])
            out.append((p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1])))
    return out


def _plane_depth(tri: NDArray[np.float64], ray: NDArray[np.float64]) -> float:
    """Depth (camera z) where ``ray`` (z = 1) meets the plane of ``tri`` (camera frame)."""
    normal = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    return float(normal @ tri[0]) / float(normal @ ray)


def rasterise_triangles_naive(
    triangles: NDArray[np.float64],
    width: int,
    height: int,
    intrinsics: tuple[float, float, float, float],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact ``(near, far)`` depth images (m) of triangles over whole pixels, shape ``(H, W)``.

    ``triangles`` ``(T, 3, 3)`` in the camera frame, every vertex in front of
    the camera. A pixel is covered when its square ``[u -+ 1/2] x [v -+ 1/2]``
    meets a triangle's image in a polygon of positive area; off the triangles
    ``near = +inf`` and ``far = -inf``.
    """
    fx, fy, cx, cy = intrinsics
    near = np.full((height, width), np.inf)
    far = np.full((height, width), -np.inf)
    for tri in np.asarray(triangles, dtype=float):
        image = [(fx * x / z + cx, fy * y / z + cy) for x, y, z in tri]
        for row in range(height):
            for col in range(width):
                poly = image
                for axis, bound, below in (
                    (0, col - 0.5, False),
                    (0, col + 0.5, True),
                    (1, row - 0.5, False),
                    (1, row + 0.5, True),
                ):
                    poly = _clip(poly, axis, bound, below)
                    if not poly:
                        break
                if len(poly) < 3 or _area(poly) <= 0.0:
                    continue
                for u, v in poly:
                    z = _plane_depth(tri, np.array([(u - cx) / fx, (v - cy) / fy, 1.0]))
                    near[row, col] = min(near[row, col], z)
                    far[row, col] = max(far[row, col], z)
    return near, far


def _area(polygon: list[tuple[float, float]]) -> float:
    """Absolute area of a simple polygon (shoelace formula), pixels^2."""
    s = 0.0
    for k in range(len(polygon)):
        (x0, y0), (x1, y1) = polygon[k], polygon[(k + 1) % len(polygon)]
        s += x0 * y1 - x1 * y0
    return abs(s) / 2.0


__all__ = ["rasterise_triangles_naive"]
