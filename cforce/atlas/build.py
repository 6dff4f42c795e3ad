"""Building the layers of a :class:`cforce.atlas.atlas.ManipulatorDepthAtlas` by ray casting.

Each layer (the shapes that depend on the same joint coordinates) is cast at
every cell centre of its sub-grid (as a configuration:
:func:`cforce.configuration.grid_configuration`, ``(cos, sin)`` for an
unbounded joint); the coordinates the layer ignores are set to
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


_CHUNK = 2048  # configurations cast between two quantisations (bounds the float64 scratch)


def build_layers(
    arm: ArmDepth, grid: CGrid, progress: bool = False
) -> tuple[list[AtlasLayer], float, float, float]:
    """Cast every layer over its sub-grid. Returns ``(layers, base, unit, seconds)``."""
    start = time.perf_counter()
    base, unit = depth_quantum(arm_depth_bound(arm.model, arm.collision_model, arm.cam))
    groups = group_layers(arm)
    q_ref = np.array([ax[0] for ax in grid.axes])
    subshapes = {axes: tuple(grid.shape[a] for a in axes) for axes in groups}
    total = sum(int(np.prod(s, dtype=np.int64)) for s in subshapes.values())
    pdtype = np.uint16 if arm.n_pixels <= MAX_LEVEL + 1 else np.uint32
    layers = []
    with Progress(total, "manipulator depth atlas", "configuration", enabled=progress) as bar:
        for axes, objects in groups.items():
            shape = subshapes[axes]
            n_sub = int(np.prod(shape, dtype=np.int64))
            counts = np.zeros(n_sub, dtype=np.int64)
            pixel, near_q, far_q = [], [], []
            chunk: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

            def flush(chunk=chunk, pixel=pixel, near_q=near_q, far_q=far_q) -> None:
                """Quantise the cast hits of ``chunk`` into the layer's uint16 parts."""
                if chunk:
                    pixel.append(np.concatenate([c[0] for c in chunk]).astype(pdtype))
                    near_q.append(quantise_near(np.concatenate([c[1] for c in chunk]), base, unit))
                    far_q.append(quantise_far(np.concatenate([c[2] for c in chunk]), base, unit))
                    chunk.clear()

            for s in range(n_sub):
                q = q_ref.copy()
                if axes:
                    multi = np.unravel_index(s, shape)
                    for a, i in zip(axes, multi, strict=True):
                        q[a] = grid.axes[a][i]
                hits = arm.hits(grid_configuration(arm.model, q), objects)
                counts[s] = hits[0].size
                chunk.append(hits)
                if len(chunk) == _CHUNK:
                    flush()
                bar.update(1)
            flush()
            indptr = np.zeros(n_sub + 1, dtype=np.int64)
            np.cumsum(counts, out=indptr[1:])
            empty = np.zeros(0, dtype=np.uint16)
            layers.append(
                AtlasLayer(
                    axes=axes,
                    shape=shape,
                    geometry=tuple(arm.names[i] for i in objects),
                    indptr=indptr,
                    pixel=np.concatenate(pixel) if pixel else empty.astype(pdtype),
                    far=np.concatenate(far_q) if far_q else empty,
                    near=np.concatenate(near_q) if near_q else empty,
                    n_pixels=arm.n_pixels,
                )
            )
    return layers, base, unit, time.perf_counter() - start
