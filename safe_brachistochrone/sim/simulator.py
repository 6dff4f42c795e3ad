"""The arm with elastic variable-stiffness joints, under a 1 kHz controller, touching bodies.

Link dynamics (Pinocchio; forward dynamics by the articulated-body algorithm)::

    M(q) q'' + C(q, q') q' + g(q) = tau_act - D q' + J_p(q)^T F_contact

with ``tau_act`` the elastic joints' torque (:mod:`safe_brachistochrone.sim.elastic_joints`:
McKibben pairs or rotor-spring-link joints), ``D`` the joint damping (N m s/rad)
and ``F_contact`` the penalty forces of :mod:`safe_brachistochrone.sim.contact`.

Time stepping. A controller ``controller(t, q, qdot) -> Command`` is called
every ``control_dt`` (1 ms); between calls its command is held and the physics
advances ``control_dt / physics_dt`` steps of semi-implicit (symplectic)
Euler::

    v_{n+1} = v_n + dt a(q_n, v_n, x_n),    q_{n+1} = q_n + dt v_{n+1}

(the rotor of the VSA model likewise; pressures by their exact first-order
update). Why this scheme: it costs one dynamics evaluation per step (RK4
costs four), it has no energy drift on conservative motion (the error stays
bounded and of order ``dt``), and it is stable for an oscillation of frequency
``w`` while ``w dt < 2``. The stiffest mode here is the arm on the force
sensor: ``w = sqrt(k / m_eff)``, about 400-1000 rad/s for ``k = 5e4-1e5 N/m``
and 0.1-0.3 kg effective mass, so the default ``physics_dt = 0.5 ms`` keeps
``w dt <= 0.5``, well inside the bound (the period comes out short by
``(w dt)^2 / 24``, at most 1 %).

Speed: Pinocchio's ABA directly, the joints' equations on Python floats (for
three joints ten times cheaper than numpy calls; the McKibben inverse's
saturated case in closed form), preallocated logs, and Coal queried once per
control tick for every pair of an arm object and a body, then at every physics
step only for the pairs closer than ``contact_margin``. ``reference=True``
turns all of it off (the benchmark's baseline; a test holds the two to the
same trajectory).

Non-finite states and commands raise
:class:`~safe_brachistochrone.errors.NonFiniteStateError` naming the time and
the quantity; NaN never reaches the controller or the logs.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from cforce import checks
from safe_brachistochrone.errors import InvalidInputError, NonFiniteStateError
from safe_brachistochrone.hardware.arm import Arm
from safe_brachistochrone.sim.contact import ContactBody, ContactSet
from safe_brachistochrone.sim.elastic_joints import JointModel, McKibbenJoints, VSAJoints
from safe_brachistochrone.sim.trajectory import Trajectory

__all__ = ["ArmSimulator", "Command", "Controller", "Trajectory"]


MAX_STEPS = 10**7
"""Most integration steps of one run (``duration / physics_dt``): 83 simulated minutes
at the default 0.5 ms step; a longer run is refused before its log is allocated."""


class Command(NamedTuple):
    """What a controller asks of the joints.

    Attributes:
        tau: desired joint torque, N m, shape ``(nq,)``.
        sigma: desired joint stiffness, N m/rad, shape ``(nq,)`` (or a scalar).
    """

    tau: np.ndarray
    sigma: np.ndarray


Controller = Callable[[float, np.ndarray, np.ndarray], Command]


def _reference_forward_dynamics(
    model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, tau: np.ndarray
) -> np.ndarray:
    """``M(q)^-1 (tau - nle(q, v))`` the plain way: CRBA, RNEA and a dense solve."""
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    return np.linalg.solve(mass, tau - pin.nonLinearEffects(model, data, q, v))


class ArmSimulator:
    """Simulate an arm with elastic variable-stiffness joints (module docstring).

    Args:
        arm: the arm (:func:`~safe_brachistochrone.hardware.arm.load_arm`).
        joint_model: a :class:`~safe_brachistochrone.sim.elastic_joints.JointModel`
            or its value: ``"mckibben"`` (antagonistic pairs with pressure
            dynamics) or ``"vsa"`` (rotor-spring-link joints); any other raises.
        physics_dt: integration step, s; ``control_dt`` must be a whole multiple of it.
        control_dt: controller period, s (1 kHz by default).
        contacts: :class:`~safe_brachistochrone.sim.contact.ContactBody` objects.
        damping: joint viscous damping, N m s/rad (scalar or per joint;
            default the actuators' ``damping``).
        contact_margin: distance (m) under which Coal is queried at every
            physics step; farther away, once per control tick. Correct while
            arm and body close at most ``contact_margin / control_dt`` (50 m/s).
        rotor_bandwidth: VSA rotor loop bandwidth, Hz.
        stiffness_time_constant: VSA stiffness lag, s (default: pressure time constant).
        sigma_rate_max: VSA bound on ``|d sigma/dt|``, N m/(rad s), or None.
        reference: switch every speed-up off: forward dynamics by
            ``M(q)^-1 (tau - nle)`` (Pinocchio's CRBA and a numpy solve),
            the joints' equations through numpy arrays, and Coal queried for
            every pair at every physics step. The same model, for checks and
            as the benchmark's baseline.
    """

    def __init__(
        self,
        arm: Arm,
        joint_model: JointModel | str = JointModel.MCKIBBEN,
        physics_dt: float = 5e-4,
        control_dt: float = 1e-3,
        contacts: Sequence[ContactBody] = (),
        damping: float | Sequence[float] | None = None,
        contact_margin: float = 0.05,
        rotor_bandwidth: float = 30.0,
        stiffness_time_constant: float | None = None,
        sigma_rate_max: float | None = None,
        reference: bool = False,
    ) -> None:
        joint_model = JointModel.parse(joint_model)
        for label, value in (("physics_dt", physics_dt), ("control_dt", control_dt)):
            checks.positive(label, value, "s")
        ratio = control_dt / physics_dt
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise InvalidInputError(
                f"control_dt {control_dt} s must be a whole multiple of physics_dt {physics_dt} s"
            )
        self.arm = arm
        self.nq = arm.nq
        self.physics_dt = float(physics_dt)
        self.control_dt = float(control_dt)
        self.substeps = int(round(ratio))
        if joint_model is JointModel.MCKIBBEN:
            self.joints: McKibbenJoints | VSAJoints = McKibbenJoints(
                arm.actuators, physics_dt, vectorised=reference
            )
        else:
            self.joints = VSAJoints(
                arm.actuators,
                physics_dt,
                control_dt=control_dt,
                rotor_bandwidth=rotor_bandwidth,
                stiffness_time_constant=stiffness_time_constant,
                sigma_rate_max=sigma_rate_max,
                vectorised=reference,
            )
        self.joint_model = joint_model
        self.reference = bool(reference)
        self.model = self.joints.link_model(arm.model)
        self.data = self.model.createData()
        damping = arm.damping if damping is None else damping
        self.damping = np.broadcast_to(np.asarray(damping, dtype=float), (self.nq,)).copy()
        if not np.all(np.isfinite(self.damping)) or np.any(self.damping < 0):
            raise InvalidInputError(
                f"damping must be finite and >= 0 N m s/rad, got {self.damping.tolist()}"
            )
        self.contacts = ContactSet(self.model, arm.collision_model, contacts)
        if not math.isfinite(contact_margin) or contact_margin < 0:
            raise InvalidInputError(f"contact_margin must be >= 0 m, got {contact_margin!r}")
        self.contact_margin = float(contact_margin)
        self.contacts.broad_margin = self.contact_margin

    def _vector(self, value: object, label: str, t: float) -> np.ndarray:
        if isinstance(value, np.ndarray) and value.shape == (self.nq,) and value.dtype == float:
            arr = value
        else:
            arr = np.asarray(value, dtype=float)
            try:
                arr = np.broadcast_to(arr, (self.nq,))
            except ValueError:
                raise InvalidInputError(
                    f"{label} must have shape ({self.nq},), got {arr.shape}"
                ) from None
        if not math.isfinite(float(arr.sum())):
            raise NonFiniteStateError(f"t = {t:.4f} s: {label} is not finite: {arr.tolist()}")
        return arr

    def run(
        self,
        q0: Sequence[float],
        duration: float,
        controller: Controller | None,
        qdot0: Sequence[float] | None = None,
        command0: Command | None = None,
    ) -> Trajectory:
        """Simulate ``duration`` seconds from rest (or ``qdot0``) at ``q0``.

        Args:
            q0: initial joint angles, rad.
            duration: simulated time, s.
            controller: ``controller(t, q, qdot) -> Command``, called every
                ``control_dt``; ``None`` for a passive run in which the
                actuators hold the state set by ``command0`` (constant
                pressures; a free rotor at constant stiffness).
            qdot0: initial joint velocities, rad/s (default zero).
            command0: the command setting the actuators' initial state when
                ``controller`` is None (default: zero torque, 100 % stiffness).

        Raises:
            NonFiniteStateError: a state or command became NaN or infinite
                (the message gives the time and the quantity).
            InvalidInputError: wrong shapes, a non-positive duration, or more than
                :data:`MAX_STEPS` integration steps (refused before the log is allocated).
        """
        q = self._vector(q0, "q0", 0.0).copy()
        v = np.zeros(self.nq) if qdot0 is None else self._vector(qdot0, "qdot0", 0.0).copy()
        duration = checks.positive("duration", duration, "s")
        checks.at_most(
            "duration / physics_dt",
            duration / self.physics_dt,
            MAX_STEPS,
            f"integration steps: duration = {duration:g} s, physics_dt = {self.physics_dt:g} s; "
            "see safe_brachistochrone.sim.simulator.MAX_STEPS",
        )
        steps = int(round(duration / self.control_dt))
        joints = self.joints
        passive = controller is None
        get_command = self._command_source(controller, command0, q, v)
        log = _RunLog(steps + 1, self.nq, len(self.contacts), joints.state().shape)
        start = time.perf_counter()
        tau_cmd, sigma_cmd = get_command(0.0)
        sat = joints.reset(q, tau_cmd, sigma_cmd, passive)
        for k in range(steps + 1):
            t = k * self.control_dt
            if k > 0:
                self._check_state(t, q, v)
                tau_cmd, sigma_cmd = get_command(t)
                if not passive:
                    sat = joints.command(tau_cmd, sigma_cmd, q, v)
            near, active = self._broad_phase(q, t)
            tau_now = log.record(k, q, v, tau_cmd, sigma_cmd, sat, joints)
            if k == steps:
                if near:
                    log.tau_c[:] = 0.0
                    self.contacts.forces(q, v, t, log.tau_c, log.forces_now, active)
                    log.force_vec[k] = log.forces_now
                break
            self._physics_tick(q, v, t, tau_now, near, active, log, k)
        return self._trajectory(log, time.perf_counter() - start)

    def _command_source(
        self, controller: Controller | None, command0: Command | None, q: np.ndarray, v: np.ndarray
    ) -> Callable[[float], tuple[np.ndarray, np.ndarray]]:
        """``t -> (tau, sigma)``: the controller's command at the current ``q, v``, checked."""
        nq = self.nq

        def get_command(t: float) -> tuple[np.ndarray, np.ndarray]:
            if controller is None:
                cmd = (
                    command0 if command0 is not None else Command(np.zeros(nq), self.arm.sigma_max)
                )
            else:
                cmd = controller(t, q.copy(), v.copy())
            if not isinstance(cmd, tuple) or len(cmd) != 2:
                raise InvalidInputError(
                    f"t = {t:.4f} s: the controller must return a Command, got {cmd!r}"
                )
            return self._vector(cmd[0], "command tau", t), self._vector(cmd[1], "command sigma", t)

        return get_command

    def _check_state(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Raise :class:`NonFiniteStateError` when the state at ``t`` (s) is not finite."""
        joints = self.joints
        if not math.isfinite(float(q.sum() + v.sum() + joints.state().sum())):
            raise NonFiniteStateError(
                f"t = {t:.4f} s: the state is not finite: q = {q.tolist()}, "
                f"qdot = {v.tolist()}, "
                f"actuator state = {joints.state().tolist()}"
            )

    def _broad_phase(self, q: np.ndarray, t: float) -> tuple[bool, list[bool] | None]:
        """Whether any body is within ``contact_margin`` at this tick, and which pairs are."""
        if not len(self.contacts):
            return False, None
        if self.reference:
            return True, None
        _, active = self.contacts.nearby(q, t)  # the pairs within contact_margin, exactly
        return any(active), active

    def _physics_tick(
        self,
        q: np.ndarray,
        v: np.ndarray,
        t: float,
        tau_now: np.ndarray,
        near: bool,
        active: list[bool] | None,
        log: _RunLog,
        k: int,
    ) -> None:
        """Advance ``q, v`` (in place) and the joints over one control period from ``t`` (s)."""
        joints, model, data, contacts = self.joints, self.model, self.data, self.contacts
        dt, damping = self.physics_dt, self.damping
        tau_c, tau_total, forces_now = log.tau_c, log.tau_total, log.forces_now
        aba = _reference_forward_dynamics if self.reference else pin.aba
        for s in range(self.substeps):
            tau_total[:] = tau_now if s == 0 else joints.torque(q, v)
            tau_total -= damping * v
            if near:
                tau_c[:] = 0.0
                contacts.forces(q, v, t + s * dt, tau_c, forces_now, active)
                tau_total += tau_c
                if s == 0:
                    log.force_vec[k] = forces_now
            a = aba(model, data, q, v, tau_total)
            joints.advance(dt, q, v)
            v += dt * a
            q += dt * v

    def _trajectory(self, log: _RunLog, wall: float) -> Trajectory:
        """The logged run as a :class:`Trajectory`; ``wall`` is its computer time, s."""
        state = log.actuator
        mckibben = self.joint_model is JointModel.MCKIBBEN
        return Trajectory(
            joint_model=self.joint_model,
            t=np.arange(log.saturated.shape[0]) * self.control_dt,
            q=log.q,
            qdot=log.qdot,
            sigma=log.sigma,
            tau=log.tau,
            tau_cmd=log.tau_cmd,
            sigma_cmd=log.sigma_cmd,
            saturated=log.saturated,
            contact_names=tuple(b.name for b in self.contacts.bodies),
            contact_force=np.linalg.norm(log.force_vec, axis=2),
            contact_force_vector=log.force_vec,
            pressures=np.moveaxis(state, 1, 2).copy() if mckibben else None,
            rotor_angle=state[:, 0].copy() if not mckibben else None,
            rotor_velocity=state[:, 1].copy() if not mckibben else None,
            physics_dt=self.physics_dt,
            control_dt=self.control_dt,
            wall_time_s=wall,
        )

    def energy(self, traj: Trajectory) -> np.ndarray:
        """Mechanical energy at every sample of a passive run, J.

        Link kinetic energy ``q'^T M(q) q' / 2`` (with the armature of the
        McKibben model), gravity potential (Pinocchio), and the joints' stored
        energy: the muscles' elastic energy at the logged pressures, or the
        springs' ``sigma (theta - q)^2 / 2`` plus the rotors' ``J_r theta'^2 / 2``.
        """
        model, data = self.model, self.model.createData()
        out = np.zeros(len(traj.t))
        for k in range(len(traj.t)):
            q, v = traj.q[k], traj.qdot[k]
            mass = pin.crba(model, data, q)
            mass = np.triu(mass) + np.triu(mass, 1).T
            out[k] = 0.5 * v @ mass @ v + pin.computePotentialEnergy(model, data, q)
            if traj.pressures is not None:
                bank = self.joints.bank
                out[k] += float(
                    np.sum(bank.elastic_energy(traj.pressures[k, :, 0], traj.pressures[k, :, 1], q))
                )
            else:
                spring = 0.5 * traj.sigma[k] * (traj.rotor_angle[k] - q) ** 2
                out[k] += float(
                    np.sum(spring + 0.5 * self.joints.J_r * traj.rotor_velocity[k] ** 2)
                )
        return out


class _RunLog:
    """The preallocated logs of one run (one row per control tick) and its scratch arrays."""

    def __init__(self, n_rows: int, nq: int, n_bodies: int, actuator_shape: tuple[int, ...]):
        self.q, self.qdot, self.sigma, self.tau, self.tau_cmd, self.sigma_cmd = (
            np.zeros((n_rows, nq)) for _ in range(6)
        )
        self.saturated = np.zeros((n_rows, nq), dtype=bool)
        self.force_vec = np.zeros((n_rows, n_bodies, 3))
        self.actuator = np.zeros((n_rows,) + actuator_shape)
        self.forces_now = np.zeros((n_bodies, 3))
        self.tau_c = np.zeros(nq)
        self.tau_total = np.zeros(nq)

    def record(self, k, q, v, tau_cmd, sigma_cmd, saturated, joints) -> np.ndarray:
        """Log tick ``k``; return its row of the actuator torque (N m), computed here."""
        self.q[k], self.qdot[k] = q, v
        self.tau_cmd[k], self.sigma_cmd[k] = tau_cmd, sigma_cmd
        self.sigma[k] = joints.stiffness(q)
        tau_now = self.tau[k]
        tau_now[:] = joints.torque(q, v)
        self.saturated[k] = saturated
        self.actuator[k] = joints.state()
        return tau_now
