"""What a stiffness law needs of the actuators: each joint's range and ``d sigma / d P_t``.

:class:`StiffnessRange` holds, per joint, the stiffness at 100 % and the softest setting
(N m/rad) and the stiffness per unit of total pressure (N m/rad per Pa) of the McKibben
pairs (:class:`~safe_brachistochrone.hardware.mckibben.McKibbenPair`);
:func:`resolve_range` makes one from an arm, a sequence of pairs, a range or ``None`` (the
shipped arm). The laws of :mod:`safe_brachistochrone.control.laws` are built on it.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.hardware.arm import load_arm
from safe_brachistochrone.hardware.mckibben import McKibbenPair

__all__ = ["StiffnessRange", "resolve_range"]


@dataclass(frozen=True, eq=False)
class StiffnessRange:
    """What a law needs of the actuators, per joint.

    Attributes:
        sigma_max: stiffness at 100 % (``P_t`` at its largest), N m/rad.
        sigma_min: the softest stiffness the actuator can take, N m/rad.
        stiffness_per_pressure: ``d sigma / d P_t``, N m/rad per Pa.
    """

    sigma_max: np.ndarray
    sigma_min: np.ndarray
    stiffness_per_pressure: np.ndarray

    def __post_init__(self) -> None:
        arrays = {}
        for name in ("sigma_max", "sigma_min", "stiffness_per_pressure"):
            value = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            if value.ndim != 1 or not np.all(np.isfinite(value)) or np.any(value <= 0):
                raise InvalidInputError(
                    f"StiffnessRange.{name} must be a 1-D array of positive finite numbers, got "
                    f"{value}"
                )
            arrays[name] = value
        n = {a.shape[0] for a in arrays.values()}
        if len(n) != 1:
            raise InvalidInputError(
                "StiffnessRange arrays must have one entry per joint, got lengths "
                f"{[a.shape[0] for a in arrays.values()]}"
            )
        if np.any(arrays["sigma_min"] > arrays["sigma_max"]):
            raise InvalidInputError(
                f"StiffnessRange needs sigma_min <= sigma_max, got {arrays['sigma_min']} and "
                f"{arrays['sigma_max']}"
            )
        for name, value in arrays.items():
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def from_actuators(cls, actuators: Sequence[McKibbenPair]) -> StiffnessRange:
        """The range of a sequence of McKibben pairs (one per joint)."""
        if len(actuators) == 0 or not all(isinstance(a, McKibbenPair) for a in actuators):
            raise InvalidInputError(
                f"expected a non-empty sequence of McKibbenPair, got {actuators!r}"
            )
        return cls(
            sigma_max=np.array([a.sigma_max for a in actuators]),
            sigma_min=np.array([a.sigma_min for a in actuators]),
            stiffness_per_pressure=np.array([a.stiffness_per_pressure for a in actuators]),
        )

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self.sigma_max.shape[0])

    @property
    def floor_fraction(self) -> np.ndarray:
        """The softest setting of each joint as a fraction of its 100 %."""
        return self.sigma_min / self.sigma_max

    @property
    def pressure_max(self) -> np.ndarray:
        """``P_t`` at 100 %, Pa."""
        return self.sigma_max / self.stiffness_per_pressure


@functools.lru_cache(maxsize=1)
def _default_range() -> StiffnessRange:
    return StiffnessRange.from_actuators(load_arm().actuators)


def resolve_range(actuators=None) -> StiffnessRange:
    """A :class:`StiffnessRange` from an ``Arm``, a sequence of ``McKibbenPair`` or a range.

    ``None`` means the shipped arm (``load_arm()``).
    """
    if actuators is None:
        return _default_range()
    if isinstance(actuators, StiffnessRange):
        return actuators
    if hasattr(actuators, "actuators"):
        return StiffnessRange.from_actuators(actuators.actuators)
    if isinstance(actuators, McKibbenPair):
        return StiffnessRange.from_actuators([actuators])
    return StiffnessRange.from_actuators(list(actuators))
