"""The MPC's warm re-solve: a full-step SQP whose QP is built once (real-time iteration).

Each step linearises the NLP ``min f(z) s.t. lbg <= g(z, p) <= ubg, lbx <= z <= ubx`` at
the current point ``z_k`` with multipliers ``lambda_k`` and solves the QP

.. math::
    \\min_{\\Delta} \\; \\tfrac12 \\Delta^T (\\nabla^2_z L(z_k, \\lambda_k) + \\delta I) \\Delta
        + \\nabla f(z_k)^T \\Delta
    \\quad \\text{s.t.} \\quad lbg - g(z_k) \\le \\nabla g(z_k) \\Delta \\le ubg - g(z_k),
    \\; lbx - z_k \\le \\Delta \\le ubx - z_k,

then takes the full step ``z_{k+1} = z_k + Delta`` and the QP's multipliers as
``lambda_{k+1}``: Newton's method on the KKT conditions, quadratically convergent near a
solution whose reduced Hessian is positive definite (Nocedal and Wright, *Numerical
Optimization*, 2nd ed., Theorem 18.4). Started from the previous plan and its
multipliers, one to a few steps per control period suffice; one step per period is
Diehl's real-time iteration (Diehl, Bock and Schloeder, "A real-time iteration scheme for
nonlinear optimization in optimal feedback control", SIAM J. Control Optim. 43(5), 2005).

``L = f + lambda^T g`` is the exact Lagrangian (its Hessian may be indefinite away
from the solution: qpOASES's active-set method needs only the reduced Hessian on the
active constraints' null space to be positive definite, and ``delta`` is a small
regularisation, not a convexification). The QP's sparsity is fixed, so qpOASES
(Ferreau et al., "qpOASES: a parametric active-set algorithm for quadratic
programming", Math. Prog. Comp. 6, 2014) is set up once and its matrices are
re-evaluated from one expanded CasADi function per step; each QP hot-starts from the
previous one's working set, dropped after a failed re-solve (:meth:`SQPStepper.reset`).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import io
import os
import sys
import threading
from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["SQPResult", "SQPStepper"]


@dataclass(frozen=True)
class SQPResult:
    """The end of a run of full SQP steps.

    Attributes:
        z, lam_x, lam_g: the primal-dual point reached.
        g: the constraints at ``z``.
        iterations: QP steps taken.
        converged: the last step's largest component was below the step tolerance.
        qp_ok: every QP was solved.
    """

    z: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    g: np.ndarray
    iterations: int
    converged: bool
    qp_ok: bool


#: One fd swap at a time: file descriptor 1 is the process's, shared by its threads.
_SWAP = threading.Lock()


@functools.cache
def _c_flush():
    """The C library's ``fflush``, loaded once when first needed; a no-op where the process
    cannot load its own C library (``ctypes.CDLL(None)`` fails on Windows)."""
    try:
        flush = ctypes.CDLL(None).fflush
    except (OSError, AttributeError, TypeError):
        return lambda _stream: 0
    return flush


def _quiet(call, sink: int | None = None):
    """``call()`` with its standard output sent to ``sink`` (a file descriptor; standard
    error when ``None``), at both levels that CasADi's plugins print at: the C library's
    file descriptor 1 and Python's ``sys.stdout`` (CasADi's messages go through it).
    qpOASES prints its licence banner each time a solver is set up (discarded: set-ups
    recur after every failed re-solve) and its errors whatever its print level (sent to
    standard error, as ``--json`` output goes to standard output)."""
    flush = _c_flush()
    with _SWAP:
        sys.stdout.flush()
        flush(None)  # what the C library buffered before goes where it was meant to
        saved = os.dup(1)
        python_sink = sys.stderr if sink is None else io.StringIO()
        try:
            os.dup2(2 if sink is None else sink, 1)
            with contextlib.redirect_stdout(python_sink):
                return call()
        finally:
            flush(None)  # what the C library buffered goes to ``sink``, not after it
            os.dup2(saved, 1)
            os.close(saved)


def _without_banner(call):
    """``call()`` with the C library's standard output discarded (:func:`_quiet`)."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        return _quiet(call, devnull)
    finally:
        os.close(devnull)


class SQPStepper:
    """Full SQP steps on ``nlp`` (a CasADi NLP dict with ``x``, ``p``, ``f``, ``g``).

    Args:
        nlp: the problem (its MX graph is expanded to SX before it is differentiated).
        lbx, ubx, lbg, ubg: its bounds.
        regularization: ``delta``, added to the Hessian's diagonal.
    """

    def __init__(self, nlp: dict, lbx, ubx, lbg, ubg, regularization: float = 1e-4) -> None:
        expanded = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]]).expand()
        z, p = ca.SX.sym("z", nlp["x"].size1()), ca.SX.sym("p", nlp["p"].size1())
        f, g = expanded(z, p)
        lam = ca.SX.sym("lam", g.size1())
        hess = ca.hessian(f + ca.dot(lam, g), z)[0]
        jac = ca.jacobian(g, z)
        self._data = ca.Function("qp_data", [z, p, lam], [ca.gradient(f, z), g, jac, hess])
        self._lin = ca.Function("qp_lin", [z, p], [ca.gradient(f, z), g, jac])
        self._g = ca.Function("g", [z, p], [g])
        n = z.size1()
        self._eye = regularization * ca.DM.eye(n)
        h_sparsity = (ca.DM(hess.sparsity(), 1.0) + ca.DM.eye(n)).sparsity()
        self._structure = {"h": h_sparsity, "a": jac.sparsity()}
        self._qp = self._new_qp()
        self.lbx, self.ubx = np.asarray(lbx, float), np.asarray(ubx, float)
        self.lbg, self.ubg = np.asarray(lbg, float), np.asarray(ubg, float)
        # One run at a dummy point sets up the functions' and the QP's work memory, so
        # that the first re-solve of a controller is timed as the later ones.
        self.run(np.zeros(n), np.ones(p.size1()), np.zeros(g.size1()), 2, step_tol=0.0)
        self.reset()  # the dummy point's working set is no start for a real re-solve

    def reset(self) -> None:
        """Set up the QP anew (about 0.1 ms): its next solve starts from an empty working set
        (qpOASES prints its banner again, on standard error)."""
        self._qp = self._new_qp()

    def _new_qp(self) -> ca.Function:
        """A qpOASES QP of the fixed structure, not yet called (its first solve starts
        from an empty working set)."""
        options = {"printLevel": "none", "sparse": False, "error_on_fail": False}
        return _without_banner(lambda: ca.conic("mpc_qp", "qpoases", self._structure, options))

    def run(
        self, z: np.ndarray, p: np.ndarray, lam_g: np.ndarray, iterations: int, step_tol: float
    ) -> SQPResult:
        """At most ``iterations`` full steps from ``(z, lam_g)``; stops once a step's
        largest component is below ``step_tol`` (in the scaled variables).

        CasADi's qpOASES hot-starts every call after the first from the working set of
        the previous call: from the last re-solve's, the QP takes a few ms, from scratch
        about 20 ms (compare's joint, N = 20). With an indefinite Hessian a stale working
        set can end the active-set method at a useless stationary point, so
        :meth:`reset` drops it after a failed re-solve."""
        z = np.clip(np.asarray(z, float), self.lbx, self.ubx)
        lam_g = np.asarray(lam_g, float)
        lam_x = np.zeros_like(z)
        converged, qp_ok, k = False, True, 0
        for k in range(1, iterations + 1):  # noqa: B007 (k is the count taken)
            if k == 1:  # the Hessian of the first step serves the later ones of this run
                grad, g, jac, hess = self._data(z, p, lam_g)
            else:
                grad, g, jac = self._lin(z, p)
            g = np.asarray(g).ravel()
            args = {"h": hess + self._eye, "g": grad, "a": jac, "lba": self.lbg - g,
                    "uba": self.ubg - g, "lbx": self.lbx - z, "ubx": self.ubx - z}  # fmt: skip
            out = _quiet(lambda a=args: self._qp(**a))
            if not self._qp.stats().get("success", False):
                qp_ok = False
                break
            step = np.asarray(out["x"]).ravel()
            z = np.clip(z + step, self.lbx, self.ubx)
            lam_g = np.asarray(out["lam_a"]).ravel()
            lam_x = np.asarray(out["lam_x"]).ravel()
            if float(np.max(np.abs(step))) < step_tol:
                converged = True
                break
        g = np.asarray(self._g(z, p)).ravel()
        return SQPResult(z, lam_x, lam_g, g, k, converged, qp_ok)
