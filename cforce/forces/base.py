"""The shared machinery of every repulsive C-force (paper, Section III).

A C-force object is told a new boolean C-obstacle frame every ``Delta t``
(:meth:`CForce.observe`) and is asked for the repulsive force at control rate
(:meth:`CForce.force`); between frames the last frame holds. All four variants
(:class:`~cforce.StaticCForce`, :class:`~cforce.COGCForce`,
:class:`~cforce.MDCForce`, :class:`~cforce.PDCForce`) share the static term
(paper, Section III, unnumbered equation)

.. math::

    F_{RS}(q) = K_S \\sum_{i=1}^{N_C} \\frac{1}{d(C_i, q)} \\vec U_i,
    \\qquad \\vec U_i = \\frac{q - C_i}{\\lVert q - C_i \\rVert},

summed over the occupied cells ``C_i`` whose centres lie within ``radius`` of
``q`` (the paper's local computation: far cells contribute little).

Distance law. The paper leaves ``d()`` open ("a function of the distance").
The callable ``magnitude`` maps an array of centre distances ``r`` (grid units,
rad) to ``1/d(r)``. The default, :class:`InverseDistance`, is
``1/d(r) = 1/r - 1/radius``: it grows like ``1/r`` near a cell and falls to zero
continuously at the cut-off radius, so the force has no jump when a cell
enters the neighbourhood. Any other callable may be passed;
:func:`inverse_distance` (plain ``1/r``) is provided as well.

Inside an obstacle. Distances are floored at ``min_distance`` (default half
the smallest cell edge) before the law is applied, so the force stays finite
when ``q`` sits on or inside an occupied cell. A cell whose centre coincides
with ``q`` exactly has no direction and contributes nothing (its neighbours
still push ``q`` out).

Speed. Neighbourhood offsets (integer cell offsets and their C-space vectors)
are computed once per grid and radius. :meth:`CForce.observe` stores the frame
in a zero-padded flat boolean array, so :meth:`CForce.force` is one gather of
the neighbouring cells' occupancy, then arithmetic on the few occupied ones;
no bounds checks and no work proportional to the whole grid. The gather is
remembered per frame and base cell of ``q``: at control rate ``q`` stays in
one cell for many calls between two frames, and only the distances to the
few occupied cells are computed anew.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.checks import all_finite, nonnegative
from cforce.errors import InvalidInputError
from cforce.grid import CGrid

Magnitude = Callable[[NDArray[np.float64]], NDArray[np.float64]]


@dataclass(frozen=True)
class InverseDistance:
    """The default distance law ``1/d(r) = 1/r - 1/radius`` (zero at the cut-off).

    It derives from the potential ``phi(r) = ln(radius / r) - (radius - r) / radius``
    (``-dphi/dr = 1/d(r)``), so :meth:`StaticCForce.potential` is defined for it.

    Args:
        radius: the cut-off radius (grid units, rad); positive.
    """

    radius: float

    def __call__(self, r: NDArray[np.float64]) -> NDArray[np.float64]:
        return 1.0 / r - 1.0 / self.radius

    def potential(self, r: NDArray[np.float64]) -> NDArray[np.float64]:
        """``phi(r)``, zero at ``r = radius`` and ``-dphi/dr = 1/r - 1/radius``."""
        return np.log(self.radius / r) - (self.radius - r) / self.radius


def inverse_distance(r: NDArray[np.float64]) -> NDArray[np.float64]:
    """The plain law ``1/d(r) = 1/r`` (jumps from ``1/radius`` to zero at the cut-off)."""
    return 1.0 / r


@dataclass(frozen=True)
class Neighbours:
    """The occupied cells near ``q`` in one frame.

    Attributes:
        diff: ``q - C_i`` for each cell, shape ``(k, N)`` (rad).
        dist: ``||q - C_i||``, shape ``(k,)`` (rad), all in ``(0, radius]``.
        values: the gathered frame's values at these cells, shape ``(k,)``.
    """

    diff: NDArray[np.float64]
    dist: NDArray[np.float64]
    values: NDArray


def check_gain(name: str, value: float) -> float:
    """``value`` as a float, or :class:`InvalidInputError` unless a finite number ``>= 0``
    (not a bool)."""
    return nonnegative(name, value)


class CForce(ABC):
    """Base of the repulsive C-forces: frames in, ``F_R(q, qdot, t)`` out.

    Args:
        grid: the C-space grid the frames live on.
        K_S: gain of the static term (N m per unit of ``1/d``; for the
            simulator's unit point mass, rad/s^2 per unit); ``>= 0``.
        radius: cut-off radius of the local computation (rad); positive.
        magnitude: the distance law ``r -> 1/d(r)`` (see the module docstring);
            default :class:`InverseDistance` ``(radius)``.
        min_distance: floor of the distances (rad) before the law is applied;
            default half the smallest cell edge.
    """

    def __init__(
        self,
        grid: CGrid,
        *,
        K_S: float,
        radius: float,
        magnitude: Magnitude | None = None,
        min_distance: float | None = None,
    ) -> None:
        if not isinstance(grid, CGrid):
            raise InvalidInputError(f"grid must be a CGrid, got {type(grid).__name__}")
        self.grid = grid
        self.K_S = check_gain("K_S", K_S)
        radius = check_gain("radius", radius)
        if radius == 0:
            raise InvalidInputError("radius must be positive, got 0")
        self.radius = radius
        if magnitude is not None and not callable(magnitude):
            raise InvalidInputError(f"magnitude must be callable r -> 1/d(r), got {magnitude!r}")
        self.magnitude: Magnitude = InverseDistance(radius) if magnitude is None else magnitude
        floor = 0.5 * float(np.min(grid.cell_size)) if min_distance is None else min_distance
        self.min_distance = check_gain("min_distance", floor)
        if self.min_distance == 0:
            raise InvalidInputError("min_distance must be positive, got 0")
        if self.min_distance >= radius:
            raise InvalidInputError(
                f"min_distance ({self.min_distance}) must be smaller than radius ({radius})"
            )

        offsets = grid.neighborhood_offsets(radius)
        half = np.max(np.abs(offsets), axis=0).astype(np.intp)
        self._half = half
        self._pad = 2 * half
        self._padded_shape = tuple(int(s) for s in np.array(grid.shape) + 2 * self._pad)
        strides = np.ones(grid.ndim, dtype=np.intp)
        for k in range(grid.ndim - 2, -1, -1):
            strides[k] = strides[k + 1] * self._padded_shape[k + 1]
        self._strides = strides
        self._flat_offsets = offsets @ strides
        self._offset_vectors = offsets * grid.cell_size
        self._inner = tuple(slice(p, p + s) for p, s in zip(self._pad, grid.shape, strict=True))
        self._lower = np.asarray(grid.lower, dtype=float)
        self._cell = np.asarray(grid.cell_size, dtype=float)
        self._inv_cell = 1.0 / self._cell
        # q's cell index must lie in [low, high): outside, no cell is within radius.
        self._base_low = (-half).astype(float).tolist()
        self._base_high = (np.array(grid.shape) + half).astype(float).tolist()
        self._frame: NDArray[np.bool_] | None = None
        self._occupied: NDArray[np.bool_] | None = None
        self._t: float | None = None
        #: Remember each read-only frame's occupied cells around the last base cell
        #: (:meth:`neighbours`); ``False`` gathers anew at every call (the obvious path).
        self.remember_neighbours = True
        self._gathered: dict[int, tuple] = {}

    # ------------------------------------------------------------------ frames
    @property
    def t_frame(self) -> float | None:
        """Time (s) of the last observed frame, ``None`` before the first."""
        return self._t

    @property
    def occupied(self) -> NDArray[np.bool_] | None:
        """The last observed frame (shape ``grid.shape``), ``None`` before the first."""
        return self._occupied

    def observe(self, occupied: ArrayLike, t: float) -> None:
        """Take a new C-obstacle frame observed at time ``t`` (s).

        Args:
            occupied: boolean array of shape ``grid.shape``; ``True`` marks a
                C-obstacle cell.
            t: observation time (s), strictly later than the previous frame's.
        """
        occ = np.asarray(occupied)
        if occ.shape != self.grid.shape:
            raise InvalidInputError(
                f"occupied has shape {occ.shape}, the grid has shape {self.grid.shape}"
            )
        if occ.dtype != np.bool_:
            raise InvalidInputError(f"occupied must be a boolean array, got dtype {occ.dtype}")
        try:
            tt = float(t)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"t must be a number (s), got {t!r}") from exc
        if not math.isfinite(tt):
            raise InvalidInputError(f"t must be finite, got {t!r}")
        if self._t is not None and tt <= self._t:
            raise InvalidInputError(
                f"frames must come in time order: t={tt} is not after the last frame t={self._t}"
            )
        frame = self.pad(occ)
        frame.setflags(write=False)  # frames are never changed: neighbours() may remember them
        self._gathered.clear()
        self._on_frame(occ, frame, tt)
        self._occupied = occ.copy()
        self._frame = frame
        self._t = tt

    def _on_frame(  # noqa: B027 - a hook: the static force has no per-frame work
        self, occupied: NDArray[np.bool_], frame: NDArray[np.bool_], t: float
    ) -> None:
        """Per-frame work of a subclass, called before the frame replaces the last one."""

    # ------------------------------------------------------------------ forces
    def check_q(self, q: ArrayLike, name: str = "q") -> NDArray[np.float64]:
        """``q`` as a float vector of the grid's dimension, or :class:`InvalidInputError`."""
        qq = np.asarray(q, dtype=float)
        if qq.ndim != 1:
            qq = qq.reshape(-1)
        if qq.size != self.grid.ndim:
            raise InvalidInputError(
                f"{name} has {qq.size} values, the grid has {self.grid.ndim}", name=name, value=qq
            )
        if not all_finite(qq):
            raise InvalidInputError(f"{name} must be finite, got {qq}", name=name, value=qq)
        return qq

    def pad(self, values: NDArray, dtype: type = bool) -> NDArray:
        """``values`` (shape ``grid.shape``) in the padded flat layout of :meth:`neighbours`."""
        out = np.zeros(self._padded_shape, dtype=dtype)
        out[self._inner] = values
        return out.reshape(-1)

    def neighbours(self, q: NDArray[np.float64], frame: NDArray | None = None) -> Neighbours:
        """The cells near ``q`` where the padded ``frame`` (default: the last) is non-zero.

        Keeps the cells whose centres lie within ``radius`` of ``q`` and not
        exactly on it (such a cell has no direction ``U_i``). ``frame`` is a
        flat array in the layout of :meth:`pad`; its values at the kept cells
        are returned as ``Neighbours.values``. The gather depends only on the
        frame and on ``q``'s base cell: for a read-only frame (the object's own
        frames are) it is remembered, until the next :meth:`observe`, and
        reused while ``q`` stays in the same cell.
        """
        if frame is None:
            frame = self._require_frame()
        rel = (q - self._lower) * self._inv_cell
        base = np.floor(rel)
        key = base.tolist()
        # Compared as floats before the integer cast, so that a huge q cannot overflow.
        for v, lo, hi in zip(key, self._base_low, self._base_high, strict=True):
            if v < lo or v >= hi:  # every cell is farther than radius
                return _empty(self.grid.ndim)
        hit = self._gathered.get(id(frame))
        if hit is not None and hit[0] is frame and hit[1] == key:
            centre, offsets, values = hit[2]
        else:
            centre, offsets, values = self._gather(base, frame)
            if self.remember_neighbours and not frame.flags.writeable:
                self._gathered[id(frame)] = (frame, key, (centre, offsets, values))
        if values.size == 0:
            return _empty(self.grid.ndim)
        diff = (q - centre) - offsets
        dist = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        keep = (dist <= self.radius) & (dist > 0.0)
        return Neighbours(diff[keep], dist[keep], values[keep])

    def _gather(self, base: NDArray[np.float64], frame: NDArray) -> tuple:
        """Base cell ``base``'s centre (rad), the C-space offsets (rad) of the cells of its
        neighbourhood where ``frame`` is non-zero, and ``frame``'s values there."""
        pb = base.astype(np.intp) + self._pad
        values = frame[pb @ self._strides + self._flat_offsets]
        sel = np.flatnonzero(values)
        # The base cell's centre computed as CGrid.center does, so that q placed on a
        # centre gives an exact zero there.
        centre = self._lower + (base + 0.5) * self._cell
        return centre, self._offset_vectors[sel], values[sel]

    def static_term(
        self, nb: Neighbours, weights: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """``F_RS`` from the neighbouring cells ``nb`` (paper, Section III).

        ``weights`` (one per cell of ``nb``) scale each cell's contribution;
        ``None`` counts each cell once.
        """
        if nb.dist.size == 0:
            return np.zeros(self.grid.ndim)
        w = self.magnitude(np.maximum(nb.dist, self.min_distance)) / nb.dist
        if weights is not None:
            w = w * weights
        return self.K_S * (w @ nb.diff)

    def static_force(self, q: ArrayLike) -> NDArray[np.float64]:
        """``F_RS(q)`` of the last frame (the static C-force alone)."""
        return self.static_term(self.neighbours(self.check_q(q)))

    def force(
        self, q: ArrayLike, qdot: ArrayLike | None = None, t: float | None = None
    ) -> NDArray[np.float64]:
        """The repulsive C-force ``F_R`` at ``q`` (one value per joint).

        Args:
            q: configuration (rad), shape ``(N,)``.
            qdot: joint velocity (rad/s), shape ``(N,)``; zero when omitted.
            t: current time (s); not before the last frame. Between frames the
                last frame holds. Unused by the static force.
        """
        qq = self.check_q(q)
        qd = np.zeros_like(qq) if qdot is None else self.check_q(qdot, "qdot")
        self._require_frame()
        if t is not None:
            try:
                tt = float(t)
            except (TypeError, ValueError) as exc:
                raise InvalidInputError(f"t must be a number (s), got {t!r}") from exc
            if not math.isfinite(tt):
                raise InvalidInputError(f"t must be finite, got {t!r}")
            if tt < self._t:
                raise InvalidInputError(f"t={tt} is before the last frame t={self._t}")
        return self._force(qq, qd)

    @abstractmethod
    def _force(self, q: NDArray[np.float64], qdot: NDArray[np.float64]) -> NDArray[np.float64]:
        """``F_R`` for validated ``q`` and ``qdot`` with at least one frame observed."""

    def _require_frame(self) -> NDArray[np.bool_]:
        if self._frame is None:
            raise InvalidInputError(
                f"{type(self).__name__}.force() called before the first observe(): "
                "no C-obstacle frame yet"
            )
        return self._frame


_EMPTY: dict[int, Neighbours] = {}


def _empty(n: int) -> Neighbours:
    """The (shared, read-only) empty neighbourhood of an ``n``-dimensional grid."""
    nb = _EMPTY.get(n)
    if nb is None:
        arrays = (np.zeros((0, n)), np.zeros(0), np.zeros(0, dtype=np.intp))
        for a in arrays:
            a.setflags(write=False)
        nb = _EMPTY[n] = Neighbours(*arrays)
    return nb
