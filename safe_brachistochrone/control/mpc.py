"""MPC-VST: the safe brachistochrone re-solved from the measured state every control period.

The receding (shrinking) horizon problem of one VSA joint, from the state ``x0`` and
the stiffness ``sigma0`` applied now to rest at ``qf``:

.. math::
    \\min_{T, x, \\sigma, u} \\; T + \\rho \\, T_{ref} \\,
        \\mathrm{mean}\\big((\\sigma_{max} - \\sigma_k)^2 / (\\sigma_{max} - \\sigma_{min})^2\\big)

subject to the joint's dynamics ``J_l qdd = sigma (theta - q) - D qd``, ``J_r thetadd =
u - sigma (theta - q)`` by RK4 on ``N`` equal intervals of ``T / N`` (``u`` constant
and ``sigma`` linear on each) from ``x0`` (single shooting: the states are not
unknowns, and ``x0`` is a parameter of the NLP), ``sigma_min <= sigma_k <= sigma_max``,
``|u_k| <= torque_max`` and the McKibben capacity ``|u_k| <= c sigma`` at both ends of
each interval, the stiffness-rate bound ``|sigma_{k+1} - sigma_k| <= r T / N`` and
``|sigma_0 - sigma0| <= r h`` (``h`` the control period), and the injury bound
``sigma |qdot| <= K_k`` (Eq. 1 of the paper, the linear rule) at every node and RK4
substep. Rest at ``qf`` at the end is an exact L1 penalty (:data:`TERMINAL_WEIGHT`
times the slacks ``e >= |x_N - x_f|``, scaled), so that every QP of a re-solve is
feasible; the cold solve holds it exactly. ``K_k`` is a parameter per node: the bound
may be tightened where the motion comes near the person (:func:`person_bound`).
``rho`` is a small pull towards the stiffest motion among equally fast ones.

The first (cold) solve is IPOPT's. Every re-solve starts from the previous plan shifted
in time (:meth:`MPCProblem.shifted`: stiffness and torque resampled onto the new
horizon's nodes) and its multipliers, and takes at most ``sqp_iterations`` full SQP
steps, each one QP whose structure is set up once
(:class:`~safe_brachistochrone.control.mpc_sqp.SQPStepper`: the exact Hessian of the
Lagrangian, qpOASES). A plan is accepted when every QP was solved, its injury, torque
and rate constraints hold to :data:`FEASIBLE` and it misses rest at ``qf`` by at most
:data:`TERMINAL`, converged or not (a real-time iteration). (IPOPT warm-started took
16-27 iterations per re-solve; CasADi's ``sqpmethod`` with OSQP stalled, and with a
convexified Hessian it crept towards the optimum over tens of steps.) A solve returns
an :class:`MPCPlan`, a frozen record that judges itself (``success``) and carries the
solve time.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from safe_brachistochrone.control.mpc_sqp import SQPStepper
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.hardware.vsa import VSAJoint
from safe_brachistochrone.injury.safety import SpeedLimit
from safe_brachistochrone.ocp.plant import joint_plant
from safe_brachistochrone.ocp.transcription import rk4_function

__all__ = [
    "FEASIBLE",
    "TERMINAL",
    "TERMINAL_WEIGHT",
    "MPCPlan",
    "MPCProblem",
    "distance_bound",
    "person_bound",
]

FEASIBLE = 1e-3
"""Largest violation of an accepted plan's injury, torque and stiffness-rate constraints,
relative to each one's scale (``K_k`` for the injury bound, ``torque_max`` for the
torque): the applied stiffness is re-checked against the measured speed in any case."""

TERMINAL_WEIGHT = 100.0
"""Weight of the miss of rest at ``qf`` (an exact L1 penalty, s per scaled unit: larger than
the end constraint's multiplier, so the penalty's minimum is the constrained one whenever
that is feasible, and the QP of a re-solve is always feasible)."""

TERMINAL = 1e-2
"""Largest miss of rest at ``qf`` at the end of an accepted plan, scaled (rad for the
angles, ``v_scale`` rad/s for the speeds): the end lies a horizon ahead and the next
re-solves go on correcting it, so a real-time iteration may leave it short of converged."""


@dataclass(frozen=True)
class MPCPlan:
    """One solve of the MPC's horizon (SI units).

    Attributes:
        t0: time of the plan's first node, s.
        T: the plan's remaining time to rest at ``qf``, s.
        x: states ``(q, qdot, theta, theta_dot)`` at the ``N + 1`` nodes, shape (4, N + 1).
        sigma: stiffness at the nodes, N m/rad, shape (N + 1,).
        u: rotor torque on each interval, N m, shape (N,).
        success: the solver converged and the plan meets its constraints.
        status: the solver's return status.
        solve_time_s: wall-clock time of the solver call, s.
        cpu_time_s: the process's CPU time in the solver call, s: its time on one core
            when the machine is shared (one thread: ``OMP_NUM_THREADS=1``).
        z, lam_x, lam_g: the primal-dual point, for the next warm start.
        iterations: the solver's iterations (SQP steps of a re-solve).
        terminal_error: the largest scaled miss of rest at ``qf`` at the plan's end (rad,
            and ``v_scale`` rad/s for the speeds).
    """

    t0: float
    T: float
    x: np.ndarray
    sigma: np.ndarray
    u: np.ndarray
    success: bool
    status: str
    solve_time_s: float
    cpu_time_s: float
    z: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    iterations: int = 0
    terminal_error: float = 0.0

    @property
    def N(self) -> int:
        """Number of intervals."""
        return int(self.u.shape[0])

    def controls_at(self, t: float) -> tuple[float, float]:
        """``(u (N m), sigma (N m/rad))`` of the plan at time ``t`` (s): the interval's torque
        and the stiffness interpolated linearly; past the end, the last node's."""
        tau = (t - self.t0) / self.T if self.T > 0 else 1.0
        k = int(np.clip(np.floor(tau * self.N), 0, self.N - 1))
        nodes = np.linspace(0.0, 1.0, self.N + 1)
        sigma = float(np.interp(np.clip(tau, 0.0, 1.0), nodes, self.sigma))
        return (float(self.u[k]) if tau < 1.0 else 0.0), sigma


def person_bound(
    q_nodes: np.ndarray, K: float, person: tuple[float, float] | None, near: float, fraction: float
) -> np.ndarray:
    """The injury bound ``K_k`` (N m/s) at joint angles ``q_nodes`` (rad).

    ``person`` is the perceived C-obstacle interval ``(lo, hi)`` of the joint (rad), or
    ``None`` (free motion: ``K`` everywhere). Within ``near`` rad of it the bound falls
    linearly to ``fraction K`` at its edge: a node the plan reaches near the person
    gets the tighter bound, as CF-VST softens with the C-force.
    """
    q_nodes = np.asarray(q_nodes, dtype=float)
    if person is None:
        return np.full(q_nodes.shape, float(K))
    lo, hi = person
    return distance_bound(
        np.maximum(np.maximum(lo - q_nodes, q_nodes - hi), 0.0), K, near, fraction
    )


def distance_bound(distance, K, near: float, fraction: float):
    """The injury bound (N m/s, as ``K``) at a ``distance`` (rad) from the perceived person:
    ``K (fraction + (1 - fraction) min(1, distance / near))``, ``fraction K`` at the person
    and ``K`` from ``near`` rad away on."""
    return K * (fraction + (1.0 - fraction) * np.clip(np.asarray(distance) / near, 0.0, 1.0))


def _ipopt_options() -> dict:
    """IPOPT's options for the cold solve (adaptive barrier, tolerance 1e-6)."""
    ipopt = {"print_level": 0, "sb": "yes", "tol": 1e-6, "max_iter": 200}
    ipopt["mu_strategy"] = "adaptive"
    return {"print_time": False, "expand": True, "ipopt": ipopt}


class MPCProblem:
    """The MPC's horizon for one joint, built once (module docstring).

    Args:
        joint: the :class:`VSAJoint` (its capacity ``c`` and rate bound, when set).
        qf: the goal, rad.
        N: intervals of the horizon.
        substeps: RK4 substeps per interval; the injury bound holds at each.
        period: the control period ``h``, s (the first stiffness's rate allowance).
        regularization: ``rho``.
        sqp_iterations: most SQP steps of a warm re-solve.
    """

    def __init__(
        self,
        joint: VSAJoint,
        qf: float,
        N: int = 16,
        substeps: int = 3,
        period: float = 0.02,
        regularization: float = 1e-3,
        sqp_iterations: int = 3,
    ) -> None:
        if N < 2 or substeps < 1 or not period > 0 or sqp_iterations < 1:
            raise InvalidInputError(
                f"need N >= 2, substeps >= 1, period > 0 and sqp_iterations >= 1, got N = "
                f"{N}, substeps = {substeps}, period = {period} s, sqp_iterations = "
                f"{sqp_iterations}"
            )
        self.sqp_iterations = int(sqp_iterations)
        self.joint, self.qf, self.N, self.m, self.period = joint, float(qf), N, substeps, period
        self.rho = regularization
        self._build()

    def _interval(self) -> ca.Function:
        """One interval: ``(x, u, sigma0, sigma1, dt) -> (x_end, sigma qdot at the substeps)``;
        its end state accumulated over the horizon is kept as ``_roll`` (the guess's)."""
        # The plant's ODE (the injury limit given does not enter it) by the transcription's RK4.
        ode = joint_plant(self.joint, SpeedLimit(K_sigma=1.0)).ode
        step = rk4_function(ode, 1, self.m, "mpc_rk4")
        xk, u1, s0k, s1k, dts = (ca.SX.sym(n, d) for n, d in (("x", 4), ("u", 1), ("a", 1),
                                                               ("b", 1), ("dt", 1)))  # fmt: skip
        x_end, subs = step(xk, u1, s0k, s1k, dts)
        ratios = [(s0k + (i + 1) / self.m * (s1k - s0k)) * subs[1, i] for i in range(self.m)]
        end = ca.Function("end", [xk, u1, s0k, s1k, dts], [x_end])
        self._roll = end.mapaccum("roll", self.N).expand()
        return ca.Function("interval", [xk, u1, s0k, s1k, dts], [x_end, ca.horzcat(*ratios)])

    def _build(self) -> None:
        """The scaled NLP (module docstring), its cold IPOPT solver and its warm SQP."""
        j, N = self.joint, self.N
        self.v_scale = 10.0 * max(1.0, abs(self.qf))
        self.u_scale = j.torque_max
        xs = ca.DM([1.0, self.v_scale, 1.0, self.v_scale])
        z = ca.MX.sym("z", 1 + (N + 1) + N + 4)
        T = z[0]
        S = z[1 : 2 + N].T * j.sigma_max
        U = z[2 + N : 2 + 2 * N].T * self.u_scale
        slack = z[2 + 2 * N :]
        p = ca.MX.sym("p", 4 + 1 + (N + 1) + 1)  # x0, sigma0, K_k, T_ref
        x0, s0, Kn, T_ref = p[:4], p[4], p[5 : 6 + N].T, p[6 + N]
        g: list = []

        def add(expr, lo, hi):
            expr = ca.vec(expr)
            g.append((expr, np.full(expr.size1(), lo), np.full(expr.size1(), hi)))

        dt = T / N
        X_end, R = self._interval().mapaccum("horizon", N)(
            x0, U, S[:, :-1], S[:, 1:], ca.repmat(dt, 1, N)
        )
        # sigma qdot / K_k at node 0 and at every substep (each interval's bound: its end node's)
        add(S[0] * x0[1] / Kn[0], -1.0, 1.0)
        add(R / ca.reshape(ca.repmat(Kn[1:], self.m, 1), 1, self.m * N), -1.0, 1.0)
        if j.torque_per_stiffness is not None:
            c = j.torque_per_stiffness
            for Sk in (S[:-1], S[1:]):
                add((U - c * Sk) / self.u_scale, -np.inf, 0.0)
                add((-U - c * Sk) / self.u_scale, -np.inf, 0.0)
        if j.sigma_rate_max is not None:
            r = j.sigma_rate_max
            add((S[1:] - S[:-1] - r * dt) / j.sigma_max, -np.inf, 0.0)
            add((S[:-1] - S[1:] - r * dt) / j.sigma_max, -np.inf, 0.0)
            add((S[0] - s0) / (r * self.period), -1.0, 1.0)
        miss = (X_end[:, N - 1] - ca.DM([self.qf, 0.0, self.qf, 0.0])) / xs
        add(miss - slack, -np.inf, 0.0)
        add(miss + slack, 0.0, np.inf)
        span = max(j.sigma_max - j.sigma_min, 1e-12)
        f = T + self.rho * T_ref * ca.sumsqr((j.sigma_max - S) / span) / (N + 1)
        f = f + TERMINAL_WEIGHT * ca.sum1(slack)
        self.lbg = np.concatenate([lo for _, lo, _ in g])
        self.ubg = np.concatenate([hi for _, _, hi in g])
        self.lbx = np.concatenate(
            [[1e-3], np.full(N + 1, j.sigma_min / j.sigma_max), -np.ones(N), np.zeros(4)]
        )
        self.ubx = np.concatenate([[60.0], np.ones(N + 1), np.ones(N), np.full(4, np.inf)])
        nlp = {"x": z, "p": p, "f": f, "g": ca.vertcat(*[e for e, _, _ in g])}
        self._cold = ca.nlpsol("mpc_cold", "ipopt", nlp, _ipopt_options())
        self._sqp = SQPStepper(nlp, self.lbx, self.ubx, self.lbg, self.ubg)

    # -- the decision vector ----------------------------------------------------------
    def pack(self, T: float, sigma: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The scaled decision vector ``(T, sigma / sigma_max, u / torque_max)`` of a plan."""
        return np.concatenate([[T], sigma / self.joint.sigma_max, u / self.u_scale, np.zeros(4)])

    def unpack(self, z: np.ndarray, x0: np.ndarray):
        """``(T (s), x (4, N + 1), sigma (N + 1), u (N))`` of a scaled decision vector, the
        states simulated from ``x0`` by the horizon's own RK4."""
        N = self.N
        T, sigma = float(z[0]), z[1 : 2 + N] * self.joint.sigma_max
        u = z[2 + N : 2 + 2 * N] * self.u_scale
        dt = np.full((1, N), T / N)
        ends = np.asarray(self._roll(x0, u[None, :], sigma[None, :-1], sigma[None, 1:], dt))
        return T, np.concatenate([np.asarray(x0, float)[:, None], ends], axis=1), sigma, u

    def guess(self, x0: np.ndarray) -> np.ndarray:
        """A cold guess from ``x0``: the time of a bang-bang motion at full torque, the
        softest stiffness and no torque."""
        j, N = self.joint, self.N
        a = j.torque_max / j.total_inertia
        dq = abs(self.qf - float(x0[0]))
        T = max(2.0 * np.sqrt(max(dq, 1e-6) / a), 1e-2)
        return self.pack(T, np.full(N + 1, j.sigma_min), np.zeros(N))

    def shifted(self, plan: MPCPlan, t0: float) -> np.ndarray:
        """``plan`` from time ``t0`` (s) on, its stiffness and torque resampled on the
        horizon's ``N`` intervals (the states follow from the new initial state)."""
        T_new = max(plan.T - (t0 - plan.t0), 2e-3)
        nodes = np.linspace(0.0, plan.T, plan.N + 1)
        t_new = (t0 - plan.t0) + np.linspace(0.0, T_new, self.N + 1)
        sigma = np.interp(t_new, nodes, plan.sigma)
        mids = 0.5 * (t_new[:-1] + t_new[1:])
        k = np.clip((mids / plan.T * plan.N).astype(int), 0, plan.N - 1)
        return self.pack(T_new, sigma, plan.u[k])

    def reset(self) -> None:
        """Drop the warm re-solves' qpOASES memory (its working set): the next warm
        re-solve's QP starts from an empty working set, as on a fresh horizon."""
        self._sqp.reset()

    def fresh(self) -> MPCProblem:
        """A horizon of its own for another user: the built CasADi functions (and IPOPT's
        cold solver, which keeps nothing between solves) shared, its own qpOASES memory
        (reset), so that no user's re-solve hot-starts from another's working set."""
        new = copy.copy(self)
        new._sqp = copy.copy(self._sqp)
        new.reset()
        return new

    def solve(
        self,
        x0: np.ndarray,
        sigma0: float,
        t0: float = 0.0,
        K: np.ndarray | float = 1.0,
        warm: MPCPlan | None = None,
    ) -> MPCPlan:
        """The plan from state ``x0`` (rad, rad/s) and stiffness ``sigma0`` (N m/rad) at time
        ``t0`` (s), under the injury bound ``K`` (N m/s, a number or one per node),
        warm-started from ``warm`` shifted to ``t0`` (cold when ``None``)."""
        x0 = np.asarray(x0, dtype=float).reshape(4)
        K = np.broadcast_to(np.asarray(K, dtype=float), (self.N + 1,))
        if not (np.all(np.isfinite(x0)) and np.all(K > 0)):
            raise InvalidInputError(f"x0 must be finite and K positive, got {x0} and {K}")
        sigma0 = float(np.clip(sigma0, self.joint.sigma_min, self.joint.sigma_max))
        z0 = self.guess(x0) if warm is None else self.shifted(warm, t0)
        z0 = np.clip(z0, self.lbx, self.ubx)
        p = np.concatenate([x0, [sigma0], K, [float(z0[0])]])
        start, cpu = time.perf_counter(), time.process_time()
        if warm is None:
            # the cold solve holds the end at rest exactly (slacks fixed at 0): from a poor
            # guess the penalty alone has local minima short of the goal
            ubx = np.concatenate([self.ubx[:-4], np.zeros(4)])
            out = self._cold(x0=z0, p=p, lbx=self.lbx, ubx=ubx, lbg=self.lbg, ubg=self.ubg)
            stats = self._cold.stats()
            converged = bool(stats.get("success", False))
            status, iterations = str(stats.get("return_status", "unknown")), stats["iter_count"]
            z, g = (np.asarray(out[k]).ravel() for k in ("x", "g"))
            lam_x, lam_g = (np.asarray(out[k]).ravel() for k in ("lam_x", "lam_g"))
        else:
            res = self._sqp.run(z0, p, warm.lam_g, self.sqp_iterations, step_tol=1e-6)
            converged, iterations = res.qp_ok, res.iterations
            status = "converged" if res.converged else ("qp failed" if not res.qp_ok else
                                                        "iteration budget")  # fmt: skip
            z, g, lam_x, lam_g = res.z, res.g, res.lam_x, res.lam_g
        elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
        violation = np.maximum(g - self.ubg, self.lbg - g)
        excess = float(np.max(violation[:-8], initial=0.0))
        terminal = float(np.max(np.abs(g[-8:-4] + g[-4:]))) / 2  # the rows are miss -+ slack
        success = (
            converged and bool(np.all(np.isfinite(z))) and excess <= FEASIBLE
            and terminal <= TERMINAL
        )  # fmt: skip
        if warm is not None and not success:
            self._sqp.reset()  # a failed re-solve's working set is no start for the next
        T, x, sigma, u = self.unpack(z, x0)
        return MPCPlan(
            t0=float(t0), T=T, x=x, sigma=sigma, u=u, success=success, status=status,
            solve_time_s=elapsed, cpu_time_s=cpu, z=z, lam_x=lam_x, lam_g=lam_g,
            iterations=int(iterations), terminal_error=terminal,
        )  # fmt: skip
