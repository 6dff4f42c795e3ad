"""The discretised configuration space: a regular grid of cells (paper, Section II).

"An elementary cells representation of the C-Space is obtained considering a
discrete set for the configuration of the manipulator." Cell ``i`` stands for
the configuration at its centre.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.checks import MAX_ELEMENTS, at_most
from cforce.errors import InvalidInputError


@dataclass(frozen=True, eq=False)
class CGrid:
    """A regular grid over the box ``[lower, upper]`` of an N-dimensional C-space.

    Args:
        lower: lower corner of the box, one value per joint (rad, or m for a
            prismatic joint).
        upper: upper corner, strictly greater than ``lower`` on every axis.
        shape: number of cells along each axis (positive integers).

    Cell ``(i, j, ...)`` covers ``lower + (i, j, ...) * cell_size`` to
    ``lower + (i + 1, j + 1, ...) * cell_size`` and stands for its centre.
    Distances in C-space are Euclidean in the grid's units.
    """

    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    shape: tuple[int, ...]

    def __init__(self, lower: ArrayLike, upper: ArrayLike, shape: Sequence[int]) -> None:
        lo = np.array(lower, dtype=float).reshape(-1)
        hi = np.array(upper, dtype=float).reshape(-1)
        try:
            shp = tuple(int(s) for s in shape)
        except TypeError as exc:
            raise InvalidInputError(
                f"shape must be a sequence of integers, got {shape!r}", name="shape", value=shape
            ) from exc
        if not (lo.size == hi.size == len(shp)) or lo.size == 0:
            raise InvalidInputError(
                f"lower ({lo.size} values), upper ({hi.size}) and shape ({len(shp)}) "
                "must have the same, non-zero length"
            )
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise InvalidInputError(
                f"grid bounds must be finite, got lower={lo}, upper={hi}", name="lower, upper"
            )
        if np.any(hi <= lo):
            axis = int(np.argmax(hi <= lo))
            raise InvalidInputError(
                f"upper must exceed lower on every axis; axis {axis}: "
                f"lower={lo[axis]}, upper={hi[axis]}"
            )
        if any(s < 1 for s in shp) or any(
            float(s) != float(t) for s, t in zip(shp, np.asarray(shape).reshape(-1), strict=True)
        ):
            raise InvalidInputError(
                f"shape must hold positive integers, got {tuple(shape)}", name="shape", value=shape
            )
        at_most(
            "grid cells",
            float(np.prod(np.array(shp, dtype=float))),
            MAX_ELEMENTS,
            f"shape {shp}; see cforce.checks.MAX_ELEMENTS",
        )
        lo.setflags(write=False)
        hi.setflags(write=False)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "shape", shp)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CGrid):
            return NotImplemented
        return (
            self.shape == other.shape
            and np.array_equal(self.lower, other.lower)
            and np.array_equal(self.upper, other.upper)
        )

    def __hash__(self) -> int:
        return hash((self.shape, self.lower.tobytes(), self.upper.tobytes()))

    def __repr__(self) -> str:
        lower, upper = self.lower.tolist(), self.upper.tolist()
        return f"CGrid(lower={lower}, upper={upper}, shape={self.shape})"

    @property
    def ndim(self) -> int:
        """Dimension N of the C-space."""
        return len(self.shape)

    @property
    def n_cells(self) -> int:
        """Total number of cells."""
        return int(np.prod(self.shape))

    @cached_property
    def cell_size(self) -> NDArray[np.float64]:
        """Edge length of a cell along each axis."""
        size = (self.upper - self.lower) / np.array(self.shape, dtype=float)
        size.setflags(write=False)
        return size

    @cached_property
    def axes(self) -> tuple[NDArray[np.float64], ...]:
        """The cell-centre coordinates along each axis."""
        return tuple(
            self.lower[k] + (np.arange(n) + 0.5) * self.cell_size[k]
            for k, n in enumerate(self.shape)
        )

    @cached_property
    def centers(self) -> NDArray[np.float64]:
        """All cell centres, shape ``(n_cells, N)``, in C order (last axis fastest)."""
        mesh = np.meshgrid(*self.axes, indexing="ij")
        out = np.stack([m.reshape(-1) for m in mesh], axis=1)
        out.setflags(write=False)
        return out

    def center(self, index: Sequence[int]) -> NDArray[np.float64]:
        """Centre of the cell with multi-index ``index``."""
        idx = np.asarray(index, dtype=float)
        return self.lower + (idx + 0.5) * self.cell_size

    def index_of(self, q: ArrayLike) -> tuple[int, ...]:
        """Multi-index of the cell containing ``q`` (clipped onto the grid)."""
        qq = self._check_q(q)
        idx = np.floor((qq - self.lower) / self.cell_size).astype(int)
        idx = np.clip(idx, 0, np.array(self.shape) - 1)
        return tuple(int(i) for i in idx)

    def indices_of(self, Q: ArrayLike) -> NDArray[np.intp]:
        """Multi-indices of the cells containing the rows of ``Q`` (shape ``(m, N)``,
        clipped onto the grid), shape ``(m, N)``: :meth:`index_of` for many at once."""
        QQ = np.atleast_2d(np.asarray(Q, dtype=float))
        if QQ.ndim != 2 or QQ.shape[1] != self.ndim or not np.all(np.isfinite(QQ)):
            raise InvalidInputError(
                f"Q must be finite configurations of shape (m, {self.ndim}), got shape {QQ.shape}",
                name="Q",
                value=Q,
            )
        idx = np.floor((QQ - self.lower) / self.cell_size).astype(np.intp)
        return np.clip(idx, 0, np.array(self.shape) - 1)

    def contains(self, q: ArrayLike) -> bool:
        """Whether ``q`` lies inside the grid's box (boundary included)."""
        qq = self._check_q(q)
        return bool(np.all(qq >= self.lower) and np.all(qq <= self.upper))

    def neighborhood_offsets(self, radius: float) -> NDArray[np.intp]:
        """Integer offsets of the cells whose centres can lie within ``radius`` of a point.

        Returns every offset ``o`` with ``|o * cell_size| <= radius + |cell_size|``
        (the extra cell diagonal covers a point anywhere inside its cell), shape
        ``(M, N)``. A superset: callers filter by the exact distance.
        """
        if not np.isfinite(radius) or radius <= 0:
            raise InvalidInputError(
                f"radius must be positive and finite, got {radius}", name="radius", value=radius
            )
        reach = radius + float(np.linalg.norm(self.cell_size))
        half = self.offset_half_widths(radius, reach)
        ranges = [np.arange(-h, h + 1) for h in half]
        mesh = np.meshgrid(*ranges, indexing="ij")
        offs = np.stack([m.reshape(-1) for m in mesh], axis=1)
        keep = np.linalg.norm(offs * self.cell_size, axis=1) <= reach
        return offs[keep]

    def offset_half_widths(self, radius: float, reach: float) -> NDArray[np.int64]:
        """Cells per axis on each side within ``reach`` (rad); refused when the box of
        offsets of ``radius`` would hold more than :data:`cforce.checks.MAX_ELEMENTS` cells."""
        half = np.ceil(reach / self.cell_size)
        count = float(np.prod(2.0 * half + 1.0))
        if not count <= MAX_ELEMENTS:
            raise InvalidInputError(
                f"radius = {radius:g} rad reaches {count:.3g} neighbour cells of this grid, "
                f"more than the limit {MAX_ELEMENTS:g}: a radius beyond the grid's diagonal "
                f"({float(np.linalg.norm(self.upper - self.lower)):.3g} rad) adds nothing",
                name="radius",
                value=radius,
            )
        return half.astype(np.int64)

    def _check_q(self, q: ArrayLike) -> NDArray[np.float64]:
        qq = np.asarray(q, dtype=float).reshape(-1)
        if qq.size != self.ndim:
            raise InvalidInputError(
                f"configuration has {qq.size} values, the grid has {self.ndim}", name="q", value=qq
            )
        if not np.all(np.isfinite(qq)):
            raise InvalidInputError(f"configuration must be finite, got {qq}", name="q", value=qq)
        return qq
