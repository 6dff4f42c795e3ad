"""The safety filter's QP solved by OSQP: the reference the closed form is tested against.

:class:`OSQPFilterQP` sets the filter's problem up once
(:mod:`safe_brachistochrone.control.filter_qp` gives its normalised rows),
and at each step updates the linear cost ``q``, the injury rows' bounds and,
under the linear rule, the speed coefficients of ``A`` in place, then solves
warm-started (OSQP: Stellato et al., Math. Prog. Comp. 2020). Its answer is
projected onto the constraints (a correction of the order of OSQP's tolerance,
reported as ``raw_violation``). :meth:`OSQPFilterQP.fresh_solve` sets up a new
problem for one step: the baseline of ``safe-brachistochrone bench filter``.
"""

from __future__ import annotations

import math

import numpy as np
import osqp
import scipy.sparse as sp

from safe_brachistochrone.control.filter_qp import (
    compiled_core,
    constraint_matrix,
    initial_bounds,
)

SOLVED = osqp.SolverStatus.OSQP_SOLVED


def status_name(status_val: int) -> str:
    """OSQP's name of a status value (``"OSQP_SOLVED"``, ``"OSQP_MAX_ITER_REACHED"``, ...)."""
    return osqp.SolverStatus(status_val).name


class OSQPFilterQP:
    """The filter's QP of ``n`` joints, set up once in OSQP.

    Args:
        sigma_lo, sigma_hi: stiffness range per joint, N m/rad.
        capacity: ``c`` per joint, rad (``|tau| <= c sigma``).
        K_sigma: the linear injury bound per joint, N m/s, or ``None`` (a
            stiffness bound given per step instead).
        weight_tau, weight_sigma: the cost weights per joint, 1/(N m)^2 and (rad/(N m))^2.
        settings: OSQP settings (``eps_abs``, ``eps_rel``, ``polishing``, ``max_iter``).
    """

    def __init__(self, sigma_lo, sigma_hi, capacity, K_sigma, weight_tau, weight_sigma, settings):
        n = sigma_lo.shape[0]
        self.n = n
        self.settings = dict(settings, verbose=False)
        A, self._injury_idx = constraint_matrix(n)
        self._A = A
        self._A_data = A.data.copy()
        self._tau_scale = capacity * sigma_hi
        self._sigma_hi = sigma_hi
        self._P_diag = 2.0 * np.r_[weight_tau * self._tau_scale**2, weight_sigma * sigma_hi**2]
        self._P = sp.diags(self._P_diag).tocsc()
        self._l, self._u = initial_bounds(sigma_lo / sigma_hi)
        self._q = np.zeros(2 * n)
        self._solver = osqp.OSQP()
        self._solver.setup(
            self._P, self._q, A, self._l, self._u, warm_starting=True, **self.settings
        )
        self._infinity = self._solver.constant("OSQP_INFTY")
        np.clip(self._l, -self._infinity, self._infinity, out=self._l)
        np.clip(self._u, -self._infinity, self._infinity, out=self._u)
        # Python-float copies of the constants, for the per-step loops.
        self._lo = sigma_lo.tolist()
        self._hi = sigma_hi.tolist()
        self._cap = capacity.tolist()
        self._lo_n = (sigma_lo / sigma_hi).tolist()
        self._q_tau = (-self._P_diag[:n] / self._tau_scale).tolist()
        self._q_sigma = (-self._P_diag[n:] / sigma_hi).tolist()
        self._ts = self._tau_scale.tolist()
        self._coef = None if K_sigma is None else (sigma_hi / K_sigma).tolist()
        self._idx = self._injury_idx.tolist()
        # The compiled solver for the hot path; the public path if it is absent.
        self._core = compiled_core(self._solver)

    def solve(self, tau_d, sigma_d, speed, limit, met, upper):
        """One warm-started step (lists of floats per joint).

        ``upper`` is the step's largest stiffness per joint, N m/rad. Returns
        ``(status_val, iterations, tau, sigma, raw_violation)``; ``tau`` and
        ``sigma`` are ``None`` when OSQP did not report a finite, solved answer.
        """
        self._update(tau_d, sigma_d, speed, limit, met)
        status_val, iterations, x = self._solve()
        xs = np.asarray(x, dtype=float).tolist()
        if status_val != SOLVED or not all(math.isfinite(v) for v in xs):
            return status_val, iterations, None, None, math.nan
        return (status_val, iterations, *self._project(xs, upper))

    def _update(self, tau_d, sigma_d, speed, limit, met) -> None:
        """Write the step's linear cost, injury-row bounds and (linear rule) coefficients."""
        n, lo, hi = self.n, self._lo, self._hi
        q, u, A_data = self._q, self._u, self._A_data
        for j in range(n):
            q[j] = self._q_tau[j] * tau_d[j]
            q[n + j] = self._q_sigma[j] * sigma_d[j]
            if self._coef is not None:
                coef = speed[j] * self._coef[j]
                A_data[self._idx[j]] = coef
                u[3 * n + j] = 1.0 if met[j] else self._lo_n[j] * coef
            else:
                u[3 * n + j] = min(max(limit[j], lo[j]) / hi[j], self._infinity)

    def _solve(self) -> tuple[int, int, np.ndarray]:
        """Hand the updated data to OSQP and solve warm-started: status value, iterations, ``x``."""
        q, u, A_data = self._q, self._u, self._A_data
        linear = self._coef is not None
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
        n, lo, cap_c = self.n, self._lo, self._cap
        tau_l = [xs[j] * self._ts[j] for j in range(n)]
        sig_l = [xs[n + j] * self._hi[j] for j in range(n)]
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

    def fresh_solve(self, tau_d, sigma_d, speed, limit, met) -> tuple[np.ndarray, np.ndarray]:
        """The same step (numpy arrays per joint) solved by a newly set-up OSQP problem."""
        n = self.n
        data = self._A.data.copy()
        u = self._u.copy()
        if self._coef is not None:
            coef = speed * np.asarray(self._coef)
            data[self._injury_idx] = coef
            u[3 * n :] = np.where(met, 1.0, np.asarray(self._lo_n) * coef)
        else:
            u[3 * n :] = np.minimum(np.maximum(limit, self._lo) / self._sigma_hi, self._infinity)
        A = sp.csc_matrix((data, self._A.indices, self._A.indptr), shape=self._A.shape)
        q = -self._P_diag * np.r_[tau_d / self._tau_scale, sigma_d / self._sigma_hi]
        solver = osqp.OSQP()
        solver.setup(self._P, q, A, self._l, u, **self.settings)
        x = np.array(solver.solve(raise_error=False).x)
        return x[:n] * self._tau_scale, x[n:] * self._sigma_hi
