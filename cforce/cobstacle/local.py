"""The C-obstacle cells near the current configuration: what the control loop asks for.

"To reduce the computational requirements the repulsive force can be computed
only for C-Obstacle cells near to q" (paper, Sec. III). :func:`local_cells`
evaluates Eq. 2 (:mod:`cforce.cobstacle.depth_map`) on the cells whose centres lie within
a C-space radius of ``q``. Everything that does not depend on the depth image
(which cells, which (layer, sub-cell) pairs, which pixels, the far depths) is
gathered once per grid cell of ``q`` and radius into a cached plan, so while
``q`` stays in a cell a query costs a few array passes over those entries.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.checks import as_depth_metres
from cforce.cobstacle.depth_map import check_eps, check_invalid
from cforce.errors import InvalidInputError

_NO_PIXEL = np.zeros(0, dtype=np.int64)  # checks an image's shape and dtype, converts nothing


@dataclass(frozen=True)
class LocalCells:
    """The C-obstacle cells near a configuration (what the C-force needs, paper Sec. III).

    Attributes:
        indices: ``(M, N)`` multi-indices of the occupied cells within the radius.
        centers: ``(M, N)`` their centre configurations (rad).
        distances: ``(M,)`` C-space distance of each centre from ``q`` (rad).
        n_checked: number of cells within the radius that were checked.
    """

    indices: NDArray[np.int64]
    centers: NDArray[np.float64]
    distances: NDArray[np.float64]
    n_checked: int


@dataclass(frozen=True)
class _LocalPlan:
    """Everything of a local query that does not depend on the depth image, for the cells
    within ``radius`` of any point of one grid cell (a superset, cut per call)."""

    cells: NDArray[np.int64]  # (K, N) multi-indices
    centers: NDArray[np.float64]  # (K, N)
    inverse: NDArray[
        np.int64
    ]  # (K, layers) index of each cell's (layer, sub-cell) pair in the plan
    pair_start: NDArray[np.int64]  # (P,) first entry of each of the plan's pairs
    pair_nonempty: NDArray[np.bool_]  # (P,) whether the pair has any entry
    entry_far: NDArray[np.float64]  # (E + 1,) far depth of each entry, m; then -inf (a sentinel)
    entry_upix: NDArray[np.int64]  # (E + 1,) index of the entry's pixel in ``pixels``; then 0
    pixels: NDArray[np.int64]  # (U,) the distinct pixels of the plan


_PLAN_CACHE_SIZE = 64
_PLAN_LOCK = threading.Lock()  # threads of one process may share an atlas


def _grid_last(grid) -> NDArray[np.int64]:
    last = grid.__dict__.get("_last_index")
    if last is None:
        last = grid.__dict__["_last_index"] = np.asarray(grid.shape, dtype=np.int64) - 1
    return last


def _offsets(grid, radius: float) -> NDArray[np.int64]:
    """Integer cell offsets whose centres lie within ``radius`` + half a cell diagonal."""
    reach = radius + 0.5 * float(np.linalg.norm(grid.cell_size)) + 1e-12
    half = grid.offset_half_widths(radius, reach)
    mesh = np.meshgrid(*[np.arange(-h, h + 1) for h in half], indexing="ij")
    offs = np.stack([m.reshape(-1) for m in mesh], axis=1)
    return offs[np.linalg.norm(offs * grid.cell_size, axis=1) <= reach]


def _local_plan(
    atlas: ManipulatorDepthAtlas, index: tuple[int, ...], radius: float, q: NDArray[np.float64]
) -> _LocalPlan:
    """The plan for ``q`` in cell ``index``; cached when ``q`` lies inside the grid's box."""
    grid = atlas.grid
    inside = bool(np.all(q >= grid.lower) and np.all(q <= grid.upper))
    cache = atlas.__dict__.setdefault("_local_plans", {})
    key = (index, radius)
    plan = cache.get(key) if inside else None
    if plan is not None:
        return plan
    if inside:
        # q is within half a cell diagonal of its cell's centre, so every cell within
        # radius of q has its centre within radius + half a diagonal of that centre
        cells = np.asarray(index) + _offsets(grid, radius)
    else:
        # q off the grid: all cells whose index box can reach within radius of q
        lo = np.floor((q - radius - grid.lower) / grid.cell_size - 0.5).astype(np.int64)
        hi = np.ceil((q + radius - grid.lower) / grid.cell_size - 0.5).astype(np.int64)
        lo = np.clip(lo, 0, np.asarray(grid.shape) - 1)
        hi = np.clip(hi, 0, np.asarray(grid.shape) - 1)
        mesh = np.meshgrid(
            *[np.arange(a, b + 1) for a, b in zip(lo, hi, strict=True)], indexing="ij"
        )
        cells = np.stack([m.reshape(-1) for m in mesh], axis=1)
    cells = cells[np.all((cells >= 0) & (cells < np.asarray(grid.shape)), axis=1)]
    strides, offsets, indptr = atlas.pair_tables
    pairs = cells @ strides + offsets
    unique, inverse = np.unique(pairs, return_inverse=True)
    lo = indptr[unique]
    lengths = indptr[unique + 1] - lo
    total = int(lengths.sum())
    entries = np.repeat(lo - (np.cumsum(lengths) - lengths), lengths) + np.arange(total)
    pixel, far = atlas.entry_arrays
    pixels, entry_upix = np.unique(pixel[entries], return_inverse=True)
    plan = _LocalPlan(
        cells=cells.astype(np.int64),
        centers=grid.lower + (cells + 0.5) * grid.cell_size,
        inverse=inverse.reshape(pairs.shape).astype(np.int64),
        pair_start=(np.cumsum(lengths) - lengths).astype(np.int64),
        pair_nonempty=lengths > 0,
        entry_far=np.append(atlas.depth_of(far[entries]), -np.inf),
        entry_upix=np.append(entry_upix.astype(np.int64), 0),
        pixels=pixels.astype(np.int64),
    )
    if inside:
        with _PLAN_LOCK:
            while len(cache) >= _PLAN_CACHE_SIZE:
                cache.pop(next(iter(cache)))
            cache[key] = plan
    return plan


def local_cells(
    atlas: ManipulatorDepthAtlas,
    depth: ArrayLike,
    q: ArrayLike,
    radius: float,
    eps: float = 0.0,
    invalid: str = "occupied",
    depth_scale: float | None = None,
) -> LocalCells:
    """Eq. 2 on the cells whose centres lie within ``radius`` (rad, Euclidean) of ``q`` only.

    Agrees with ``c_obstacle(atlas, depth, eps, invalid)`` on those cells; the
    work is proportional to the pixels the arm covers in them. Only those
    pixels of ``depth`` are read (and checked for negative values). The part
    that does not depend on the image (which cells, pairs and pixels) is cached
    per grid cell of ``q`` and radius, so a control loop pays it once per cell.
    ``depth_scale`` (m per unit) as in :func:`~cforce.cobstacle.depth_map.c_obstacle`.
    """
    eps = check_eps(eps)
    check_invalid(invalid)
    try:
        radius = float(radius)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"radius must be a number (rad), got {radius!r}", name="radius", value=radius
        ) from exc
    if not math.isfinite(radius) or radius <= 0:
        raise InvalidInputError(
            f"radius must be positive and finite (rad), got {radius}", name="radius", value=radius
        )
    as_depth_metres(depth, atlas.image_shape, depth_scale, pixels=_NO_PIXEL)  # shape, dtype
    grid = atlas.grid
    qq = np.asarray(q, dtype=float).reshape(-1)
    if qq.size != grid.ndim or not np.isfinite(qq).all():
        raise InvalidInputError(
            f"q must hold {grid.ndim} finite values (rad), got {qq}", name="q", value=qq
        )
    # grid.index_of(qq), inlined: the cell containing q, clipped onto the grid
    index = np.minimum(
        np.maximum(((qq - grid.lower) // grid.cell_size).astype(np.int64), 0), _grid_last(grid)
    )
    plan = _local_plan(atlas, tuple(index.tolist()), radius, qq)
    diff = plan.centers - qq
    dist = np.sqrt(np.einsum("ij,ij->i", diff, diff))
    near = np.flatnonzero(dist <= radius)
    obs = as_depth_metres(depth, atlas.image_shape, depth_scale, pixels=plan.pixels)
    unknown = np.isnan(obs) | (obs == 0.0)
    if unknown.any():
        obs[unknown] = 0.0 if invalid == "occupied" else np.inf
    # Eq. 2 on every entry of the plan (a superset of the cells within the radius: fewer
    # numpy calls than gathering the exact subset), then one OR per (layer, sub-cell) pair
    if plan.pixels.size:
        hit = plan.entry_far >= (obs - eps)[plan.entry_upix]
        occ_pair = np.logical_or.reduceat(hit, plan.pair_start) & plan.pair_nonempty
        occ = occ_pair[plan.inverse[near]].any(axis=1)
    else:  # the arm covers no pixel in any of these cells
        occ = np.zeros(near.size, dtype=bool)
    cells = plan.cells[near]
    centers = plan.centers[near]
    dist = dist[near]
    return LocalCells(
        indices=cells[occ],
        centers=centers[occ],
        distances=dist[occ],
        n_checked=int(len(cells)),
    )
