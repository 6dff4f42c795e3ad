"""A per-step safety filter on torque and stiffness, solved exactly in closed form.

At each control step the controller asks for the torque ``tau_C + F_R``
(Arimoto torque plus the repulsive C-force, Section III) and a stiffness law
asks for ``sigma_law`` (Section IV). The filter returns the pair
``(tau, sigma)`` per joint closest to both in the weighted sense

.. math::
    \\min_{\\tau, \\sigma} \\sum_j w_{\\tau,j} (\\tau_j - \\tau_{C,j} - F_{R,j})^2
        + w_{\\sigma,j} (\\sigma_j - \\sigma_{law,j})^2

subject to, for each joint ``j``:

* the injury bound at the measured speed, linear in stiffness: the paper's
  suboptimal rule ``f(sigma, v) = sigma v <= K_sigma`` (Eq. 1) gives the row
  ``|qdot_j| sigma_j <= K_j``, whose coefficient is the measured speed; any
  other injury model enters as ``sigma_j <= sigma_bound_j(|qdot_j|)``;
* the stiffness-dependent torque capacity of the McKibben pair,
  ``|tau_j| <= c_j sigma_j`` (two linear rows, ``c`` the arm's
  ``torque_per_stiffness``, rad);
* the stiffness range ``sigma_lo_j <= sigma_j <= sigma_hi_j`` (N m/rad).

The problem separates into one two-variable QP per joint, whose minimiser
has a closed form (:func:`~safe_brachistochrone.control.filter_qp.closed_form_joint`):
that is the production path
(:attr:`~safe_brachistochrone.control.filter_result.FilterSolver.CLOSED_FORM`,
a few microseconds a step).
:attr:`~safe_brachistochrone.control.filter_result.FilterSolver.OSQP` solves
the same QP with OSQP, set up once and warm-started
(:class:`~safe_brachistochrone.control.filter_osqp.OSQPFilterQP`): the
reference the closed form is tested against; when OSQP does not report
"solved", the closed form answers and the step reports ``fallback = True``.
When no stiffness in the range meets the injury bound (the joint is already
too fast), the bound is relaxed to the softest stiffness, ``sigma_lo``, and
the step reports ``bound_met = False`` for that joint: no stiffness can do
better and only braking can. Every answer meets every bound exactly.

Each step also reports how much it changed the request (``tau_change``,
``sigma_change``, ``active``), which
:class:`~safe_brachistochrone.control.filter_activity.FilterActivity` sums up per run.
"""

from __future__ import annotations

import math
import time

import numpy as np

from safe_brachistochrone.control.filter_osqp import OSQPFilterQP, status_name
from safe_brachistochrone.control.filter_qp import (
    SigmaBound,
    clip_targets,
    closed_form_joint,
    closed_form_solution,
    positive_per_joint,
    tabulated_sigma_bound,
    target_caps,
)
from safe_brachistochrone.control.filter_result import (
    ACTIVE_TOLERANCE,
    FilterResult,
    FilterSolver,
)
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.injury.safety import LinearSafety, Safety


class SafetyFilter:
    """Torque-and-stiffness safety filter of one arm (see the module docstring).

    Args:
        sigma_lo, sigma_hi: stiffness range per joint, N m/rad.
        torque_per_stiffness: ``c``, the torque capacity per unit stiffness, rad
            (``|tau| <= c sigma``).
        K_sigma: the linear injury bound ``sigma |qdot| <= K_sigma`` per joint,
            N m/s (scalar or per joint). Exactly one of ``K_sigma`` and
            ``sigma_bound`` is given.
        sigma_bound: any other injury model: ``sigma_bound(speed)`` returns the
            largest safe stiffness per joint (N m/rad) at ``speed = |qdot|``
            (rad/s); ``inf`` where unbounded.
        weight_tau, weight_sigma: cost weights per joint, 1/(N m)^2 and
            (rad/(N m))^2; default: each term normalised by its range,
            ``1/(c sigma_hi)^2`` and ``1/sigma_hi^2``.
        solver: :class:`~safe_brachistochrone.control.filter_result.FilterSolver`
            (or its name): the closed form (default) or OSQP.
        eps_abs, eps_rel, polishing, max_iter: OSQP settings (its path and :meth:`fresh_solve`).
    """

    def __init__(
        self,
        sigma_lo,
        sigma_hi,
        torque_per_stiffness,
        *,
        K_sigma=None,
        sigma_bound: SigmaBound | None = None,
        weight_tau=None,
        weight_sigma=None,
        eps_abs: float = 1e-6,
        eps_rel: float = 1e-6,
        polishing: bool = False,
        max_iter: int = 4000,
        solver: FilterSolver | str = FilterSolver.CLOSED_FORM,
    ) -> None:
        self.sigma_lo = positive_per_joint(sigma_lo, "sigma_lo")
        n = self.sigma_lo.shape[0]
        self.n = n
        self.sigma_hi = positive_per_joint(sigma_hi, "sigma_hi", n)
        self.capacity = positive_per_joint(torque_per_stiffness, "torque_per_stiffness", n)
        if np.any(self.sigma_lo > self.sigma_hi):
            raise InvalidInputError(
                f"SafetyFilter needs sigma_lo <= sigma_hi, got {self.sigma_lo} and "
                f"{self.sigma_hi} N m/rad"
            )
        if (K_sigma is None) == (sigma_bound is None):
            raise InvalidInputError(
                "SafetyFilter needs exactly one of K_sigma (N m/s) and sigma_bound (callable)"
            )
        self.K_sigma = None if K_sigma is None else positive_per_joint(K_sigma, "K_sigma", n)
        if sigma_bound is not None and not callable(sigma_bound):
            raise InvalidInputError(
                f"sigma_bound must be callable speed -> sigma, got {sigma_bound!r}"
            )
        self.sigma_bound = sigma_bound
        self.weight_tau = (
            1.0 / (self.capacity * self.sigma_hi) ** 2
            if weight_tau is None
            else positive_per_joint(weight_tau, "weight_tau", n)
        )
        self.weight_sigma = (
            1.0 / self.sigma_hi**2
            if weight_sigma is None
            else positive_per_joint(weight_sigma, "weight_sigma", n)
        )
        self.solver = FilterSolver.parse(solver)
        self.settings = {
            "eps_abs": eps_abs,
            "eps_rel": eps_rel,
            "polishing": polishing,
            "max_iter": max_iter,
        }
        self._osqp_qp: OSQPFilterQP | None = None
        if self.solver is FilterSolver.OSQP:
            self._osqp_qp = self.osqp
        self._float_copies()

    @classmethod
    def from_arm(
        cls, arm, *, K_sigma=None, sigma_bound=None, lo: float = 0.3, hi: float = 1.0, **kwargs
    ) -> SafetyFilter:
        """A filter for ``arm`` with the range ``[lo, hi]`` in fractions of each joint's 100 %."""
        if not 0 < lo <= hi <= 1:
            raise InvalidInputError(
                f"need 0 < lo <= hi <= 1 (fractions of 100 %), got lo={lo}, hi={hi}"
            )
        floor = arm.sigma_min / arm.sigma_max
        if np.any(lo < floor - 1e-12):
            raise InvalidInputError(f"lo={lo} is below the actuators' softest setting {floor}")
        return cls(
            lo * arm.sigma_max,
            hi * arm.sigma_max,
            arm.torque_per_stiffness,
            K_sigma=K_sigma,
            sigma_bound=sigma_bound,
            **kwargs,
        )

    @classmethod
    def from_safety(
        cls, arm, safety, *, lo: float = 0.3, hi: float = 1.0, samples: int = 400, **kwargs
    ) -> SafetyFilter:
        """A filter for ``arm`` under a :mod:`safe_brachistochrone.injury.safety` injury model.

        :class:`~safe_brachistochrone.injury.safety.LinearSafety` gives the linear row
        ``sigma |qdot| <= K_sigma``. Any other model gives, per joint, its speed limit
        ``v_max(sigma)`` inverted on a table of ``samples`` stiffnesses
        (:func:`~safe_brachistochrone.control.filter_qp.tabulated_sigma_bound`),
        ``sigma_lo`` where no entry is safe.
        """
        if not isinstance(safety, Safety):
            raise InvalidInputError(f"safety must be a Safety (LinearSafety, ...), got {safety!r}")
        if isinstance(safety, LinearSafety):
            return cls.from_arm(arm, K_sigma=float(safety.K_sigma), lo=lo, hi=hi, **kwargs)
        sigma_bound = tabulated_sigma_bound(arm, safety, lo, hi, samples)
        return cls.from_arm(arm, sigma_bound=sigma_bound, lo=lo, hi=hi, **kwargs)

    @property
    def osqp(self) -> OSQPFilterQP:
        """The same QP set up in OSQP (built on first use)."""
        if self._osqp_qp is None:
            self._osqp_qp = OSQPFilterQP(
                self.sigma_lo,
                self.sigma_hi,
                self.capacity,
                self.K_sigma,
                self.weight_tau,
                self.weight_sigma,
                self.settings,
            )
        return self._osqp_qp

    def _float_copies(self) -> None:
        """Python-float copies of the constants, for the hot path of :meth:`filter`."""
        self._lo_list = self.sigma_lo.tolist()
        self._hi_list = self.sigma_hi.tolist()
        self._cap_list = self.capacity.tolist()
        self._K_list = None if self.K_sigma is None else self.K_sigma.tolist()
        self._wt_list = self.weight_tau.tolist()
        self._ws_list = self.weight_sigma.tolist()
        self._caps = target_caps(self.capacity, self.sigma_lo, self.sigma_hi, self.K_sigma)
        self._tau_tol = (ACTIVE_TOLERANCE * self.capacity * self.sigma_hi).tolist()
        self._sigma_tol = (ACTIVE_TOLERANCE * self.sigma_hi).tolist()

    # -- one step -------------------------------------------------------------

    def injury_limit(self, qdot) -> tuple[np.ndarray, np.ndarray]:
        """The largest stiffness (N m/rad) the bound allows at ``|qdot|``, and where it is met.

        Where that limit is below ``sigma_lo`` the bound cannot be met; the
        limit is then ``sigma_lo`` and ``met`` is ``False``.
        """
        limit = self._raw_limit(np.abs(self._joint(qdot, "qdot")))
        met = limit >= self.sigma_lo
        return np.maximum(limit, self.sigma_lo), met

    def _raw_limit(self, speed: np.ndarray) -> np.ndarray:
        if self.K_sigma is not None:
            limit = np.full(self.n, np.inf)
            np.divide(self.K_sigma, speed, out=limit, where=speed > 0)
            return limit
        limit = np.array(self.sigma_bound(speed), dtype=float)
        if limit.shape != (self.n,) or np.isnan(limit).any():
            raise InvalidInputError(
                f"sigma_bound must return {self.n} stiffness values (N m/rad), got {limit!r}"
            )
        return limit

    def filter(self, tau_C, F_R, sigma_law, qdot) -> FilterResult:
        """Filter one step.

        Args:
            tau_C: the free-motion controller's torque, N m, per joint.
            F_R: the repulsive C-force, N m, per joint (zeros when nothing is seen).
            sigma_law: the stiffness law's reference, N m/rad, per joint.
            qdot: the measured joint speed, rad/s, per joint.

        Non-finite inputs are refused; any finite one gives an answer within the bounds
        (:func:`~safe_brachistochrone.control.filter_qp.clip_targets`). Python floats: faster.
        """
        start = time.perf_counter()
        tc, fr, sl, qd = self._step_lists(tau_C, F_R, sigma_law, qdot)
        status, fallback, iterations, raw_violation = "closed form", False, 0, 0.0
        if self.solver is FilterSolver.CLOSED_FORM:
            tau, sigma, met, d_tau, d_sigma, active = self._closed_form_step(tc, fr, sl, qd)
        else:
            tau, sigma, met, status_val, iterations, raw_violation, fallback = self._osqp_step(
                tc, fr, sl, qd
            )
            status = f"{status_name(status_val)}: closed-form fallback" if fallback else "solved"
            d_tau, d_sigma, active = self._changes(tau, sigma, tc, fr, sl)
        return FilterResult(
            tau=np.array(tau),
            sigma=np.array(sigma),
            status=status,
            fallback=fallback,
            bound_met=np.array(met),
            iterations=iterations,
            raw_violation=raw_violation,
            solve_time_s=time.perf_counter() - start,
            tau_change=d_tau,
            sigma_change=d_sigma,
            active=active,
        )

    def _closed_form_step(self, tc, fr, sl, qd):
        """The production path, one loop over the joints (lists of floats in and out).

        Returns ``tau, sigma, met, tau_change, sigma_change, active``: the targets
        clipped as :func:`~safe_brachistochrone.control.filter_qp.clip_targets` does,
        the injury limit, then :func:`~safe_brachistochrone.control.filter_qp.closed_form_joint`.
        """
        t_cap, s_cap, v_cap = self._caps
        lo, hi, cap, wt, ws, K = (
            self._lo_list,
            self._hi_list,
            self._cap_list,
            self._wt_list,
            self._ws_list,
            self._K_list,
        )
        tt, st_ = self._tau_tol, self._sigma_tol
        limits = None if K is not None else self._raw_limit(np.abs(np.array(qd))).tolist()
        tau, sigma, met = [], [], []
        d_tau = d_sigma = 0.0
        active = False
        for j in range(self.n):
            td = min(max(tc[j] + fr[j], -t_cap[j]), t_cap[j])
            sd = min(max(sl[j], -s_cap[j]), s_cap[j])
            if K is None:
                limit = limits[j]
            else:
                v = min(abs(qd[j]), v_cap[j])
                limit = K[j] / v if v > 0.0 else math.inf
            low = lo[j]
            met.append(limit >= low)
            t, s = closed_form_joint(td, sd, low, min(max(limit, low), hi[j]), cap[j], wt[j], ws[j])
            tau.append(t)
            sigma.append(s)
            dt, ds = abs(t - tc[j] - fr[j]), abs(s - sl[j])
            active = active or dt > tt[j] or ds > st_[j]
            d_tau, d_sigma = max(d_tau, dt), max(d_sigma, ds)
        return tau, sigma, met, d_tau, d_sigma, active

    def _osqp_step(self, tc, fr, sl, qd):
        """The reference path: OSQP warm-started, the closed form where it fails.

        Returns ``tau, sigma, met, status_val, iterations, raw_violation, fallback``
        (``fallback``: the closed form answered).
        """
        n, lo, hi = self.n, self._lo_list, self._hi_list
        tau_d, sd, speed = clip_targets(tc, fr, sl, qd, self._caps)
        K = self._K_list
        if K is None:
            limit = self._raw_limit(np.array(speed)).tolist()
        else:
            limit = [K[j] / v if v > 0.0 else math.inf for j, v in enumerate(speed)]
        met = [limit[j] >= lo[j] for j in range(n)]
        upper = [min(max(limit[j], lo[j]), hi[j]) for j in range(n)]
        status_val, iterations, tau, sigma, raw_violation = self.osqp.solve(
            tau_d, sd, speed, limit, met, upper
        )
        if tau is None:
            tau, sigma = self._closed_form_lists(tau_d, sd, upper)
            return tau, sigma, met, status_val, iterations, raw_violation, True
        return tau.tolist(), sigma.tolist(), met, status_val, iterations, raw_violation, False

    __call__ = filter

    def _changes(self, tau, sigma, tc, fr, sl) -> tuple[float, float, bool]:
        """The largest torque (N m) and stiffness (N m/rad) change, and whether the filter acted."""
        tt, st_ = self._tau_tol, self._sigma_tol
        d_tau = d_sigma = 0.0
        active = False
        for j in range(self.n):
            dt = abs(tau[j] - tc[j] - fr[j])
            ds = abs(sigma[j] - sl[j])
            active = active or dt > tt[j] or ds > st_[j]
            d_tau = max(d_tau, dt)
            d_sigma = max(d_sigma, ds)
        return d_tau, d_sigma, active

    def _closed_form_lists(self, tau_d, sigma_d, upper) -> tuple[list[float], list[float]]:
        """:func:`~safe_brachistochrone.control.filter_qp.closed_form_joint` joint by joint."""
        lo, cap, wt, ws = self._lo_list, self._cap_list, self._wt_list, self._ws_list
        tau, sigma = [], []
        for j in range(self.n):
            t, s = closed_form_joint(tau_d[j], sigma_d[j], lo[j], upper[j], cap[j], wt[j], ws[j])
            tau.append(t)
            sigma.append(s)
        return tau, sigma

    def _step_lists(self, tau_C, F_R, sigma_law, qdot) -> list[list[float]]:
        """The step's four inputs as lists of floats, each refused by name when malformed."""
        try:
            step = np.array((tau_C, F_R, sigma_law, qdot), dtype=float)
        except ValueError:
            step = None
        if step is None or step.shape != (4, self.n):
            self._check_each(tau_C, F_R, sigma_law, qdot)
        lists = step.tolist()
        # A sum of finite numbers is finite unless it overflows: then each is checked.
        if not math.isfinite(sum(lists[0]) + sum(lists[1]) + sum(lists[2]) + sum(lists[3])):
            self._check_each(tau_C, F_R, sigma_law, qdot)
        return lists

    def _check_each(self, tau_C, F_R, sigma_law, qdot) -> None:
        """Refuse a malformed or non-finite input by its name."""
        names = ("tau_C", "F_R", "sigma_law", "qdot")
        for value, name in zip((tau_C, F_R, sigma_law, qdot), names, strict=True):
            self._joint(value, name)

    def _targets(self, tau_C, F_R, sigma_law, qdot):
        """The step's targets and bounds as arrays: ``tau_d, sigma_d, speed, limit, met``."""
        tau_d = self._joint(tau_C, "tau_C") + self._joint(F_R, "F_R")
        sigma_d = self._joint(sigma_law, "sigma_law")
        speed = np.abs(self._joint(qdot, "qdot"))
        limit, met = self.injury_limit(speed)
        return tau_d, sigma_d, speed, limit, met

    def reference(self, tau_C, F_R, sigma_law, qdot) -> tuple[np.ndarray, np.ndarray]:
        """The same step's QP solved by enumerating its active sets
        (:func:`~safe_brachistochrone.control.filter_qp.closed_form_solution`): ``(tau, sigma)``."""
        tau_d, sigma_d, _, limit, _ = self._targets(tau_C, F_R, sigma_law, qdot)
        upper = np.minimum(limit, self.sigma_hi)
        return closed_form_solution(
            tau_d, sigma_d, self.sigma_lo, upper, self.capacity, self.weight_tau, self.weight_sigma
        )

    def fresh_solve(self, tau_C, F_R, sigma_law, qdot) -> tuple[np.ndarray, np.ndarray]:
        """The same step solved by a newly set-up OSQP problem (the benchmark's baseline)."""
        return self.osqp.fresh_solve(*self._targets(tau_C, F_R, sigma_law, qdot))

    def _joint(self, value, name: str) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        if arr.shape != (self.n,):
            raise InvalidInputError(
                f"{name} must have one entry per joint ({self.n}), got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"{name} must be finite, got {arr}")
        return arr
