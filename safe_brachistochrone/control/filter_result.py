"""One step of the safety filter: its result, and how its QP is solved.

:class:`FilterResult` is what
:meth:`~safe_brachistochrone.control.safety_filter.SafetyFilter.filter` returns;
:class:`FilterSolver` chooses its closed form or OSQP.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cforce.choices import Choice

#: A change of the request below this fraction of the joint's range (``c sigma_hi``,
#: ``sigma_hi``) is rounding, not the filter acting.
ACTIVE_TOLERANCE = 1e-9


class FilterSolver(Choice):
    """How :class:`SafetyFilter` solves its QP.

    ``CLOSED_FORM`` (default): the exact minimiser per joint, in plain floats;
    ``OSQP``: OSQP warm-started, the reference (closed form where it fails).
    """

    CLOSED_FORM = "closed-form"
    OSQP = "osqp"

    @classmethod
    def what(cls) -> str:
        return "filter solver"


@dataclass(frozen=True)
class FilterResult:
    """One filtered step.

    Attributes:
        tau: joint torque to apply, N m.
        sigma: joint stiffness to apply, N m/rad.
        status: ``"closed form"``, OSQP's ``"solved"``, or why OSQP's fallback ran.
        fallback: ``True`` when the closed form replaced OSQP's answer.
        bound_met: per joint, ``False`` where no stiffness in range meets the
            injury bound at this speed (``sigma`` is then ``sigma_lo``).
        iterations: OSQP iterations (0 for the closed form).
        raw_violation: largest constraint violation of OSQP's raw answer,
            before the projection (N m or N m/rad; about OSQP's ``eps_abs``;
            0 for the closed form, nan for the fallback).
        solve_time_s: wall time of the step, s.
        tau_change: largest ``|tau_j - (tau_C + F_R)_j|`` over the joints, N m.
        sigma_change: largest ``|sigma_j - sigma_law_j|`` over the joints, N m/rad.
        active: whether the filter changed the request on any joint (by more
            than :data:`ACTIVE_TOLERANCE` of the joint's range).
    """

    tau: np.ndarray
    sigma: np.ndarray
    status: str
    fallback: bool
    bound_met: np.ndarray
    iterations: int
    raw_violation: float
    solve_time_s: float
    tau_change: float = 0.0
    sigma_change: float = 0.0
    active: bool = False
