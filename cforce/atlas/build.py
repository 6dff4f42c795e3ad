"""Building the layers of a :class:`cforce.atlas.atlas.ManipulatorDepthAtlas` by ray casting.

Each layer (the shapes that depend on the same joint coordinates) is cast at
every cell centre of its sub-grid (as a configuration:
:func:`cforce.configuration.grid_configuration`, ``(cos, sin)`` for an
unbounded joint), a chunk of sub-cells at a time
(:meth:`cforce.geometry.armdepth.ArmDepth.keyed_hits`: each primitive cast at
all the chunk's placements in one vectorised pass, the meshes rasterised in
one call); the coordinates the layer ignores are set to
the first cell centre of their axis (they do not move its shapes). The depths
are then quantised (see :mod:`cforce.atlas.atlas`): far rounded up, near rounded
down, so the stored arm is never thinner than the exact one.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from cforce.atlas.key import DEPTH_UNIT
from cforce.atlas.layer import MAX_LEVEL, AtlasLayer
from cforce.configuration import grid_configuration
from cforce.geometry.armdepth import ArmDepth, arm_depth_bound
from cforce.grid import CGrid
from cforce.progress import Progress


def group_layers(arm: ArmDepth) -> dict[tuple[int, ...], list[int]]:
    """Collision object indices grouped by the coordinates they depend on (sorted by axes)."""
    groups: dict[tuple[int, ...], list[int]] = {}
    for i, axes in enumerate(arm.axes):
        groups.setdefault(axes, []).append(i)
    return dict(sorted(groups.items(), key=lambda item: (len(item[0]), item[0])))


def quantise_far(depth: NDArray[np.float64], base: float, unit: float) -> NDArray[np.uint16]:
    """Smallest level whose depth ``base + level * unit`` is >= ``depth`` (rounded up)."""
    level = np.ceil((depth - base) / unit)
    level -= (base + (level - 1.0) * unit) >= depth
    level += (base + level * unit) < depth
    return np.clip(level, 0, MAX_LEVEL).astype(np.uint16)


def quantise_near(depth: NDArray[np.float64], base: float, unit: float) -> NDArray[np.uint16]:
    """Largest level whose depth ``base + level * unit`` is <= ``depth`` (rounded down)."""
    level = np.floor((depth - base) / unit)
    level += (base + (level + 1.0) * unit) <= depth
    level -= (base + level * unit) > depth
    return np.clip(level, 0, MAX_LEVEL).astype(np.uint16)


def depth_quantum(depth_bound: float) -> tuple[float, float]:
    """``(base, unit)`` of the quantisation: base 0 and unit 0.1 mm, or a larger unit
    when ``depth_bound`` (m, the arm's largest possible depth) exceeds 65,534 units."""
    span = 1.001 * float(depth_bound)
    unit = DEPTH_UNIT if span <= DEPTH_UNIT * (MAX_LEVEL - 1) else span / (MAX_LEVEL - 1)
    return 0.0, float(unit)


_CHUNK = 2048  # configurations cast together (bounds the scratch of the vectorised casting)
_CHUNK_TRIANGLES = 20_000  # triangles rasterised together, for layers with meshes (scratch)


def _sub_configurations(arm: ArmDepth, grid: CGrid, axes, shape, lo: int, hi: int) -> np.ndarray:
    """Configurations (``(hi - lo, nq)``) of sub-cells ``lo..hi - 1`` of a layer over ``axes``;
    the other coordinates at the first cell centre of their axis."""
    q = np.tile(np.array([ax[0] for ax in grid.axes]), (hi - lo, 1))
    if axes:
        multi = np.unravel_index(np.arange(lo, hi), shape)
        for a, i in zip(axes, multi, strict=True):
            q[:, a] = grid.axes[a][i]
    return np.array([grid_configuration(arm.model, row) for row in q]).reshape(hi - lo, -1)


def _cast_layer(
    arm: ArmDepth, grid: CGrid, axes, objects, base: float, unit: float, bar
) -> AtlasLayer:
    """One layer: its objects cast at every sub-cell, in chunks, quantised per chunk."""
    shape = tuple(grid.shape[a] for a in axes)
    n_sub = int(np.prod(shape, dtype=np.int64))
    pdtype = np.uint16 if arm.n_pixels <= MAX_LEVEL + 1 else np.uint32
    triangles = sum(arm.triangle_count(i) for i in objects)
    chunk = max(1, min(_CHUNK, _CHUNK_TRIANGLES // max(triangles, 1)))
    counts = np.zeros(n_sub, dtype=np.int64)
    pixel, near_q, far_q = [], [], []
    for lo in range(0, n_sub, chunk):
        hi = min(lo + chunk, n_sub)
        key, near, far = arm.keyed_hits(
            _sub_configurations(arm, grid, axes, shape, lo, hi), objects
        )
        counts[lo:hi] = np.bincount(key // arm.n_pixels, minlength=hi - lo)
        pixel.append((key % arm.n_pixels).astype(pdtype))
        near_q.append(quantise_near(near, base, unit))
        far_q.append(quantise_far(far, base, unit))
        bar.update(hi - lo)
    indptr = np.zeros(n_sub + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    return AtlasLayer(
        axes=axes,
        shape=shape,
        geometry=tuple(arm.names[i] for i in objects),
        indptr=indptr,
        pixel=np.concatenate(pixel),
        far=np.concatenate(far_q),
        near=np.concatenate(near_q),
        n_pixels=arm.n_pixels,
    )


def build_layers(
    arm: ArmDepth, grid: CGrid, progress: bool = False
) -> tuple[list[AtlasLayer], float, float, float]:
    """Cast every layer over its sub-grid. Returns ``(layers, base, unit, seconds)``."""
    start = time.perf_counter()
    base, unit = depth_quantum(arm_depth_bound(arm.model, arm.collision_model, arm.cam))
    groups = group_layers(arm)
    total = sum(int(np.prod([grid.shape[a] for a in axes], dtype=np.int64)) for axes in groups)
    with Progress(total, "manipulator depth atlas", "configuration", enabled=progress) as bar:
        layers = [
            _cast_layer(arm, grid, axes, objects, base, unit, bar)
            for axes, objects in groups.items()
        ]
    return layers, base, unit, time.perf_counter() - start
