"""Free-motion controllers for the arm simulator.

A controller is any callable ``controller(t, q, qdot) -> Command`` (t in s, q in
rad, qdot in rad/s), called at the control rate.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.hardware.arm import Arm
from safe_brachistochrone.sim.elastic_joints import JointModel
from safe_brachistochrone.sim.simulator import ArmSimulator, Command, Trajectory

ArrayOrSchedule = float | np.ndarray | Callable[[float], np.ndarray]


def _resolve(value: ArrayOrSchedule, t: float) -> np.ndarray:
    return np.asarray(value(t) if callable(value) else value, dtype=float)


class ArimotoController:
    """PD plus gravity compensation (Takegaki and Arimoto, 1981): the paper's free-motion law.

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
        *,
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
            raise InvalidInputError(
                f"q_ref must have shape ({nq},) or be a callable, got shape {np.shape(q_ref)}"
            )

    def __call__(self, t: float, q: np.ndarray, qdot: np.ndarray) -> Command:
        gravity = pin.computeGeneralizedGravity(self.model, self.data, q)
        tau = self.Kp * (_resolve(self.q_ref, t) - q) - self.Kd * qdot + gravity
        return Command(tau=tau, sigma=_resolve(self.sigma, t))


def default_gains(
    arm: Arm, stiffness_ratio: float = 1.0, damping_ratio: float = 0.9
) -> tuple[np.ndarray, np.ndarray]:
    """Arimoto gains: ``Kp = stiffness_ratio * sigma_max``, ``Kd = 2 zeta sqrt(Kp M_jj)``.

    ``M_jj`` is the diagonal of the joint-space inertia at ``q = 0`` with the
    actuators' reflected inertia (kg m^2). A PD stiffness equal to the joint's
    own keeps the loop's bandwidth ``sqrt(Kp / M_jj)`` (4.5-13 rad/s on the
    shipped arm) below the pressure dynamics that realise the torque
    (``1 / T`` = 33 rad/s) and within what the VSA model's rotor loop can
    follow (measured: with ``Kp = 1.7 sigma_max`` its elbow overshoots by
    half), and ``zeta = 0.9`` damps each joint almost critically. Returns
    ``(Kp, Kd)`` in N m/rad and N m s/rad.
    """
    model = pin.Model(arm.model)
    model.armature = np.asarray(model.armature) + arm.rotor_inertia
    mass = pin.crba(model, model.createData(), pin.neutral(model))
    kp = stiffness_ratio * arm.sigma_max
    kd = 2.0 * damping_ratio * np.sqrt(kp * np.diag(mass))
    return kp, kd


DEFAULT_TARGET = (0.6, -0.5, 0.9)
"""Target of the shipped point-to-point task from ``q = 0``, rad: yaw, raise the upper arm, bend."""


def point_to_point(
    arm: Arm,
    target: np.ndarray | None = None,
    duration: float = 3.0,
    joint_model: JointModel | str = JointModel.MCKIBBEN,
    q0: np.ndarray | None = None,
    sigma: ArrayOrSchedule | None = None,
    **simulator_options: object,
) -> tuple[Trajectory, np.ndarray]:
    """Simulate a point-to-point motion under the Arimoto controller with :func:`default_gains`.

    Args:
        arm: the arm.
        target: reference angles, rad (default :data:`DEFAULT_TARGET` for a 3-joint arm).
        duration: simulated time, s.
        joint_model: a :class:`~safe_brachistochrone.sim.elastic_joints.JointModel` or its value.
        q0: start, rad (default zeros).
        sigma: commanded stiffness, N m/rad (default 100 %).
        simulator_options: passed to :class:`~safe_brachistochrone.sim.simulator.ArmSimulator`.

    Returns:
        The trajectory and the target used.
    """
    if target is None:
        if arm.nq != len(DEFAULT_TARGET):
            raise InvalidInputError(f"give a target for an arm of {arm.nq} joints")
        target = np.array(DEFAULT_TARGET)
    target = np.asarray(target, dtype=float)
    if target.shape != (arm.nq,) or not np.all(np.isfinite(target)):
        raise InvalidInputError(
            f"target must be {arm.nq} finite angles in rad, got {target.tolist()}"
        )
    lo, hi = arm.model.lowerPositionLimit, arm.model.upperPositionLimit
    if np.any(target < lo) or np.any(target > hi):
        raise InvalidInputError(
            f"target {target.tolist()} rad is outside the joint limits "
            f"{lo.tolist()} .. {hi.tolist()}"
        )
    q0 = np.zeros(arm.nq) if q0 is None else np.asarray(q0, dtype=float)
    kp, kd = default_gains(arm)
    sim = ArmSimulator(arm, joint_model, **simulator_options)
    return sim.run(q0, duration, ArimotoController(arm, target, Kp=kp, Kd=kd, sigma=sigma)), target
