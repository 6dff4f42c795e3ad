"""MPC-VST: the safe brachistochrone re-solved from the measured state every control period.

The receding (shrinking) horizon problem of one VSA joint, from the state ``x0`` and
the stiffness ``sigma0`` applied now to rest at ``qf``:

.. math::
    \\min_{T, x, \\sigma, u} \\; T + \\rho \\, T_{ref} \\,
        \\mathrm{mean}\\big((\\sigma_{max} - \\sigma_k)^2 / (\\sigma_{max} - \\sigma_{min})^2\\big)

subject to ``x_0 = x0`` (the measured state, a parameter of the NLP, not a bound), the
joint's dynamics ``J_l qdd = sigma (theta - q) - D qd``, ``J_r thetadd = u - sigma
(theta - q)`` by RK4 on ``N`` equal intervals of ``T / N`` (``u`` constant and
``sigma`` linear on each), ``sigma_min <= sigma_k <= sigma_max``, ``|u_k| <=
torque_max`` and the McKibben capacity ``|u_k| <= c sigma`` at both ends of each
interval, the stiffness-rate bound ``|sigma_{k+1} - sigma_k| <= r T / N`` and
``|sigma_0 - sigma0| <= r h`` (``h`` the control period), rest at ``qf`` at the end,
and the injury bound ``sigma |qdot| <= K_k`` (Eq. 1 of the paper, the linear rule) at
every node and RK4 substep. ``K_k`` is a parameter per node: the bound may be
tightened where the motion comes near the person (:func:`person_bound`). ``rho`` is a
small pull towards the stiffest motion among equally fast ones.

The NLP is solved by IPOPT warm-started from the previous plan shifted in time
(:meth:`MPCProblem.shifted`: the controls resampled, the states re-simulated from the
new initial state) and its multipliers. (CasADi's ``sqpmethod`` as a real-time
iteration was tried: with OSQP and the default convexification it stalled for tens
of seconds in one step; with eigenvalue clipping its first QP was infeasible from the
resampled plan, so every re-solve failed.) A solve returns a
:class:`MPCPlan`, a frozen record that judges itself (``success``) and carries the
solve time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.hardware.vsa import VSAJoint

__all__ = ["FEASIBLE", "MPCPlan", "MPCProblem", "person_bound"]

FEASIBLE = 1e-3
"""Largest constraint violation of an accepted plan, relative to each constraint's scale
(state scales for the dynamics, ``K_k`` for the injury bound, ``torque_max`` for the
torque): the applied stiffness is re-checked against the measured speed in any case."""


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
    d = np.maximum(np.maximum(lo - q_nodes, q_nodes - hi), 0.0)
    return K * (fraction + (1.0 - fraction) * np.clip(d / near, 0.0, 1.0))


def _rk4(ode: ca.Function, x, u, s0, s1, dt, m: int):
    """``m`` RK4 substeps of ``ode`` over ``dt`` with ``sigma`` linear from ``s0`` to ``s1``;
    the states at the substeps."""
    h = dt / m
    out = []
    for i in range(m):
        sa, sm, sb = (s0 + (i + f) / m * (s1 - s0) for f in (0.0, 0.5, 1.0))
        k1 = ode(x, u, sa)
        k2 = ode(x + 0.5 * h * k1, u, sm)
        k3 = ode(x + 0.5 * h * k2, u, sm)
        k4 = ode(x + h * k3, u, sb)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x)
    return out


def _joint_ode(joint: VSAJoint) -> ca.Function:
    """``(x, u, sigma) -> xdot`` of the rotor-spring-link joint with link damping."""
    x, u, s = ca.SX.sym("x", 4), ca.SX.sym("u"), ca.SX.sym("s")
    tau = s * (x[2] - x[0])
    xdot = ca.vertcat(
        x[1],
        (tau - joint.damping * x[1]) / joint.link_inertia,
        x[3],
        (u - tau) / joint.rotor_inertia,
    )
    return ca.Function("ode", [x, u, s], [xdot])


def _ipopt_options(warm: bool) -> dict:
    """IPOPT's options: a cold start (adaptive barrier), or a warm start from the previous
    plan's primal-dual point (small barrier, at most 40 iterations)."""
    ipopt = {"print_level": 0, "sb": "yes", "tol": 1e-6, "max_iter": 200}
    if warm:
        ipopt |= {
            "warm_start_init_point": "yes",
            "mu_strategy": "monotone",
            "mu_init": 1e-3,
            "warm_start_bound_push": 1e-6,
            "warm_start_mult_bound_push": 1e-6,
            "max_iter": 40,
        }
    else:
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
    """

    def __init__(
        self,
        joint: VSAJoint,
        qf: float,
        N: int = 16,
        substeps: int = 3,
        period: float = 0.02,
        regularization: float = 1e-3,
    ) -> None:
        if N < 2 or substeps < 1 or not period > 0:
            raise InvalidInputError(
                f"need N >= 2, substeps >= 1 and period > 0, got N = {N}, substeps = "
                f"{substeps}, period = {period} s"
            )
        self.joint, self.qf, self.N, self.m, self.period = joint, float(qf), N, substeps, period
        self.rho = regularization
        self._build()

    def _interval(self) -> ca.Function:
        """One interval: ``(x, u, sigma0, sigma1, dt) -> (x_end, sigma qdot at the substeps)``;
        its end state accumulated over the horizon is kept as ``_roll`` (the guess's)."""
        ode = _joint_ode(self.joint)
        xk, u1, s0k, s1k, dts = (ca.SX.sym(n, d) for n, d in (("x", 4), ("u", 1), ("a", 1),
                                                               ("b", 1), ("dt", 1)))  # fmt: skip
        subs = _rk4(ode, xk, u1, s0k, s1k, dts, self.m)
        ratios = [(s0k + (i + 1) / self.m * (s1k - s0k)) * subs[i][1] for i in range(self.m)]
        end = ca.Function("end", [xk, u1, s0k, s1k, dts], [subs[-1]])
        self._roll = end.mapaccum("roll", self.N)
        return ca.Function("interval", [xk, u1, s0k, s1k, dts], [subs[-1], ca.horzcat(*ratios)])

    def _build(self) -> None:
        """The scaled NLP (module docstring) and its cold and warm IPOPT solvers."""
        j, N = self.joint, self.N
        self.v_scale = 10.0 * max(1.0, abs(self.qf))
        self.u_scale = j.torque_max
        xs = ca.DM([1.0, self.v_scale, 1.0, self.v_scale])
        z = ca.MX.sym("z", 1 + 5 * (N + 1) + N)
        T = z[0]
        X = ca.diag(xs) @ ca.reshape(z[1 : 1 + 4 * (N + 1)], 4, N + 1)
        S = z[1 + 4 * (N + 1) : 1 + 5 * (N + 1)].T * j.sigma_max
        U = z[1 + 5 * (N + 1) :].T * self.u_scale
        p = ca.MX.sym("p", 4 + 1 + (N + 1) + 1)  # x0, sigma0, K_k, T_ref
        x0, s0, Kn, T_ref = p[:4], p[4], p[5 : 6 + N].T, p[6 + N]
        g: list = []

        def add(expr, lo, hi):
            expr = ca.vec(expr)
            g.append((expr, np.full(expr.size1(), lo), np.full(expr.size1(), hi)))

        add((X[:, 0] - x0) / xs, 0.0, 0.0)
        dt = T / N
        X_end, R = self._interval().map(N, "serial")(
            X[:, :-1], U, S[:, :-1], S[:, 1:], ca.repmat(dt, 1, N)
        )
        add((X_end - X[:, 1:]) / ca.repmat(xs, 1, N), 0.0, 0.0)
        # sigma qdot / K_k at node 0 and at every substep (each interval's bound: its end node's)
        add(S[0] * X[1, 0] / Kn[0], -1.0, 1.0)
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
        add((X[:, N] - ca.DM([self.qf, 0.0, self.qf, 0.0])) / xs, 0.0, 0.0)
        span = max(j.sigma_max - j.sigma_min, 1e-12)
        f = T + self.rho * T_ref * ca.sumsqr((j.sigma_max - S) / span) / (N + 1)
        self.lbg = np.concatenate([lo for _, lo, _ in g])
        self.ubg = np.concatenate([hi for _, _, hi in g])
        self.lbx = np.concatenate(
            [[1e-3], np.full(4 * (N + 1), -np.inf), np.full(N + 1, j.sigma_min / j.sigma_max),
             np.full(N, -1.0)]
        )  # fmt: skip
        self.ubx = np.concatenate(
            [[60.0], np.full(4 * (N + 1), np.inf), np.ones(N + 1), np.ones(N)]
        )
        nlp = {"x": z, "p": p, "f": f, "g": ca.vertcat(*[e for e, _, _ in g])}
        self._cold = ca.nlpsol("mpc_cold", "ipopt", nlp, _ipopt_options(warm=False))
        self._warm = ca.nlpsol("mpc_warm", "ipopt", nlp, _ipopt_options(warm=True))

    # -- the decision vector ----------------------------------------------------------
    def pack(self, T: float, x: np.ndarray, sigma: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The scaled decision vector of a physical plan."""
        xs = np.array([1.0, self.v_scale, 1.0, self.v_scale])[:, None]
        return np.concatenate(
            [[T], (x / xs).T.ravel(), sigma / self.joint.sigma_max,
             u / self.u_scale]
        )  # fmt: skip

    def unpack(self, z: np.ndarray):
        """``(T (s), x (4, N + 1), sigma (N + 1), u (N))`` of a scaled decision vector."""
        N = self.N
        xs = np.array([1.0, self.v_scale, 1.0, self.v_scale])[:, None]
        x = z[1 : 1 + 4 * (N + 1)].reshape(N + 1, 4).T * xs
        sigma = z[1 + 4 * (N + 1) : 1 + 5 * (N + 1)] * self.joint.sigma_max
        u = z[1 + 5 * (N + 1) :] * self.u_scale
        return float(z[0]), x, sigma, u

    def guess(self, x0: np.ndarray) -> np.ndarray:
        """A cold guess from ``x0``: a straight line to ``qf`` at the softest stiffness's speed."""
        j, N = self.joint, self.N
        q0 = float(x0[0])
        a = j.torque_max / j.total_inertia
        dq = abs(self.qf - q0)
        T = max(2.0 * np.sqrt(max(dq, 1e-6) / a), 1e-2)
        s = np.linspace(0.0, 1.0, N + 1)
        q = q0 + (self.qf - q0) * s
        v = np.full(N + 1, (self.qf - q0) / T)
        x = np.vstack([q, v, q, v])
        return self.pack(T, x, np.full(N + 1, j.sigma_min), np.zeros(N))

    def shifted(self, plan: MPCPlan, t0: float, x0: np.ndarray | None = None) -> np.ndarray:
        """``plan`` from time ``t0`` (s) on, resampled on the horizon's ``N`` intervals; with
        ``x0`` the states re-simulated from it under the resampled controls (the guess then
        meets the dynamics, and only the end's drift is left to correct)."""
        T_new = max(plan.T - (t0 - plan.t0), 2e-3)
        nodes = np.linspace(0.0, plan.T, plan.N + 1)
        t_new = (t0 - plan.t0) + np.linspace(0.0, T_new, self.N + 1)
        x = np.array([np.interp(t_new, nodes, row) for row in plan.x])
        sigma = np.interp(t_new, nodes, plan.sigma)
        mids = 0.5 * (t_new[:-1] + t_new[1:])
        k = np.clip((mids / plan.T * plan.N).astype(int), 0, plan.N - 1)
        u = plan.u[k]
        if x0 is not None:
            dt = np.full((1, self.N), T_new / self.N)
            ends = np.asarray(self._roll(x0, u[None, :], sigma[None, :-1], sigma[None, 1:], dt))
            x = np.concatenate([np.asarray(x0, dtype=float)[:, None], ends], axis=1)
        return self.pack(T_new, x, sigma, u)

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
        args = {"lbx": self.lbx, "ubx": self.ubx, "lbg": self.lbg, "ubg": self.ubg}
        if warm is None:
            z0 = self.guess(x0)
            solver = self._cold
        else:
            z0 = self.shifted(warm, t0, x0)
            args |= {"lam_x0": warm.lam_x, "lam_g0": warm.lam_g}
            solver = self._warm
        z0[1:5] = x0 / np.array([1.0, self.v_scale, 1.0, self.v_scale])
        T_ref = float(z0[0])
        args["x0"] = np.clip(z0, self.lbx, self.ubx)
        args["p"] = np.concatenate([x0, [sigma0], K, [T_ref]])
        start, cpu = time.perf_counter(), time.process_time()
        out = solver(**args)
        elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
        stats = solver.stats()
        z = np.asarray(out["x"]).ravel()
        g = np.asarray(out["g"]).ravel()
        excess = float(np.max(np.maximum(g - self.ubg, self.lbg - g), initial=0.0))
        converged = bool(stats.get("success", False))
        success = converged and bool(np.all(np.isfinite(z))) and excess <= FEASIBLE
        T, x, sigma, u = self.unpack(z)
        return MPCPlan(
            t0=float(t0), T=T, x=x, sigma=sigma, u=u, success=success,
            status=str(stats.get("return_status", "unknown")), solve_time_s=elapsed,
            cpu_time_s=cpu, z=z,
            lam_x=np.asarray(out["lam_x"]).ravel(), lam_g=np.asarray(out["lam_g"]).ravel(),
        )  # fmt: skip
