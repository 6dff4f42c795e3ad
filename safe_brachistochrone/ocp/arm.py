"""The plant of the whole arm: three elastic joints, injury bounds at impact points.

Plant (per joint ``j``, link dynamics of Pinocchio's model through
:class:`~safe_brachistochrone.hardware.dynamics.CasadiDynamics`)::

    M(q) qdd + C(q, qd) qd + g(q) = sigma * (theta - q) - D qd
    J_r thetadd = u - sigma * (theta - q)
    |u| <= c sigma    (torque capacity falls with stiffness; c = arm.torque_per_stiffness)

``capacity=False`` uses the fixed 100 % capacity ``c sigma_max`` instead.
The stiffness rate is bounded by ``(sigma_max - sigma_min) / tau_p`` with the
muscles' pressure time constant ``tau_p`` (``sigma_rate=False`` drops it):
without it the optimum "catapults", winding a soft spring and stiffening it
abruptly, which a pneumatic muscle cannot do.

Transcribed by Hermite-Simpson collocation (the link dynamics in inverse form).

Injury bound:

- :class:`LinearSafety`: the paper's rule on every joint, ``sigma_j |qdot_j| <= K``.
- :class:`HICSafety`, :class:`ISO15066Safety`: on the speed of each impact point
  (by default the elbow and the tool frame), ``|v_p| <= v_max_p(k_p)``. The
  point's translational velocity is ``J_p(q) qdot`` from a CasADi forward
  kinematics (:func:`frame_position`, checked against Pinocchio). Along the
  nominal motion direction ``u`` (unit, of ``J_p (qf - q0)`` on the straight
  joint-space path at each node) the point sees

  * the link-side effective mass ``(u^T J M^-1 J^T u)^-1`` (Pinocchio's
    operational-space inertia ``Lambda = (J M^-1 J^T)^-1`` along ``u``),
  * the rotor-side effective mass ``(u^T J B^-1 J^T u)^-1``, ``B = diag(J_r)``,
  * the transmission stiffness ``k_p = (sum_j a_j^2 / sigma_j)^-1``, ``a = J^T u``
    (springs in series seen through the point's displacement per joint angle).

  The masses are evaluated on the nominal path and the largest over the nodes
  is used for the whole motion (a constant per point, conservative); ``u`` is a
  parameter per node (``a = J_p(q)^T u`` is formed with the actual ``q``).
  One injury table per point over the range of ``k_p`` on the nominal path
  gives ``v_max_p``; the constraint is
  ``|v_p|^2 / v_max_p(k_p)^2 <= 1``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from safe_brachistochrone.errors import InvalidInputError, ModelError
from safe_brachistochrone.hardware.dynamics import CasadiDynamics
from safe_brachistochrone.injury.safety import LinearSafety, Safety
from safe_brachistochrone.ocp.modes import Scheme
from safe_brachistochrone.ocp.plant import Plant

DEFAULT_IMPACT_FRAMES = ("elbow_pitch", "tool")


def _rotation(axis: np.ndarray, angle) -> ca.SX:
    """Rodrigues rotation about a unit axis, casadi."""
    k = ca.DM(axis)
    K = ca.skew(k)
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def frame_position(model: pin.Model, frame: str, q: ca.SX) -> ca.SX:
    """World position (m) of a frame's origin, a casadi expression of ``q`` (revolute joints)."""
    if not model.existFrame(frame):
        raise InvalidInputError(
            f"no frame {frame!r} in the model; frames: {[f.name for f in model.frames]}"
        )
    f = model.frames[model.getFrameId(frame)]
    chain = []
    j = f.parentJoint
    while j > 0:
        chain.append(j)
        j = model.parents[j]
    R, p = ca.DM.eye(3), ca.DM.zeros(3)
    for j in reversed(chain):
        joint = model.joints[j]
        short = joint.shortname()
        if short in ("JointModelRX", "JointModelRY", "JointModelRZ"):
            axis = np.eye(3)["XYZ".index(short[-1])]
        elif short == "JointModelRevoluteUnaligned":
            axis = np.asarray(joint.extract().axis, dtype=float)
        else:
            raise ModelError(
                f"frame_position supports revolute joints only, joint {model.names[j]!r} is {short}"
            )
        placement = model.jointPlacements[j]
        p = p + R @ ca.DM(placement.translation)
        R = R @ ca.DM(placement.rotation) @ _rotation(axis, q[joint.idx_q])
    return p + R @ ca.DM(f.placement.translation)


@dataclass(frozen=True)
class _InjuryModel:
    """The injury bound's part of a :class:`Plant` (see its attributes)."""

    safety: ca.Function
    lower: float
    params: Callable[[np.ndarray, np.ndarray, int], np.ndarray]
    speed_cap: Callable[[np.ndarray, np.ndarray], np.ndarray]
    sigma_guess: Callable[[np.ndarray], np.ndarray]
    describe: str


def _linear_rule(K: float, n: int, sigma_min: np.ndarray, sigma_max: np.ndarray) -> _InjuryModel:
    """The paper's rule ``sigma_j |qdot_j| <= K`` (N m/s) on every joint."""
    x = ca.SX.sym("x", 4 * n)
    s = ca.SX.sym("s", n)
    p = ca.SX.sym("p")
    safety_fn = ca.Function("safety", [x, s, p], [s * x[n : 2 * n] / K])

    def sigma_guess(Qd):
        # The stiffest safe value, smoothed: 0.95 K / |qdot| capped by sigma_max.
        return sigma_max[:, None] / np.sqrt(
            1.0 + (np.abs(Qd) * sigma_max[:, None] / (0.95 * K)) ** 2
        )

    return _InjuryModel(
        safety=safety_fn,
        lower=-1.0,
        params=lambda q0_, qf_, N: np.zeros((1, N + 1)),
        speed_cap=lambda q0_, qf_: K / sigma_min,
        sigma_guess=sigma_guess,
        describe=f"linear rule sigma |qdot| <= K = {K:g} N m/s on every joint",
    )


class _ImpactPoints:
    """The HIC or ISO/TS 15066 bound on the speed of impact points (module docstring)."""

    NOMINAL = np.linspace(0.0, 1.0, 41)
    """Path fractions of the straight joint-space line where masses and stiffnesses are taken."""

    def __init__(self, model, safety: Safety, frames, q0, qf, inertia, J_r, sigma_min, sigma_max):
        n = int(model.nq)
        qs = ca.SX.sym("q", n)
        self.n, self.frames = n, tuple(frames)
        self.jacobians = []
        for name in self.frames:
            pos = frame_position(model, name, qs)
            self.jacobians.append(ca.Function(f"J_{name}", [qs], [ca.jacobian(pos, qs)]))
        self.limits = [
            safety.for_point(
                *self._masses_and_stiffness(jac, q0, qf, inertia, J_r, sigma_min, sigma_max)
            )
            for jac in self.jacobians
        ]

    def _masses_and_stiffness(self, jac, q0, qf, inertia, J_r, sigma_min, sigma_max):
        """``(m_r, m_l, k_lo, k_hi)``: the largest masses (kg), the stiffness range (N/m)."""
        dq = qf - q0
        m_l = m_r = 0.0
        k_lo, k_hi = np.inf, 0.0
        for sv in self.NOMINAL:
            qv = q0 + sv * dq
            Jp = np.asarray(jac(qv))
            Minv = np.linalg.inv(inertia(qv))
            direction = Jp @ dq
            if np.linalg.norm(direction) < 1e-9:  # the point does not move: worst direction
                w, V = np.linalg.eigh(Jp @ Minv @ Jp.T)
                direction = V[:, 0]
            uvec = direction / np.linalg.norm(direction)
            a = Jp.T @ uvec
            m_l = max(m_l, 1.0 / float(uvec @ Jp @ Minv @ Jp.T @ uvec))
            m_r = max(m_r, 1.0 / float(np.sum(a**2 / J_r)))
            k_lo = min(k_lo, 1.0 / float(np.sum(a**2 / sigma_min) + 1e-300))
            k_hi = max(k_hi, 1.0 / float(np.sum(a**2 / sigma_max) + 1e-300))
        return m_r, m_l, k_lo, k_hi

    def safety_function(self) -> ca.Function:
        """``(x, sigma, p) -> |v_p|^2 / v_max_p(k_p)^2`` per point, ``p`` the unit directions."""
        n = self.n
        x = ca.SX.sym("x", 4 * n)
        s = ca.SX.sym("s", n)
        q, qd = x[:n], x[n : 2 * n]
        p = ca.SX.sym("p", 3 * len(self.jacobians))
        cons = []
        for i, (jac, limit) in enumerate(zip(self.jacobians, self.limits, strict=True)):
            direction = p[3 * i : 3 * i + 3]  # u of the node, a numeric parameter
            Jp = jac(q)
            v = Jp @ qd
            a = ca.mtimes(Jp.T, direction)  # displacement along u per joint angle, m/rad
            k_p = 1.0 / (ca.sum1(a**2 / s) + 1e-12)
            k_p = ca.fmin(ca.fmax(k_p, limit.table_sigma[0]), limit.table_sigma[-1])
            cons.append(ca.sumsqr(v) / limit.v_max(k_p) ** 2)
        return ca.Function("safety", [x, s, p], [ca.vertcat(*cons)])

    def params(self, q0_, qf_, N):
        """The unit direction ``u`` of each point's nominal motion per node, ``(3 P, N + 1)``."""
        out = np.zeros((3 * len(self.jacobians), N + 1))
        d = qf_ - q0_
        for k, sv in enumerate(np.linspace(0.0, 1.0, N + 1)):
            qv = q0_ + sv * d
            for i, jac in enumerate(self.jacobians):
                Jp = np.asarray(jac(qv))
                direction = Jp @ d
                if np.linalg.norm(direction) < 1e-9:
                    direction = np.array([1.0, 0.0, 0.0])
                # Store u (unit direction): the constraint forms a = J(q)^T u with the actual q.
                out[3 * i : 3 * i + 3, k] = direction / np.linalg.norm(direction)
        return out

    def speed_cap(self, q0_, qf_):
        """Joint speeds (rad/s) at which the fastest point reaches its softest allowed speed."""
        d = qf_ - q0_
        worst = 0.0
        for sv in self.NOMINAL:
            qv = q0_ + sv * d
            for jac, limit in zip(self.jacobians, self.limits, strict=True):
                vmax = float(limit.v_max(limit.table_sigma[0]))
                worst = max(worst, np.linalg.norm(np.asarray(jac(qv)) @ d) / vmax)
        return np.abs(d) / max(worst, 1e-12) + 1e-12

    def model(self, safety: Safety, sigma_max: np.ndarray) -> _InjuryModel:
        """The injury part of the plant."""
        return _InjuryModel(
            safety=self.safety_function(),
            lower=-np.inf,
            params=self.params,
            speed_cap=self.speed_cap,
            sigma_guess=lambda Qd: np.tile(sigma_max[:, None], (1, Qd.shape[1])),
            describe=f"{type(safety).__name__} on frames {', '.join(self.frames)}",
        )


def _stiffness_range(arm, sigma_floor: float | None) -> tuple[np.ndarray, np.ndarray]:
    """``(sigma_min, sigma_max)``, N m/rad, ``sigma_min`` raised to ``sigma_floor sigma_max``."""
    sigma_min, sigma_max = np.asarray(arm.sigma_min, float), np.asarray(arm.sigma_max, float)
    if sigma_floor is not None:
        if not 0 < sigma_floor <= 1:
            raise InvalidInputError(
                f"sigma_floor must be a fraction in (0, 1] of sigma_max, got {sigma_floor!r}"
            )
        sigma_min = np.maximum(sigma_min, sigma_floor * sigma_max)
    return sigma_min, sigma_max


def _link_dynamics(dyn: CasadiDynamics, n: int, J_r: np.ndarray, D: np.ndarray):
    """``(ode, link_residual)``: the state equation and the link dynamics in inverse form."""
    x = ca.SX.sym("x", 4 * n)
    u = ca.SX.sym("u", n)
    s = ca.SX.sym("s", n)
    q, qd, th, thd = x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :]
    tau = s * (th - q)
    ode = ca.Function(
        "ode", [x, u, s], [ca.vertcat(qd, dyn.aba(q, qd, tau - D * qd), thd, (u - tau) / J_r)]
    )
    qdd = ca.SX.sym("qdd", n)
    residual = ca.Function("link_residual", [x, qdd, s], [dyn.rnea(q, qd, qdd) + D * qd - tau])
    return ode, residual


def arm_plant(
    arm,
    safety: Safety,
    q0: np.ndarray,
    qf: np.ndarray,
    impact_frames: tuple[str, ...] = DEFAULT_IMPACT_FRAMES,
    capacity: bool = True,
    sigma_rate: bool = True,
    sigma_floor: float | None = None,
) -> Plant:
    """The :class:`~safe_brachistochrone.ocp.plant.Plant` of an arm (module docstring).

    Args:
        arm: the :class:`~safe_brachistochrone.hardware.arm.Arm`.
        safety: the injury bound (:class:`LinearSafety` on every joint, or
            :class:`HICSafety` / :class:`ISO15066Safety` at the impact points).
        q0, qf: start and target joint angles, rad (the nominal straight path).
        impact_frames: the frames whose origins are the impact points.
        capacity: ``|u| <= c sigma`` (else the fixed ``c sigma_max``).
        sigma_rate: bound the stiffness rate by the muscles' pressure time constant.
        sigma_floor: raise ``sigma_min`` to this fraction of ``sigma_max``, or ``None``.
    """
    model = arm.model
    n = int(model.nq)
    dyn = CasadiDynamics(model)
    J_r = np.asarray(arm.rotor_inertia, float)
    D = np.asarray(arm.damping, float)
    sigma_min, sigma_max = _stiffness_range(arm, sigma_floor)
    c = np.asarray(arm.torque_per_stiffness, float)
    # The muscles' pressure follows its command with a first-order lag: the stiffness
    # (proportional to the total pressure) cannot sweep its range faster than range / tau,
    # the actuator's whole range whatever sigma_floor (the muscles do not change with it).
    tau_p = np.array([a.pressure_time_constant for a in arm.actuators], dtype=float)
    rate = (arm.sigma_max - arm.sigma_min) / tau_p
    sigma_rate = sigma_rate and bool(np.any(sigma_max > sigma_min))
    ode, residual = _link_dynamics(dyn, n, J_r, D)
    data = model.createData()

    def inertia(qv):
        return pin.crba(model, data, np.asarray(qv, float)).copy()

    if isinstance(safety, LinearSafety):
        injury = _linear_rule(float(safety.K_sigma), n, sigma_min, sigma_max)
    else:
        points = _ImpactPoints(
            model, safety, impact_frames, q0, qf, inertia, J_r, sigma_min, sigma_max
        )
        injury = points.model(safety, sigma_max)
    return Plant(
        n=n,
        ode=ode,
        safety=injury.safety,
        safety_lower=injury.lower,
        safety_params=injury.params,
        sigma_min=sigma_min,
        sigma_max=sigma_max,
        sigma_rate_max=rate if sigma_rate else None,
        torque_max=None if capacity else c * sigma_max,
        capacity=c if capacity else None,
        gravity=dyn.gravity,
        inertia=inertia,
        rotor_inertia=J_r,
        speed_cap=injury.speed_cap,
        sigma_guess=injury.sigma_guess,
        describe_injury=injury.describe,
        rigorous_time_bounds=False,
        q_lower=np.asarray(model.lowerPositionLimit, float),
        q_upper=np.asarray(model.upperPositionLimit, float),
        link_residual=residual,
        omega_max=float(np.max(np.sqrt(sigma_max * (1 / J_r + 1 / np.diag(inertia(q0)))))),
        scheme=Scheme.HERMITE_SIMPSON,
    )
