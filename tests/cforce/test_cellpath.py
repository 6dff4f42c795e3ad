"""The per-cell path's pieces: the tile sparse table and the cell summaries."""

from __future__ import annotations

import numpy as np
import pytest

from cforce.atlas import MAX_LEVEL
from cforce.cellpath import TILE, tile_min_table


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
