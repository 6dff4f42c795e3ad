"""Exact ray casting through Coal primitives: where each pixel ray enters and leaves a shape.

A ray is ``t -> t d`` in the camera frame (the camera centre is the origin).
With the camera's pixel rays (``d_z = 1``, :meth:`PinholeCamera.rays`) the
ray parameter ``t`` is the depth (camera z, m), so the entry parameter is the
shape's near-side depth on that pixel and the exit parameter its far-side
depth: the manipulator depth map ``M_dm`` of Eq. 2 is the farthest exit, and a
rendered obstacle depth map ``O_dm`` the nearest entry.

Every primitive here is convex, so a ray meets it in one interval (possibly
empty). All formulas are closed-form and vectorised over rays.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from cforce.errors import InvalidInputError

SUPPORTED_SHAPES = ("Sphere", "Capsule", "Cylinder", "Box")

Interval = tuple[NDArray[np.float64], NDArray[np.float64]]


def ray_intervals(shape: object, camera_T_shape: pin.SE3, rays: ArrayLike) -> Interval:
    """Entry and exit ray parameters of rays from the camera centre through a Coal primitive.

    Args:
        shape: a ``coal.Sphere`` (``radius``), ``coal.Capsule`` (``radius``,
            ``halfLength``; axis along the shape's local z), ``coal.Cylinder``
            (``radius``, ``halfLength``, local z, flat caps included) or
            ``coal.Box`` (``halfSide``), centred on its frame's origin.
        camera_T_shape: placement of the shape frame in the camera frame.
        rays: directions in the camera frame, shape ``(M, 3)`` (or ``(..., 3)``,
            flattened). With ``z = 1`` the parameter is the depth in metres.

    Returns:
        ``(near, far)``, each of shape ``(M,)``: the parameters where the ray
        enters and leaves the shape, restricted to the part in front of the
        camera (``t > 0``): ``near`` is clipped at 0 when the camera centre is
        inside the shape. Rays that miss (or meet the shape only at ``t <= 0``)
        get ``near = +inf`` and ``far = -inf``. A ray tangent to the surface
        counts as a hit with ``near == far``.

    Raises:
        InvalidInputError: unsupported shape type (named), non-SE3 placement,
            rays not of shape ``(M, 3)``.
    """
    if not isinstance(camera_T_shape, pin.SE3):
        raise InvalidInputError(
            f"camera_T_shape must be a pinocchio.SE3, got {type(camera_T_shape).__name__}"
        )
    d = np.asarray(rays, dtype=float)
    if d.ndim < 1 or d.shape[-1] != 3:
        raise InvalidInputError(f"rays must have shape (M, 3), got {d.shape}")
    d = d.reshape(-1, 3)
    R = np.asarray(camera_T_shape.rotation)
    p = np.asarray(camera_T_shape.translation)
    # In the shape frame: origin o = R^T (0 - p), direction R^T d (t unchanged).
    return shape_frame_intervals(shape, -(R.T @ p), d @ R)


def shape_frame_intervals(shape: object, origins: ArrayLike, directions: ArrayLike) -> Interval:
    """:func:`ray_intervals` with the rays given in the shape's own frame.

    Args:
        shape: a Coal primitive, as in :func:`ray_intervals`.
        origins: the rays' origin (the camera centre in the shape frame, m),
            ``(3,)`` for all rays or ``(M, 3)``, one per ray (rays of the
            shape at several placements at once).
        directions: ``(M, 3)`` ray directions in the shape frame.

    Returns:
        ``(near, far)`` as :func:`ray_intervals`.
    """
    ds = np.asarray(directions, dtype=float).reshape(-1, 3)
    o = np.broadcast_to(np.asarray(origins, dtype=float), ds.shape).T  # o[k]: (M,) per axis
    if isinstance(shape, coal.Sphere):
        t0, t1 = _sphere(o, ds, float(shape.radius), np.zeros(3))
    elif isinstance(shape, coal.Capsule):
        t0, t1 = _capsule(o, ds, float(shape.radius), float(shape.halfLength))
    elif isinstance(shape, coal.Cylinder):
        t0, t1 = _cylinder(o, ds, float(shape.radius), float(shape.halfLength))
    elif isinstance(shape, coal.Box):
        t0, t1 = _box(o, ds, np.asarray(shape.halfSide, dtype=float))
    else:
        raise InvalidInputError(
            f"ray casting supports {', '.join('coal.' + s for s in SUPPORTED_SHAPES)}; "
            f"got {type(shape).__module__}.{type(shape).__name__}"
        )
    return _front(t0, t1)


def _front(t0: NDArray[np.float64], t1: NDArray[np.float64]) -> Interval:
    """Keep the part ``t > 0`` of the intervals ``[t0, t1]``; empty -> (+inf, -inf)."""
    hit = (t1 >= t0) & (t1 > 0.0)
    near = np.where(hit, np.maximum(t0, 0.0), np.inf)
    far = np.where(hit, t1, -np.inf)
    return near, far


def _quadratic(a: NDArray, b: NDArray, c: NDArray) -> Interval:
    """Roots of ``a t^2 + 2 b t + c = 0`` (``a > 0``) as (low, high); no root -> empty.

    Uses the cancellation-free form ``q = -(b + sign(b) sqrt(disc))``,
    ``t = q / a`` and ``t = c / q``.
    """
    disc = b * b - a * c
    real = (disc >= 0.0) & (a > 0.0)
    sq = np.sqrt(np.where(real, disc, 0.0))
    q = -(b + np.copysign(sq, b))
    with np.errstate(divide="ignore", invalid="ignore"):
        r1 = q / a
        r2 = np.where(q != 0.0, c / q, r1)  # q == 0 only when b == 0 and c == 0: double root 0
    lo = np.where(real, np.minimum(r1, r2), np.inf)
    hi = np.where(real, np.maximum(r1, r2), -np.inf)
    return lo, hi


def _sphere(o: NDArray, d: NDArray, r: float, centre: NDArray) -> Interval:
    """Sphere of radius ``r`` about ``centre``; ``o`` is ``(3, M)``, one origin per ray."""
    oc = o - centre[:, None]
    a = np.einsum("ij,ij->i", d, d)
    b = np.einsum("ij,ji->i", d, oc)
    c = np.einsum("ji,ji->i", oc, oc) - r * r
    return _quadratic(a, b, c)


def _cylinder(o: NDArray, d: NDArray, r: float, h: float) -> Interval:
    """Finite cylinder ``x^2 + y^2 <= r^2, |z| <= h``: lateral surface and caps."""
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = o[0] * d[:, 0] + o[1] * d[:, 1]
    c = o[0] ** 2 + o[1] ** 2 - r * r
    lo, hi = _quadratic(a, b, c)
    # A ray parallel to the axis (a == 0) stays at radial distance |o_xy| forever.
    axial = a == 0.0
    if np.any(axial):
        inside = c <= 0.0
        lo = np.where(axial, np.where(inside, -np.inf, np.inf), lo)
        hi = np.where(axial, np.where(inside, np.inf, -np.inf), hi)
    zlo, zhi = _slab(o[2], d[:, 2], h)
    return np.maximum(lo, zlo), np.minimum(hi, zhi)


def _slab(o: NDArray, d: NDArray, h: float) -> Interval:
    """Parameters where ``|o + t d| <= h``; ``d == 0`` -> all or nothing."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = (-h - o) / d
        tb = (h - o) / d
    lo = np.minimum(ta, tb)
    hi = np.maximum(ta, tb)
    flat = d == 0.0
    if np.any(flat):
        inside = np.abs(o) <= h
        lo = np.where(flat, np.where(inside, -np.inf, np.inf), lo)
        hi = np.where(flat, np.where(inside, np.inf, -np.inf), hi)
    return lo, hi


def _box(o: NDArray, d: NDArray, half: NDArray) -> Interval:
    lo = np.full(d.shape[0], -np.inf)
    hi = np.full(d.shape[0], np.inf)
    for k in range(3):  # the three slabs (a loop over axes, not over rays)
        a, b = _slab(o[k], d[:, k], float(half[k]))
        lo = np.maximum(lo, a)
        hi = np.minimum(hi, b)
    return lo, hi


def _capsule(o: NDArray, d: NDArray, r: float, h: float) -> Interval:
    """Capsule = finite cylinder U two end spheres; convex, so the union of the
    three (possibly empty) intervals is one interval: min of entries, max of exits."""
    lo, hi = _cylinder(o, d, r, h)
    empty = ~(lo <= hi)
    lo = np.where(empty, np.inf, lo)
    hi = np.where(empty, -np.inf, hi)
    for zc in (-h, h):
        a, b = _sphere(o, d, r, np.array([0.0, 0.0, zc]))
        lo = np.where(a <= b, np.minimum(lo, a), lo)
        hi = np.where(a <= b, np.maximum(hi, b), hi)
    return lo, hi


__all__ = ["SUPPORTED_SHAPES", "ray_intervals", "shape_frame_intervals"]
