"""The speed cascade that drives a stiffness law on one VSA joint, and the joint's integrator.

The cascade (:func:`speed_reference`, :func:`rotor_torque`): a speed reference
``v_ref(q)``; a link-torque command ``J_l k_v (v_ref - qdot)``, realised through the
spring by a fast rotor position loop of bandwidth ``omega_b``; the rotor torque clipped
to the actuator's capacity (``c sigma`` for a McKibben pair, and ``torque_max``).

The final approach (:class:`Approach`):

* :attr:`Approach.PTOS`, the default: the *proximate time-optimal servomechanism* of
  Workman (M. L. Workman, "Adaptive proximate time-optimal servomechanisms", PhD
  thesis, Stanford University, 1987; also G. F. Franklin, J. D. Powell and
  M. L. Workman, *Digital Control of Dynamic Systems*, 3rd ed., Addison-Wesley, 1998).
  With the remaining distance ``e`` and the braking deceleration ``a`` (the capacity
  at the law's softest stiffness over the rotor-plus-link inertia),

  .. math::
      v_{ref}(e) = \\begin{cases} k_p e, & |e| \\le y_l = a / (k_p k_v), \\\\
      \\operatorname{sign}(e) \\big(\\sqrt{2 \\alpha a |e|} - a / k_v\\big), & |e| > y_l,
      \\end{cases}
      \\qquad k_p = \\alpha k_v / 2 .

  Away from the goal the motion follows the time-optimal braking curve at the
  fraction ``alpha < 1`` of the deceleration the actuator has (the margin ``1 - alpha``
  absorbs the speed loop's lag and the spring); ``k_p = alpha k_v / 2`` is the one
  gain for which ``v_ref`` and its slope are continuous at ``y_l``. Near the goal the
  loop is linear: with the speed loop ``qddot = k_v (v_ref - qdot)`` the error obeys
  ``e'' + k_v e' + k_v k_p e = 0``, stable for any positive gains, with damping ratio
  ``zeta = sqrt(k_v / (4 k_p)) = 1 / sqrt(2 alpha)`` (0.79 at ``alpha = 0.8``): it
  enters the goal without overshoot to speak of. The speed loop itself is well inside
  the rotor loop (``k_v`` of 25 1/s against ``omega_b`` of 150 rad/s).
* :attr:`Approach.LINEAR`: the earlier cascade's approach ``v_ref = min(v_plan,
  sqrt(2 a e), k_a e)`` with the approach gain ``k_a`` (6 1/s: critically damped
  over the speed loop, ``k_a <= k_v / 4``); kept to measure what the approach costs.

The joint is integrated with RK4 under a held ``(u, sigma)`` (:func:`rk4`).
"""

from __future__ import annotations

import math

import numpy as np

from cforce.choices import Choice
from safe_brachistochrone.hardware.vsa import VSAJoint


class Approach(Choice):
    """How the cascade approaches the goal (module docstring)."""

    PTOS = "ptos"
    LINEAR = "linear"

    @classmethod
    def what(cls) -> str:
        """``"final approach"``."""
        return "final approach"


def torque_limit(joint: VSAJoint, sigma: float) -> float:
    """The rotor torque the actuator has at stiffness ``sigma`` (N m/rad), N m:
    ``min(torque_max, c sigma)``, or ``torque_max`` for the ideal actuator."""
    if joint.ideal:
        return joint.torque_max
    return min(joint.torque_max, joint.torque_per_stiffness * sigma)


def braking_deceleration(joint: VSAJoint, sigma_lo: float) -> float:
    """The deceleration the actuator has at its softest stiffness ``sigma_lo``, rad/s^2."""
    return torque_limit(joint, sigma_lo) / joint.total_inertia


def ptos_speed(e: float, a: float, k_v: float, alpha: float) -> float:
    """Workman's PTOS speed for the remaining distance ``e`` (rad), rad/s (module docstring)."""
    k_p = 0.5 * alpha * k_v
    y_l = a / (k_p * k_v)
    if abs(e) <= y_l:
        return k_p * e
    return math.copysign(math.sqrt(2.0 * alpha * a * abs(e)) - a / k_v, e)


def speed_reference(
    approach: Approach, e: float, v_cap: float, a: float, k_v: float, alpha: float, k_a: float
) -> float:
    """``v_ref`` (rad/s, positive towards the goal) for the remaining distance ``e`` (rad).

    ``v_cap`` is the law's speed plan at the current angle (rad/s), ``a`` the braking
    deceleration (rad/s^2), ``k_v`` the speed-loop gain (1/s), ``alpha`` the braking
    fraction and ``k_a`` the linear approach's gain (1/s).
    """
    if approach is Approach.PTOS:
        v = ptos_speed(e, a, k_v, alpha)
        return min(v, v_cap) if e > 0 else v
    if e < 0:
        return k_a * e
    return max(0.0, min(v_cap, math.sqrt(2.0 * a * e), k_a * e))


def rotor_torque(
    joint: VSAJoint, x: np.ndarray, sigma: float, v_ref: float, k_v: float, omega_b: float
) -> float:
    """The cascade's rotor torque (N m) for the state ``x = (q, qdot, theta, thetadot)``.

    The link torque ``J_l k_v (v_ref - qdot)`` is clipped to the actuator's capacity
    (:func:`torque_limit`), realised through the spring by the rotor position loop of
    bandwidth ``omega_b`` (rad/s), and the rotor torque clipped again.
    """
    q, qd, th, thd = x
    limit = torque_limit(joint, sigma)
    tau_link = min(max(joint.link_inertia * k_v * (v_ref - qd), -limit), limit)
    theta_ref = q + tau_link / sigma
    u = joint.rotor_inertia * (
        omega_b * omega_b * (theta_ref - th) + 2 * omega_b * (qd - thd)
    ) + sigma * (th - q)
    return float(min(max(u, -limit), limit))


def vsa_rhs(x: np.ndarray, u: float, sigma: float, joint: VSAJoint) -> np.ndarray:
    """``dx/dt`` of the rotor-spring-link joint (:mod:`safe_brachistochrone.hardware.vsa`)."""
    q, qd, th, thd = x
    spring = sigma * (th - q)
    return np.array(
        [
            qd,
            (spring - joint.damping * qd) / joint.link_inertia,
            thd,
            (u - spring) / joint.rotor_inertia,
        ]
    )


def rk4(x: np.ndarray, u: float, sigma: float, joint: VSAJoint, h: float, sub: int) -> np.ndarray:
    """``sub`` RK4 steps of ``h`` seconds of the joint under a held ``(u, sigma)``.

    The joint is linear under a held ``(u, sigma)``, so each stage is written out on
    plain floats (the arithmetic of :func:`vsa_rhs`, without its small arrays).
    """
    q, qd, th, thd = (float(v) for v in x)
    a_l, b_l = sigma / joint.link_inertia, joint.damping / joint.link_inertia
    a_r, b_r = sigma / joint.rotor_inertia, u / joint.rotor_inertia

    def f(q, qd, th, thd):
        spring = th - q
        return qd, a_l * spring - b_l * qd, thd, b_r - a_r * spring

    for _ in range(sub):
        k1 = f(q, qd, th, thd)
        k2 = f(
            q + 0.5 * h * k1[0], qd + 0.5 * h * k1[1], th + 0.5 * h * k1[2], thd + 0.5 * h * k1[3]
        )
        k3 = f(
            q + 0.5 * h * k2[0], qd + 0.5 * h * k2[1], th + 0.5 * h * k2[2], thd + 0.5 * h * k2[3]
        )
        k4 = f(q + h * k3[0], qd + h * k3[1], th + h * k3[2], thd + h * k3[3])
        w = h / 6.0
        q += w * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        qd += w * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        th += w * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
        thd += w * (k1[3] + 2 * k2[3] + 2 * k3[3] + k4[3])
    return np.array([q, qd, th, thd])
