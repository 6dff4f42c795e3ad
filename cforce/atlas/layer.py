"""The atlas's layers: per-pixel depths of the shapes moved by the same joints (Sec. II-A).

A layer holds, sparse by pixel, the far and near depth of the collision shapes
whose placement depends on the same joint coordinates, over the sub-grid of
those coordinates. See :mod:`cforce.atlas.atlas` for the layout (cell-major
CSR, stored; pixel-major, derived) and the depth quantisation (``uint16``
levels, :data:`MAX_LEVEL`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from cforce.errors import InvalidInputError
from cforce.grid import CGrid

MAX_LEVEL = 65535
"""Largest quantised depth level (``uint16``)."""


@dataclass(frozen=True)
class PixelMajor:
    """The entries of a layer sorted by pixel, then by decreasing far depth.

    Attributes:
        key: ``pixel << 16 | (65535 - far_level)``, ascending (``uint32`` or ``uint64``).
        cell: the sub-cell index of each entry, in the same order.
        start: ``(n_pixels + 1,)`` offsets of each pixel's segment in ``key``.
    """

    key: NDArray[np.unsignedinteger]
    cell: NDArray[np.unsignedinteger]
    start: NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class AtlasLayer:
    """The depth of the shapes that move with the same joint coordinates, per sub-cell.

    Attributes:
        axes: the grid axes (joint coordinates) the layer's shapes depend on, ascending.
        shape: the sub-grid shape, ``grid.shape`` restricted to ``axes``.
        geometry: names of the collision objects in the layer.
        indptr: ``(n_sub + 1,)`` int64 CSR offsets; sub-cell ``s`` owns entries
            ``indptr[s]:indptr[s + 1]`` (sub-cells in C order over ``axes``).
        pixel: pixel index ``row * width + col`` of each entry, ascending within a sub-cell.
        far: quantised far depth level of each entry (``uint16``, rounded up).
        near: quantised near depth level of each entry (``uint16``, rounded down).
        n_pixels: number of pixels of the image.
    """

    axes: tuple[int, ...]
    shape: tuple[int, ...]
    geometry: tuple[str, ...]
    indptr: NDArray[np.int64]
    pixel: NDArray[np.unsignedinteger]
    far: NDArray[np.uint16]
    near: NDArray[np.uint16]
    n_pixels: int

    @property
    def n_sub(self) -> int:
        """Number of sub-cells."""
        return int(np.prod(self.shape, dtype=np.int64))

    @property
    def n_entries(self) -> int:
        """Number of stored (sub-cell, pixel) pairs."""
        return int(self.pixel.size)

    @property
    def nbytes(self) -> int:
        """Bytes of the stored (cell-major) arrays."""
        return int(self.indptr.nbytes + self.pixel.nbytes + self.far.nbytes + self.near.nbytes)

    @cached_property
    def entry_cell(self) -> NDArray[np.unsignedinteger]:
        """Sub-cell index of every entry (cell-major order)."""
        dtype = np.uint16 if self.n_sub <= MAX_LEVEL + 1 else np.uint32
        return np.repeat(np.arange(self.n_sub, dtype=dtype), np.diff(self.indptr))

    @cached_property
    def by_pixel(self) -> PixelMajor:
        """The pixel-major layout, built on first use (one sort of the entries)."""
        wide = self.n_pixels > MAX_LEVEL + 1
        kdtype = np.uint64 if wide else np.uint32
        key = (self.pixel.astype(kdtype) << kdtype(16)) | (MAX_LEVEL - self.far).astype(kdtype)
        order = np.argsort(key, kind="stable")
        key = key[order]
        cell = self.entry_cell[order]
        bounds = np.arange(self.n_pixels + 1, dtype=kdtype) << kdtype(16)
        start = np.searchsorted(key, bounds, side="left").astype(np.int64)
        return PixelMajor(key=key, cell=cell, start=start)

    @cached_property
    def nonempty(self) -> NDArray[np.bool_]:
        """Whether each sub-cell covers any pixel."""
        return np.diff(self.indptr) > 0

    @cached_property
    def deepest(self) -> tuple[NDArray[np.bool_], NDArray[np.int64], NDArray[np.int64]]:
        """``(nonempty, pixel, level)``: for each non-empty sub-cell, a pixel of its
        largest far depth and that depth's level (built on first use, one pass)."""
        nonempty = self.nonempty
        if not nonempty.any():
            empty = np.zeros(0, dtype=np.int64)
            return nonempty, empty, empty
        packed = (self.far.astype(np.int64) << 32) | self.pixel.astype(np.int64)
        best = np.maximum.reduceat(packed, self.indptr[:-1][nonempty])
        return nonempty, best & 0xFFFFFFFF, best >> 32

    @cached_property
    def covered_pixels(self) -> NDArray[np.int64]:
        """The pixels on which some sub-cell of the layer has an entry, ascending."""
        counts = np.bincount(self.pixel.astype(np.int64), minlength=self.n_pixels)
        return np.flatnonzero(counts)

    def sub_index(self, cells: NDArray[np.integer]) -> NDArray[np.int64]:
        """Sub-cell indices of full-grid multi-indices ``cells`` (shape ``(M, N)``)."""
        if not self.axes:
            return np.zeros(len(cells), dtype=np.int64)
        return np.ravel_multi_index(tuple(cells[:, a] for a in self.axes), self.shape).astype(
            np.int64
        )

    def broadcast(self, values: NDArray, grid_shape: tuple[int, ...]) -> NDArray:
        """Per-sub-cell ``values`` viewed with ``grid_shape`` (broadcast over the other axes)."""
        full = [1] * len(grid_shape)
        for a, n in zip(self.axes, self.shape, strict=True):
            full[a] = n
        return np.broadcast_to(values.reshape(full), grid_shape)


def check_layers(
    grid: CGrid,
    image_shape: tuple[int, int],
    layers: Sequence[AtlasLayer],
    base: float,
    unit: float,
) -> None:
    """Refuse inconsistent atlas arrays (a corrupt file must never be used).

    ``base`` and ``unit`` (m) are the depth quantisation, ``image_shape`` the
    ``(height, width)`` of the image in pixels. Raises :class:`InvalidInputError`
    naming the layer and the bad array.
    """
    if not (np.isfinite(base) and np.isfinite(unit) and unit > 0):
        raise InvalidInputError(f"bad depth quantisation base={base}, unit={unit}")
    if min(image_shape) < 1:
        raise InvalidInputError(f"bad image shape {image_shape}", name="image_shape")
    n_pixels = image_shape[0] * image_shape[1]
    pdtype = np.uint16 if n_pixels <= MAX_LEVEL + 1 else np.uint32
    for i, layer in enumerate(layers):
        name = f"layer {i} ({', '.join(layer.geometry)})"
        if list(layer.axes) != sorted(set(layer.axes)) or any(
            not 0 <= a < grid.ndim for a in layer.axes
        ):
            raise InvalidInputError(f"{name}: axes {layer.axes} not ascending grid axes")
        if layer.n_pixels != n_pixels:
            raise InvalidInputError(f"{name}: {layer.n_pixels} pixels, the image has {n_pixels}")
        ip = layer.indptr
        if ip.dtype != np.int64 or ip.shape != (layer.n_sub + 1,):
            raise InvalidInputError(
                f"{name}: indptr {ip.dtype}{ip.shape}, expected int64({layer.n_sub + 1},)"
            )
        n = layer.pixel.size
        if ip[0] != 0 or ip[-1] != n or np.any(np.diff(ip) < 0):
            raise InvalidInputError(f"{name}: indptr not a monotone 0..{n} offset array")
        for label, arr, dtype in (
            ("pixel", layer.pixel, pdtype),
            ("far", layer.far, np.uint16),
            ("near", layer.near, np.uint16),
        ):
            if arr.dtype != dtype or arr.shape != (n,):
                raise InvalidInputError(
                    f"{name}: {label} {arr.dtype}{arr.shape}, expected {np.dtype(dtype)}({n},)"
                )
        if n and int(layer.pixel.max()) >= n_pixels:
            raise InvalidInputError(f"{name}: pixel index {int(layer.pixel.max())} >= {n_pixels}")
        if np.any(layer.near > layer.far):
            raise InvalidInputError(f"{name}: a near depth exceeds its far depth")
