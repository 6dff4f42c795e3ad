"""Building the layers of a :class:`cforce.atlas.ManipulatorDepthAtlas` by ray casting.

Each layer (the shapes that depend on the same joint coordinates) is cast at
every cell centre of its sub-grid; the coordinates the layer ignores are set to
the first cell centre of their axis (they do not move its shapes). The depths
are then quantised (see :mod:`cforce.atlas`): far rounded up, near rounded
down, so the stored arm is never thinner than the exact one.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from cforce.armdepth import ArmDepth, merge_hits
from cforce.atlas import DEPTH_UNIT, MAX_LEVEL, AtlasLayer
from cforce.grid import CGrid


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


def depth_quantum(near_min: float, far_max: float) -> tuple[float, float]:
    """``(base, unit)``: base the smallest near depth floored to 1 mm; unit 0.1 mm, or
    larger when the depth span does not fit in 65,535 levels."""
    if not np.isfinite(near_min):
        return 0.0, DEPTH_UNIT
    base = float(np.floor(near_min * 1000.0) / 1000.0)
    span = far_max - base
    unit = DEPTH_UNIT if span <= DEPTH_UNIT * (MAX_LEVEL - 1) else span / (MAX_LEVEL - 1)
    return base, float(unit)


def build_layers(
    arm: ArmDepth, grid: CGrid, progress: bool = False
) -> tuple[list[AtlasLayer], float, float, float]:
    """Cast every layer over its sub-grid. Returns ``(layers, base, unit, seconds)``."""
    start = time.perf_counter()
    groups = group_layers(arm)
    q_ref = np.array([ax[0] for ax in grid.axes])
    subshapes = {axes: tuple(grid.shape[a] for a in axes) for axes in groups}
    total = sum(int(np.prod(s, dtype=np.int64)) for s in subshapes.values())
    pdtype = np.uint16 if arm.n_pixels <= MAX_LEVEL + 1 else np.uint32
    raw = []
    with tqdm(
        total=total,
        desc="manipulator depth atlas",
        unit="cfg",
        disable=not progress,
        file=sys.stderr,
        leave=False,
    ) as bar:
        for axes, objects in groups.items():
            shape = subshapes[axes]
            n_sub = int(np.prod(shape, dtype=np.int64))
            counts = np.zeros(n_sub, dtype=np.int64)
            pix_parts, near_parts, far_parts = [], [], []
            for s in range(n_sub):
                q = q_ref.copy()
                if axes:
                    multi = np.unravel_index(s, shape)
                    for a, i in zip(axes, multi, strict=True):
                        q[a] = grid.axes[a][i]
                placements = arm.camera_placements(q)
                pix, near, far = merge_hits([arm.shape_hits(i, placements[i]) for i in objects])
                counts[s] = pix.size
                pix_parts.append(pix)
                near_parts.append(near)
                far_parts.append(far)
                bar.update(1)
            indptr = np.zeros(n_sub + 1, dtype=np.int64)
            np.cumsum(counts, out=indptr[1:])
            raw.append(
                (
                    axes,
                    shape,
                    tuple(arm.names[i] for i in objects),
                    indptr,
                    np.concatenate(pix_parts).astype(pdtype),
                    np.concatenate(near_parts),
                    np.concatenate(far_parts),
                )
            )
    near_min = min((float(r[5].min()) for r in raw if r[5].size), default=np.inf)
    far_max = max((float(r[6].max()) for r in raw if r[6].size), default=0.0)
    base, unit = depth_quantum(near_min, far_max)
    layers = [
        AtlasLayer(
            axes=axes,
            shape=shape,
            geometry=names,
            indptr=indptr,
            pixel=pixel,
            far=quantise_far(far, base, unit),
            near=quantise_near(near, base, unit),
            n_pixels=arm.n_pixels,
        )
        for axes, shape, names, indptr, pixel, near, far in raw
    ]
    return layers, base, unit, time.perf_counter() - start
