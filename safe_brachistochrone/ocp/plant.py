"""The plant of the safe-brachistochrone OCP: what the transcription needs to know about the joints.

:class:`Plant` describes ``n`` elastic joints, state ``x = (q, qdot, theta, theta_dot)``
(rad, rad/s), rotor torques ``u`` (N m) and stiffnesses ``sigma`` (N m/rad), and the
injury bound as relative constraints. :func:`joint_plant` builds the one-joint VSA
plant of the paper's Eq. (1) (:class:`~safe_brachistochrone.hardware.vsa.VSAJoint`);
the arm's plant is :func:`safe_brachistochrone.ocp.arm.arm_plant`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from safe_brachistochrone.hardware.vsa import VSAJoint
from safe_brachistochrone.injury.safety import SpeedLimit
from safe_brachistochrone.ocp.modes import Scheme


@dataclass(frozen=True)
class Plant:
    """What the transcription needs to know about ``n`` elastic joints (SI units).

    Attributes:
        n: number of joints.
        ode: casadi Function ``(x[4n], u[n], sigma[n]) -> xdot[4n]``.
        safety: casadi Function ``(x[4n], sigma[n], p[n_p]) -> r[n_c]``, relative
            injury ratios with ``safety_lower <= r <= 1`` (``v / v_max`` two-sided,
            ``safety_lower = -1``, or ``|v|^2 / v_max^2``, ``safety_lower = -inf``).
        safety_params: ``(q0, qf, N) -> (n_p, N + 1)`` node parameters of ``safety``.
        sigma_min, sigma_max: stiffness bounds, N m/rad.
        sigma_rate_max: stiffness-rate bounds, N m/(rad s), or ``None``.
        torque_max: ``|u| <= torque_max`` (N m), or ``None``.
        capacity: ``|u| <= capacity * sigma`` (rad), or ``None``; at least one of the two
            is set.
        gravity: casadi Function ``q -> g(q)`` (N m) or ``None`` (no gravity).
        inertia: ``q -> (n, n)`` numpy link inertia matrix (kg m^2), for the initial guess.
        rotor_inertia: kg m^2 per joint.
        speed_cap: ``(q0, qf) -> (n,)`` largest joint speeds the injury bound can
            allow anywhere (at ``sigma_min``), rad/s, for the guess and the
            infeasibility check.
        sigma_guess: ``(qdot (n, N+1)) -> sigma (n, N+1)``, the stiffest safe profile.
        describe_injury: one line naming the injury bound, for error messages.
        rigorous_time_bounds: the rigid bang-bang time and ``|dq| / speed_cap`` are
            true lower bounds on ``T`` (one joint without gravity); else they only
            seed the guess.
        q_lower, q_upper: joint position limits, rad, or ``None``.
        link_residual: casadi Function ``(x[4n], qdd[n], sigma[n]) -> r[n]`` (N m), the
            link dynamics in inverse form (``rnea(q, qd, qdd) + D qd - sigma (theta - q)``),
            which :attr:`Scheme.HERMITE_SIMPSON` needs; or ``None``.
        omega_max: fastest natural frequency, rad/s (picks the substeps).
        flow: casadi Function ``(x[4n], u[n], sigma[n], h) -> x(h)``, the exact motion
            over ``h`` seconds under constant ``u`` and ``sigma``, or ``None`` (then the
            transcription integrates ``ode`` by RK4).
        safety_lower: lower bound of the injury ratios (see ``safety``).
        scheme: the transcription of the dynamics.
    """

    n: int
    ode: ca.Function
    safety: ca.Function
    safety_params: Callable[[np.ndarray, np.ndarray, int], np.ndarray]
    sigma_min: np.ndarray
    sigma_max: np.ndarray
    sigma_rate_max: np.ndarray | None
    torque_max: np.ndarray | None
    capacity: np.ndarray | None
    gravity: ca.Function | None
    inertia: Callable[[np.ndarray], np.ndarray]
    rotor_inertia: np.ndarray
    speed_cap: Callable[[np.ndarray, np.ndarray], np.ndarray]
    sigma_guess: Callable[[np.ndarray], np.ndarray]
    describe_injury: str
    rigorous_time_bounds: bool = True
    q_lower: np.ndarray | None = None
    q_upper: np.ndarray | None = None
    link_residual: ca.Function | None = None
    omega_max: float = 0.0
    safety_lower: float = -np.inf
    scheme: Scheme = Scheme.MULTIPLE_SHOOTING
    flow: ca.Function | None = None

    @property
    def torque_scale(self) -> np.ndarray:
        """The largest torque per joint, N m: ``torque_max``, else ``capacity * sigma_max``."""
        return self.torque_max if self.torque_max is not None else self.capacity * self.sigma_max


def _stiffest_safe(grid: np.ndarray, v_grid: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """The stiffest ``sigma`` of ``grid`` whose allowed speed ``v_grid`` is ``|qdot| / 0.95``
    or more."""
    ok = v_grid[None, :] >= np.abs(qdot).reshape(-1, 1) / 0.95
    last = np.where(ok.any(axis=1), ok.shape[1] - 1 - np.argmax(ok[:, ::-1], axis=1), 0)
    return grid[last].reshape(qdot.shape)


def joint_flow(joint: VSAJoint) -> ca.Function:
    """The motion of the joint over ``h`` s under constant ``u`` and ``sigma``.

    Without damping the joint splits, in the centre-of-inertia angle
    ``c = (J_l q + J_r theta) / M`` (``M = J_l + J_r``) and the spring deflection
    ``d = theta - q``, into a double integrator, ``M c'' = u``, and a harmonic oscillator,
    ``d'' = u / J_r - omega^2 d`` with ``omega^2 = sigma (1/J_l + 1/J_r)``: both have
    closed-form solutions, so the flow is exact however many oscillation periods ``h``
    spans (RK4 needs ``omega h`` small). The link's viscous damping ``D`` is added by
    Strang splitting (half a step of ``J_l qdd = -D qd``, exact, on either side of the
    undamped flow): second order in ``D h / J_l``, which the re-check measures.
    """
    J_l, J_r = joint.link_inertia, joint.rotor_inertia
    M = J_l + J_r
    x = ca.SX.sym("x", 4)
    u, s, h = ca.SX.sym("u"), ca.SX.sym("s"), ca.SX.sym("h")
    half_decay = ca.exp(-0.5 * joint.damping * h / J_l)
    q, qd, th, thd = x[0], x[1] * half_decay, x[2], x[3]
    c, cd = (J_l * q + J_r * th) / M, (J_l * qd + J_r * thd) / M
    d, dd = th - q, thd - qd
    w = ca.sqrt(s * (1.0 / J_l + 1.0 / J_r))
    d_eq = u / (J_r * w**2)
    cos_wh, sin_wh = ca.cos(w * h), ca.sin(w * h)
    c1, cd1 = c + cd * h + 0.5 * u * h**2 / M, cd + u * h / M
    d1 = d_eq + (d - d_eq) * cos_wh + dd * sin_wh / w
    dd1 = -(d - d_eq) * w * sin_wh + dd * cos_wh
    x1 = ca.vertcat(
        c1 - J_r / M * d1,
        (cd1 - J_r / M * dd1) * half_decay,
        c1 + J_l / M * d1,
        cd1 + J_l / M * dd1,
    )
    return ca.Function("flow", [x, u, s, h], [x1])


def joint_plant(joint: VSAJoint, limit: SpeedLimit) -> Plant:
    """The one-joint plant: link and rotor on a spring, the injury bound on ``qdot``.

    ``J_l qdd = sigma (theta - q) - D qd`` and ``J_r thetadd = u - sigma (theta - q)``
    with ``|u| <= torque_max`` and, for a McKibben joint, ``|u| <= c sigma``; the bound is
    ``|qdot| / v_max(sigma) <= 1`` for the speed limit ``limit`` of the joint's injury
    bound. Transcribed by multiple shooting: at fixed stiffness by the exact flow
    (:func:`joint_flow`), else by RK4.
    """
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u")
    s = ca.SX.sym("s")
    q, qd, th, thd = x[0], x[1], x[2], x[3]
    tau = s * (th - q)
    xdot = ca.vertcat(
        qd, (tau - joint.damping * qd) / joint.link_inertia, thd, (u - tau) / joint.rotor_inertia
    )
    ode = ca.Function("ode", [x, u, s], [xdot])
    p = ca.SX.sym("p")
    safety = ca.Function("safety", [x, s, p], [qd / limit.v_max(s)])
    grid = np.geomspace(joint.sigma_min, joint.sigma_max, 400)
    v_grid = np.asarray(limit.v_max(grid), dtype=float)
    return Plant(
        n=1,
        ode=ode,
        safety=safety,
        safety_lower=-1.0,
        safety_params=lambda q0, qf, N: np.zeros((1, N + 1)),
        sigma_min=np.array([joint.sigma_min]),
        sigma_max=np.array([joint.sigma_max]),
        sigma_rate_max=None if joint.sigma_rate_max is None else np.array([joint.sigma_rate_max]),
        torque_max=np.array([joint.torque_max]),
        capacity=None if joint.ideal else np.array([joint.torque_per_stiffness]),
        gravity=None,
        inertia=lambda q: np.array([[joint.link_inertia]]),
        rotor_inertia=np.array([joint.rotor_inertia]),
        speed_cap=lambda q0, qf: np.array([float(limit.v_max(joint.sigma_min))]),
        sigma_guess=lambda qdot: _stiffest_safe(grid, v_grid, qdot),
        describe_injury=(
            type(limit).__name__ if limit.K_sigma is None else "linear rule sigma |qdot| <= K"
        ),
        omega_max=joint.natural_frequency(joint.sigma_max),
        scheme=Scheme.MULTIPLE_SHOOTING,
        # The flow is exact at constant stiffness; RK4 follows a changing one to 4th order.
        flow=joint_flow(joint) if joint.sigma_min == joint.sigma_max else None,
    )
