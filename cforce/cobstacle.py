"""The depth-map C-obstacle (paper, Sec. II-A, Eq. 2) and the minimum-distance estimate.

A configuration ``q`` is in the C-obstacle when some pixel ``(x, y)`` satisfies

    M_dm(q)(x, y) >= O_dm(x, y) - eps                                   (Eq. 2)

with ``M_dm(q)`` the arm's far-side depth (:class:`cforce.atlas.ManipulatorDepthAtlas`)
and ``O_dm`` the observed depth image; the paper's estimate of the distance
between arm and obstacles is ``min over pixels of O_dm - M_dm(q)``
(:func:`depth_clearance`).

Observed depth conventions (DESIGN.md): camera-frame z in metres; ``inf`` means
nothing was seen on that pixel (free); ``NaN`` and ``0`` mean *no valid return*.
With ``invalid="occupied"`` (the default, the safe choice) such a pixel is
treated as an obstacle surface at the camera itself, ``O = 0``: everything
along its ray is grey area, so every cell whose arm covers that pixel is
occupied. With ``invalid="free"`` those pixels are ignored, like ``inf``.
Negative depths are refused.

:func:`c_obstacle` evaluates Eq. 2 over the whole grid in time proportional to
the number of (cell, pixel) pairs that satisfy it: per pixel, the cells whose
far depth reaches ``O - eps`` are a prefix of the atlas's pixel-major list
(sorted by decreasing far depth), found with one ``searchsorted`` over all
pixels. :func:`c_obstacle_naive` is the obvious per-cell comparison of full
depth maps; the two agree exactly (both compare the same stored far depths
with the same ``O - eps`` in float64).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.atlas import MAX_LEVEL, AtlasLayer, ManipulatorDepthAtlas
from cforce.errors import InvalidInputError

INVALID_POLICIES = ("occupied", "free")
"""Accepted values of ``invalid``: how NaN and 0 depths are treated."""

_NO_LEVEL = MAX_LEVEL + 1  # a threshold level no entry reaches


def check_eps(eps: float) -> float:
    """The safety margin ``eps`` of Eq. 2 as a float (m); must be finite and >= 0."""
    try:
        value = float(eps)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"eps must be a number (m), got {eps!r}") from exc
    if not math.isfinite(value) or value < 0:
        raise InvalidInputError(f"eps must be finite and >= 0 (m), got {eps!r}")
    return value


def observed_depth(
    atlas: ManipulatorDepthAtlas, depth: ArrayLike, invalid: str = "occupied"
) -> NDArray[np.float64]:
    """The observed depth as a flat float64 array, invalid pixels resolved.

    Returns ``O`` of shape ``(H * W,)``: NaN and 0 become ``0.0`` (obstacle at
    the camera) with ``invalid="occupied"`` and ``inf`` with ``invalid="free"``.

    Raises:
        InvalidInputError: shape differs from the atlas camera's (both named),
            a depth is negative, or ``invalid`` is not one of :data:`INVALID_POLICIES`.
    """
    if invalid not in INVALID_POLICIES:
        raise InvalidInputError(f"invalid must be one of {INVALID_POLICIES}, got {invalid!r}")
    arr = np.asarray(depth)
    if arr.shape != atlas.image_shape:
        raise InvalidInputError(
            f"depth image has shape {arr.shape}, the atlas camera's image is {atlas.image_shape} (H, W)"
        )
    if not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise InvalidInputError(f"depth image must hold real numbers (m), got dtype {arr.dtype}")
    obs = np.array(arr, dtype=np.float64).reshape(-1)
    bad = obs < 0  # NaN compares False
    if bad.any():
        k = int(np.argmax(bad))
        raise InvalidInputError(
            f"depth must be >= 0 (m) or NaN/inf; pixel (row {k // atlas.image_shape[1]}, "
            f"col {k % atlas.image_shape[1]}) holds {obs[k]} ({int(bad.sum())} negative pixels)"
        )
    unknown = np.isnan(obs) | (obs == 0.0)
    obs[unknown] = 0.0 if invalid == "occupied" else np.inf
    return obs


def threshold_levels(atlas: ManipulatorDepthAtlas, threshold: NDArray[np.float64]) -> NDArray[np.int64]:
    """Per pixel, the smallest stored far level whose depth is >= ``threshold`` (m).

    ``base + level * unit >= threshold`` is evaluated in float64 exactly as
    :meth:`ManipulatorDepthAtlas.depth_of` computes depths, so comparing levels
    is the same as comparing depths. Infinite thresholds give ``65536`` (no entry).
    """
    with np.errstate(invalid="ignore"):
        level = np.ceil((threshold - atlas.base) / atlas.unit)
    np.clip(level, -1, _NO_LEVEL, out=level)  # -inf -> -1 (every entry), +inf -> none
    level[np.isnan(level)] = _NO_LEVEL
    level -= (atlas.base + (level - 1.0) * atlas.unit) >= threshold
    level += (atlas.base + level * atlas.unit) < threshold
    np.clip(level, 0, _NO_LEVEL, out=level)
    return level.astype(np.int64)


def _layer_occupied(layer: AtlasLayer, levels: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Eq. 2 for every sub-cell of one layer, given the per-pixel threshold levels."""
    occ = np.zeros(layer.n_sub, dtype=bool)
    pix = layer.covered_pixels
    k = levels[pix]
    seen = k <= MAX_LEVEL
    if not seen.any():
        return occ
    pix, k = pix[seen], k[seen]
    pm = layer.by_pixel
    start = pm.start[pix]
    end = pm.start[pix + 1]
    max_level = MAX_LEVEL - (pm.key[start] & 0xFFFF).astype(np.int64)  # first entry: deepest far
    min_level = MAX_LEVEL - (pm.key[end - 1] & 0xFFFF).astype(np.int64)  # last entry: shallowest
    stop = np.where(k <= min_level, end, start)
    partial = np.flatnonzero((k > min_level) & (k <= max_level))
    if partial.size:
        kd = pm.key.dtype.type
        needle = (pix[partial].astype(pm.key.dtype) << kd(16)) | (MAX_LEVEL - k[partial]).astype(pm.key.dtype)
        stop[partial] = np.searchsorted(pm.key, needle, side="right")
    lengths = stop - start
    total = int(lengths.sum())
    if total == 0:
        return occ
    if total > _HEAVY_MARKS_PER_CELL * layer.n_sub and _layer_occupied_by_cell(layer, levels, total, occ):
        return occ
    nz = lengths > 0
    start, lengths = start[nz], lengths[nz]
    shift = start - (np.cumsum(lengths) - lengths)
    entries = np.repeat(shift, lengths) + np.arange(total)
    occ[pm.cell[entries]] = True
    return occ


_HEAVY_MARKS_PER_CELL = 8  # above this many (cell, pixel) pairs per cell, try the per-cell path


def _layer_occupied_by_cell(
    layer: AtlasLayer, levels: NDArray[np.int64], marks: int, occ: NDArray[np.bool_]
) -> bool:
    """The per-cell path for images where much is near the camera (a wall, invalid pixels).

    First each sub-cell's deepest entry decides it when that pixel already sees
    the arm's far side (one comparison per sub-cell); the undecided sub-cells
    are then checked entry by entry, cell-major, when that reads fewer entries
    than marking the ``marks`` prefix entries would. Fills ``occ`` and returns
    True, or returns False (``occ`` untouched) to let the caller mark prefixes.
    """
    nonempty, deep_pixel, deep_level = layer.deepest
    decided = np.zeros(layer.n_sub, dtype=bool)
    decided[nonempty] = deep_level >= levels[deep_pixel]
    undecided = np.flatnonzero(~decided & layer.nonempty)
    lo = layer.indptr[undecided]
    lengths = layer.indptr[undecided + 1] - lo
    total = int(lengths.sum())
    if 8 * total > 5 * marks:  # ~8 array passes per entry here, ~5 per mark there
        return False
    occ[decided] = True
    if total:
        entries = np.repeat(lo - (np.cumsum(lengths) - lengths), lengths) + np.arange(total)
        hit = layer.far[entries] >= levels[layer.pixel[entries]]
        starts = np.cumsum(lengths) - lengths
        occ[undecided] = np.logical_or.reduceat(hit, starts)  # every segment is non-empty
    return True


def c_obstacle(
    atlas: ManipulatorDepthAtlas, depth: ArrayLike, eps: float = 0.0, invalid: str = "occupied"
) -> NDArray[np.bool_]:
    """Eq. 2 over the whole grid: which cells can collide with what the camera sees.

    Args:
        atlas: the arm's depth atlas for this camera and grid.
        depth: observed depth image ``(H, W)``, camera-frame z in m (``inf``
            free, ``NaN``/``0`` invalid, see the module docstring).
        eps: safety margin of Eq. 2, m (finite, >= 0).
        invalid: ``"occupied"`` (invalid pixels hide an obstacle at the camera)
            or ``"free"`` (invalid pixels are ignored).

    Returns:
        bool array of shape ``atlas.grid.shape``, True for C-obstacle cells.
    """
    eps = check_eps(eps)
    obs = observed_depth(atlas, depth, invalid)
    levels = threshold_levels(atlas, obs - eps)
    out = np.zeros(atlas.grid.shape, dtype=bool)
    for layer in atlas.layers:
        occ = _layer_occupied(layer, levels)
        if occ.any():
            np.logical_or(out, layer.broadcast(occ, atlas.grid.shape), out=out)
    return out


def depth_clearance(
    atlas: ManipulatorDepthAtlas, depth: ArrayLike, invalid: str = "occupied"
) -> NDArray[np.float64]:
    """The paper's minimum-distance estimate ``min over pixels of O_dm - M_dm(q)``, m, per cell.

    Float array of shape ``atlas.grid.shape``; ``+inf`` where no pixel covered
    by the arm sees a finite depth. Eq. 2 holds for a cell exactly when its
    clearance is ``<= eps`` (up to one rounding of the subtraction). With
    ``invalid="occupied"`` an invalid pixel counts as ``O = 0``, so the clearance
    is minus the arm's far depth there. Runs over the pixel-major layout: only
    the entries of pixels that see something are read.
    """
    obs = observed_depth(atlas, depth, invalid)
    out = np.full(atlas.grid.shape, np.inf)
    for layer in atlas.layers:
        pix = layer.covered_pixels
        seen = obs[pix]
        finite = np.isfinite(seen)
        pix, seen = pix[finite], seen[finite]
        if pix.size == 0:
            continue
        pm = layer.by_pixel
        start = pm.start[pix]
        lengths = pm.start[pix + 1] - start
        total = int(lengths.sum())
        best = np.full(layer.n_sub, np.inf)
        if 4 * total > layer.n_entries:  # much is seen: one cell-major pass is cheaper
            gap = obs[layer.pixel] - atlas.depth_of(layer.far)
            best[layer.nonempty] = np.minimum.reduceat(gap, layer.indptr[:-1][layer.nonempty])
        else:  # only the entries of the pixels that see something
            entries = np.repeat(start - (np.cumsum(lengths) - lengths), lengths) + np.arange(total)
            level = MAX_LEVEL - (pm.key[entries] & 0xFFFF).astype(np.int64)
            gap = np.repeat(seen, lengths) - atlas.depth_of(level)
            np.minimum.at(best, pm.cell[entries], gap)
        np.minimum(out, layer.broadcast(best, atlas.grid.shape), out=out)
    return out


def c_obstacle_naive(
    atlas: ManipulatorDepthAtlas,
    depth: ArrayLike,
    eps: float = 0.0,
    invalid: str = "occupied",
    cells: Sequence[int] | NDArray[np.integer] | None = None,
) -> NDArray[np.bool_]:
    """The obvious Eq. 2: for each cell build the full ``M_dm(q)`` and compare it with ``O_dm``.

    Slow (one full-image comparison per cell); the reference for :func:`c_obstacle`.
    With ``cells`` (flat indices) only those are checked and a 1-D array is returned.
    """
    eps = check_eps(eps)
    if invalid not in INVALID_POLICIES:
        raise InvalidInputError(f"invalid must be one of {INVALID_POLICIES}, got {invalid!r}")
    obs = np.array(depth, dtype=np.float64)
    if obs.shape != atlas.image_shape:
        raise InvalidInputError(f"depth image has shape {obs.shape}, the atlas camera's is {atlas.image_shape}")
    if np.any(obs < 0):
        raise InvalidInputError("depth must be >= 0 (m) or NaN/inf")
    unknown = np.isnan(obs) | (obs == 0)
    obs[unknown] = 0.0 if invalid == "occupied" else np.inf
    chosen = range(atlas.grid.n_cells) if cells is None else [int(c) for c in cells]
    result = np.array([bool(np.any(atlas.far_map(c) >= obs - eps)) for c in chosen], dtype=bool)
    return result.reshape(atlas.grid.shape) if cells is None else result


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
    inverse: NDArray[np.int64]  # (K, layers) index of each cell's (layer, sub-cell) pair in the plan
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
        # every point of the cell is within half a diagonal of its centre, which the
        # offsets' reach (radius + one diagonal) covers
        cells = np.asarray(index) + grid.neighborhood_offsets(radius)
    else:
        # q off the grid: all cells whose index box can reach within radius of q
        lo = np.floor((q - radius - grid.lower) / grid.cell_size - 0.5).astype(np.int64)
        hi = np.ceil((q + radius - grid.lower) / grid.cell_size - 0.5).astype(np.int64)
        lo = np.clip(lo, 0, np.asarray(grid.shape) - 1)
        hi = np.clip(hi, 0, np.asarray(grid.shape) - 1)
        mesh = np.meshgrid(*[np.arange(a, b + 1) for a, b in zip(lo, hi, strict=True)], indexing="ij")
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
) -> LocalCells:
    """Eq. 2 on the cells whose centres lie within ``radius`` (rad, Euclidean) of ``q`` only.

    Agrees with ``c_obstacle(atlas, depth, eps, invalid)`` on those cells; the
    work is proportional to the pixels the arm covers in them. Only those
    pixels of ``depth`` are read (and checked for negative values). The part
    that does not depend on the image (which cells, pairs and pixels) is cached
    per grid cell of ``q`` and radius, so a control loop pays it once per cell.
    """
    eps = check_eps(eps)
    if invalid not in INVALID_POLICIES:
        raise InvalidInputError(f"invalid must be one of {INVALID_POLICIES}, got {invalid!r}")
    try:
        radius = float(radius)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"radius must be a number (rad), got {radius!r}") from exc
    if not math.isfinite(radius) or radius <= 0:
        raise InvalidInputError(f"radius must be positive and finite (rad), got {radius}")
    arr = np.asarray(depth)
    if arr.shape != atlas.image_shape:
        raise InvalidInputError(
            f"depth image has shape {arr.shape}, the atlas camera's image is {atlas.image_shape} (H, W)"
        )
    grid = atlas.grid
    qq = np.asarray(q, dtype=float).reshape(-1)
    if qq.size != grid.ndim or not np.isfinite(qq).all():
        raise InvalidInputError(f"q must hold {grid.ndim} finite values (rad), got {qq}")
    # grid.index_of(qq), inlined: the cell containing q, clipped onto the grid
    index = np.minimum(np.maximum(((qq - grid.lower) // grid.cell_size).astype(np.int64), 0), _grid_last(grid))
    plan = _local_plan(atlas, tuple(index.tolist()), radius, qq)
    diff = plan.centers - qq
    dist = np.sqrt(np.einsum("ij,ij->i", diff, diff))
    near = np.flatnonzero(dist <= radius)
    obs = np.asarray(arr.reshape(-1)[plan.pixels], dtype=np.float64)
    if np.any(obs < 0):
        k = int(plan.pixels[np.argmax(obs < 0)])
        raise InvalidInputError(
            f"depth must be >= 0 (m) or NaN/inf; pixel (row {k // atlas.image_shape[1]}, "
            f"col {k % atlas.image_shape[1]}) holds {arr.reshape(-1)[k]}"
        )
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
