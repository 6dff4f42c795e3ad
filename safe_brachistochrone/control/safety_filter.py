"""A per-step safety filter on torque and stiffness: one small OSQP problem, built once.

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

The QP is set up once (OSQP, Stellato et al., Math. Prog. Comp. 2020);
each step updates the linear cost ``q``, the bounds ``l, u`` and the speed
entries of ``A`` in place and solves warm-started. When no stiffness in the
range meets the injury bound (the joint is already too fast), the bound is
relaxed to the softest stiffness, ``sigma_lo``, and the step reports
``bound_met = False`` for that joint: no stiffness can do better and only
braking can. When OSQP does not report "solved", the exact closed-form
solution (:func:`~safe_brachistochrone.control.filter_qp.closed_form_solution`)
is used and the step reports ``fallback = True``. OSQP's answer is then
projected onto the constraints (a correction of the order of its tolerance,
reported as ``raw_violation``), so the returned ``(tau, sigma)`` meets every
bound exactly.

Its accuracy against the exact minimiser is measured in docs/section4_vst.rst.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from safe_brachistochrone.control.filter_qp import (
    SigmaBound,
    clip_targets,
    closed_form_solution,
    compiled_core,
    constraint_matrix,
    initial_bounds,
    positive_per_joint,
    tabulated_sigma_bound,
    target_caps,
)
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.injury.safety import LinearSafety, Safety

_SOLVED = osqp.SolverStatus.OSQP_SOLVED


@dataclass(frozen=True)
class FilterResult:
    """One filtered step.

    Attributes:
        tau: joint torque to apply, N m.
        sigma: joint stiffness to apply, N m/rad.
        status: OSQP's status string (``"solved"``) or why the fallback ran.
        fallback: ``True`` when the closed form replaced OSQP's answer.
        bound_met: per joint, ``False`` where no stiffness in range meets the
            injury bound at this speed (``sigma`` is then ``sigma_lo``).
        iterations: OSQP iterations.
        raw_violation: largest constraint violation of OSQP's raw answer,
            before the projection (N m or N m/rad; about OSQP's ``eps_abs``).
        solve_time_s: wall time of the update and solve, s.
    """

    tau: np.ndarray
    sigma: np.ndarray
    status: str
    fallback: bool
    bound_met: np.ndarray
    iterations: int
    raw_violation: float
    solve_time_s: float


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
        eps_abs, eps_rel, polishing, max_iter: OSQP settings.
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
        self._setup(eps_abs, eps_rel, polishing, max_iter)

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

    # -- set-up (the normalised problem: see safe_brachistochrone.control.filter_qp) ----

    def _setup(self, eps_abs: float, eps_rel: float, polishing: bool, max_iter: int) -> None:
        n = self.n
        A, self._injury_idx = constraint_matrix(n)
        self._A = A
        self._A_data = A.data.copy()
        self._tau_scale = self.capacity * self.sigma_hi
        self._P_diag = (
            2.0 * np.r_[self.weight_tau * self._tau_scale**2, self.weight_sigma * self.sigma_hi**2]
        )
        self._P = sp.diags(self._P_diag).tocsc()
        self._lo_n = self.sigma_lo / self.sigma_hi
        self._l, self._u = initial_bounds(self._lo_n)
        self._q = np.zeros(2 * n)
        self._q_tau = -self._P_diag[:n] / self._tau_scale
        self._q_sigma = -self._P_diag[n:] / self.sigma_hi
        self.settings = {
            "eps_abs": eps_abs,
            "eps_rel": eps_rel,
            "polishing": polishing,
            "max_iter": max_iter,
            "verbose": False,
        }
        self._solver = osqp.OSQP()
        self._solver.setup(
            self._P, self._q, A, self._l, self._u, warm_starting=True, **self.settings
        )
        infinity = self._solver.constant("OSQP_INFTY")
        self._infinity = infinity
        self._ones = np.ones(self.n)
        self._coef_scale = None if self.K_sigma is None else self.sigma_hi / self.K_sigma
        self._float_copies()
        np.clip(self._l, -infinity, infinity, out=self._l)
        np.clip(self._u, -infinity, infinity, out=self._u)
        # The compiled solver for the hot path; the public path if it is absent.
        self._core = compiled_core(self._solver)

    def _float_copies(self) -> None:
        """Python-float copies of the constants, for the hot path of :meth:`filter`."""
        self._lo_list = self.sigma_lo.tolist()
        self._hi_list = self.sigma_hi.tolist()
        self._cap_list = self.capacity.tolist()
        self._K_list = None if self.K_sigma is None else self.K_sigma.tolist()
        self._coef_list = None if self._coef_scale is None else self._coef_scale.tolist()
        self._lo_n_list = self._lo_n.tolist()
        self._q_tau_list = self._q_tau.tolist()
        self._q_sigma_list = self._q_sigma.tolist()
        self._tau_scale_list = self._tau_scale.tolist()
        self._injury_idx_list = self._injury_idx.tolist()
        self._caps = target_caps(self.capacity, self.sigma_lo, self.sigma_hi, self.K_sigma)

    def _rows(
        self, speed: np.ndarray, limit: np.ndarray, met: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Coefficient and bound of the injury rows (normalised, see above)."""
        if self.K_sigma is not None:
            coef = speed * self._coef_scale
            bound = np.where(met, 1.0, self._lo_n * coef)
        else:
            coef = self._ones
            bound = np.minimum(limit / self.sigma_hi, self._infinity)
        return coef, bound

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
        n = self.n
        # `reference` and `fresh_solve` compute the same QP with numpy.
        tc, fr, sd, qd = self._step_lists(tau_C, F_R, sigma_law, qdot)
        lo, hi = self._lo_list, self._hi_list
        linear = self.K_sigma is not None
        tau_d, sd, speed = clip_targets(tc, fr, sd, qd, self._caps)
        if linear:
            K = self._K_list
            limit = [K[j] / sp_ if sp_ > 0.0 else math.inf for j, sp_ in enumerate(speed)]
        else:
            limit = self._raw_limit(np.array(speed)).tolist()
        met = [limit[j] >= lo[j] for j in range(n)]
        upper = [min(max(limit[j], lo[j]), hi[j]) for j in range(n)]
        self._update(tau_d, sd, speed, limit, met, linear)
        status_val, iterations, x = self._solve(linear)
        xs = np.asarray(x, dtype=float).tolist()
        ok = status_val == _SOLVED and all(math.isfinite(v) for v in xs)
        if ok:
            status = "solved"
            tau, sigma, raw_violation = self._project(xs, upper)
        else:
            status = f"OSQP status {osqp.SolverStatus(status_val).name}: closed-form fallback"
            raw_violation = float("nan")
            tau, sigma = self._closed_form(np.array(tau_d), np.array(sd), np.array(upper))
        return FilterResult(
            tau=tau,
            sigma=sigma,
            status=status,
            fallback=not ok,
            bound_met=np.array(met),
            iterations=iterations,
            raw_violation=raw_violation,
            solve_time_s=time.perf_counter() - start,
        )

    __call__ = filter

    def _step_lists(self, tau_C, F_R, sigma_law, qdot) -> list[list[float]]:
        """The step's four inputs as lists of floats, each refused by name when malformed."""
        try:
            step = np.array((tau_C, F_R, sigma_law, qdot), dtype=float)
        except ValueError:
            step = None
        if step is None or step.shape != (4, self.n) or not np.isfinite(step).all():
            names = ("tau_C", "F_R", "sigma_law", "qdot")
            for value, name in zip((tau_C, F_R, sigma_law, qdot), names, strict=True):
                self._joint(value, name)
        return step.tolist()

    def _update(self, tau_d, sd, speed, limit, met, linear: bool) -> None:
        """Write the step's linear cost, injury-row bounds and (linear rule) coefficients."""
        n, lo, hi = self.n, self._lo_list, self._hi_list
        q, u, A_data = self._q, self._u, self._A_data
        qt, qs = self._q_tau_list, self._q_sigma_list
        for j in range(n):
            q[j] = qt[j] * tau_d[j]
            q[n + j] = qs[j] * sd[j]
            if linear:
                coef = speed[j] * self._coef_list[j]
                A_data[self._injury_idx_list[j]] = coef
                u[3 * n + j] = 1.0 if met[j] else self._lo_n_list[j] * coef
            else:
                u[3 * n + j] = min(max(limit[j], lo[j]) / hi[j], self._infinity)

    def _solve(self, linear: bool) -> tuple[int, int, np.ndarray]:
        """Hand the updated data to OSQP and solve warm-started: status value, iterations, ``x``."""
        q, u, A_data = self._q, self._u, self._A_data
        core = self._core
        if core is not None:
            # The bounds are kept within +-OSQP_INFTY, as OSQP.update would clamp them.
            core.update_data_vec(q=q, l=None, u=u)
            if linear:  # the speed is a coefficient of A: new values, same sparsity
                core.update_data_mat(P_x=None, P_i=None, A_x=A_data, A_i=None)
            core.solve()
            info = core.info
            x = core.solution.x
        else:
            if linear:
                self._solver.update(q=q, u=u, Ax=A_data)
            else:
                self._solver.update(q=q, u=u)
            result = self._solver.solve(raise_error=False)
            info = result.info
            x = result.x
        return info.status_val, int(info.iter), x

    def _project(self, xs: list[float], upper: list[float]) -> tuple[np.ndarray, np.ndarray, float]:
        """OSQP's normalised answer in N m and N m/rad, projected onto the constraints.

        Returns ``(tau, sigma, raw_violation)``: the projection moves the answer by
        about OSQP's tolerance, and ``raw_violation`` is the largest violation before it.
        """
        n, lo, cap_c = self.n, self._lo_list, self._cap_list
        ts, sh = self._tau_scale_list, self._hi_list
        tau_l = [xs[j] * ts[j] for j in range(n)]
        sig_l = [xs[n + j] * sh[j] for j in range(n)]
        raw_violation = 0.0
        for j in range(n):
            raw_violation = max(
                raw_violation,
                lo[j] - sig_l[j],
                sig_l[j] - upper[j],
                abs(tau_l[j]) - cap_c[j] * sig_l[j],
            )
            sig_l[j] = min(max(sig_l[j], lo[j]), upper[j])
            c = cap_c[j] * sig_l[j]
            tau_l[j] = min(max(tau_l[j], -c), c)
        return np.array(tau_l), np.array(sig_l), raw_violation

    def reference(self, tau_C, F_R, sigma_law, qdot) -> tuple[np.ndarray, np.ndarray]:
        """The exact solution of the same step's QP (closed form), for checks: ``(tau, sigma)``."""
        tau_d = self._joint(tau_C, "tau_C") + self._joint(F_R, "F_R")
        limit, _ = self.injury_limit(qdot)
        upper = np.minimum(limit, self.sigma_hi)
        sigma_d = self._joint(sigma_law, "sigma_law")
        return self._closed_form(tau_d, sigma_d, upper)

    def _closed_form(self, tau_d, sigma_d, upper) -> tuple[np.ndarray, np.ndarray]:
        """The exact minimiser for these targets and upper stiffness bounds: ``(tau, sigma)``."""
        return closed_form_solution(
            tau_d, sigma_d, self.sigma_lo, upper, self.capacity, self.weight_tau, self.weight_sigma
        )

    def fresh_solve(self, tau_C, F_R, sigma_law, qdot) -> tuple[np.ndarray, np.ndarray]:
        """The same step solved by a newly set-up OSQP problem (the benchmark's baseline)."""
        n = self.n
        tau_d = self._joint(tau_C, "tau_C") + self._joint(F_R, "F_R")
        sigma_d = self._joint(sigma_law, "sigma_law")
        speed = np.abs(self._joint(qdot, "qdot"))
        limit, met = self.injury_limit(speed)
        coef, bound = self._rows(speed, limit, met)
        data = self._A.data.copy()
        data[self._injury_idx] = coef
        u = self._u.copy()
        u[3 * n :] = bound
        A = sp.csc_matrix((data, self._A.indices, self._A.indptr), shape=self._A.shape)
        q = -self._P_diag * np.r_[tau_d / self._tau_scale, sigma_d / self.sigma_hi]
        solver = osqp.OSQP()
        solver.setup(self._P, q, A, self._l, u, **self.settings)
        x = np.array(solver.solve(raise_error=False).x)
        return x[:n] * self._tau_scale, x[n:] * self.sigma_hi

    def _joint(self, value, name: str) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        if arr.shape != (self.n,):
            raise InvalidInputError(
                f"{name} must have one entry per joint ({self.n}), got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"{name} must be finite, got {arr}")
        return arr
