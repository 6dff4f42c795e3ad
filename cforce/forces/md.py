"""The MD (mean-distance) C-force (paper, Section III-C).

Instead of cluster centres, the MD C-force looks only at the occupied cells
near ``q`` (within ``radius``). Its direction is the mean of their unit
vectors,

.. math:: \\vec V = \\frac{1}{N_C} \\sum_{i=1}^{N_C} \\vec U_i ,

(the paper calls it a unit vector; the mean of unit vectors is shorter than 1
when the cells surround ``q``, and is kept as the paper writes it), and its
speed is the variation of the mean distance per C-space component,

.. math::

    \\frac{\\Delta d_M}{\\Delta t} = \\sum_j
        \\frac{d_{M,j}(t) - d_{M,j}(t + \\Delta t)}{\\Delta t} \\vec q_j ,
    \\qquad F_R = F_{RS}
        + K \\left\\langle \\frac{\\Delta d_M}{\\Delta t}, \\vec V \\right\\rangle \\vec V .

Here ``d_{M,j} = mean_i (q_j - C_{i,j})``, the signed mean offset of ``q`` from
the neighbouring cells on axis ``j`` (the sign makes an approaching obstacle
push, whichever side it comes from). Its decrease has two parts: the motion of
the mean of the neighbouring cells between the last two frames, taken at the
current ``q`` over the time between those frames, and the arm's own motion
``qdot``. So ``Delta d_M / Delta t = (Cbar(t) - Cbar(t - Delta t)) / Delta t - qdot``,
positive along ``V`` when the two close in. The obstacle part is zero until two
frames have been seen and while either frame has no cell near ``q``.

With ``approach_only`` (default) a negative closing speed (obstacle and arm
separating) adds nothing instead of pulling ``q`` toward the obstacle.

Known roughness: ``V`` is a mean of unit vectors, so it jumps from zero to
nearly unit length when the first cell enters the radius; with the ``qdot``
part of the closing speed the MD term then jumps by about ``K |qdot|`` at
first contact (the static term, zero at the cut-off, does not).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from cforce.forces.base import CForce, Magnitude, Neighbours, check_gain
from cforce.grid import CGrid


class MDCForce(CForce):
    """``F_R = F_RS + K <Delta d_M / Delta t, V> V`` (the MD C-force).

    Args:
        grid, K_S, radius, magnitude, min_distance: as for
            :class:`cforce.forces.base.CForce`.
        K: gain of the mean-distance term (force per rad/s); ``>= 0``.
        approach_only: drop negative closing speeds (default ``True``).
    """

    def __init__(
        self,
        grid: CGrid,
        *,
        K_S: float,
        K: float,
        radius: float,
        magnitude: Magnitude | None = None,
        min_distance: float | None = None,
        approach_only: bool = True,
    ) -> None:
        super().__init__(
            grid, K_S=K_S, radius=radius, magnitude=magnitude, min_distance=min_distance
        )
        self.K = check_gain("K", K)
        self.approach_only = bool(approach_only)
        self._previous: NDArray[np.bool_] | None = None
        self._dt: float | None = None
        self._codes: NDArray[np.uint8] | None = None

    def _on_frame(self, occupied: NDArray[np.bool_], frame: NDArray[np.bool_], t: float) -> None:
        # One gather serves both frames: bit 0 marks the last frame, bit 1 the one before.
        codes = frame.astype(np.uint8)
        if self._frame is not None:
            self._previous = self._frame
            self._dt = t - self._t
            codes |= self._frame.astype(np.uint8) << 1
        codes.setflags(write=False)
        self._codes = codes

    def direction(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """``V`` at ``q``: the mean unit vector ``U_i`` of the last frame's cells near ``q``."""
        nb = self.neighbours(self.check_q(q))
        if nb.dist.size == 0:
            return np.zeros(self.grid.ndim)
        return (nb.diff / nb.dist[:, None]).mean(axis=0)

    def closing_velocity(
        self, q: NDArray[np.float64], qdot: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """``Delta d_M / Delta t`` (rad/s) at ``q``: near cells' mean velocity minus ``qdot``."""
        nb = self.neighbours(self.check_q(q), self._codes)
        return self._closing(nb, self.check_q(qdot, "qdot"))

    def _closing(self, nb: Neighbours, qdot: NDArray[np.float64]) -> NDArray[np.float64]:
        now = (nb.values & 1).astype(float)
        prev = (nb.values >> 1).astype(float)
        n_now, n_prev = now.sum(), prev.sum()
        if self._previous is None or n_now == 0 or n_prev == 0:
            return -qdot
        # Cbar = q - mean(diff), so Cbar(t) - Cbar(t - dt) = mean(diff_before) - mean(diff_now).
        moved = (prev @ nb.diff) / n_prev - (now @ nb.diff) / n_now
        return moved / self._dt - qdot

    def _force(self, q: NDArray[np.float64], qdot: NDArray[np.float64]) -> NDArray[np.float64]:
        nb = self.neighbours(q, self._codes)
        if nb.dist.size == 0:
            return np.zeros_like(q)
        # One product gives F_RS, V and the two frames' mean offsets: the rows are
        # the weights of F_RS, of V, and the indicators of the last and previous frames.
        M = np.empty((4, nb.dist.size))
        now, prev = M[2], M[3]
        np.bitwise_and(nb.values, 1, out=now, casting="unsafe")
        np.right_shift(nb.values, 1, out=prev, casting="unsafe")
        n_now, n_prev = float(now.sum()), float(prev.sum())
        inv = 1.0 / nb.dist
        np.multiply(self.magnitude(np.maximum(nb.dist, self.min_distance)) * inv, now, out=M[0])
        np.multiply(inv, now, out=M[1])
        rows = M @ nb.diff
        f = self.K_S * rows[0]
        if n_now == 0 or self.K == 0:
            return f
        V = rows[1] / n_now
        closing = -qdot
        if self._previous is not None and n_prev > 0:
            closing = (rows[3] / n_prev - rows[2] / n_now) / self._dt - qdot
        speed = float(closing @ V)
        if self.approach_only and speed < 0:
            return f
        return f + self.K * speed * V
