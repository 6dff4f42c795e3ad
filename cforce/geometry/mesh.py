"""Triangle meshes in depth maps: a conservative z-buffer over the triangles Coal loaded.

Robot descriptions (the URDFs of example-robot-data, for instance) give the
links' collision geometry as meshes, which Pinocchio loads into Coal
``BVHModel`` objects. A mesh is not convex, so the closed-form ray casting of
:mod:`cforce.geometry.raycast` does not apply; this module rasterises its
triangles instead, vectorised over triangles and pixels.

Conservative rounding. Pixel ``(u, v)`` is the square ``[u - 1/2, u + 1/2] x
[v - 1/2, v + 1/2]`` of the image plane (pixel centres at integers, as in
:class:`cforce.geometry.camera.PinholeCamera`). A pixel is *covered* by a
triangle when its square meets the triangle's image, edges included (the
separating-axis test of two convex polygons: the square's two axes are the
bounding-box test, the triangle's three edge normals the rest). On a covered
pixel the triangle's depth is bounded over the whole square, not sampled at
its centre:

* on the triangle's plane ``1 / z`` is an affine function of ``(u, v)`` (a
  point ``z d(u, v)`` with ``n . z d = k`` has ``1 / z = n . d(u, v) / k``), so
  over the square its extremes are at corners: ``a u_c + b v_c + c -+ (|a| +
  |b|) / 2`` with ``(u_c, v_c)`` the centre;
* the part of the triangle over the pixel lies between the triangle's
  smallest and largest vertex depths.

The far depth of a covered pixel is the smaller of the two upper bounds, the
near depth the larger of the two lower bounds; a triangle whose image is
(nearly) a segment, or that reaches the camera plane, gets its vertex bounds
alone (and the latter the whole image, near depth 0). Per pixel the mesh's far
depth is the largest over its triangles and its near depth the smallest. The
stored arm is therefore never thinner than the mesh: every point of the mesh
seen along any ray through a pixel lies between that pixel's near and far
depths. It is thicker by at most one pixel's footprint across the ray (a
pixel whose centre ray just misses the mesh) and by the depth the mesh spans
over one pixel along it.
"""

from __future__ import annotations

import coal
import numpy as np
from numpy.typing import NDArray

from cforce.errors import ModelError

_MIN_Z = 1e-6  # m: a triangle with a vertex nearer the camera plane covers the whole image
_DEGENERATE = 1e-9  # px^2: twice the image area under which a triangle is treated as a segment
_SLACK = 1e-9  # px: pixels touching a triangle within this margin count as covered

Hits = tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]


def is_mesh(shape: object) -> bool:
    """Whether ``shape`` is a Coal triangle mesh (a ``BVHModel`` of any bounding-volume type)."""
    return isinstance(shape, coal.BVHModelBase)


def mesh_triangles(shape: coal.BVHModelBase) -> NDArray[np.float64]:
    """The triangles of a Coal mesh in its own frame, shape ``(T, 3, 3)`` (m).

    Raises:
        ModelError: the mesh holds no triangle (a point cloud, or not built).
    """
    n = int(shape.num_tris)
    if n == 0:
        raise ModelError(
            f"mesh {type(shape).__name__} holds no triangle", name=type(shape).__name__
        )
    vertices = np.asarray(shape.vertices(), dtype=float).reshape(-1, 3)
    index = np.empty((n, 3), dtype=np.int64)
    for i in range(n):
        tri = shape.tri_indices(i)
        index[i] = (tri[0], tri[1], tri[2])
    return np.ascontiguousarray(vertices[index])


def rasterise_triangles(
    triangles: NDArray[np.float64],
    width: int,
    height: int,
    intrinsics: tuple[float, float, float, float],
    image: NDArray[np.int64] | None = None,
    n_images: int = 1,
) -> Hits:
    """Conservative near and far depth of triangles on the pixels they cover.

    Args:
        triangles: ``(T, 3, 3)`` vertices in the camera frame (m; OpenCV axes).
        width, height: image size, pixels.
        intrinsics: ``(fx, fy, cx, cy)`` in pixels.
        image: for several images at once (the arm at several configurations),
            the image number of each triangle, ``(T,)`` in ``0 .. n_images - 1``;
            default all in image 0.
        n_images: number of images.

    Returns:
        ``(pixel, near, far)``: the flat indices (``image * width * height +
        row * width + column``, ascending) of the covered pixels, and on each
        the smallest near and largest far depth bound over the triangles (m,
        camera z; ``near >= 0``).
    """
    tri = np.asarray(triangles, dtype=float).reshape(-1, 3, 3)
    img = np.zeros(tri.shape[0], dtype=np.int64) if image is None else np.asarray(image)
    z = tri[:, :, 2]
    zmin, zmax = z.min(axis=1), z.max(axis=1)
    seen = zmax > 0.0
    tri, img, zmin, zmax = tri[seen], img[seen], zmin[seen], zmax[seen]
    n_pixels = width * height
    far_img = np.full(n_images * n_pixels, -np.inf)
    near_img = np.full(n_images * n_pixels, np.inf)
    crossing = zmin < _MIN_Z
    for k in np.unique(img[crossing]):  # reaches the camera plane: every pixel, vertex bounds
        span = slice(int(k) * n_pixels, (int(k) + 1) * n_pixels)
        far_img[span] = zmax[crossing & (img == k)].max()
        near_img[span] = 0.0
    front = ~crossing
    if np.any(front):
        t, pix, near, far = _front_hits(
            tri[front], zmin[front], zmax[front], width, height, intrinsics
        )
        pix += img[front][t] * n_pixels
        np.maximum.at(far_img, pix, far)
        np.minimum.at(near_img, pix, near)
    covered = np.flatnonzero(far_img > -np.inf)
    return covered, np.maximum(near_img[covered], 0.0), far_img[covered]


def _front_hits(
    tri: NDArray[np.float64],
    zmin: NDArray[np.float64],
    zmax: NDArray[np.float64],
    width: int,
    height: int,
    intrinsics: tuple[float, float, float, float],
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Per (triangle, covered pixel) pair: triangle, pixel in the image, near and far bound."""
    fx, fy, cx, cy = intrinsics
    z = tri[:, :, 2]
    u = fx * tri[:, :, 0] / z + cx
    v = fy * tri[:, :, 1] / z + cy
    c0 = np.maximum(np.ceil(u.min(axis=1) - 0.5 - _SLACK), 0)
    c1 = np.minimum(np.floor(u.max(axis=1) + 0.5 + _SLACK), width - 1)
    r0 = np.maximum(np.ceil(v.min(axis=1) - 0.5 - _SLACK), 0)
    r1 = np.minimum(np.floor(v.max(axis=1) + 0.5 + _SLACK), height - 1)
    ncol = np.maximum(c1 - c0 + 1, 0)
    count = (ncol * np.maximum(r1 - r0 + 1, 0)).astype(np.int64)
    edges_a, edges_b, edges_c, flat = _edge_tests(u, v)
    a, b, c = _inverse_depth_plane(u, v, 1.0 / z, flat)
    # One row of coefficients per triangle, gathered once per candidate pixel:
    # 0-8 edge tests, 9-11 plane, 12 half spread of 1/z over a pixel, 13-14 vertex
    # depths, 15 segment flag, 16-18 first column, first row, columns of the box.
    table = np.column_stack(
        [edges_a, edges_b, edges_c, a, b, c, 0.5 * (np.abs(a) + np.abs(b)), zmin, zmax]
        + [flat, c0, r0, ncol]
    )
    t = np.repeat(np.arange(tri.shape[0]), count)
    g = table[t]
    local = np.arange(t.size) - np.repeat(np.cumsum(count) - count, count)
    row_in_box = np.floor_divide(local, g[:, 18])
    col = g[:, 16] + (local - row_in_box * g[:, 18])
    row = g[:, 17] + row_in_box
    inside = np.all(g[:, 0:3] * col[:, None] + g[:, 3:6] * row[:, None] + g[:, 6:9] >= 0.0, axis=1)
    t, g, col, row = t[inside], g[inside], col[inside], row[inside]
    centre = g[:, 9] * col + g[:, 10] * row + g[:, 11]
    w_lo, w_hi = centre - g[:, 12], centre + g[:, 12]
    plane = g[:, 15] == 0.0
    with np.errstate(divide="ignore"):
        far = np.where(plane & (w_lo > 0.0), np.minimum(g[:, 14], 1.0 / w_lo), g[:, 14])
        near = np.where(plane & (w_hi > 0.0), np.maximum(g[:, 13], 1.0 / w_hi), g[:, 13])
    return t, (row * width + col).astype(np.int64), near, far


def _edge_tests(u: NDArray[np.float64], v: NDArray[np.float64]) -> tuple[NDArray, ...]:
    """Per triangle, three tests ``A col + B row + C >= 0`` of the pixel squares it meets.

    For edge ``p -> p'`` with inward normal ``n = sign * (-(v' - v), u' - u)``
    (``sign`` the orientation of the image), the square centred at ``(col,
    row)`` meets the half-plane ``n . (x - p) >= 0`` when its farthest corner
    does: ``n . ((col, row) - p) + (|n_u| + |n_v|) / 2 >= 0``. A triangle whose
    image is (nearly) a segment is tested against the line of its longest edge,
    on both sides, instead. Returns ``(A, B, C, flat)``, ``(T, 3)`` arrays and
    the segment flags ``(T,)``; ``C`` includes a slack of ``_SLACK`` pixels.
    """
    eu = np.roll(u, -1, axis=1) - u
    ev = np.roll(v, -1, axis=1) - v
    area2 = eu[:, 0] * ev[:, 1] - eu[:, 1] * ev[:, 0]
    flat = np.abs(area2) < _DEGENERATE
    sign = np.where(flat, 1.0, np.sign(area2))[:, None]
    reach = 0.5 * (np.abs(eu) + np.abs(ev))
    slack = _SLACK * (reach + 1.0)
    A = -ev * sign
    B = eu * sign
    C = sign * (ev * u - eu * v) + reach + slack
    if np.any(flat):
        k = np.argmax((eu * eu + ev * ev)[flat], axis=1)
        rows = np.flatnonzero(flat)
        la, lb = -ev[rows, k], eu[rows, k]
        lc = ev[rows, k] * u[rows, k] - eu[rows, k] * v[rows, k]
        lr = reach[rows, k] + slack[rows, k]
        A[rows] = np.stack([la, -la, np.zeros_like(la)], axis=1)
        B[rows] = np.stack([lb, -lb, np.zeros_like(lb)], axis=1)
        C[rows] = np.stack([lc + lr, lr - lc, np.ones_like(lc)], axis=1)
    return A, B, C, flat


def _inverse_depth_plane(
    u: NDArray[np.float64], v: NDArray[np.float64], w: NDArray[np.float64], flat: NDArray[np.bool_]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``(a, b, c)`` with ``1 / z = a u + b v + c`` on each triangle's plane (0, 0, w0 if flat)."""
    du1, dv1 = u[:, 1] - u[:, 0], v[:, 1] - v[:, 0]
    du2, dv2 = u[:, 2] - u[:, 0], v[:, 2] - v[:, 0]
    dw1, dw2 = w[:, 1] - w[:, 0], w[:, 2] - w[:, 0]
    area2 = du1 * dv2 - du2 * dv1
    safe = np.where(flat, 1.0, area2)
    a = np.where(flat, 0.0, (dw1 * dv2 - dw2 * dv1) / safe)
    b = np.where(flat, 0.0, (du1 * dw2 - du2 * dw1) / safe)
    return a, b, w[:, 0] - a * u[:, 0] - b * v[:, 0]


__all__ = ["is_mesh", "mesh_triangles", "rasterise_triangles"]
