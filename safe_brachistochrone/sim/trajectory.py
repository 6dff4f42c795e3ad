"""The result of a simulated run: :class:`Trajectory`, sampled at the control rate."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Trajectory:
    """A simulated run, sampled at every control tick (``len(t) = steps + 1``).

    Attributes:
        joint_model: the simulator's joint model (a ``str``: ``"mckibben"`` or ``"vsa"``).
        t: time, s, ``(N,)``.
        q: joint angles, rad, ``(N, nq)``.
        qdot: joint velocities, rad/s, ``(N, nq)``.
        sigma: actual joint stiffness, N m/rad, ``(N, nq)``.
        tau: actuator torque on the links (without damping), N m, ``(N, nq)``.
        tau_cmd: the controller's torque, N m, ``(N, nq)``.
        sigma_cmd: the controller's stiffness, N m/rad, ``(N, nq)``.
        saturated: the commanded torque exceeded the actuator's capacity at
            the commanded stiffness at that tick, ``(N, nq)`` bool (compare
            ``sigma`` with ``sigma_cmd`` for the stiffness).
        contact_names: names of the contact bodies.
        contact_force: magnitude of each body's force on the arm, N, ``(N, n_bodies)``.
        contact_force_vector: the forces, world frame, N, ``(N, n_bodies, 3)``.
        pressures: ``(N, nq, 2)`` muscle pressures ``P1, P2``, Pa (McKibben model) or None.
        rotor_angle: ``(N, nq)`` rotor angles, rad (VSA model) or None.
        rotor_velocity: ``(N, nq)`` rotor velocities, rad/s (VSA model) or None.
        physics_dt: integration step, s.
        control_dt: controller period, s.
        wall_time_s: computer time the run took, s.
    """

    joint_model: str
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    sigma: np.ndarray
    tau: np.ndarray
    tau_cmd: np.ndarray
    sigma_cmd: np.ndarray
    saturated: np.ndarray
    contact_names: tuple[str, ...]
    contact_force: np.ndarray
    contact_force_vector: np.ndarray
    pressures: np.ndarray | None
    rotor_angle: np.ndarray | None
    rotor_velocity: np.ndarray | None
    physics_dt: float
    control_dt: float
    wall_time_s: float

    @property
    def duration(self) -> float:
        """Simulated time, s."""
        return float(self.t[-1] - self.t[0])

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.duration / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def final_error(self, q_ref: Sequence[float]) -> np.ndarray:
        """``|q_ref - q(T)|`` per joint, rad."""
        return np.abs(np.asarray(q_ref, dtype=float) - self.q[-1])

    def overshoot(self, q_ref: Sequence[float]) -> np.ndarray:
        """Overshoot per joint, % of the step ``q_ref - q(0)`` (0 for a joint that did not move)."""
        q_ref = np.asarray(q_ref, dtype=float)
        step = q_ref - self.q[0]
        past = np.max((self.q - q_ref) * np.sign(step), axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            pct = np.where(np.abs(step) > 1e-9, 100.0 * np.maximum(past, 0.0) / np.abs(step), 0.0)
        return pct

    def peak_contact_force(self) -> np.ndarray:
        """Largest force of each contact body, N."""
        if self.contact_force.shape[1] == 0:
            return np.zeros(0)
        return self.contact_force.max(axis=0)

    def impulse(self, window: float = 3.0) -> np.ndarray:
        """Each body's force integrated over ``window`` s from first contact, N s (Sec. VI)."""
        out = np.zeros(self.contact_force.shape[1])
        for b in range(self.contact_force.shape[1]):
            touching = np.nonzero(self.contact_force[:, b] > 0)[0]
            if touching.size:
                t0 = self.t[touching[0]]
                mask = (self.t >= t0) & (self.t <= t0 + window)
                out[b] = np.trapezoid(self.contact_force[mask, b], self.t[mask])
        return out
