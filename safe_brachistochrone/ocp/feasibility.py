"""Whether a polytope ``{z : A_ub z <= b_ub, A_eq z = b_eq, lo <= z <= hi}`` holds a point.

The fixed-stiffness certificate of the cold solve (:func:`~.solve.lp_motion`) asks this
of the transcription linearised at a fixed ``T``: a linear program with a zero
objective, which HiGHS decides globally. :data:`LP_METHODS` are tried in turn until one
of them decides (a point, or infeasibility proven); a method that stops undecided
(HiGHS's numerical difficulties, an iteration limit) passes the question on.

Measured (``scipy.optimize.linprog``, CPU of one core) on the 42 certificates of the
issue's two joints and twelve seeded problems of the benchmark's family at
``N = 50, 200, 400``: the interior-point method (IPX, with crossover) decided all 42
(infeasible, as the simplex where it decided), in 2.5 s in all; HiGHS's default choice
(the dual simplex here) took 11.0 s, 4.1 s on one LP of ``N = 400``, and stopped
with numerical difficulties (status 4) on 16 of the 42, which the previous certificate
read as "no faster motion" (:data:`REFERENCE_LP_METHODS`).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from safe_brachistochrone.errors import SolverError

LP_METHODS = ("highs-ipm", "highs-ds")
"""``linprog`` methods tried in turn until one decides: the interior point, then the dual
simplex."""

REFERENCE_LP_METHODS = ("highs",)
"""The previous certificate's LP, kept as the reference: HiGHS's default choice, and
every outcome but a point read as infeasible (:func:`feasible_point`'s ``reference``)."""

FEASIBLE, INFEASIBLE = 0, 2
"""``linprog``'s statuses of a decided problem."""


def feasible_point(A_ub, b_ub, A_eq, b_eq, bounds, reference: bool = False):
    """A point of the polytope, or ``None`` when it is empty (proven by one of
    :data:`LP_METHODS`).

    ``A_ub``, ``A_eq`` are sparse matrices (``A_ub`` may have no rows), ``bounds`` the
    ``(n, 2)`` variable bounds. ``reference``: the previous certificate's LP instead
    (:data:`REFERENCE_LP_METHODS`, every outcome but a point read as empty).

    Raises:
        SolverError: no method decided (each one's message is named).
    """
    n = bounds.shape[0]
    ub = A_ub.shape[0] > 0
    why = []
    for method in REFERENCE_LP_METHODS if reference else LP_METHODS:
        res = linprog(
            np.zeros(n),
            A_ub=A_ub if ub else None,
            b_ub=b_ub if ub else None,
            A_eq=A_eq,
            b_eq=b_eq,
            bounds=bounds,
            method=method,
        )
        if res.status == FEASIBLE:
            return res.x
        if res.status == INFEASIBLE or reference:
            return None
        why.append(f"{method}: status {res.status} ({res.message})")
    raise SolverError(f"no linear program decided whether a motion exists: {'; '.join(why)}")
