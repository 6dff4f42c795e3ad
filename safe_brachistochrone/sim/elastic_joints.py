"""The two elastic joint models of the arm simulator, vectorised over the arm's joints.

Both turn a controller's command (desired joint torque ``tau``, N m, and
stiffness ``sigma``, N m/rad) into the torque the actuator applies to the link,
and both realise the torque only within the stiffness-dependent capacity
(softer is weaker, paper Sec. IV).

* :class:`McKibbenJoints`: each joint is an antagonistic McKibben pair
  (:mod:`safe_brachistochrone.hardware.mckibben`). At every control tick the command is
  turned into pressure set points with ``pressures_for(tau, sigma, q)`` at the
  measured ``q``; each pressure follows its set point with first-order dynamics
  ``T dP/dt = P_cmd - P`` (integrated exactly: ``P <- P_cmd + (P - P_cmd) e^(-dt/T)``);
  the link feels ``torque(P1, P2, q)``. Between ticks, and during an impact,
  the pressures cannot follow, so the passive stiffness of the muscles acts.
  The muscles and pulley move with the link: their inertia is added to the
  link model as armature.
* :class:`VSAJoints`: the rotor-spring-link joint of
  :class:`~safe_brachistochrone.hardware.vsa.VSAJoint`,
  ``J_r theta'' = u - sigma (theta - q)``, the link feeling ``sigma (theta - q)``.
  A low-level rotor loop realises the commanded elastic torque by tracking
  the rotor angle ``theta_d = q + tau_d / sigma`` that gives it:
  ``u = tau_d + K_r (theta_d - theta) - D_r (theta' - theta_d')`` with
  ``tau_d`` the command clamped to the stiffness-dependent capacity
  ``|tau_d| <= torque_per_stiffness * sigma`` (the spring's deflection range)
  and ``|u| <= torque_max``, the capacity at 100 % (``VSAJoint.torque_max`` of
  :meth:`~safe_brachistochrone.hardware.mckibben.McKibbenPair.to_vsa_joint`);
  ``K_r = J_r w^2 - sigma_max`` and ``D_r = 2 zeta J_r w`` place the rotor
  error's poles at ``w`` (the loop bandwidth) with damping ratio ``zeta``.
  The torque set point moves from one control tick's value to the next along
  a ramp over the control period (a first-order hold, one tick late), so
  ``theta_d'`` is defined and the loop does not kick at each tick. The stiffness follows its command
  (clamped to ``[sigma_min, sigma_max]``) with a first-order lag and an
  optional rate limit.

In a *passive* run (no controller) the actuator inputs are frozen: constant
pressures, or a free rotor (``u = 0``) at constant stiffness, so the arm plus
its springs is a conservative system.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from cforce.choices import Choice
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.hardware.mckibben import McKibbenBank, McKibbenPair
from safe_brachistochrone.sim.pair_scalars import PairScalars


class JointModel(Choice):
    """The elastic joint model of the arm simulator (a ``str``: ``"mckibben"`` or ``"vsa"``)."""

    MCKIBBEN = "mckibben"
    """Antagonistic McKibben pairs with pressure dynamics: :class:`McKibbenJoints`."""
    VSA = "vsa"
    """Rotor-spring-link joints with a low-level rotor loop: :class:`VSAJoints`."""

    @classmethod
    def what(cls) -> str:
        """``"joint_model"``, the argument's name."""
        return "joint_model"


class McKibbenJoints:
    """Antagonistic McKibben pairs with first-order pressure dynamics (module docstring).

    Args:
        actuators: one pair per joint.
        physics_dt: integration step, s.
        vectorised: evaluate the pairs through :class:`McKibbenBank` (numpy)
            instead of the float-by-float fast path: the slow, obvious
            reference the fast path is checked and benchmarked against.
    """

    name = JointModel.MCKIBBEN

    def __init__(
        self, actuators: Sequence[McKibbenPair], physics_dt: float, vectorised: bool = False
    ) -> None:
        self.bank = McKibbenBank(actuators)
        self.n = len(self.bank)
        self.decay = np.exp(-physics_dt / self.bank.pressure_time_constant)
        self.P = np.zeros((2, self.n))
        self.P_cmd = np.zeros((2, self.n))
        self.passive = False
        self._pairs = [PairScalars(p) for p in actuators]
        self._flags = np.zeros(self.n, dtype=bool)
        self._tau = np.zeros(self.n)
        self.vectorised = vectorised

    def link_model(self, model: pin.Model) -> pin.Model:
        """A copy of ``model`` whose armature carries the muscles' and pulley's inertia."""
        model = pin.Model(model)
        model.armature = np.asarray(model.armature) + self.bank.rotor_inertia
        return model

    def reset(self, q: np.ndarray, tau: np.ndarray, sigma: np.ndarray, passive: bool) -> np.ndarray:
        """Start at the pressures realising ``(tau, sigma)`` at ``q``; return saturation flags."""
        self.passive = passive
        saturated = self.command(tau, sigma, q, q)
        self.P[:] = self.P_cmd
        return saturated

    def command(
        self, tau: np.ndarray, sigma: np.ndarray, q: np.ndarray, v: np.ndarray
    ) -> np.ndarray:
        """Pressure set points for the command at the measured ``q``; return saturation flags."""
        if self.vectorised:
            sol = self.bank.pressures_for(tau, sigma, q)
            self.P_cmd[0], self.P_cmd[1] = sol.P1, sol.P2
            return sol.torque_saturated
        flags = self._flags
        for j, pair in enumerate(self._pairs):
            self.P_cmd[0, j], self.P_cmd[1, j], flags[j] = pair.pressures(
                float(tau[j]), float(sigma[j]), float(q[j])
            )
        return flags

    def torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Muscle torque on the link, N m."""
        if self.vectorised:
            return self.bank.torque(self.P[0], self.P[1], q, clip=True)
        p1, p2 = self.P[0].tolist(), self.P[1].tolist()
        ql = q.tolist()
        out = self._tau
        for j, pair in enumerate(self._pairs):
            out[j] = pair.torque(p1[j], p2[j], ql[j])
        return out

    def advance(self, dt: float, q: np.ndarray, v: np.ndarray) -> None:
        """Pressures over one physics step (exact for the first-order lag)."""
        if not self.passive:
            self.P -= self.P_cmd
            self.P *= self.decay
            self.P += self.P_cmd

    def stiffness(self, q: np.ndarray) -> np.ndarray:
        """Actual joint stiffness ``-d tau / d q`` at the current pressures, N m/rad."""
        if self.vectorised:
            return self.bank.stiffness(self.P[0], self.P[1], q, clip=True)
        p1, p2 = self.P[0].tolist(), self.P[1].tolist()
        return np.array(
            [pair.stiffness(p1[j], p2[j], float(q[j])) for j, pair in enumerate(self._pairs)]
        )

    def state(self) -> np.ndarray:
        """The actuator state (pressures, Pa) for logging and finiteness checks."""
        return self.P

    def stored_energy(self, q: np.ndarray) -> float:
        """Elastic energy of the muscles at the current (frozen) pressures, J."""
        return float(np.sum(self.bank.elastic_energy(self.P[0], self.P[1], q)))


class VSAJoints:
    """Rotor-spring-link joints with a low-level rotor torque loop (module docstring).

    Args:
        actuators: one McKibben pair per joint: rotor inertia, stiffness range,
            torque per stiffness and time constant come from it.
        physics_dt: integration step, s.
        control_dt: controller period, s (the length of the set point's ramp).
        rotor_bandwidth: ``w / (2 pi)`` of the rotor loop, Hz.
        damping_ratio: ``zeta`` of the rotor loop.
        stiffness_time_constant: first-order lag of the stiffness, s (default:
            each actuator's ``pressure_time_constant``, the same physics).
        sigma_rate_max: bound on ``|d sigma / dt|``, N m/(rad s), or None.
        vectorised: step the rotors and take the commands with numpy arrays
            instead of the float loops: the slow, obvious reference the fast
            path is checked and benchmarked against.
    """

    name = JointModel.VSA

    def __init__(
        self,
        actuators: Sequence[McKibbenPair],
        physics_dt: float,
        control_dt: float | None = None,
        rotor_bandwidth: float = 30.0,
        damping_ratio: float = 0.7,
        stiffness_time_constant: float | None = None,
        sigma_rate_max: float | None = None,
        vectorised: bool = False,
    ) -> None:
        bank = McKibbenBank(actuators)
        self.n = len(bank)
        self.vectorised = vectorised
        for label, value in (
            ("rotor_bandwidth", rotor_bandwidth),
            ("damping_ratio", damping_ratio),
        ):
            if not math.isfinite(value) or value <= 0:
                raise InvalidInputError(f"{label} must be positive and finite, got {value!r}")
        self.J_r = bank.rotor_inertia
        self.sigma_min = bank.sigma_min
        self.sigma_max = bank.sigma_max
        self.torque_per_stiffness = bank.torque_per_stiffness
        self.torque_max = bank.torque_per_stiffness * bank.sigma_max
        w = 2 * math.pi * rotor_bandwidth
        self.K_r = np.maximum(self.J_r * w**2 - self.sigma_max, 0.0)
        self.D_r = 2 * damping_ratio * self.J_r * w
        tc = (
            bank.pressure_time_constant
            if stiffness_time_constant is None
            else stiffness_time_constant
        )
        if np.any(np.asarray(tc) <= 0):
            raise InvalidInputError(f"stiffness_time_constant must be positive, got {tc!r}")
        self.decay = np.exp(-physics_dt / np.asarray(tc, dtype=float)) * np.ones(self.n)
        if sigma_rate_max is not None and not (
            math.isfinite(sigma_rate_max) and sigma_rate_max > 0
        ):
            raise InvalidInputError(
                f"sigma_rate_max must be positive or None, got {sigma_rate_max!r}"
            )
        self.sigma_step_max = None if sigma_rate_max is None else sigma_rate_max * physics_dt
        self.passive = False
        control_dt = physics_dt if control_dt is None else control_dt
        self._ramp_steps = max(1, int(round(control_dt / physics_dt)))
        self._ramp_time = self._ramp_steps * physics_dt
        self._ramp_k = self._ramp_steps
        # The state and the constants as float lists: the per-step loop runs on floats.
        n = self.n
        self._th, self._thv, self._s = [0.0] * n, [0.0] * n, self.sigma_max.tolist()
        self._s_cmd, self._tau_cmd, self._tau_from = self.sigma_max.tolist(), [0.0] * n, [0.0] * n
        self._const = list(
            zip(
                self.J_r.tolist(),
                self.K_r.tolist(),
                self.D_r.tolist(),
                self.torque_per_stiffness.tolist(),
                self.torque_max.tolist(),
                (1.0 - self.decay).tolist(),
                strict=True,
            )
        )
        self._state = np.zeros((3, n))
        self._tau = np.zeros(n)
        self._range = (
            self.sigma_min.tolist(),
            self.sigma_max.tolist(),
            self.torque_per_stiffness.tolist(),
        )

    def link_model(self, model: pin.Model) -> pin.Model:
        """The link model as is: the rotor is a separate body behind the spring."""
        return model

    @property
    def theta(self) -> np.ndarray:
        """Rotor angles, rad."""
        return np.array(self._th)

    @property
    def theta_v(self) -> np.ndarray:
        """Rotor velocities, rad/s."""
        return np.array(self._thv)

    @property
    def sigma(self) -> np.ndarray:
        """Actual stiffness, N m/rad."""
        return np.array(self._s)

    def _saturation(self, tau: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """Commanded torque beyond the capacity at the commanded (clamped) stiffness."""
        cap = self.torque_per_stiffness * np.minimum(
            np.maximum(sigma, self.sigma_min), self.sigma_max
        )
        return np.abs(tau) > cap

    def reset(self, q: np.ndarray, tau: np.ndarray, sigma: np.ndarray, passive: bool) -> np.ndarray:
        """Start at rest at the rotor angle that gives ``tau`` through the spring ``sigma``."""
        self.passive = passive
        s = np.clip(sigma, self.sigma_min, self.sigma_max)
        cap = self.torque_per_stiffness * s
        self._s, self._s_cmd = s.tolist(), s.tolist()
        self._tau_cmd = np.asarray(tau, dtype=float).tolist()
        self._tau_from = list(self._tau_cmd)
        self._ramp_k = self._ramp_steps
        self._th = (q + np.clip(tau, -cap, cap) / s).tolist()
        self._thv = [0.0] * self.n
        return self._saturation(tau, sigma)

    def command(
        self, tau: np.ndarray, sigma: np.ndarray, q: np.ndarray, v: np.ndarray
    ) -> np.ndarray:
        """Take a new torque and stiffness command; return saturation flags."""
        frac = min(1.0, self._ramp_k / self._ramp_steps)
        self._tau_from = [
            f + (c - f) * frac for f, c in zip(self._tau_from, self._tau_cmd, strict=True)
        ]
        self._tau_cmd = tau.tolist()
        self._ramp_k = 0
        if self.vectorised:
            self._s_cmd = np.minimum(np.maximum(sigma, self.sigma_min), self.sigma_max).tolist()
            return self._saturation(tau, sigma)
        # The same clamp and comparison as _saturation, on floats.
        self._s_cmd = [
            min(max(s, lo), hi)
            for s, lo, hi in zip(sigma.tolist(), self._range[0], self._range[1], strict=True)
        ]
        return np.array(
            [
                abs(t) > tps * s
                for t, tps, s in zip(self._tau_cmd, self._range[2], self._s_cmd, strict=True)
            ]
        )

    def torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Elastic torque ``sigma (theta - q)`` on the link, N m."""
        out = self._tau
        for j, (s, th, qj) in enumerate(zip(self._s, self._th, q.tolist(), strict=True)):
            out[j] = s * (th - qj)
        return out

    def advance(self, dt: float, q: np.ndarray, v: np.ndarray) -> None:
        """Rotor and stiffness over one step (semi-implicit Euler; ``q, v`` at the step's start)."""
        if self.vectorised:
            self._advance_vectorised(dt, q, v)
            return
        th, thv, sig = self._th, self._thv, self._s
        ql, vl = q.tolist(), v.tolist()
        passive = self.passive
        self._ramp_k += 1
        k, n = self._ramp_k, self._ramp_steps
        frac = k / n if k < n else 1.0
        ramping = k <= n
        step_max = self.sigma_step_max
        for j, (J, K, D, tps, u_max, blend) in enumerate(self._const):
            s = sig[j]
            spring = s * (th[j] - ql[j])
            if passive:
                u = 0.0
            else:
                cmd, start = self._tau_cmd[j], self._tau_from[j]
                ref = start + (cmd - start) * frac
                theta_d_v = vl[j] + (cmd - start) / (self._ramp_time * s) if ramping else vl[j]
                cap = tps * s
                ref = -cap if ref < -cap else (cap if ref > cap else ref)
                u = ref + K * (ql[j] + ref / s - th[j]) - D * (thv[j] - theta_d_v)
                u = -u_max if u < -u_max else (u_max if u > u_max else u)
            thv[j] += dt * (u - spring) / J
            th[j] += dt * thv[j]
            if not passive:
                step = (self._s_cmd[j] - s) * blend
                if step_max is not None:
                    step = (
                        -step_max if step < -step_max else (step_max if step > step_max else step)
                    )
                sig[j] = s + step

    def _advance_vectorised(self, dt: float, q: np.ndarray, v: np.ndarray) -> None:
        """:meth:`advance` written with numpy arrays over the joints."""
        s, th, thv = self.sigma, self.theta, self.theta_v
        spring = s * (th - q)
        self._ramp_k += 1
        if self.passive:
            u = np.zeros(self.n)
        else:
            cmd, start = np.array(self._tau_cmd), np.array(self._tau_from)
            ramping = self._ramp_k <= self._ramp_steps
            ref = start + (cmd - start) * min(1.0, self._ramp_k / self._ramp_steps)
            theta_d_v = v + (cmd - start) / (self._ramp_time * s) if ramping else v
            cap = self.torque_per_stiffness * s
            ref = np.clip(ref, -cap, cap)
            u = ref + self.K_r * (q + ref / s - th) - self.D_r * (thv - theta_d_v)
            u = np.clip(u, -self.torque_max, self.torque_max)
        thv = thv + dt * (u - spring) / self.J_r
        th = th + dt * thv
        if not self.passive:
            step = (np.array(self._s_cmd) - s) * (1.0 - self.decay)
            if self.sigma_step_max is not None:
                step = np.clip(step, -self.sigma_step_max, self.sigma_step_max)
            s = s + step
        self._th, self._thv, self._s = th.tolist(), thv.tolist(), s.tolist()

    def stiffness(self, q: np.ndarray) -> np.ndarray:
        """Actual joint stiffness, N m/rad."""
        return np.array(self._s)

    def state(self) -> np.ndarray:
        """Rotor angle (rad), rotor velocity (rad/s) and stiffness (N m/rad), stacked."""
        self._state[0], self._state[1], self._state[2] = self._th, self._thv, self._s
        return self._state

    def stored_energy(self, q: np.ndarray) -> float:
        """Spring energy plus rotor kinetic energy, J."""
        s, th, thv = self.sigma, self.theta, self.theta_v
        return float(np.sum(0.5 * s * (th - q) ** 2 + 0.5 * self.J_r * thv**2))
