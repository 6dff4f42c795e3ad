"""The depth-map C-obstacle (paper, Sec. II-A, Eq. 2) and the minimum-distance estimate.

A configuration ``q`` is in the C-obstacle when some pixel ``(x, y)`` satisfies

    M_dm(q)(x, y) >= O_dm(x, y) - eps                                   (Eq. 2)

with ``M_dm(q)`` the arm's far-side depth (:class:`cforce.atlas.atlas.ManipulatorDepthAtlas`)
and ``O_dm`` the observed depth image; the paper's estimate of the distance
between arm and obstacles is ``min over pixels of O_dm - M_dm(q)``
(:func:`depth_clearance`).

Observed depth conventions: camera-frame z in metres; ``inf`` means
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
pixels. When much of the image is near the camera (a wall, a blind sensor)
that many pairs hold; a per-cell path then decides most cells from a few
probes and bounds each (:mod:`cforce.atlas.cellpath`). The obvious per-cell
comparison of full depth maps, :func:`cforce.testing.cobstacle.c_obstacle_naive`,
is the reference they are tested against; they agree exactly (both compare the
same stored far depths with the same ``O - eps`` in float64).
The C-obstacle near one configuration only, for the control loop, is
:func:`cforce.cobstacle.local.local_cells`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.atlas.cellpath import layer_occupied_by_cell
from cforce.atlas.layer import MAX_LEVEL, AtlasLayer
from cforce.checks import as_depth_metres, nonnegative
from cforce.errors import InvalidInputError

INVALID_POLICIES = ("occupied", "free")
"""Accepted values of ``invalid``: how NaN and 0 depths are treated."""

_NO_LEVEL = MAX_LEVEL + 1  # a threshold level no entry reaches


def check_eps(eps: float) -> float:
    """The safety margin ``eps`` of Eq. 2 as a float (m); must be a finite number >= 0."""
    return nonnegative("eps", eps, "m")


def observed_depth(
    atlas: ManipulatorDepthAtlas,
    depth: ArrayLike,
    invalid: str = "occupied",
    depth_scale: float | None = None,
) -> NDArray[np.float64]:
    """The observed depth as a flat float64 array, invalid pixels resolved.

    Returns ``O`` of shape ``(H * W,)``: NaN and 0 become ``0.0`` (obstacle at
    the camera) with ``invalid="occupied"`` and ``inf`` with ``invalid="free"``.
    ``depth_scale`` (m per unit) is required for integer images, see
    :func:`cforce.checks.as_depth_metres`.

    Raises:
        InvalidInputError: shape differs from the atlas camera's (both named),
            a depth is negative, an integer image comes without ``depth_scale``,
            or ``invalid`` is not one of :data:`INVALID_POLICIES`.
    """
    check_invalid(invalid)
    obs = as_depth_metres(depth, atlas.image_shape, depth_scale)
    unknown = np.isnan(obs) | (obs == 0.0)
    obs[unknown] = 0.0 if invalid == "occupied" else np.inf
    return obs


def check_invalid(invalid: str) -> str:
    """``invalid`` unless it is not one of :data:`INVALID_POLICIES`."""
    if invalid not in INVALID_POLICIES:
        raise InvalidInputError(
            f"invalid must be one of {INVALID_POLICIES}, got {invalid!r}",
            name="invalid",
            value=invalid,
        )
    return invalid


def threshold_levels(
    atlas: ManipulatorDepthAtlas, threshold: NDArray[np.float64]
) -> NDArray[np.int64]:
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


def _layer_occupied(
    layer: AtlasLayer, levels: NDArray[np.int64], image_shape: tuple[int, int]
) -> NDArray[np.bool_]:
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
        needle = (pix[partial].astype(pm.key.dtype) << kd(16)) | (MAX_LEVEL - k[partial]).astype(
            pm.key.dtype
        )
        stop[partial] = np.searchsorted(pm.key, needle, side="right")
    lengths = stop - start
    total = int(lengths.sum())
    if total == 0:
        return occ
    heavy = total > _HEAVY_MARKS_PER_CELL * layer.n_sub
    if heavy and layer_occupied_by_cell(layer, levels, image_shape, total, occ):
        return occ
    nz = lengths > 0
    start, lengths = start[nz], lengths[nz]
    shift = start - (np.cumsum(lengths) - lengths)
    entries = np.repeat(shift, lengths) + np.arange(total)
    occ[pm.cell[entries]] = True
    return occ


_HEAVY_MARKS_PER_CELL = 32  # above this many (cell, pixel) pairs per cell, try the per-cell path


def c_obstacle(
    atlas: ManipulatorDepthAtlas,
    depth: ArrayLike,
    eps: float = 0.0,
    invalid: str = "occupied",
    depth_scale: float | None = None,
) -> NDArray[np.bool_]:
    """Eq. 2 over the whole grid: which cells can collide with what the camera sees.

    Args:
        atlas: the arm's depth atlas for this camera and grid.
        depth: observed depth image ``(H, W)``, camera-frame z in m (``inf``
            free, ``NaN``/``0`` invalid, see the module docstring).
        eps: safety margin of Eq. 2, m (finite, >= 0).
        invalid: ``"occupied"`` (invalid pixels hide an obstacle at the camera)
            or ``"free"`` (invalid pixels are ignored).
        depth_scale: metres per unit of ``depth``; required for an integer
            image (``0.001`` for uint16 millimetres, 0 then means no return).

    Returns:
        bool array of shape ``atlas.grid.shape``, True for C-obstacle cells.

    Cost: about 0.6 ms for the default scene (32^3 cells, 160 x 120 pixels, a
    person's arm in view; ``cforce bench``), a few ms when a wall fills the
    frame. The first call builds the atlas's lazy layouts (about a second);
    :meth:`ManipulatorDepthAtlas.prepare` does that ahead of a control loop.
    """
    eps = check_eps(eps)
    obs = observed_depth(atlas, depth, invalid, depth_scale)
    levels = threshold_levels(atlas, obs - eps)
    out = np.zeros(atlas.grid.shape, dtype=bool)
    for layer in atlas.layers:
        occ = _layer_occupied(layer, levels, atlas.image_shape)
        if occ.any():
            np.logical_or(out, layer.broadcast(occ, atlas.grid.shape), out=out)
    return out


def depth_clearance(
    atlas: ManipulatorDepthAtlas,
    depth: ArrayLike,
    invalid: str = "occupied",
    depth_scale: float | None = None,
) -> NDArray[np.float64]:
    """The paper's minimum-distance estimate ``min over pixels of O_dm - M_dm(q)``, m, per cell.

    Float array of shape ``atlas.grid.shape``; ``+inf`` where no pixel covered
    by the arm sees a finite depth. Eq. 2 holds for a cell exactly when its
    clearance is ``<= eps`` (up to one rounding of the subtraction). With
    ``invalid="occupied"`` an invalid pixel counts as ``O = 0``, so the clearance
    is minus the arm's far depth there. Runs over the pixel-major layout: only
    the entries of pixels that see something are read. ``depth_scale`` as in
    :func:`c_obstacle`.
    """
    obs = observed_depth(atlas, depth, invalid, depth_scale)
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
