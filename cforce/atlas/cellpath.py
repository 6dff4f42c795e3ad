"""The per-cell path of the C-obstacle, for images where much is near the camera.

The prefix search of :mod:`cforce.cobstacle.depth_map` costs one array write per
(cell, pixel) pair that satisfies Eq. 2; a wall or a person close to the
camera, or a blind sensor (invalid pixels count as occupied), makes that a
large share of the atlas. This path decides most cells from a few numbers each:

* **certainly occupied**: Eq. 2 holds on one of a few *probe* entries of the
  cell: its deepest entry and four entries spread over its pixel range;
* **certainly free**: the cell's largest far depth is below the threshold of
  every pixel in the bounding box of its pixels. The box is taken in tiles of
  ``TILE`` x ``TILE`` pixels and the smallest threshold over a box of tiles
  comes from a 2-D sparse table of tile minima (four look-ups per cell);
* the few others are checked entry by entry (cell-major).

Every test is exact (a sufficient condition, then the full check), so the
result equals Eq. 2; ``tests/cforce/test_cobstacle.py`` forces this path and
compares it with the naive loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cforce.atlas.layer import MAX_LEVEL, AtlasLayer

TILE = 8
"""Tile edge (pixels) of the free test's bounding boxes."""

_PROBE_FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)


@dataclass(frozen=True)
class CellSummary:
    """Per non-empty sub-cell of a layer: probes, deepest level and tile box.

    Attributes:
        cells: indices of the non-empty sub-cells.
        probe_pixel, probe_level: ``(m, n)`` pixel and far level of the probe entries.
        deep_level: ``(n,)`` the largest far level of each sub-cell.
        rows, cols: ``(2, n)`` first and last tile row / column of its pixels' box.
        row_log, col_log: ``(n,)`` floor(log2) of the box's height / width in tiles.
    """

    cells: NDArray[np.int64]
    probe_pixel: NDArray[np.int64]
    probe_level: NDArray[np.int64]
    deep_level: NDArray[np.int64]
    rows: NDArray[np.int64]
    cols: NDArray[np.int64]
    row_log: NDArray[np.int64]
    col_log: NDArray[np.int64]


def cell_summary(layer: AtlasLayer, width: int) -> CellSummary:
    """The :class:`CellSummary` of ``layer`` for an image ``width`` pixels wide (cached)."""
    key = f"_cell_summary_{width}"
    cached = layer.__dict__.get(key)
    if cached is not None:
        return cached
    cells = np.flatnonzero(layer.nonempty)
    if cells.size == 0:
        none = np.zeros(0, dtype=np.int64)
        empty = CellSummary(
            none, none.reshape(0, 0), none.reshape(0, 0), none, none, none, none, none
        )
        layer.__dict__[key] = empty
        return empty
    lo = layer.indptr[cells]
    last = layer.indptr[cells + 1] - 1
    _, deep_pixel, deep_level = layer.deepest
    probes = [lo + np.round(f * (last - lo)).astype(np.int64) for f in _PROBE_FRACTIONS]
    probe_pixel = np.vstack([deep_pixel, *[layer.pixel[p].astype(np.int64) for p in probes]])
    probe_level = np.vstack([deep_level, *[layer.far[p].astype(np.int64) for p in probes]])
    pixel = layer.pixel.astype(np.int64)
    row, col = pixel // width // TILE, pixel % width // TILE
    starts = layer.indptr[:-1][cells]
    rows = np.vstack([np.minimum.reduceat(row, starts), np.maximum.reduceat(row, starts)])
    cols = np.vstack([np.minimum.reduceat(col, starts), np.maximum.reduceat(col, starts)])
    summary = CellSummary(
        cells=cells,
        probe_pixel=probe_pixel,
        probe_level=probe_level,
        deep_level=deep_level,
        rows=rows,
        cols=cols,
        row_log=np.floor(np.log2(rows[1] - rows[0] + 1)).astype(np.int64),
        col_log=np.floor(np.log2(cols[1] - cols[0] + 1)).astype(np.int64),
    )
    layer.__dict__[key] = summary
    return summary


def tile_min_table(levels: NDArray[np.int64], image_shape: tuple[int, int]) -> NDArray[np.int64]:
    """2-D sparse table ``T[a, b, i, j]`` = min of ``levels`` over tiles ``i..i+2^a-1``,
    ``j..j+2^b-1`` (tiles of ``TILE`` x ``TILE`` pixels; ``MAX_LEVEL + 1`` off the image)."""
    h, w = image_shape
    th, tw = -(-h // TILE), -(-w // TILE)
    padded = np.full((th * TILE, tw * TILE), MAX_LEVEL + 1, dtype=np.int64)
    padded[:h, :w] = levels.reshape(h, w)
    tiles = padded.reshape(th, TILE, tw, TILE).min(axis=(1, 3))
    na, nb = int(np.log2(th)) + 1, int(np.log2(tw)) + 1
    table = np.full((na, nb, th, tw), MAX_LEVEL + 1, dtype=np.int64)
    table[0, 0] = tiles
    for a in range(1, na):
        s = 1 << (a - 1)
        table[a, 0, : th - s] = np.minimum(table[a - 1, 0, : th - s], table[a - 1, 0, s:])
    for a in range(na):
        for b in range(1, nb):
            s = 1 << (b - 1)
            table[a, b, :, : tw - s] = np.minimum(
                table[a, b - 1, :, : tw - s], table[a, b - 1, :, s:]
            )
    return table


def classify(
    layer: AtlasLayer, levels: NDArray[np.int64], image_shape: tuple[int, int]
) -> tuple[CellSummary, NDArray[np.bool_], NDArray[np.int64]]:
    """The cheap tests: ``(summary, hit, undecided)`` over ``summary.cells``.

    ``hit[k]`` is True when a probe of sub-cell ``summary.cells[k]`` satisfies
    Eq. 2; ``undecided`` are the positions (into ``summary.cells``) of the
    sub-cells neither hit nor certainly free.
    """
    summary = cell_summary(layer, image_shape[1])
    # probes, the deepest entry (row 0) first: most cells of a near wall stop there
    hit = summary.probe_level[0] >= levels[summary.probe_pixel[0]]
    rest = np.flatnonzero(~hit)
    if rest.size:
        probes = summary.probe_level[1:, rest] >= levels[summary.probe_pixel[1:, rest]]
        hit[rest] = probes.any(axis=0)
        rest = rest[~hit[rest]]
    if rest.size:
        table = tile_min_table(levels, image_shape)
        _, nb, th, tw = table.shape
        flat = table.reshape(-1)
        a, b = summary.row_log[rest], summary.col_log[rest]
        base = (a * nb + b) * (th * tw)
        r0 = summary.rows[0, rest] * tw
        r1 = (summary.rows[1, rest] - (1 << a) + 1) * tw
        c0 = summary.cols[0, rest]
        c1 = summary.cols[1, rest] - (1 << b) + 1
        box_min = np.minimum(
            np.minimum(flat[base + r0 + c0], flat[base + r1 + c0]),
            np.minimum(flat[base + r0 + c1], flat[base + r1 + c1]),
        )
        rest = rest[summary.deep_level[rest] >= box_min]  # the others are certainly free
    return summary, hit, rest


def layer_occupied_by_cell(
    layer: AtlasLayer,
    levels: NDArray[np.int64],
    image_shape: tuple[int, int],
    marks: int,
    occ: NDArray[np.bool_],
) -> bool:
    """Eq. 2 for every sub-cell of ``layer`` by the per-cell path (module docstring).

    ``levels`` are the per-pixel threshold levels; ``marks`` the number of
    writes the prefix search would make. Fills ``occ`` and returns True, or
    returns False (``occ`` untouched) when the cell-major remainder would read
    more entries than the prefix search writes.
    """
    if not layer.nonempty.any():
        return True
    summary, hit, rest = classify(layer, levels, image_shape)
    undecided = summary.cells[rest]
    lo = layer.indptr[undecided]
    lengths = layer.indptr[undecided + 1] - lo
    total = int(lengths.sum())
    if 8 * total > 5 * marks:  # ~8 array passes per entry here, ~5 per mark there
        return False
    occ[summary.cells[hit]] = True
    if total:
        starts = np.cumsum(lengths) - lengths
        entries = np.repeat(lo - starts, lengths) + np.arange(total)
        check = layer.far[entries] >= levels[layer.pixel[entries]]
        occ[undecided] = np.logical_or.reduceat(check, starts)  # every segment is non-empty
    return True
