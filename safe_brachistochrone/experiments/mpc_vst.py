"""MPC-VST on the comparison's joint: re-solved every period, simulated as the laws are.

The loop (all SI units): every ``period`` s (50 Hz by default) the controller measures
the joint's state, predicts it one period ahead under the plan being applied, and
re-solves the horizon (:class:`~safe_brachistochrone.control.mpc.MPCProblem`) from the
predicted state, warm-started from the newest plan (the last re-solve's, accepted or
not, unless its QP failed or it misses rest at the goal by ``iterate_terminal`` or more:
then from the last accepted plan); the new plan takes over at the next period, so the
solve has one period to finish. Between updates the plan's torque and
stiffness are applied at the scenario's ``control_dt`` (zero-order hold) and the joint
is integrated by RK4 at ``physics_dt``, the model of
:func:`~safe_brachistochrone.experiments.one_joint.simulate_law`.

*Fallback*: when a re-solve fails or takes longer than ``deadline`` (the period by
default), the last accepted plan's torque goes on being applied with the stiffness of V-VST,
``sigma = clip(K / v)`` over the actuator's range; the fallbacks are counted.

*The stiffness applied* at every control step is the plan's, checked on the controller's
model of the step (the simulator's RK4 over the control step from the measured state):
where ``sigma`` times the fastest substep's ``|qdot|`` exceeds ``K_k`` it is lowered to
``K_k`` over that speed, at least ``sigma_min`` (up to four rounds, the torque held within
the capacity); a plan made from a prediction is so re-checked against the measured
state, and how often this ceiling acts is counted. Should the rounds not settle, the
stiffness is first capped at ``K_k / v``, ``v`` the measured ``|qdot|`` plus the most the
link can speed up within the step (the spring at ``sigma_max``), and checked again. The
V-VST of the fallback starts from ``K_k / v`` and is checked the same way.

*Ground truth*: the injury ratio ``sigma |qdot| / K`` at every physics step.

*Timing*: the time to enter the goal band (``reach_tol``) and stay there, the
comparison's clock; in ``compare`` the like-for-like optimum is the comparison's own
optimum of the same joint, range (10-100 %), capacity, rate bound and bound ``K``,
run through the comparison's simulator; :func:`like_for_like_optimum` times the
optimum's own motion by the same rule, for use outside the comparison.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from safe_brachistochrone.control.mpc import MPCPlan, MPCProblem, person_bound
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments.cascade import rk4
from safe_brachistochrone.experiments.one_joint import CompareScenario, OneJointSetup
from safe_brachistochrone.hardware.vsa import VSAJoint
from safe_brachistochrone.injury.safety import LinearSafety
from safe_brachistochrone.ocp.problem import SafeBrachistochrone

__all__ = [
    "MPCRun",
    "MPCSettings",
    "like_for_like_optimum",
    "mpc_compare_entry",
    "reference_ms",
    "simulate_mpc",
    "time_in_band",
]


@dataclass(frozen=True)
class MPCSettings:
    """The MPC-VST controller.

    Attributes:
        period: control period of the re-solve, s.
        N, substeps: the horizon's intervals and RK4 substeps.
        margin: the plan's bound is ``margin K_k`` (the ceiling keeps ``K_k``).
        deadline: a re-solve longer than this (s of CPU time: its time on one core) is
            late; ``None``: the period.
        person: the perceived C-obstacle ``(lo, hi)`` (rad) the bound tightens near, or
            ``None`` (free motion).
        near, near_fraction: the bound falls to ``near_fraction K`` within ``near`` rad
            of the person (:func:`~safe_brachistochrone.control.mpc.person_bound`).
        stop_horizon: no re-solve once the plan has less than this left, s.
        sqp_iterations: most SQP steps per re-solve
            (:class:`~safe_brachistochrone.control.mpc.MPCProblem`).
        iterate_terminal: a failed re-solve's iterate that misses rest at the goal by less
            than this (scaled) is the next warm start; a farther one is dropped, and the
            next re-solve starts again from the last accepted plan (the arm's rule,
            :class:`~safe_brachistochrone.control.mpc_arm_settings.MPCArmSettings`).
    """

    period: float = 0.02
    N: int = 20
    substeps: int = 2
    margin: float = 0.995
    deadline: float | None = None
    person: tuple[float, float] | None = None
    near: float = 0.35
    near_fraction: float = 0.5
    stop_horizon: float = 0.04
    sqp_iterations: int = 2
    iterate_terminal: float = 1.0

    def __post_init__(self) -> None:
        if not (self.period > 0 and 0 < self.margin <= 1 and 0 < self.near_fraction <= 1):
            raise InvalidInputError(
                f"need period > 0, 0 < margin <= 1 and 0 < near_fraction <= 1, got "
                f"{self.period} s, {self.margin} and {self.near_fraction}"
            )


@dataclass(frozen=True)
class MPCRun:
    """One MPC-VST motion: the log (at ``control_dt``) and its figures.

    ``injury`` is the largest ``sigma |qdot| / K_k`` within each control step (at its
    physics steps); ``T`` the time into the goal band (:func:`time_in_band`), s;
    ``resolve_ms`` and ``resolve_wall_ms`` the CPU and wall-clock time of each re-solve,
    ms; ``fallbacks = failures + late`` periods run on V-VST and the last plan;
    ``ceiling_acts`` the control steps where the stiffness cap lowered the plan's.
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    sigma: np.ndarray
    u: np.ndarray
    injury: np.ndarray
    T: float
    max_injury_ratio: float
    resolve_ms: np.ndarray
    resolve_wall_ms: np.ndarray
    fallbacks: int
    ceiling_acts: int
    failures: int = 0
    late: int = 0


def time_in_band(t: np.ndarray, q: np.ndarray, qdot: np.ndarray, qf: float, s: CompareScenario):
    """The first time (s) after which the motion stays within ``reach_tol`` of ``qf``;
    ``nan`` if it does not end there: the comparison's clock
    (:func:`~safe_brachistochrone.experiments.one_joint.settling_time`). ``qdot`` is not
    used (the band is on the position alone)."""
    outside = np.abs(q - qf) > s.reach_tol
    if outside[-1]:
        return float("nan")
    return float(t[np.flatnonzero(outside)[-1] + 1]) if outside.any() else float(t[0])


def _step(x, u, sigma, joint: VSAJoint, h: float, sub: int):
    """``sub`` RK4 steps of ``h`` s under held ``(u, sigma)`` (the comparison's
    :func:`~safe_brachistochrone.experiments.cascade.rk4`): the end state and the largest
    ``|qdot|`` at the substeps."""
    fastest = abs(x[1])
    for _ in range(sub):
        x = rk4(x, u, sigma, joint, h, 1)
        fastest = max(fastest, abs(x[1]))
    return x, fastest


class _Controller:
    """The stiffness and torque of MPC-VST at one control step, and its counters."""

    def __init__(self, setup: OneJointSetup, settings: MPCSettings, problem: MPCProblem):
        self.setup, self.settings, self.problem = setup, settings, problem
        self.joint = setup.joint
        self.K = setup.scenario.K_sigma
        self.ceiling_acts = 0
        s = setup.scenario
        self.sub = max(1, int(round(s.control_dt / s.physics_dt)))
        self.h = s.control_dt / self.sub

    def bound(self, q) -> np.ndarray:
        st = self.settings
        return person_bound(q, self.K, st.person, st.near, st.near_fraction)

    def hold(self, x: np.ndarray, sigma: float) -> float:
        """The rotor torque (N m) that holds the link at ``qf`` once the plan has ended: the
        laws' cascade (a link-torque command ``J_l k_v (v_ref - qdot)``, ``v_ref`` the
        approach ``approach_gain (qf - q)``, realised through the spring by the rotor loop)."""
        s, j = self.setup.scenario, self.joint
        q, qd, th, thd = x
        wb = s.rotor_bandwidth
        v_ref = s.approach_gain * (float(self.problem.qf) - q)
        theta_ref = q + j.link_inertia * s.speed_gain * (v_ref - qd) / sigma
        return j.rotor_inertia * (wb * wb * (theta_ref - th) + 2 * wb * (qd - thd)) + sigma * (
            th - q
        )

    def act(self, x: np.ndarray, t: float, plan: MPCPlan, fallback: bool) -> tuple[float, float]:
        """``(u (N m), sigma (N m/rad))`` applied at time ``t`` (module docstring)."""
        j = self.joint
        u, sigma = plan.controls_at(t)
        # The speed this step can reach: |qdot| plus the largest link acceleration (the
        # spring at sigma_max) over one control step, so the bound holds within the step.
        accel = (j.sigma_max * abs(x[2] - x[0]) + j.damping * abs(x[1])) / j.link_inertia
        speed = abs(float(x[1])) + self.setup.scenario.control_dt * accel
        K_here = float(self.bound(np.array([x[0]]))[0])
        safe = K_here / speed if speed > 0 else j.sigma_max
        planned = sigma = float(np.clip(safe if fallback else sigma, j.sigma_min, j.sigma_max))
        if t >= plan.t0 + plan.T:
            u = self.hold(x, sigma)
        u, sigma, ok = self._bounded(x, self._capped(u, sigma), sigma, K_here)
        if not ok:  # the model's rounds did not settle: the estimate's cap, then again
            sigma = float(np.clip(min(sigma, safe), j.sigma_min, j.sigma_max))
            u, sigma, _ = self._bounded(x, self._capped(u, sigma), sigma, K_here)
        self.ceiling_acts += int(not fallback and sigma < planned)
        return u, sigma

    def _bounded(self, x, u: float, sigma: float, K: float) -> tuple[float, float, bool]:
        """The stiffness lowered until the model's step (the simulator's RK4) keeps ``sigma
        |qdot| <= K`` at its fastest substep (three rounds at most; the torque held within
        the capacity): ``(u, sigma, whether it holds)``; ``sigma_min`` ends the search."""
        j = self.joint
        for _ in range(4):
            _, fastest = _step(x, u, sigma, j, self.h, self.sub)
            if sigma * fastest <= K or sigma <= j.sigma_min:
                return u, sigma, True
            sigma = float(max(K / fastest, j.sigma_min))
            u = self._capped(u, sigma)
        return u, sigma, False

    def _capped(self, u: float, sigma: float) -> float:
        """``u`` (N m) within the capacity at ``sigma``: ``torque_max``, ``c sigma``."""
        j = self.joint
        limit = j.torque_max
        if j.torque_per_stiffness is not None:
            limit = min(limit, j.torque_per_stiffness * sigma)
        return float(np.clip(u, -limit, limit))


def _predict(ctrl: _Controller, x, t, plan, fallback, steps, h, sub):
    """The state one period ahead under the controller's own actions (its model)."""
    for k in range(steps):
        u, sigma = ctrl.act(x, t + k * h * sub, plan, fallback)
        x, _ = _step(x, u, sigma, ctrl.joint, h, sub)
    return x


def simulate_mpc(
    setup: OneJointSetup, settings: MPCSettings | None = None, problem: MPCProblem | None = None
) -> MPCRun:
    """Drive the scenario's joint with MPC-VST (module docstring)."""
    st = MPCSettings() if settings is None else settings
    s, joint = setup.scenario, setup.joint
    if problem is None:
        problem = MPCProblem(
            joint, s.qf, st.N, st.substeps, st.period, sqp_iterations=st.sqp_iterations
        )
    ctrl = _Controller(setup, st, problem)
    deadline = st.period if st.deadline is None else st.deadline
    x = np.array([s.q0, 0.0, s.q0, 0.0])
    K_plan = lambda q: st.margin * ctrl.bound(q)  # noqa: E731
    plan = problem.solve(x, joint.sigma_max, 0.0, K_plan(np.linspace(s.q0, s.qf, st.N + 1)))
    if not plan.success:
        raise InvalidInputError(f"the MPC's first (cold) solve failed: {plan.status}")
    per = max(1, int(round(st.period / s.control_dt)))
    sub = max(1, int(round(s.control_dt / s.physics_dt)))
    h = s.control_dt / sub
    steps = int(round(s.duration / s.control_dt))
    log = np.zeros((steps + 1, 6))
    times, fallback, pending, counts = [], False, None, {"failures": 0, "late": 0}
    latest = plan  # the next warm start: the newest iterate near a plan, or the plan
    for k in range(steps + 1):
        t = k * s.control_dt
        if k % per == 0 and k > 0 and pending is not None:
            plan, fallback = pending
        if k % per == 0 and plan.t0 + plan.T - t > st.stop_horizon + st.period:
            t_next = t + per * s.control_dt
            x_pred = _predict(ctrl, x.copy(), t, plan, fallback, per, h, sub)
            new = problem.solve(x_pred, plan.controls_at(t_next)[1], t_next,
                                K_plan(plan.x[0]), warm=latest)  # fmt: skip
            near = np.all(np.isfinite(new.z)) and new.status != "qp failed"
            if new.success or (near and new.terminal_error < st.iterate_terminal):
                latest = new
            else:
                latest = plan  # the last accepted plan (the one applied)
            times.append((1e3 * new.cpu_time_s, 1e3 * new.solve_time_s))
            late = new.cpu_time_s > deadline
            counts["failures"] += not new.success
            counts["late"] += late and new.success
            pending = (new, False) if new.success and not late else (plan, True)
        u, sigma = ctrl.act(x, t, plan, fallback)
        x_next, fastest = _step(x, u, sigma, joint, h, sub)
        K_true = float(ctrl.bound(np.array([x[0]]))[0])
        log[k] = (t, x[0], x[1], sigma, u, sigma * fastest / K_true)
        x = x_next
    t_log, q, qd, sig, u_log, inj = log.T
    T = time_in_band(t_log, q, qd, s.qf, s)
    upto = t_log <= (T if np.isfinite(T) else t_log[-1])
    return MPCRun(
        t=t_log, q=q, qdot=qd, sigma=sig, u=u_log, injury=inj, T=T,
        max_injury_ratio=float(np.max(inj[upto])),
        resolve_ms=np.asarray(times).reshape(-1, 2)[:, 0],
        resolve_wall_ms=np.asarray(times).reshape(-1, 2)[:, 1],
        fallbacks=counts["failures"] + counts["late"], ceiling_acts=ctrl.ceiling_acts,
        failures=counts["failures"], late=counts["late"],
    )  # fmt: skip


def like_for_like_optimum(setup: OneJointSetup, N: int | None = None) -> tuple[float, float]:
    """The like-for-like optimum: ``(T in the goal band (s), T of the plan (s))``.

    The safe brachistochrone of the same joint (its 10-100 % range, capacity and rate
    bound) under ``sigma |qdot| <= K``, timed by :func:`time_in_band` on its own motion
    (the simulator's model, at the re-check's resolution). Played open loop through the
    simulator instead, it drifts from the plan, and its tail is the cascade's, not the
    optimum's.
    """
    s = setup.scenario
    sol = SafeBrachistochrone(setup.joint, LinearSafety(s.K_sigma), s.q0, s.qf, N=N or s.N).solve()
    t, q, qd = (np.asarray(a, dtype=float).reshape(-1) for a in (sol.t, sol.q, sol.qdot))
    return time_in_band(t, q, qd, s.qf, s), float(sol.T)


def reference_ms(repeat: int = 20) -> float:
    """A fixed reference computation (a 200 x 200 LU solve in numpy), median ms: the
    machine's speed in the same run, to read re-solve times against."""
    rng = np.random.default_rng(0)
    A, b = rng.standard_normal((200, 200)) + 200 * np.eye(200), rng.standard_normal(200)
    samples = []
    for _ in range(repeat):
        start = time.perf_counter()
        np.linalg.solve(A, b)
        samples.append(1e3 * (time.perf_counter() - start))
    return float(np.median(samples))


def mpc_compare_entry(
    setup: OneJointSetup,
    settings: MPCSettings | None = None,
    optimum: tuple[float, float] | None = None,
) -> dict:
    """``compare --json``'s ``laws["MPC-VST"]``: the run against its like-for-like optimum,
    ``optimum = (T in the goal band, T of the plan)`` (s), or
    :func:`like_for_like_optimum` when ``None``."""
    run = simulate_mpc(setup, settings)
    T_opt, T_plan = like_for_like_optimum(setup) if optimum is None else optimum
    ms, nan = run.resolve_ms, float("nan")
    return {
        "T": run.T,
        "T_opt": T_opt,
        "T_opt_plan": T_plan,
        "T_ratio": run.T / T_opt,
        "max_injury_ratio": run.max_injury_ratio,
        "resolve_ms_median": float(np.median(ms)) if ms.size else float("nan"),
        "resolve_ms_p99": float(np.percentile(ms, 99)) if ms.size else float("nan"),
        "resolve_wall_ms_median": float(np.median(run.resolve_wall_ms)) if ms.size else nan,
        "resolve_wall_ms_p99": float(np.percentile(run.resolve_wall_ms, 99)) if ms.size else nan,
        "resolves": int(ms.size),
        "fallbacks": run.fallbacks,
        "failed_resolves": run.failures,
        "late_resolves": run.late,
        "ceiling_acts": run.ceiling_acts,
        "reference_ms": reference_ms(),
    }
