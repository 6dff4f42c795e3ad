"""The PD (proportional-derivative) C-force (paper, Section III-C, last equation).

.. math::

    F_R(q, t) = F_{RS}(q, t) + K \\frac{F_{RS}(q, t) - F_{RS}(q, t - \\Delta t)}{\\Delta t}

Both static terms are evaluated at the current ``q``: the one of the last
frame and the one of the frame before it, ``Delta t`` being the time between
the two frames, floored at ``min_interval`` (default :data:`MIN_FRAME_INTERVAL`).

The derivative therefore sees the obstacle's motion only (not
the arm's), and for a static obstacle, once two equal frames have been seen,
the PD C-force equals the static one. Until a second frame arrives the
derivative is zero. Differentiating an inverse distance gives the method its
high bandwidth (paper: "fast changes of direction").

The floor bounds the derivative. The difference of two frames is bounded (by the
two static terms), but divided by a ``Delta t`` that a jittery or duplicated
frame makes arbitrarily small it is not: with no floor the force grows as
``1 / Delta t`` without bound as the frames come closer. With the floor,
``|F_R| <= (1 + K / min_interval) |F_RS(t)| + (K / min_interval) |F_RS(t - Delta t)|``
for any ``Delta t``, and for frames at least ``min_interval`` apart the paper's
law holds unchanged.

Speed: ``F_RS`` is linear in the occupancy, so ``F_R`` is one weighted sum over
the cells occupied in either frame, with weight 1 for a cell in both,
``1 + K / Delta t`` for a cell only in the last and ``-K / Delta t`` for one only
in the previous; :meth:`PDCForce.observe` builds that weight frame once, and
:meth:`PDCForce.force` costs one gather, as the static force does.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from cforce.checks import positive
from cforce.forces.base import CForce, Magnitude, check_gain
from cforce.grid import CGrid

MIN_FRAME_INTERVAL = 0.01
"""s, the default floor of ``Delta t`` in the derivative: a 100 Hz frame rate, faster
than the depth cameras this models (ToF and structured light, 20 to 60 Hz)."""


class PDCForce(CForce):
    """``F_R = F_RS + K (F_RS(t) - F_RS(t - Delta t)) / max(Delta t, min_interval)``.

    Args:
        grid, K_S, radius, magnitude, min_distance: as for
            :class:`cforce.forces.base.CForce`.
        K: gain of the derivative term (s); ``>= 0``.
        min_interval: floor of the frame interval in the derivative, s
            (positive, finite; see the module docstring).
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
        min_interval: float = MIN_FRAME_INTERVAL,
    ) -> None:
        super().__init__(
            grid, K_S=K_S, radius=radius, magnitude=magnitude, min_distance=min_distance
        )
        self.K = check_gain("K", K)
        self.min_interval = positive("min_interval", min_interval, "s")
        self._previous: NDArray[np.bool_] | None = None
        self._dt: float | None = None
        self._weights: NDArray[np.float64] | None = None

    def _on_frame(self, occupied: NDArray[np.bool_], frame: NDArray[np.bool_], t: float) -> None:
        if self._frame is None:
            self._weights = frame.astype(float)
            self._weights.setflags(write=False)
            return
        prev = self._frame
        self._previous = prev
        self._dt = max(t - self._t, self.min_interval)
        c = self.K / self._dt
        self._weights = np.where(frame & prev, 1.0, frame * (1.0 + c) - prev * c)
        self._weights.setflags(write=False)

    def derivative(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(F_RS(q, t) - F_RS(q, t - Delta t)) / max(Delta t, min_interval)`` (force units
        per second)."""
        q = self.check_q(q)
        if self._previous is None:
            return np.zeros(self.grid.ndim)
        now = self.static_term(self.neighbours(q))
        before = self.static_term(self.neighbours(q, self._previous))
        return (now - before) / self._dt

    def _force(self, q: NDArray[np.float64], qdot: NDArray[np.float64]) -> NDArray[np.float64]:
        nb = self.neighbours(q, self._weights)
        return self.static_term(nb, nb.values)
