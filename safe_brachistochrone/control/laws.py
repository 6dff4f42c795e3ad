"""Real-time stiffness laws of Section IV: MAX, MIN, V-VST, CF-VST and the blended law.

Each law maps the measured joint speed ``qdot`` (rad/s) and the repulsive
C-force ``F_R`` (N m, one component per joint, Section III) to a stiffness
reference ``sigma`` per joint in N m/rad, saturated to a range
``[lo, hi]`` given as fractions of the joint's 100 % stiffness.

The paper's laws speak in the total pressure ``P_t`` of the antagonistic
McKibben pair; the actuator model turns pressure into stiffness
(``sigma = stiffness_per_pressure * P_t``, nearly exact near ``q = 0``, see
:class:`~safe_brachistochrone.hardware.mckibben.McKibbenPair`):

========  =====================================  =============  ==============
law       rule                                    speaks in      paper
========  =====================================  =============  ==============
MAX       ``sigma = 100 %``                       fraction       Table I
MIN       ``sigma = 68 %``                        fraction       Table I
V-VST     ``P_t = K1 / |qdot|``                   pressure       Sec. IV
CF-VST    ``P_t = K2 / |F_R|``                    pressure       Sec. IV
blended   ``P_t = (K1 - gamma |F_R|) / |qdot|``   pressure       Sec. IV
========  =====================================  =============  ==============

V-VST is the paper's suboptimal safe brachistochrone with the linear injury
measure ``f(sigma, v) = sigma v`` (Eq. 1): while unsaturated it keeps
``sigma |qdot| = stiffness_per_pressure * K1``, which is
:class:`~safe_brachistochrone.injury.safety.LinearSafety` with
``K_sigma = stiffness_per_pressure * K1`` (:meth:`VelocityVST.from_injury_bound`).

Every law is finite at ``qdot = 0`` and ``F_R = 0``: ``K / x`` is evaluated as
``min(hi, K / x)`` without dividing by zero (``x = 0`` gives ``hi``), and the
blended law's allowed injury ``K1 - gamma |F_R|`` is floored at zero (a
non-positive allowance gives ``lo``, the softest the range allows).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cforce.checks import all_finite
from cforce.choices import Choice
from safe_brachistochrone.control.stiffness_range import StiffnessRange as StiffnessRange
from safe_brachistochrone.control.stiffness_range import resolve_range
from safe_brachistochrone.errors import InvalidInputError

ArrayLike = float | Sequence[float] | np.ndarray


class Law(Choice):
    """A stiffness law of this module by its name in Table I (the laws' ``name``)."""

    MAX = "MAX"
    MIN = "MIN"
    V_VST = "V-VST"
    CF_VST_A = "CF-VSTa"
    CF_VST_B = "CF-VSTb"
    BLENDED = "blended"
    #: MPC-VST (:class:`~safe_brachistochrone.control.mpc_arm.MPCArmLaw`): not a map of
    #: ``(qdot, F_R)`` but a plan re-solved from the state; in the closed loop, the
    #: campaign, the faults and (opt-in) Table I.
    MPC_VST = "MPC-VST"

    @classmethod
    def what(cls) -> str:
        """``"stiffness law"``."""
        return "stiffness law"


@dataclass(frozen=True)
class SetPoint:
    """A planning law's motion at one instant, per joint: the angle ``q`` (rad), speed
    ``qdot`` (rad/s) and link torque ``tau`` (N m, the feed-forward) of its plan; NaN in
    ``q`` for a joint without a plan (the controller's own reference drives it)."""

    q: np.ndarray
    qdot: np.ndarray
    tau: np.ndarray

    def torque(self, tau_cascade, q_ref, Kp, Kd) -> np.ndarray:
        """The controller's torque with the plan's set point in place of its reference:
        ``tau_cascade = Kp (q_ref - q) - Kd qdot (+ g(q))`` becomes ``Kp (q_plan - q) +
        Kd (qdot_plan - qdot) + tau_plan (+ g(q))`` on the planned joints, N m; the other
        joints keep ``tau_cascade`` as it is."""
        planned = np.isfinite(self.q)
        track = tau_cascade + Kp * (self.q - q_ref) + Kd * self.qdot + self.tau
        return np.where(planned, track, tau_cascade)


class StiffnessLaw:
    """Base class: a map ``(qdot, F_R) -> sigma`` saturated to ``[lo, hi]`` of 100 %.

    Args:
        actuators: an ``Arm``, a sequence of :class:`McKibbenPair`, a
            :class:`StiffnessRange`, or ``None`` for the shipped arm.
        lo: lowest stiffness as a fraction of each joint's 100 % (0.68 = 68 %).
        hi: highest stiffness as a fraction (1.0 = 100 %).

    Every law takes the actuators first and its gains and range by keyword.

    Raises:
        InvalidInputError: ``lo > hi``, ``hi > 1`` or ``lo`` below a joint's
            softest setting ``sigma_min / sigma_max``.
    """

    name = "law"

    def __init__(self, actuators=None, *, lo: float, hi: float) -> None:
        self.range = resolve_range(actuators)
        lo = _scalar(lo, "lo")
        hi = _scalar(hi, "hi")
        floor = float(np.max(self.range.floor_fraction))
        if not floor - 1e-12 <= lo <= hi <= 1.0 + 1e-12:
            raise InvalidInputError(
                f"{type(self).__name__}: the range lo={lo}, hi={hi} (fractions of 100 %) must "
                "satisfy "
                f"{floor:.3f} <= lo <= hi <= 1, the actuators' range (softest setting "
                "sigma_min/sigma_max)"
            )
        self.lo = lo
        self.hi = hi
        self.sigma_lo = lo * self.range.sigma_max
        self.sigma_hi = hi * self.range.sigma_max

    @property
    def n_joints(self) -> int:
        """Number of joints the law is set up for."""
        return self.range.n_joints

    def stiffness(self, qdot: ArrayLike, F_R: ArrayLike | None = None) -> np.ndarray:
        """Stiffness reference per joint, N m/rad.

        Args:
            qdot: joint speeds, rad/s, shape ``(n,)`` or ``(..., n)``.
            F_R: repulsive C-force per joint, N m, same shape (``None``: zero,
                no obstacle seen).

        Returns:
            ``sigma`` of the same shape, within ``[lo, hi] * sigma_max``.
        """
        qdot = self._joint_array(qdot, "qdot")
        F_R = np.zeros_like(qdot) if F_R is None else self._joint_array(F_R, "F_R")
        if F_R.shape != qdot.shape:
            try:
                qdot, F_R = np.broadcast_arrays(qdot, F_R)
            except ValueError:
                raise InvalidInputError(
                    f"qdot and F_R must have the same shape, got {qdot.shape} and {F_R.shape}"
                ) from None
        sigma = self._raw(np.abs(qdot), np.abs(F_R))
        return np.clip(sigma, self.sigma_lo, self.sigma_hi)

    def fraction(self, qdot: ArrayLike, F_R: ArrayLike | None = None) -> np.ndarray:
        """The stiffness reference as a fraction of each joint's 100 %."""
        return self.stiffness(qdot, F_R) / self.range.sigma_max

    # -- the hooks every controller calls, whatever the law ------------------------------
    def stiffness_at(self, t: float, q, qdot, F_R=None, occupied=None) -> np.ndarray:
        """The stiffness per joint (N m/rad) at time ``t`` (s) in the measured state ``q``
        (rad), ``qdot`` (rad/s), with the C-force ``F_R`` (N m) and the perceived
        C-obstacle ``occupied`` (a bool grid, or ``None``: nothing seen).

        A map of ``(qdot, F_R)`` is :meth:`stiffness` and ignores the rest; a law with a
        state of its own (MPC-VST, :class:`~safe_brachistochrone.control.mpc_arm.MPCArmLaw`)
        overrides it."""
        return self.stiffness(qdot, F_R)

    def for_motion(self, q0, q_goal) -> StiffnessLaw:
        """The law for a motion from ``q0`` to ``q_goal`` (rad): a map plans nothing, so
        itself; a planning law a fresh one for that motion."""
        return self

    def figures(self) -> dict | None:
        """What the law counted over a run (a planning law's re-solves and fallbacks), or
        ``None``: a map counts nothing."""
        return None

    def set_point_at(self, t: float) -> SetPoint | None:
        """The motion the law plans at time ``t`` (s), for the controller's torque
        (:class:`SetPoint`), or ``None``: a map plans no motion, the controller's own
        reference drives the joints."""
        return None

    def _raw(self, speed: np.ndarray, force: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _joint_array(self, value: ArrayLike, name: str) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0 or arr.shape[-1] != self.n_joints:
            raise InvalidInputError(
                f"{name} must have one entry per joint ({self.n_joints}) on its last axis, got "
                f"shape {arr.shape}"
            )
        if not all_finite(arr):
            raise InvalidInputError(f"{name} must be finite, got {arr}")
        return arr

    def _gain(self, value: ArrayLike, name: str, unit: str) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            arr = np.full(self.n_joints, float(arr))
        elif arr.shape != (self.n_joints,):
            raise InvalidInputError(
                f"{type(self).__name__}: {name} must be a scalar or one value per joint "
                f"({self.n_joints}), got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise InvalidInputError(
                f"{type(self).__name__}: gain {name} must be positive and finite ({unit}), got "
                f"{value!r}"
            )
        return arr.copy()

    def _saturating_ratio(self, numerator: np.ndarray, denominator: np.ndarray) -> np.ndarray:
        """``min(sigma_hi, numerator / denominator)``, with ``x / 0 = sigma_hi`` and ``0 / 0 = 0``.

        Evaluated without dividing by zero.
        """
        hi = self.sigma_hi
        if np.shape(hi) != numerator.shape:
            hi = np.broadcast_to(hi, numerator.shape)
        saturated = numerator >= hi * denominator
        out = np.where(saturated & (numerator > 0), hi, 0.0)
        np.divide(numerator, denominator, out=out, where=~saturated)
        return out

    def __repr__(self) -> str:
        return f"{type(self).__name__}(lo={self.lo}, hi={self.hi})"


class ConstantStiffness(StiffnessLaw):
    """A constant stiffness: ``fraction`` of each joint's 100 %. Speaks in fraction."""

    name = "constant"

    def __init__(self, actuators=None, *, fraction: float) -> None:
        super().__init__(actuators, lo=fraction, hi=fraction)
        self.fraction_value = self.lo

    def _raw(self, speed: np.ndarray, force: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.sigma_hi, speed.shape).copy()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(fraction={self.fraction_value})"


class MaxStiffness(ConstantStiffness):
    """MAX of Table I: 100 % stiffness at all times. Speaks in fraction (default 1.0)."""

    name = "MAX"

    def __init__(self, actuators=None, *, fraction: float = 1.0) -> None:
        super().__init__(actuators, fraction=fraction)


class MinStiffness(ConstantStiffness):
    """MIN of Table I: 68 % stiffness at all times. Speaks in fraction (default 0.68)."""

    name = "MIN"

    def __init__(self, actuators=None, *, fraction: float = 0.68) -> None:
        super().__init__(actuators, fraction=fraction)


class VelocityVST(StiffnessLaw):
    """V-VST (Section IV): ``P_t = K1 / |qdot_j|``, saturated to ``[lo, hi]``. Speaks in pressure.

    Args:
        actuators: see :class:`StiffnessLaw`.
        K1: scale factor, Pa rad/s (scalar or per joint). While unsaturated,
            ``sigma_j |qdot_j| = stiffness_per_pressure_j * K1`` (N m/s): the
            linear injury bound of Eq. 1 held with equality.
        lo, hi: range as fractions of 100 % (the paper: 68 % and 100 %).

    At ``qdot = 0`` the law gives ``hi``: it stiffens when the joint stops,
    also when it stops because it is clamping someone (the paper's warning).
    """

    name = "V-VST"

    def __init__(self, actuators=None, *, K1: ArrayLike, lo: float = 0.68, hi: float = 1.0) -> None:
        super().__init__(actuators, lo=lo, hi=hi)
        self.K1 = self._gain(K1, "K1", "Pa rad/s")

    @classmethod
    def from_injury_bound(
        cls, actuators=None, *, K_sigma: ArrayLike, lo: float = 0.68, hi: float = 1.0
    ) -> VelocityVST:
        """The V-VST whose unsaturated stiffness keeps ``sigma |qdot| = K_sigma`` (N m/s)."""
        rng = resolve_range(actuators)
        K_sigma = np.asarray(K_sigma, dtype=float)
        if K_sigma.ndim and K_sigma.shape != (rng.n_joints,):
            raise InvalidInputError(
                f"K_sigma must be a scalar or one value per joint ({rng.n_joints}), got shape "
                f"{K_sigma.shape}"
            )
        return cls(rng, K1=K_sigma / rng.stiffness_per_pressure, lo=lo, hi=hi)

    def _raw(self, speed: np.ndarray, force: np.ndarray) -> np.ndarray:
        numerator = np.broadcast_to(self.range.stiffness_per_pressure * self.K1, speed.shape)
        return self._saturating_ratio(numerator, speed)

    def __repr__(self) -> str:
        return f"VelocityVST(K1={self.K1.tolist()}, lo={self.lo}, hi={self.hi})"


class CForceVST(StiffnessLaw):
    """CF-VST (Section IV): ``P_t = K2 / |F_R_j|``, saturated to ``[lo, hi]``. Speaks in pressure.

    Args:
        actuators: see :class:`StiffnessLaw`.
        K2: scale factor, Pa N m (scalar or per joint). With no obstacle seen
            (``F_R = 0``) the joint stays at ``hi``; the stiffness drops below
            ``hi`` once ``|F_R_j| > K2 * stiffness_per_pressure_j / sigma_hi_j``.
        lo, hi: range as fractions of 100 %: variant a 68 %-100 %
            (:meth:`variant_a`), variant b 30 %-100 % (:meth:`variant_b`).
    """

    name = "CF-VST"

    def __init__(self, actuators=None, *, K2: ArrayLike, lo: float = 0.68, hi: float = 1.0) -> None:
        super().__init__(actuators, lo=lo, hi=hi)
        self.K2 = self._gain(K2, "K2", "Pa N m")

    @classmethod
    def variant_a(cls, actuators=None, *, K2: ArrayLike) -> CForceVST:
        """CF-VSTa of Table I: between 68 % and 100 %."""
        return cls(actuators, K2=K2, lo=0.68, hi=1.0)

    @classmethod
    def variant_b(cls, actuators=None, *, K2: ArrayLike) -> CForceVST:
        """CF-VSTb of Table I: between 30 % and 100 %."""
        return cls(actuators, K2=K2, lo=0.30, hi=1.0)

    def _raw(self, speed: np.ndarray, force: np.ndarray) -> np.ndarray:
        numerator = np.broadcast_to(self.range.stiffness_per_pressure * self.K2, force.shape)
        return self._saturating_ratio(numerator, force)

    def __repr__(self) -> str:
        return f"CForceVST(K2={self.K2.tolist()}, lo={self.lo}, hi={self.hi})"


class BlendedVST(StiffnessLaw):
    """Blended law (Section IV): ``P_t = (K1 - gamma |F_R_j|) / |qdot_j|``. Speaks in pressure.

    The allowed injury ``K_sigma = K1 - gamma |F_R|`` of Eq. 1 shrinks as the
    vision system reports a collision risk; without any C-force it is V-VST,
    so it stays safe at speed when the vision fails.

    Args:
        actuators: see :class:`StiffnessLaw`.
        K1: scale factor, Pa rad/s (scalar or per joint).
        gamma: weight of the C-force, Pa rad/(s N m) (scalar or per joint),
            set by how much the vision system is trusted.
        lo, hi: range as fractions of 100 %.

    An allowance ``K1 - gamma |F_R| <= 0`` gives ``lo``, also at ``qdot = 0``.
    """

    name = "blended"

    def __init__(
        self,
        actuators=None,
        *,
        K1: ArrayLike,
        gamma: ArrayLike,
        lo: float = 0.68,
        hi: float = 1.0,
    ) -> None:
        super().__init__(actuators, lo=lo, hi=hi)
        self.K1 = self._gain(K1, "K1", "Pa rad/s")
        self.gamma = self._gain(gamma, "gamma", "Pa rad/(s N m)")

    def injury_allowance(self, F_R: ArrayLike) -> np.ndarray:
        """The law's own allowance ``K_sigma = stiffness_per_pressure (K1 - gamma |F_R|)``, N m/s.

        Floored at zero; with ``F_R = 0`` it is V-VST's ``sigma |qdot|``.
        """
        force = np.abs(self._joint_array(F_R, "F_R"))
        return self.range.stiffness_per_pressure * np.maximum(self.K1 - self.gamma * force, 0.0)

    def _raw(self, speed: np.ndarray, force: np.ndarray) -> np.ndarray:
        allowance = np.maximum(self.K1 - self.gamma * force, 0.0)
        return self._saturating_ratio(self.range.stiffness_per_pressure * allowance, speed)

    def __repr__(self) -> str:
        return (
            f"BlendedVST(K1={self.K1.tolist()}, gamma={self.gamma.tolist()}, "
            f"lo={self.lo}, hi={self.hi})"
        )


def _scalar(value: float, name: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(out):
        raise InvalidInputError(f"{name} must be finite, got {value!r}")
    return out
