"""The obvious, slow depth-map C-obstacle (Eq. 2): the reference of the fast paths.

For every cell it builds the arm's full far-depth map ``M_dm(q)``
(:meth:`cforce.atlas.atlas.ManipulatorDepthAtlas.far_map`) and compares it with
the observed depth ``O_dm`` pixel by pixel. It shares no code with
:mod:`cforce.cobstacle.depth_map` beyond the atlas's stored depths and the check of
its arguments, so that the
prefix search and the per-cell path are tested against an independent
computation (they agree exactly: both compare the same stored far depths with
the same ``O - eps`` in float64).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.checks import as_depth_metres
from cforce.cobstacle.depth_map import check_eps, check_invalid


def c_obstacle_naive(
    atlas: ManipulatorDepthAtlas,
    depth: ArrayLike,
    eps: float = 0.0,
    invalid: str = "occupied",
    cells: Sequence[int] | NDArray[np.integer] | None = None,
    depth_scale: float | None = None,
) -> NDArray[np.bool_]:
    """The obvious Eq. 2: for each cell build the full ``M_dm(q)`` and compare it with ``O_dm``.

    ``depth`` is the observed image (m), ``eps`` the margin (m), ``invalid``
    how NaN and 0 pixels count (``"occupied"``: an obstacle at the camera;
    ``"free"``). Slow (one full-image comparison per cell); the reference for
    :func:`cforce.cobstacle.depth_map.c_obstacle`. With ``cells`` (flat
    indices) only those are checked and a 1-D array is returned. ``depth_scale``
    (m per unit, required for integer images) as in the fast path.
    """
    eps = check_eps(eps)
    check_invalid(invalid)
    obs = as_depth_metres(depth, atlas.image_shape, depth_scale).reshape(atlas.image_shape)
    unknown = np.isnan(obs) | (obs == 0)
    obs[unknown] = 0.0 if invalid == "occupied" else np.inf
    chosen = range(atlas.grid.n_cells) if cells is None else [int(c) for c in cells]
    result = np.array([bool(np.any(atlas.far_map(c) >= obs - eps)) for c in chosen], dtype=bool)
    return result.reshape(atlas.grid.shape) if cells is None else result
