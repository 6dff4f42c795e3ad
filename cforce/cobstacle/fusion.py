"""Several depth cameras: a fused C-obstacle with fewer grey-area cells (the paper's future work).

"This approach can be improved by using multiple depth sensors in order to
integrate multiple obstacle depth maps that will reduce the grey areas"
(paper, Sec. VII). Each camera's C-obstacle (Eq. 2) over-approximates the
configurations that meet an obstacle: space hidden behind an obstacle from that
camera (its grey area, or shadow) counts as occupied. A configuration that one
camera proves free (the arm's far side in front of every surface that camera
sees) is free whatever the others see, so the fused C-obstacle is the
intersection (logical AND) of the cameras' C-obstacles. Every camera needs its
own atlas over the same grid.

*Grey-area cells* are the C-obstacle cells where the arm does not actually
touch an obstacle: ``occupied & ~touching`` with ``touching`` the exact
C-obstacle of the obstacles themselves (``exact_c_obstacle(..., shadow=False)``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.cobstacle.depth_map import c_obstacle
from cforce.errors import InvalidInputError


def fused_c_obstacle(
    views: Sequence[tuple[ManipulatorDepthAtlas, ArrayLike]],
    eps: float = 0.0,
    invalid: str = "occupied",
    depth_scale: float | None = None,
) -> NDArray[np.bool_]:
    """The C-obstacle seen by several cameras: a cell is free when any camera proves it free.

    Args:
        views: ``(atlas, depth)`` pairs, one per camera; all atlases over the same grid.
        eps: safety margin of Eq. 2, m.
        invalid: policy for NaN/0 pixels, as in :func:`cforce.cobstacle.depth_map.c_obstacle`.
        depth_scale: metres per unit of the images (required for integer images).

    Returns:
        bool array of the grid's shape: the AND of the cameras' C-obstacles.
    """
    views = list(views)
    if not views:
        raise InvalidInputError("fused_c_obstacle needs at least one (atlas, depth) pair")
    grid = views[0][0].grid
    out = np.ones(grid.shape, dtype=bool)
    for k, (atlas, depth) in enumerate(views):
        if not isinstance(atlas, ManipulatorDepthAtlas):
            raise InvalidInputError(
                f"views[{k}][0] must be a ManipulatorDepthAtlas, got {type(atlas).__name__}"
            )
        if atlas.grid != grid:
            raise InvalidInputError(f"views[{k}] has grid {atlas.grid!r}, views[0] has {grid!r}")
        np.logical_and(out, c_obstacle(atlas, depth, eps, invalid, depth_scale), out=out)
    return out


def grey_area_cells(occupied: ArrayLike, touching: ArrayLike) -> NDArray[np.bool_]:
    """Cells of the C-obstacle ``occupied`` where the arm touches no obstacle (``touching``)."""
    occ = np.asarray(occupied, dtype=bool)
    touch = np.asarray(touching, dtype=bool)
    if occ.shape != touch.shape:
        raise InvalidInputError(f"occupied has shape {occ.shape}, touching {touch.shape}")
    return occ & ~touch


def grey_area_reduction(
    views: Sequence[tuple[ManipulatorDepthAtlas, ArrayLike]],
    touching: ArrayLike,
    eps: float = 0.0,
    invalid: str = "occupied",
    depth_scale: float | None = None,
) -> dict[str, object]:
    """Grey-area cells of each camera alone and of the fused C-obstacle.

    Args:
        views: ``(atlas, depth)`` pairs, one per camera.
        touching: the exact C-obstacle of the obstacles themselves (no shadow).
        eps, invalid, depth_scale: as in :func:`fused_c_obstacle`.

    Returns:
        ``per_camera_grey`` (list of counts), ``fused_grey``, ``best_single_grey``
        (the smallest single-camera count), ``reduction_vs_first`` (``1 - fused /
        per_camera[0]``: the share of the first camera's grey area that adding
        the others removes), ``reduction_vs_best`` (the same against the best
        single camera), ``missed_touching`` (cells touching an obstacle that the
        fused C-obstacle misses: only where a sliver of contact falls between
        pixel rays, see :mod:`cforce.cobstacle.validation`), ``n_cells``.
    """
    views = list(views)
    touch = np.asarray(touching, dtype=bool)
    per = [c_obstacle(atlas, depth, eps, invalid, depth_scale) for atlas, depth in views]
    fused = fused_c_obstacle(views, eps, invalid, depth_scale)
    grey = [int(grey_area_cells(o, touch).sum()) for o in per]
    fused_grey = int(grey_area_cells(fused, touch).sum())
    best = min(grey)
    return {
        "per_camera_grey": grey,
        "per_camera_occupied": [int(o.sum()) for o in per],
        "fused_grey": fused_grey,
        "fused_occupied": int(fused.sum()),
        "touching": int(touch.sum()),
        "best_single_grey": best,
        "reduction_vs_first": (1.0 - fused_grey / grey[0]) if grey[0] else 0.0,
        "reduction_vs_best": (1.0 - fused_grey / best) if best else 0.0,
        "missed_touching": int((touch & ~fused).sum()),
        "n_cells": int(touch.size),
    }
