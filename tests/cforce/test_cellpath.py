"""The per-cell path's pieces: the tile sparse table and the cell summaries."""

from __future__ import annotations

import numpy as np
import pytest

from cforce.atlas.atlas import MAX_LEVEL
from cforce.atlas.cellpath import TILE, tile_min_table


@pytest.mark.parametrize("shape", [(48, 64), (45, 61), (8, 8), (120, 160)])
def test_tile_table_gives_the_minimum_over_any_box_of_tiles(shape) -> None:
    rng = np.random.default_rng(shape[0])
    levels = rng.integers(0, MAX_LEVEL + 2, shape[0] * shape[1])
    table = tile_min_table(levels, shape)
    th, tw = -(-shape[0] // TILE), -(-shape[1] // TILE)
    image = np.full((th * TILE, tw * TILE), MAX_LEVEL + 1)
    image[: shape[0], : shape[1]] = levels.reshape(shape)
    for _ in range(200):
        r0, r1 = np.sort(rng.integers(0, th, 2))
        c0, c1 = np.sort(rng.integers(0, tw, 2))
        a = int(np.log2(r1 - r0 + 1))
        b = int(np.log2(c1 - c0 + 1))
        ra, cb = r1 - (1 << a) + 1, c1 - (1 << b) + 1
        got = min(
            table[a, b, r0, c0], table[a, b, ra, c0], table[a, b, r0, cb], table[a, b, ra, cb]
        )
        box = image[r0 * TILE : (r1 + 1) * TILE, c0 * TILE : (c1 + 1) * TILE]
        assert got == box.min()


def patchy_atlas(seed: int, image_shape=(24, 40)):
    """Sub-cells covering small rectangles of pixels (as an arm's silhouette does)."""
    from cforce.atlas.atlas import AtlasLayer, ManipulatorDepthAtlas
    from cforce.grid import CGrid

    rng = np.random.default_rng(seed)
    h, w = image_shape
    grid = CGrid([0.0, 0.0], [1.0, 1.0], (6, 7))
    pix, far, near, counts = [], [], [], []
    for _ in range(grid.n_cells):
        r0, c0 = rng.integers(0, h - 4), rng.integers(0, w - 6)
        rows, cols = np.meshgrid(
            np.arange(r0, r0 + rng.integers(1, 5)), np.arange(c0, c0 + rng.integers(1, 7))
        )
        p = np.unique((rows * w + cols).reshape(-1))
        f = rng.integers(500, 1500, p.size)
        pix.append(p)
        far.append(f)
        near.append(f - 100)
        counts.append(p.size)
    layer = AtlasLayer(
        axes=(0, 1),
        shape=grid.shape,
        geometry=("patch",),
        indptr=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        pixel=np.concatenate(pix).astype(np.uint16),
        far=np.concatenate(far).astype(np.uint16),
        near=np.concatenate(near).astype(np.uint16),
        n_pixels=h * w,
    )
    return ManipulatorDepthAtlas(grid, image_shape, [layer], base=0.0, unit=1e-3, key="patchy")


@pytest.mark.parametrize("seed", range(5))
def test_per_cell_path_decides_hits_free_cells_and_the_rest_exactly(seed) -> None:
    from cforce.atlas.cellpath import classify, layer_occupied_by_cell
    from cforce.cobstacle.depth_map import observed_depth, threshold_levels
    from cforce.testing.cobstacle import c_obstacle_naive

    atlas = patchy_atlas(seed)
    rng = np.random.default_rng(seed + 50)
    depth = np.full(atlas.image_shape, np.inf)  # a near object over part of the image
    r, c = rng.integers(0, 12), rng.integers(0, 20)
    depth[r : r + 12, c : c + 20] = rng.uniform(0.4, 1.6, (12, 20))[: 24 - r, : 40 - c]
    levels = threshold_levels(atlas, observed_depth(atlas, depth))
    layer = atlas.layers[0]
    summary, hit, undecided = classify(layer, levels, atlas.image_shape)
    free = summary.cells.size - hit.sum() - undecided.size
    assert hit.any() and free > 0 and undecided.size > 0  # all three kinds occur
    occ = np.zeros(layer.n_sub, dtype=bool)
    assert layer_occupied_by_cell(layer, levels, atlas.image_shape, 10**12, occ)
    np.testing.assert_array_equal(
        occ.reshape(atlas.grid.shape), c_obstacle_naive(atlas, depth, 0.0)
    )
