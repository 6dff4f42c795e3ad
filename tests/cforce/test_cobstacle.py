"""Eq. 2 and the clearance estimate: the fast kernels against the obvious per-cell loops.

The atlases here are synthetic (random layers of random entries), so every
branch of the pixel-major prefix search is exercised: ties between the observed
depth and a stored far depth, invalid pixels, pixels the arm never covers,
layers over every subset of axes, empty sub-cells.
"""

from __future__ import annotations

from contextlib import contextmanager
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cforce.atlas.atlas import AtlasLayer, ManipulatorDepthAtlas
from cforce.cobstacle import depth_map as cobstacle
from cforce.cobstacle.depth_map import (
    c_obstacle,
    depth_clearance,
    observed_depth,
    threshold_levels,
)
from cforce.cobstacle.local import local_cells
from cforce.errors import InvalidInputError
from cforce.grid import CGrid
from cforce.testing.cobstacle import c_obstacle_naive

LAYER_AXES = [(), (0,), (1, 2), (0, 1, 2)]


def synthetic_atlas(
    seed: int, grid_shape=(4, 5, 3), image_shape=(6, 7), density=0.3
) -> ManipulatorDepthAtlas:
    """A random atlas: each layer covers a random subset of pixels per sub-cell."""
    rng = np.random.default_rng(seed)
    grid = CGrid([-1.0, -0.5, -2.0], [1.0, 0.5, 2.0], grid_shape)
    n_pix = image_shape[0] * image_shape[1]
    layers = []
    for axes in LAYER_AXES:
        shape = tuple(grid_shape[a] for a in axes)
        n_sub = int(np.prod(shape, dtype=int))
        pix, far, near, counts = [], [], [], []
        # the fixed layer is small and close to the camera, so that not every cell collides
        layer_density, deepest = (0.05, 300) if not axes else (density, 2000)
        for _ in range(n_sub):
            mask = rng.random(n_pix) < layer_density * rng.random()
            p = np.flatnonzero(mask)
            f = rng.integers(0, deepest, p.size)
            n = f - rng.integers(0, 300, p.size).clip(max=f)
            pix.append(p)
            far.append(f)
            near.append(n)
            counts.append(p.size)
        indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        layers.append(
            AtlasLayer(
                axes=axes,
                shape=shape,
                geometry=(f"shape{len(layers)}",),
                indptr=indptr,
                pixel=np.concatenate(pix).astype(np.uint16),
                far=np.concatenate(far).astype(np.uint16),
                near=np.concatenate(near).astype(np.uint16),
                n_pixels=n_pix,
            )
        )
    return ManipulatorDepthAtlas(grid, image_shape, layers, base=0.5, unit=1e-3, key="synthetic")


def random_depth(atlas: ManipulatorDepthAtlas, seed: int) -> np.ndarray:
    """Depths between the atlas's extremes, with exact ties to stored depths, NaN, 0 and inf."""
    rng = np.random.default_rng(seed)
    n = atlas.n_pixels
    depth = atlas.base + rng.random(n) * 2.2
    ties = rng.random(n) < 0.3
    depth[ties] = atlas.depth_of(rng.integers(0, 2000, ties.sum()))
    special = rng.choice([np.nan, 0.0, np.inf], size=n)
    pick = rng.random(n) < 0.15
    depth[pick] = special[pick]
    return depth.reshape(atlas.image_shape)


@contextmanager
def per_cell_path_forced():
    """Take the per-cell path of ``c_obstacle`` whenever it applies; counts its uses."""
    original = cobstacle.layer_occupied_by_cell
    used = {"per_cell": 0}

    def forced(layer, levels, image_shape, marks, occ):
        done = original(layer, levels, image_shape, 10**12, occ)
        used["per_cell"] += done
        return done

    with (
        mock.patch.object(cobstacle, "_HEAVY_MARKS_PER_CELL", 0),
        mock.patch.object(cobstacle, "layer_occupied_by_cell", forced),
    ):
        yield used


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("invalid", ["occupied", "free"])
def test_fast_c_obstacle_equals_naive(seed: int, invalid: str) -> None:
    atlas = synthetic_atlas(seed)
    depth = random_depth(atlas, seed + 100)
    for eps in (0.0, 0.001, 0.0375, 1.0):
        fast = c_obstacle(atlas, depth, eps, invalid)
        slow = c_obstacle_naive(atlas, depth, eps, invalid)
        assert fast.shape == atlas.grid.shape
        np.testing.assert_array_equal(fast, slow)
        with per_cell_path_forced() as used:
            np.testing.assert_array_equal(c_obstacle(atlas, depth, eps, invalid), slow)
        assert used["per_cell"] > 0
    # the test is not vacuous: some cells are free and some occupied
    deeper = np.where(np.isnan(depth) | (depth == 0), np.inf, depth + 1.2)
    mixed = c_obstacle(atlas, deeper, 0.0, invalid)
    np.testing.assert_array_equal(mixed, c_obstacle_naive(atlas, deeper, 0.0, invalid))
    assert mixed.any() and not mixed.all()


@pytest.mark.parametrize("seed", range(4))
def test_ties_count_as_collision(seed: int) -> None:
    """Eq. 2 is ``M >= O - eps``: an observed depth equal to the far depth collides."""
    atlas = synthetic_atlas(seed, density=0.2)
    cell = 7
    far = atlas.far_map(cell)
    depth = np.where(np.isfinite(far), far, np.inf)
    occ = c_obstacle(atlas, depth, 0.0).reshape(-1)
    assert occ[cell]
    # nudging every observed depth beyond the far depth frees that cell
    just_behind = np.where(np.isfinite(far), np.nextafter(far, np.inf), np.inf)
    assert not c_obstacle(atlas, just_behind, 0.0).reshape(-1)[cell]
    np.testing.assert_array_equal(
        c_obstacle(atlas, just_behind, 0.0), c_obstacle_naive(atlas, just_behind, 0.0)
    )


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("invalid", ["occupied", "free"])
@pytest.mark.parametrize("seen_fraction", [1.0, 0.05])  # cell-major and pixel-major paths
def test_depth_clearance_equals_naive(seed: int, invalid: str, seen_fraction: float) -> None:
    atlas = synthetic_atlas(seed)
    depth = random_depth(atlas, seed + 7)
    blank = np.random.default_rng(seed).random(depth.shape) > seen_fraction
    depth[blank] = np.inf
    clearance = depth_clearance(atlas, depth, invalid)
    obs = observed_depth(atlas, depth, invalid).reshape(atlas.image_shape)
    expected = np.array(
        [np.min(obs - atlas.far_map(c)) for c in range(atlas.grid.n_cells)]
    ).reshape(atlas.grid.shape)
    np.testing.assert_array_equal(clearance, expected)


def test_clearance_and_eq2_are_consistent() -> None:
    atlas = synthetic_atlas(3)
    depth = random_depth(atlas, 11)
    depth[np.isnan(depth) | (depth == 0)] = np.inf
    clearance = depth_clearance(atlas, depth)
    occ = c_obstacle(atlas, depth, 0.0)
    # with eps = 0, a cell is occupied exactly when min(O - M) <= 0
    np.testing.assert_array_equal(occ, clearance <= 0.0)
    assert occ.any() and not occ.all()


def test_no_arm_pixel_seen_gives_infinite_clearance() -> None:
    atlas = synthetic_atlas(1)
    depth = np.full(atlas.image_shape, np.inf)
    assert not c_obstacle(atlas, depth, 0.5).any()
    assert np.all(np.isposinf(depth_clearance(atlas, depth)))


def test_invalid_pixels_follow_the_policy() -> None:
    atlas = synthetic_atlas(2)
    for bad in (np.nan, 0.0):
        depth = np.full(atlas.image_shape, np.inf)
        depth[2, 3] = bad
        occupied = c_obstacle(atlas, depth, 0.0, invalid="occupied").reshape(-1)
        covers = np.array([np.isfinite(atlas.far_map(c)[2, 3]) for c in range(atlas.grid.n_cells)])
        np.testing.assert_array_equal(occupied, covers)
        assert covers.any() and not covers.all()
        assert not c_obstacle(atlas, depth, 0.0, invalid="free").any()


@pytest.mark.parametrize("seed, density", [(0, 0.3), (1, 0.3), (2, 0.3), (3, 0.02), (4, 0.05)])
def test_local_cells_agree_with_full_grid(seed: int, density: float) -> None:
    atlas = synthetic_atlas(seed, density=density)  # sparse atlases have empty sub-cells
    assert density > 0.1 or any((np.diff(layer.indptr) == 0).any() for layer in atlas.layers)
    depth = random_depth(atlas, seed + 3)
    full = c_obstacle(atlas, depth, 0.01)
    grid = atlas.grid
    rng = np.random.default_rng(seed)
    for k in range(8):
        span = grid.upper - grid.lower
        # inside the box, and (last three) outside it, where the plan is not cached
        q = (
            rng.uniform(grid.lower, grid.upper)
            if k < 5
            else grid.upper + rng.uniform(0, 0.3) * span
        )
        radius = float(rng.uniform(0.3, 1.5))
        local = local_cells(atlas, depth, q, radius, 0.01)
        centers = grid.centers
        within = np.linalg.norm(centers - q, axis=1) <= radius
        expected = np.flatnonzero(within & full.reshape(-1))
        got = np.ravel_multi_index(tuple(local.indices.T), grid.shape) if len(local.indices) else []
        np.testing.assert_array_equal(np.sort(got), expected)
        assert local.n_checked == int(within.sum())
        np.testing.assert_allclose(local.distances, np.linalg.norm(local.centers - q, axis=1))


def test_threshold_levels_match_depth_comparison() -> None:
    atlas = synthetic_atlas(0)
    levels = np.arange(0, 65536)
    depths = atlas.depth_of(levels)
    rng = np.random.default_rng(5)
    t = np.concatenate(
        [depths[rng.integers(0, 65536, 500)], rng.uniform(-1, 70, 500), [np.inf, -np.inf]]
    )
    k = threshold_levels(atlas, t)
    for ti, ki in zip(t, k, strict=True):
        ok = np.flatnonzero(depths >= ti)
        assert ki == (ok[0] if ok.size else 65536)


def test_bad_inputs_are_refused_with_clear_messages() -> None:
    atlas = synthetic_atlas(0)
    good = np.full(atlas.image_shape, 1.0)
    with pytest.raises(InvalidInputError, match=r"\(7, 6\).*\(6, 7\)"):
        c_obstacle(atlas, good.T, 0.0)
    negative = good.copy()
    negative[1, 2] = -0.5
    with pytest.raises(InvalidInputError, match="row 1, col 2.*-0.5"):
        c_obstacle(atlas, negative, 0.0)
    with pytest.raises(InvalidInputError, match="negative"):
        depth_clearance(atlas, np.full(atlas.image_shape, -np.inf))
    for eps in (-0.1, np.inf, np.nan, "a"):
        with pytest.raises(InvalidInputError, match="eps"):
            c_obstacle(atlas, good, eps)
    with pytest.raises(InvalidInputError, match="occupied"):
        c_obstacle(atlas, good, 0.0, invalid="unknown")
    with pytest.raises(InvalidInputError, match="radius"):
        local_cells(atlas, good, [0.0, 0.0, 0.0], -1.0)
    with pytest.raises(InvalidInputError, match=r"\(7, 6\).*\(6, 7\)"):
        local_cells(atlas, good.T, [0.0, 0.0, 0.0], 1.0)
    with pytest.raises(InvalidInputError, match=">= 0"):
        local_cells(atlas, np.full(atlas.image_shape, -1.0), [0.0, 0.0, 0.0], 5.0)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    eps=st.floats(0.0, 0.5, allow_nan=False),
    invalid=st.sampled_from(["occupied", "free"]),
    shape=st.tuples(st.integers(1, 4), st.integers(1, 3), st.integers(1, 4)),
)
def test_property_fast_equals_naive(seed: int, eps: float, invalid: str, shape) -> None:
    atlas = synthetic_atlas(seed, grid_shape=shape, image_shape=(3, 5), density=0.5)
    depth = random_depth(atlas, seed + 1)
    slow = c_obstacle_naive(atlas, depth, eps, invalid)
    np.testing.assert_array_equal(c_obstacle(atlas, depth, eps, invalid), slow)
    with per_cell_path_forced():
        np.testing.assert_array_equal(c_obstacle(atlas, depth, eps, invalid), slow)
