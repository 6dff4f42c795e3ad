"""The self-filter: remove the arm itself from the observed depth image.

A camera that sees the arm measures the arm's own surface. Left in ``O_dm``,
those pixels make Eq. 2 hold for the current configuration and its
neighbours (the arm "collides" with its own image). The self-filter casts the
arm's collision shapes exactly at the *measured* configuration
(:class:`cforce.geometry.armdepth.ArmDepth`, not the nearest grid cell) and declares
free (``inf``) every pixel whose observed depth lies within ``margin`` of the
arm's depth interval on that pixel:

    near(q)(x, y) - margin <= O(x, y) <= far(q)(x, y) + margin.

Pixels off the arm's silhouette, invalid pixels (NaN, 0) and pixels where
something is seen clearly in front of the arm (a hand over the arm) are kept.
``dilate`` grows the arm's silhouette by that many pixels (taking the
neighbourhood's smallest near and largest far depth) to absorb calibration and
joint-reading errors of a real setup.

The space hidden behind the arm becomes free in the filtered image: an obstacle
there touches the arm's far side before any other cell, and the arm itself
occupies the ray up to its far depth.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from cforce.checks import as_depth_metres, nonnegative
from cforce.errors import InvalidInputError
from cforce.geometry.armdepth import ArmDepth


def _arm_depth(arm):
    if isinstance(arm, ArmDepth):
        return arm
    inner = getattr(arm, "arm_depth", None)
    if isinstance(inner, ArmDepth):
        return inner
    raise InvalidInputError(
        "self_filter needs an ArmDepth(model, collision_model, cam), or an atlas built in this "
        "process by ManipulatorDepthAtlas.build (a loaded atlas has no model); "
        f"got {type(arm).__name__}"
    )


def explained_pixels(
    arm,
    depth: ArrayLike,
    q_measured: ArrayLike,
    margin: float = 0.01,
    dilate: int = 0,
    depth_scale: float | None = None,
) -> NDArray[np.bool_]:
    """Mask ``(H, W)`` of the pixels whose observed depth the arm at ``q_measured`` explains.

    Args:
        arm: an :class:`cforce.geometry.armdepth.ArmDepth`, or an atlas from
            :meth:`ManipulatorDepthAtlas.build` (which keeps one).
        depth: observed depth image ``(H, W)``, m.
        q_measured: the arm's measured configuration (rad).
        margin: depth tolerance, m (finite, >= 0).
        dilate: grow the arm's silhouette by this many pixels (integer >= 0).
        depth_scale: metres per unit of ``depth``; required for an integer image
            (:func:`cforce.checks.as_depth_metres`).
    """
    caster = _arm_depth(arm)
    margin = nonnegative("margin", margin, "m")
    if isinstance(dilate, bool) or not isinstance(dilate, int | np.integer) or dilate < 0:
        raise InvalidInputError(
            f"dilate must be a non-negative integer (pixels), got {dilate!r}",
            name="dilate",
            value=dilate,
        )
    shape = (caster.height, caster.width)
    obs = as_depth_metres(depth, shape, depth_scale).reshape(shape)
    near, far = caster.intervals(q_measured)
    if dilate:
        size = 2 * int(dilate) + 1
        near = ndimage.grey_erosion(near, size=(size, size), mode="nearest")
        far = ndimage.grey_dilation(far, size=(size, size), mode="nearest")
    with np.errstate(invalid="ignore"):
        return (obs >= near - margin) & (obs <= far + margin)


def self_filter(
    arm,
    depth: ArrayLike,
    q_measured: ArrayLike,
    margin: float = 0.01,
    dilate: int = 0,
    depth_scale: float | None = None,
) -> NDArray[np.float64]:
    """The observed depth with the arm's own pixels set to ``inf`` (free), float64 ``(H, W)``, m.

    See :func:`explained_pixels` for the arguments and the module docstring for
    what is removed; an integer image (with ``depth_scale``) comes back in metres.
    """
    mask = explained_pixels(arm, depth, q_measured, margin, dilate, depth_scale)
    out = as_depth_metres(depth, mask.shape, depth_scale).reshape(mask.shape)
    out[mask] = np.inf
    return out
