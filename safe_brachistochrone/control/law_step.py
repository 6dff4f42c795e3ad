"""The stiffness laws at one control step, on Python floats (the closed loop's hot path).

:class:`JointStiffness` gives what ``law.stiffness(qdot, F_R)``
(:mod:`safe_brachistochrone.control.laws`) gives for one vector of joints: the
same operations in the same order, on Python floats instead of NumPy arrays
(for three joints several times cheaper than a dozen NumPy calls on 3-vectors),
so the result is equal bit for bit. MAX, MIN, V-VST, CF-VST and the blended
law are covered; any other law object is asked its own ``stiffness``. The hook the
controllers call for every law, :meth:`JointStiffness.stiffness_at`, is the law's own
:meth:`~safe_brachistochrone.control.laws.StiffnessLaw.stiffness_at` for the laws not
covered (MPC-VST), this fast path for the others.
"""

from __future__ import annotations

import math

import numpy as np

from safe_brachistochrone.control.laws import (
    BlendedVST,
    CForceVST,
    ConstantStiffness,
    VelocityVST,
)


class JointStiffness:
    """``law.stiffness(qdot, F_R)`` for one joint vector, computed on Python floats.

    Args:
        law: a stiffness law of :mod:`safe_brachistochrone.control.laws`.

    Calling it with ``qdot`` (rad/s) and ``F_R`` (N m), each of shape
    ``(n_joints,)``, returns the stiffness per joint, N m/rad; inputs that are
    not finite or of another shape go to ``law.stiffness``, which names them.
    """

    def __init__(self, law) -> None:
        self.law = law
        self._kind = None
        if not isinstance(law, ConstantStiffness | VelocityVST | CForceVST | BlendedVST):
            return
        self.n = law.n_joints
        spp = law.range.stiffness_per_pressure
        self._lo = np.broadcast_to(law.sigma_lo, (self.n,)).tolist()
        self._hi = np.broadcast_to(law.sigma_hi, (self.n,)).tolist()
        self._spp = np.broadcast_to(spp, (self.n,)).tolist()
        if isinstance(law, ConstantStiffness):
            self._kind = "constant"
        elif isinstance(law, VelocityVST):
            self._kind, self._numerator = "speed", (spp * law.K1).tolist()
        elif isinstance(law, CForceVST):
            self._kind, self._numerator = "force", (spp * law.K2).tolist()
        else:
            self._kind, self._K1, self._gamma = "blended", law.K1.tolist(), law.gamma.tolist()

    def __call__(self, qdot: np.ndarray, F_R: np.ndarray) -> np.ndarray:
        """The stiffness per joint (N m/rad) at ``qdot`` (rad/s) and ``F_R`` (N m)."""
        if (
            self._kind is None
            or not isinstance(qdot, np.ndarray)
            or not isinstance(F_R, np.ndarray)
            or qdot.shape != (self.n,)
            or F_R.shape != (self.n,)
        ):
            return self.law.stiffness(qdot, F_R)
        qd, fr = qdot.tolist(), F_R.tolist()
        # A sum of finite numbers is finite unless it overflows: then the law checks each.
        if not math.isfinite(sum(qd) + sum(fr)):
            return self.law.stiffness(qdot, F_R)
        lo, hi, kind = self._lo, self._hi, self._kind
        out = []
        for j in range(self.n):
            if kind == "constant":
                raw = hi[j]
            elif kind == "speed":
                raw = _saturating_ratio(self._numerator[j], abs(qd[j]), hi[j])
            elif kind == "force":
                raw = _saturating_ratio(self._numerator[j], abs(fr[j]), hi[j])
            else:
                allowance = max(self._K1[j] - self._gamma[j] * abs(fr[j]), 0.0)
                raw = _saturating_ratio(self._spp[j] * allowance, abs(qd[j]), hi[j])
            out.append(min(max(raw, lo[j]), hi[j]))
        return np.array(out)

    def stiffness_at(self, t: float, q, qdot, F_R=None, occupied=None) -> np.ndarray:
        """``law.stiffness_at(t, q, qdot, F_R, occupied)`` (N m/rad): for the laws covered,
        maps of ``(qdot, F_R)``, the fast path; any other law is asked its own hook."""
        if self._kind is None:
            return self.law.stiffness_at(t, q, qdot, F_R, occupied)
        return self(qdot, F_R)


def _saturating_ratio(numerator: float, denominator: float, hi: float) -> float:
    """``StiffnessLaw._saturating_ratio`` for one joint: ``min(hi, numerator / denominator)``,
    ``x / 0 = hi`` and ``0 / 0 = 0``, without dividing by zero."""
    if numerator >= hi * denominator:
        return hi if numerator > 0 else 0.0
    return numerator / denominator
