"""Ray casting one primitive at many placements in one vectorised pass (the atlas's inner loop).

The atlas renders each layer at every cell of its sub-grid
(:mod:`cforce.atlas.build`); cast one configuration at a time, the Python
overhead of a primitive (about a millisecond) dominates, and a 6-dof arm's
32,768 wrist configurations would take minutes. Here a shape's placements
for a whole batch of configurations are cast together, with the same
geometry as :meth:`cforce.geometry.armdepth.ArmDepth.shape_hits`:

* the image box of each placement is the 2-D bounding box of the images of
  the shape's eight local-AABB corners (exact: see :mod:`cforce.geometry.armdepth`),
  the whole image when a corner comes within ``1e-6`` m of the camera plane,
  nothing when all lie behind it;
* every pixel centre inside a box is cast exactly
  (:func:`cforce.geometry.raycast.shape_frame_intervals`, one origin per ray).

The results are *keyed*: pixel ``x`` of configuration ``b`` has key
``b * n_pixels + x``, so that a sort by key is the atlas's cell-major order.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from cforce.geometry.raycast import shape_frame_intervals

Keyed = tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]
"""``(key, near, far)``: ``key = configuration * n_pixels + pixel``; depths in m."""

_MIN_Z = 1e-6  # m: as ArmDepth.box_pixels, a corner this close to the camera plane: whole image
_PAIRS = 1 << 17  # rays cast in one vectorised pass (bounds the scratch: about 40 MB)


def image_windows(
    corners: NDArray[np.float64],
    intrinsics: tuple[float, float, float, float],
    width: int,
    height: int,
) -> tuple[NDArray[np.int64], ...]:
    """Pixel boxes ``(r0, r1, c0, c1)`` (inclusive) of ``(B, 8, 3)`` camera-frame corners.

    An empty box has ``r1 < r0``; a box reaching the camera plane is the whole image.
    """
    fx, fy, cx, cy = intrinsics
    z = corners[:, :, 2]
    behind = np.all(z <= 0.0, axis=1)
    whole = ~behind & np.any(z < _MIN_Z, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = fx * corners[:, :, 0] / z + cx
        v = fy * corners[:, :, 1] / z + cy
    c0 = np.maximum(np.ceil(u.min(axis=1) - 1e-6), 0)
    c1 = np.minimum(np.floor(u.max(axis=1) + 1e-6), width - 1)
    r0 = np.maximum(np.ceil(v.min(axis=1) - 1e-6), 0)
    r1 = np.minimum(np.floor(v.max(axis=1) + 1e-6), height - 1)
    c0 = np.where(whole, 0, c0)
    c1 = np.where(whole, width - 1, np.where(behind, -1, c1))
    r0 = np.where(whole, 0, r0)
    r1 = np.where(whole, height - 1, np.where(behind, -1, r1))
    bad = ~(np.isfinite(c0) & np.isfinite(c1) & np.isfinite(r0) & np.isfinite(r1))
    c1 = np.where(bad, -1, c1)
    return tuple(np.nan_to_num(a, nan=0.0).astype(np.int64) for a in (r0, r1, c0, c1))


def window_pixels(
    r0: NDArray[np.int64],
    r1: NDArray[np.int64],
    c0: NDArray[np.int64],
    c1: NDArray[np.int64],
    width: int,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Every pixel of every box: ``(box, pixel)`` pairs, boxes in order, pixels ascending."""
    cols = np.maximum(c1 - c0 + 1, 0)
    rows = np.maximum(r1 - r0 + 1, 0)
    counts = rows * cols
    box = np.repeat(np.arange(counts.size, dtype=np.int64), counts)
    first = np.concatenate(([0], np.cumsum(counts)[:-1]))
    offset = np.arange(box.size, dtype=np.int64) - first[box]
    span = np.maximum(cols[box], 1)
    pixel = (r0[box] + offset // span) * width + c0[box] + offset % span
    return box, pixel


def cast_placements(
    shape: object,
    rotation: NDArray[np.float64],
    translation: NDArray[np.float64],
    corners: NDArray[np.float64],
    rays: NDArray[np.float64],
    intrinsics: tuple[float, float, float, float],
    width: int,
    height: int,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """A Coal primitive at ``B`` placements: ``(placement, pixel, near, far)`` of its hits.

    Args:
        shape: a primitive of :data:`cforce.geometry.raycast.SUPPORTED_SHAPES`.
        rotation, translation: ``(B, 3, 3)`` and ``(B, 3)``, ``camera_T_shape`` of
            each placement (translation in m).
        corners: ``(8, 3)`` corners of the shape's local AABB, m.
        rays: ``(width * height, 3)`` pixel rays (``z = 1``) in the camera frame.
        intrinsics: ``(fx, fy, cx, cy)``, pixels.
        width, height: image size, pixels.

    Returns:
        Per hit: the placement index, the pixel (ascending within a placement),
        the near depth (clipped at 0) and the far depth, m.
    """
    posed = np.einsum("kj,bij->bki", corners, rotation) + translation[:, None, :]
    r0, r1, c0, c1 = image_windows(posed, intrinsics, width, height)
    size = np.maximum(r1 - r0 + 1, 0) * np.maximum(c1 - c0 + 1, 0)
    # groups of placements with at most _PAIRS rays each (whole-image boxes add up fast)
    group = np.cumsum(size) // _PAIRS
    out = []
    for g in np.unique(group):
        sel = np.flatnonzero(group == g)
        box, pixel = window_pixels(r0[sel], r1[sel], c0[sel], c1[sel], width)
        R = rotation[sel][box]
        origins = -np.einsum("bji,bj->bi", R, translation[sel][box])  # R^T (0 - p)
        directions = np.einsum("bj,bji->bi", rays[pixel], R)  # R^T d
        near, far = shape_frame_intervals(shape, origins, directions)
        hit = np.isfinite(far) & (far >= near) & (far > 0.0)
        out.append((sel[box[hit]], pixel[hit], np.maximum(near[hit], 0.0), far[hit]))
    if not out:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0)
    return tuple(np.concatenate(parts) for parts in zip(*out, strict=True))


def merge_keyed(parts: list[Keyed]) -> Keyed:
    """Union of keyed hits: sorted unique keys, the min near and the max far on each."""
    parts = [p for p in parts if p[0].size]
    if not parts:
        return np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0)
    key = np.concatenate([p[0] for p in parts])
    near = np.concatenate([p[1] for p in parts])
    far = np.concatenate([p[2] for p in parts])
    order = np.argsort(key, kind="stable")
    key, near, far = key[order], near[order], far[order]
    first = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    return key[first], np.minimum.reduceat(near, first), np.maximum.reduceat(far, first)


__all__ = ["Keyed", "cast_placements", "image_windows", "merge_keyed", "window_pixels"]
