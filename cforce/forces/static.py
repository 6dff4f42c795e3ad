"""The static repulsive C-force ``F_RS`` (paper, Section III).

Each occupied cell ``C_i`` within ``radius`` of ``q`` pushes ``q`` away along
``U_i = (q - C_i)/||q - C_i||`` with magnitude ``1/d(C_i, q)``:

.. math:: F_{RS}(q) = K_S \\sum_i \\frac{1}{d(C_i, q)} \\vec U_i .

It knows only the last frame, so a fast obstacle that moves far between two
frames can catch it (paper, Section V-2): that is what the velocity-aware
variants (:mod:`cforce.forces.cog`, :mod:`cforce.forces.md`,
:mod:`cforce.forces.pd`) add to.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.errors import InvalidInputError
from cforce.forces.base import CForce


class StaticCForce(CForce):
    """``F_R = F_RS``: the repulsion of the last frame's cells near ``q``.

    See :class:`cforce.forces.base.CForce` for the arguments (``grid``, ``K_S``,
    ``radius``, ``magnitude``, ``min_distance``). ``qdot`` and ``t`` are
    accepted by :meth:`force` for a common interface and ignored.
    """

    def _force(self, q: NDArray[np.float64], qdot: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.static_term(self.neighbours(q))

    def potential(self, q: ArrayLike) -> float:
        """The potential ``Phi(q)`` whose negative gradient is ``F_RS`` (``F_RS = -grad Phi``).

        ``Phi(q) = K_S sum_i phi(max(r_i, min_distance))`` plus, below the floor,
        the linear continuation ``phi(m) + (m - r) / d(m)`` (so the floored,
        constant magnitude stays a gradient). Defined only when the distance
        law has a ``potential(r)`` method, as :class:`~cforce.forces.base.InverseDistance`
        does; ``Phi`` is continuous where cells cross the cut-off only when
        ``phi(radius) = 0``, as it is for that law.
        """
        phi = getattr(self.magnitude, "potential", None)
        if phi is None:
            raise InvalidInputError(
                f"the distance law {self.magnitude!r} has no potential(r) method; "
                "use InverseDistance or pass a law that defines one"
            )
        nb = self.neighbours(self.check_q(q))
        if nb.dist.size == 0:
            return 0.0
        m = self.min_distance
        r = np.maximum(nb.dist, m)
        below = np.minimum(nb.dist - m, 0.0)  # <= 0 where the floor holds
        values = phi(r) - self.magnitude(np.full_like(r, m)) * below
        return float(self.K_S * np.sum(values))
