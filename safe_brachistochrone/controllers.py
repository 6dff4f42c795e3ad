"""Free-motion controllers for the arm simulator.

A controller is any callable ``controller(t, q, qdot) -> Command`` (t in s, q in
rad, qdot in rad/s), called at the control rate.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Union

import numpy as np
import pinocchio as pin

from safe_brachistochrone.arm import Arm
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.simulator import Command

ArrayOrSchedule = Union[float, np.ndarray, Callable[[float], np.ndarray]]


def _resolve(value: ArrayOrSchedule, t: float) -> np.ndarray:
    return np.asarray(value(t) if callable(value) else value, dtype=float)


class ArimotoController:
    """PD control plus gravity compensation (Takegaki and Arimoto, 1981), the paper's free-motion law.

    .. math:: \\tau = K_p (q_{ref} - q) - K_d \\dot q + g(q)

    with ``g(q)`` Pinocchio's ``computeGeneralizedGravity`` (N m). For a constant
    reference, rigid joints and positive gains the closed loop is globally
    asymptotically stable at ``q_ref``; the elastic joints realise ``tau``
    through their own dynamics.

    Args:
        arm: the arm (its Pinocchio model gives ``g(q)``).
        q_ref: reference angles, rad: an array or a callable ``t -> array``.
        Kp: proportional gain, N m/rad (scalar or per joint).
        Kd: derivative gain, N m s/rad (scalar or per joint).
        sigma: commanded stiffness, N m/rad: scalar, per joint, or a callable
            ``t -> array`` (default 100 %, ``arm.sigma_max``).
    """

    def __init__(
        self,
        arm: Arm,
        q_ref: ArrayOrSchedule,
        Kp: float | np.ndarray,
        Kd: float | np.ndarray,
        sigma: ArrayOrSchedule | None = None,
    ) -> None:
        self.model = arm.model
        self.data = arm.model.createData()
        nq = arm.nq
        self.Kp = np.broadcast_to(np.asarray(Kp, dtype=float), (nq,)).copy()
        self.Kd = np.broadcast_to(np.asarray(Kd, dtype=float), (nq,)).copy()
        for label, gain in (("Kp", self.Kp), ("Kd", self.Kd)):
            if not np.all(np.isfinite(gain)) or np.any(gain < 0):
                raise InvalidInputError(f"{label} must be finite and >= 0, got {gain.tolist()}")
        self.q_ref = q_ref
        self.sigma = arm.sigma_max if sigma is None else sigma
        if not callable(q_ref) and np.shape(q_ref) != (nq,):
            raise InvalidInputError(f"q_ref must have shape ({nq},) or be a callable, got shape {np.shape(q_ref)}")

    def __call__(self, t: float, q: np.ndarray, qdot: np.ndarray) -> Command:
        gravity = pin.computeGeneralizedGravity(self.model, self.data, q)
        tau = self.Kp * (_resolve(self.q_ref, t) - q) - self.Kd * qdot + gravity
        return Command(tau=tau, sigma=_resolve(self.sigma, t))
