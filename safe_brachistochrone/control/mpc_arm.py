"""MPC-VST on the arm: one receding-horizon safe brachistochrone per joint, re-solved at 50 Hz.

:class:`MPCArmLaw` is the stiffness law of MPC-VST for an arm of ``n`` VSA joints. Each
joint ``j`` has its own horizon (:class:`~safe_brachistochrone.control.mpc.MPCProblem`)
on the one-joint :class:`~safe_brachistochrone.hardware.vsa.VSAJoint` of the arm at the
current configuration (:meth:`~safe_brachistochrone.hardware.arm.Arm.vsa_joint`: the link
inertia ``M(q)[j, j]``, the pair's stiffness range, capacity and rate bound), from the
measured joint state to that joint's goal. All units SI.

*Re-solve.* Every ``period`` s (50 Hz) each joint's plan is re-solved from the measured
``(q_j, qdot_j)`` (the rotor is not measured: the spring is taken undeflected, ``theta_j =
q_j``), warm-started from the last accepted plan or a failed re-solve's iterate near one
(``iterate_terminal``): shifted to now while the controller tracks the plans (*Tracking*,
below), as it is otherwise (the measured state is then the last plan's start moved a
little, since the cascade drives the joint); at most ``sqp_iterations`` SQP
steps; after ``cold_after`` failures in a row the joint starts again from a cold solve. The
new plan takes over at the next period, so the solves of a period have one period to finish;
a plan that waited longer (the loop did not call the law meanwhile: its perception fallback)
is dropped. The re-solves of one period run one after another, each timed in CPU
(``time.thread_time``); one is *over budget* when the period's CPU time up to its end
exceeds ``budget`` (the period by default). By default (:attr:`Deadline.NONE`) that is only
counted, so that a run does not depend on the machine's load; with :attr:`Deadline.MEASURED`
such a re-solve is *late* and its joint stays on V-VST until its CPU time has passed in
simulated time. A joint whose plan has ended, within ``band`` of its goal and slower than
``v_band``, is at rest: not re-solved; one that has no accepted plan and is not at rest gets
a cold (IPOPT) solve, timed as a re-solve, at most every ``cold_retry`` s (V-VST holds it
meanwhile). Its horizon is built again when the link inertia at the current configuration
has moved more than ``inertia_tolerance`` from the one it was built on (the build's CPU time
counted in that joint's re-solve).

*Injury bound.* ``sigma_j |qdot_j| <= K_j(q)``, ``K_j`` the joint's allowance tightened by
the perceived distance to the person: ``d`` (rad, C-space) from the centre of the grid cell
holding a configuration to the centre of the nearest cell of the perceived C-obstacle (a
Euclidean distance transform of the grid, made once per new frame), and ``K_j(q) = K_j (f +
(1 - f) min(1, d / near))``, ``f`` the ``near_fraction``
(:func:`~safe_brachistochrone.control.mpc.distance_bound`, the rule of
:func:`~safe_brachistochrone.control.mpc.person_bound`). The plan is made under ``margin
K_j`` at its nodes (the joint's angle along the previous plan, the other joints where they
are now), and accepted only if it keeps ``sigma |qdot| <= K_j(q)`` at its own nodes.

*Stiffness applied* at every control step: the plan's, capped at ``K_j(q) / |qdot_j|``
(the bound at the measured speed; how often it acts is counted), within the joint's range.
*Fallback*: while a joint's re-solve failed or was late, V-VST on the same bound,
``sigma_j = K_j(q) / |qdot_j|`` clipped to V-VST's range (``lo``, 68 %, to 100 %);
counted. Where ``lo`` exceeds ``K_j(q) / |qdot_j|`` the bound cannot hold: counted as
``floor_violations``.

*Tracking* (``settings.track``, while no person is perceived): :meth:`MPCArmLaw.set_point_at`
gives the controllers each planned joint's angle and speed on its plan and its link torque
(the link inertia times the plan's acceleration), which they follow with their own gains
in place of their reference (:class:`~safe_brachistochrone.control.laws.SetPoint`); the
C-force's torque is added and the safety filter clips the sum as for every law. A tracked
joint within ``band`` of its goal at its plan's end is not re-solved for its speed: the
plan's end and the feedback bring it to rest. With a person perceived (the C-force's
repulsion and the tightened bound move the joints off any plan) and untracked, the law
gives the stiffness only and the torque stays the cascade's.
"""

from __future__ import annotations

import functools
import time
from dataclasses import replace

import numpy as np
from scipy.ndimage import distance_transform_edt

from safe_brachistochrone.control.laws import Law, SetPoint, StiffnessLaw
from safe_brachistochrone.control.mpc import MPCPlan, MPCProblem, distance_bound
from safe_brachistochrone.control.mpc_arm_settings import Deadline, MPCArmSettings
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.hardware.vsa import VSAJoint

__all__ = ["BOUND_TOLERANCE", "Deadline", "MPCArmLaw", "MPCArmSettings"]

BOUND_TOLERANCE = 1e-9
"""Relative slack of the bound checks: the rounding of a product and a division. The
solvers' own constraint tolerance (IPOPT's 1e-4 on the scaled ``sigma qdot / K``) is
covered by the plans' ``margin`` (0.5 % below ``K`` by default), not by this slack."""


@functools.lru_cache(maxsize=16)
def _built(joint: VSAJoint, qf: float, N: int, substeps: int, period: float, sqp: int):
    """A joint's horizon, built once per process for the same joint and goal (the build,
    CasADi's derivatives and qpOASES's set-up, takes about 0.7 s of CPU). Never handed out
    itself: :func:`_problem` gives each caller its own copy."""
    return MPCProblem(joint, qf, N, substeps, period, sqp_iterations=sqp)


def _problem(joint: VSAJoint, qf: float, N: int, substeps: int, period: float, sqp: int):
    """A horizon of its own: the built CasADi functions shared, its own qpOASES memory
    (:meth:`MPCProblem.fresh`), so that no joint, trial or test hot-starts from another's."""
    return _built(joint, qf, N, substeps, period, sqp).fresh()


def _joint_values(nq: int, name: str, value) -> np.ndarray:
    """``value`` as ``nq`` finite numbers (for ``K_sigma`` a number stands for all), or
    InvalidInputError naming it."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is not None and a.ndim == 0 and name == "K_sigma":
        a = np.full(nq, float(a))
    if a is None or a.shape != (nq,) or not np.all(np.isfinite(a)):
        raise InvalidInputError(
            f"MPCArmLaw needs {name} as {nq} finite numbers (one per joint), got {value!r}"
        )
    return a


class _Joint:
    """One joint's horizon, plans and counters."""

    def __init__(self, joint: VSAJoint, qf: float, K: float, st: MPCArmSettings) -> None:
        self.qf, self.K, self.st = float(qf), float(K), st
        self.joint = joint
        self.problem: MPCProblem | None = None
        self.plan: MPCPlan | None = None  # the plan applied
        self.latest: MPCPlan | None = None  # the last accepted plan (the next warm start)
        self.pending: tuple[MPCPlan | None, bool, float] | None = None
        self.fallback = False
        self.last_cold = -np.inf
        self.misses = 0  # failed re-solves in a row
        self.busy_until = -np.inf  # measured deadline: an overrun's CPU time, in sim time

    def horizon(self, joint: VSAJoint) -> MPCProblem:
        """The horizon on ``joint`` (the current configuration's), built again when its
        link inertia moved beyond the tolerance."""
        built = self.joint.link_inertia
        if self.problem is None or abs(joint.link_inertia - built) > (
            self.st.inertia_tolerance * built
        ):
            st = self.st
            self.joint = joint
            self.problem = _problem(joint, self.qf, st.N, st.substeps, st.period,
                                    st.sqp_iterations)  # fmt: skip
        return self.problem

    def needs_solve(self, t: float, q: float, qdot: float, tracked: bool = False) -> bool:
        """Whether the joint is re-solved at ``t``: its plan still runs, or it is not at rest
        at its goal (off it by more than ``band``, or faster than ``v_band``). Tracked, a
        joint within ``band`` of its goal at its plan's end is not re-solved however fast:
        the end of the plan it follows, then the controller's feedback, bring it to rest."""
        plan, st = self.plan, self.st
        if self.latest is None and t - self.last_cold < st.cold_retry:
            return False
        if plan is not None and plan.t0 + plan.T - t > st.stop_horizon + st.period:
            return True
        off = abs(q - self.qf) > st.band
        return off or (abs(qdot) > st.v_band and not (tracked and plan is not None))


class MPCArmLaw(StiffnessLaw):
    """MPC-VST's stiffness for the joints of ``arm`` (module docstring).

    A :class:`~safe_brachistochrone.control.laws.StiffnessLaw` that is no map of ``(qdot,
    F_R)``: it overrides the hooks the controllers call for every law,
    :meth:`stiffness_at` (from the time and the measured state), :meth:`for_motion` and
    :meth:`figures`; its range is ``[lo, 1]`` of the arm's 100 %.

    Args:
        arm: the :class:`~safe_brachistochrone.hardware.arm.Arm`.
        q0: the start configuration, rad (where the horizons are first built).
        q_goal: each joint's goal, rad.
        K_sigma: each joint's allowance ``sigma |qdot|``, N m/s (a number or one per joint).
        settings: :class:`MPCArmSettings`.
        grid: the :class:`cforce.CGrid` of the perceived C-obstacles, or ``None`` (no
            person perceived: the bound is ``K_sigma`` everywhere).
        lo: the softest stiffness, a fraction of each joint's 100 % (``None``: the arm's
            ``levels["min"]``, 68 %, V-VST's): the plans' ``sigma_min`` and the clip of
            the stiffness applied, so that the fallback is the package's V-VST.
    """

    name = Law.MPC_VST.value

    def __init__(self, arm, q0, q_goal, K_sigma, settings: MPCArmSettings | None = None,
                 grid=None, lo: float | None = None) -> None:  # fmt: skip
        self.arm, self.grid = arm, grid
        self.lo = float(arm.levels["min"] if lo is None else lo)
        self.settings = st = MPCArmSettings() if settings is None else settings
        q0, q_goal, K = (_joint_values(arm.nq, n, a) for n, a in
                         (("q0", q0), ("q_goal", q_goal), ("K_sigma", K_sigma)))  # fmt: skip
        if not np.all(K > 0):
            raise InvalidInputError(f"MPCArmLaw needs K_sigma > 0 (N m/s), got {K}")
        self.q0, self.q_goal, self.K = q0, q_goal, np.array(K)
        self.joints = [_Joint(self._vsa(j, q0), q_goal[j], K[j], st) for j in range(arm.nq)]
        super().__init__(arm, lo=self.lo, hi=1.0)
        self.sigma_min = np.array([jt.joint.sigma_min for jt in self.joints])
        self.sigma_max = np.array([jt.joint.sigma_max for jt in self.joints])
        self.sigma = self.sigma_max.copy()  # the stiffness applied last
        self.resolve_ms: list[float] = []
        self.failures = self.late = self.ceiling_acts = self.fallback_steps = 0
        self.over_budget = self.busy_periods = 0
        self.bound_rejections = self.floor_violations = self.stale_plans = 0
        self._next = 0.0
        self._started = False
        self._occupied = None
        self._distance = None

    def for_motion(self, q0, q_goal) -> MPCArmLaw:
        """A fresh law of the same set-up for another motion (no plans, no counters)."""
        return MPCArmLaw(self.arm, q0, q_goal, self.K, self.settings, self.grid, self.lo)

    def _vsa(self, j: int, q: np.ndarray) -> VSAJoint:
        """Joint ``j`` at ``q`` as a :class:`VSAJoint` whose softest stiffness is ``lo``'s."""
        joint = self.arm.vsa_joint(j, q)
        lo = self.lo * joint.sigma_max
        if not joint.sigma_min - 1e-9 * joint.sigma_max <= lo <= joint.sigma_max:
            raise InvalidInputError(
                f"MPCArmLaw's lo must lie within joint {j}'s range "
                f"[{joint.sigma_min / joint.sigma_max:.3f}, 1] of 100 %, got {self.lo}"
            )
        return replace(joint, sigma_min=max(lo, joint.sigma_min))

    # -- the perceived distance ---------------------------------------------------------
    def perceive(self, occupied: np.ndarray | None) -> None:
        """Take the perceived C-obstacle (bool, the grid's shape; ``None``: nothing seen)."""
        if occupied is self._occupied:
            return
        self._occupied = occupied
        if occupied is None or self.grid is None or not np.any(occupied):
            self._distance = None
            return
        self._distance = distance_transform_edt(~occupied, sampling=self.grid.cell_size)

    def bound(self, Q: np.ndarray) -> np.ndarray:
        """``K_j(q)`` (N m/s) at configurations ``Q`` (rad, shape ``(m, n)``), shape ``(m, n)``."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        if self._distance is None:
            return np.broadcast_to(self.K, Q.shape).copy()
        d = self._distance[tuple(self.grid.indices_of(Q).T)]
        st = self.settings
        return distance_bound(d[:, None], self.K[None, :], st.near, st.near_fraction)

    # -- the re-solves -------------------------------------------------------------------
    def _solve(self, j: int, t: float, q: np.ndarray, qdot: np.ndarray) -> MPCPlan | None:
        """Joint ``j``'s new plan from the measured state at ``t`` (``None``: none made)."""
        jt, st = self.joints[j], self.settings
        problem = jt.horizon(self._vsa(j, q))
        x0 = np.array([q[j], qdot[j], q[j], qdot[j]])
        warm = jt.latest
        if warm is None:
            jt.last_cold = t
        nodes = np.linspace(q[j], jt.qf, st.N + 1) if warm is None else warm.x[0]
        Q = np.repeat(q[None, :], st.N + 1, axis=0)
        Q[:, j] = nodes
        K = st.margin * self.bound(Q)[:, j]
        # Tracked (settings.track), the joint follows the plan: the measured state is the
        # plan's a period on, so the warm start is the last plan shifted to now and the rate
        # allowance counts from the plan's stiffness now. Untracked, the cascade drives the
        # joint and the measured state is the last plan's start moved a little: the warm
        # start is that plan as it is, the allowance from its first stiffness.
        if warm is None:
            t_warm, sigma0 = t, self.sigma[j]
        elif self.tracked:
            t_warm, sigma0 = t, warm.controls_at(t)[1]
        else:
            t_warm, sigma0 = warm.t0, warm.sigma[0]
        plan = replace(problem.solve(x0, sigma0, t_warm, K, warm=warm), t0=t)
        near = np.all(np.isfinite(plan.z)) and plan.status != "qp failed"
        if plan.success or (near and plan.terminal_error < st.iterate_terminal):
            jt.latest = plan  # an accepted plan, or an iterate near one (real-time iteration)
        jt.misses = 0 if plan.success else jt.misses + 1
        if jt.misses >= st.cold_after:
            jt.latest, jt.misses = None, 0  # start again from a cold solve
        return plan

    def _within_bound(self, j: int, q: np.ndarray, plan: MPCPlan) -> bool:
        """Whether ``plan`` keeps ``sigma |qdot| <= K_j(q)`` at its own nodes (its angles of
        joint ``j``, the others where they are now; to :data:`BOUND_TOLERANCE`); counted in
        ``bound_rejections`` (and as a failed re-solve) when not."""
        Q = np.repeat(q[None, :], plan.x.shape[1], axis=0)
        Q[:, j] = plan.x[0]
        K = self.bound(Q)[:, j]
        ok = bool(np.all(plan.sigma * np.abs(plan.x[1]) <= K * (1 + BOUND_TOLERANCE)))
        self.bound_rejections += not ok
        return ok

    def _update(self, t: float, q: np.ndarray, qdot: np.ndarray) -> None:
        """A period's boundary: the plans solved last period take over; the new re-solves."""
        st = self.settings
        budget = st.period if st.budget is None else st.budget
        measured = st.deadline is Deadline.MEASURED
        spent = 0.0
        for j, jt in enumerate(self.joints):
            if jt.pending is not None:
                new, jt.fallback, made = jt.pending
                jt.pending = None
                if new is not None and t - made > st.period + 1e-9:
                    # solved before a stretch without this law (the loop's perception
                    # fallback): too old to take over
                    new, jt.fallback = None, True
                    self.stale_plans += 1
                jt.plan = new if new is not None else jt.plan
            if measured and t < jt.busy_until - 1e-12:
                jt.fallback = True  # still paying for an overrun: V-VST, not re-solved
                self.busy_periods += 1
                continue
            if not jt.needs_solve(t, q[j], qdot[j], self.tracked):
                continue
            start = time.thread_time()
            plan = self._solve(j, t, q, qdot)
            cpu = time.thread_time() - start
            if not self._started and plan is not None and plan.success:
                jt.plan = plan  # the start-up solve, before the motion, as the one-joint loop's
                continue
            spent += cpu
            self.resolve_ms.append(1e3 * cpu)
            ok = plan is not None and plan.success and self._within_bound(j, q, plan)
            over = spent > budget
            self.over_budget += over
            late = measured and over
            if late:
                jt.busy_until = t + spent  # the overrun holds the joint until it has elapsed
            self.failures += not ok
            self.late += late and ok
            jt.pending = (plan, False, t) if ok and not late else (None, True, t)

    def stiffness(self, qdot, F_R=None) -> np.ndarray:
        """Refused: MPC-VST's stiffness needs the time and the state (:meth:`stiffness_at`)."""
        raise InvalidInputError("MPC-VST is no map of (qdot, F_R): call stiffness_at(t, q, qdot)")

    def stiffness_at(self, t: float, q, qdot, F_R=None, occupied=None) -> np.ndarray:
        """The stiffness (N m/rad per joint) at ``t`` (s) for the measured ``q`` (rad) and
        ``qdot`` (rad/s), with the perceived C-obstacle ``occupied`` (module docstring;
        ``F_R`` is not used: the bound tightens by the distance to ``occupied``)."""
        q, qdot = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
        self.perceive(occupied)
        if t >= self._next - 1e-12:
            self._update(t, q, qdot)
            self._next = t + self.settings.period
            self._started = True
        K_here = self.bound(q[None, :])[0]
        speed = np.abs(qdot)
        safe = np.where(speed > 0, K_here / np.maximum(speed, 1e-300), self.sigma_max)
        sigma = np.empty_like(safe)
        for j, jt in enumerate(self.joints):
            if jt.plan is None or jt.fallback:
                sigma[j] = safe[j]
                self.fallback_steps += jt.fallback
                continue
            planned = jt.plan.controls_at(t)[1]
            if safe[j] < planned:
                self.ceiling_acts += 1
            sigma[j] = min(planned, safe[j])
        self.sigma = np.clip(sigma, self.sigma_min, self.sigma_max)
        # the softest stiffness lifts sigma above K / |qdot|: the bound cannot hold there
        self.floor_violations += int(np.sum(self.sigma > safe * (1 + BOUND_TOLERANCE)))
        return self.sigma.copy()

    @property
    def tracked(self) -> bool:
        """Whether the controller follows the plans now: ``settings.track`` and no person
        perceived (near a person the C-force's repulsion and the tightened bound move the
        joints off their plans; there the cascade's torque drives them, as untracked)."""
        return self.settings.track and self._distance is None

    def set_point_at(self, t: float) -> SetPoint | None:
        """Each planned joint's motion at ``t`` (s) for the controller to follow: the plan's
        angle and speed (linear between its nodes) and its link torque, the link inertia
        times the plan's acceleration on the interval (N m); past the plan's end, at rest
        at the goal with no torque. NaN for a joint without a plan; ``None`` untracked."""
        if not self.tracked:
            return None
        out = np.full((3, len(self.joints)), np.nan)
        for j, jt in enumerate(self.joints):
            plan = jt.plan
            if plan is None:
                continue
            s = (t - plan.t0) / plan.T if plan.T > 0 else 1.0
            if s >= 1.0:
                out[:, j] = (jt.qf, 0.0, 0.0)
                continue
            s, N = max(s, 0.0), plan.N
            k = min(int(s * N), N - 1)
            a, v = s * N - k, plan.x[1]
            q = (1 - a) * plan.x[0, k] + a * plan.x[0, k + 1]
            qdot = (1 - a) * v[k] + a * v[k + 1]
            out[:, j] = (q, qdot, jt.joint.link_inertia * (v[k + 1] - v[k]) * N / plan.T)
        return SetPoint(*out)

    @property
    def fallbacks(self) -> int:
        """Re-solves that left their joint on V-VST: failed or late."""
        return self.failures + self.late

    def figures(self) -> dict:
        """Re-solves, fallbacks (failed, late), the cap's acts and the re-solve CPU time, ms.

        ``fallback_steps`` counts joint-steps on V-VST after a failed or late re-solve, until
        the joint's next accepted one (also while it rests in its goal band, not re-solved);
        ``ceiling_acts`` the joint-steps where the cap lowered the plan's stiffness;
        ``over_budget`` the re-solves that ended beyond the period's CPU budget (late only
        with :attr:`Deadline.MEASURED`), ``busy_periods`` the joint-periods an overrun kept
        on V-VST (measured mode); ``bound_rejections`` the converged plans refused because
        they broke ``sigma |qdot| <= K_j(q)`` at their own nodes (counted as failed);
        ``floor_violations`` the joint-steps where the softest stiffness lifted sigma above
        ``K_j(q) / |qdot_j|`` (the joint too fast for the bound even at its softest: there
        the bound does not hold); ``stale_plans`` the plans dropped because a stretch
        without this law (the loop's perception fallback) made them older than a period."""
        ms = np.asarray(self.resolve_ms)
        return {
            "resolves": int(ms.size),
            "fallbacks": self.fallbacks,
            "failed_resolves": self.failures,
            "late_resolves": self.late,
            "over_budget": self.over_budget,
            "busy_periods": self.busy_periods,
            "bound_rejections": self.bound_rejections,
            "floor_violations": self.floor_violations,
            "stale_plans": self.stale_plans,
            "fallback_steps": self.fallback_steps,
            "ceiling_acts": self.ceiling_acts,
            "resolve_ms_median": float(np.median(ms)) if ms.size else float("nan"),
            "resolve_ms_p99": float(np.percentile(ms, 99)) if ms.size else float("nan"),
        }
