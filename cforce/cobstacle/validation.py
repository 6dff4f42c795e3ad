"""Checking the depth-map C-obstacle against Coal's exact one, cell by cell.

Eq. 2 samples the image at pixel centres, so where the arm meets an obstacle's
shadow in a sliver narrower than the gap between two pixel rays, the depth map
cannot see it. The gap at camera depth ``z`` is one pixel footprint ``z / f``
(:meth:`PinholeCamera.pixel_footprint`) along a row and 1.4 of it along a
diagonal. Cells whose exact signed distance ``d`` lies within a *band*
``|d| <= band_pixels * footprint(z)`` may go either way; outside the band the
two must agree: no miss (``d < -band``: Eq. 2 must report the cell) and no
false alarm (``d > band``: Eq. 2 must leave it free).

The depth ``z`` of a cell is the largest far depth of the arm on any pixel in
that cell (:func:`cell_max_depth`): every point of the arm that the camera
sees lies at most that deep, so its footprint bounds the ray gap near the
contact. A cell whose arm covers no pixel gets ``+inf`` (always in the band:
the camera cannot judge it).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.errors import InvalidInputError


def cell_max_depth(atlas: ManipulatorDepthAtlas) -> NDArray[np.float64]:
    """Per cell, the arm's largest far depth (m) over its pixels; ``-inf`` if it covers none."""
    out = np.full(atlas.grid.shape, -np.inf)
    for layer in atlas.layers:
        nonempty = np.diff(layer.indptr) > 0
        if not nonempty.any():
            continue
        best = np.full(layer.n_sub, -np.inf)
        best[nonempty] = np.maximum.reduceat(atlas.depth_of(layer.far), layer.indptr[:-1][nonempty])
        np.maximum(out, layer.broadcast(best, atlas.grid.shape), out=out)
    return out


@dataclass(frozen=True)
class Agreement:
    """How a depth-map C-obstacle compares with the exact one.

    Attributes:
        n_cells: cells compared.
        band_fraction: fraction of the cells inside the band (undecidable from pixels).
        agreement_outside_band: fraction of the cells outside the band on which both agree.
        misses_outside_band: cells the exact C-obstacle holds (``d < -band``) but Eq. 2 misses.
        false_alarms_outside_band: cells Eq. 2 reports with ``d > band``.
        misses_in_band, false_alarms_in_band: the same inside the band (allowed).
        occupied_fraction, exact_fraction: fraction of cells in each C-obstacle.
    """

    n_cells: int
    band_fraction: float
    agreement_outside_band: float
    misses_outside_band: int
    false_alarms_outside_band: int
    misses_in_band: int
    false_alarms_in_band: int
    occupied_fraction: float
    exact_fraction: float

    def as_dict(self) -> dict[str, float | int]:
        """The figures as a plain dictionary."""
        return asdict(self)


def compare_with_exact(
    atlas: ManipulatorDepthAtlas,
    cam,
    occupied: ArrayLike,
    exact_distance: ArrayLike,
    band_pixels: float = 2.0,
    cells: ArrayLike | None = None,
) -> Agreement:
    """Compare ``occupied`` (Eq. 2 with ``eps = 0``) with the exact signed distances (m).

    The exact C-obstacle is ``exact_distance <= 0``; the band is
    ``band_pixels * cam.pixel_footprint(cell_max_depth(atlas))`` wide on each side.
    ``cells`` (flat indices) restricts the comparison to a subsample of the
    grid, as checked by ``exact_c_obstacle(..., cells=cells)``; default all.
    """
    occ = np.asarray(occupied, dtype=bool)
    dist = np.asarray(exact_distance, dtype=float)
    if occ.shape != atlas.grid.shape or dist.shape != atlas.grid.shape:
        raise InvalidInputError(
            f"occupied {occ.shape} and exact_distance {dist.shape} must have the grid's "
            f"shape {atlas.grid.shape}"
        )
    depth = cell_max_depth(atlas)
    band = np.where(
        np.isfinite(depth), band_pixels * cam.pixel_footprint(np.maximum(depth, 0.0)), np.inf
    )
    if cells is not None:
        chosen = np.asarray(cells, dtype=np.int64).reshape(-1)
        occ, dist, band = (
            occ.reshape(-1)[chosen],
            dist.reshape(-1)[chosen],
            band.reshape(-1)[chosen],
        )
    inside = np.abs(dist) <= band
    exact = dist <= 0.0
    miss = exact & ~occ
    false = occ & ~exact
    outside = ~inside
    n_out = int(outside.sum())
    agree_out = int((outside & (occ == exact)).sum())
    return Agreement(
        n_cells=int(occ.size),
        band_fraction=float(inside.mean()),
        agreement_outside_band=agree_out / n_out if n_out else 1.0,
        misses_outside_band=int((miss & outside).sum()),
        false_alarms_outside_band=int((false & outside).sum()),
        misses_in_band=int((miss & inside).sum()),
        false_alarms_in_band=int((false & inside).sum()),
        occupied_fraction=float(occ.mean()),
        exact_fraction=float(exact.mean()),
    )
