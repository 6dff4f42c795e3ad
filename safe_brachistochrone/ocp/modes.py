"""The named choices of the safe-brachistochrone OCP: start kind, transcription scheme, solver.

Each is a :class:`~cforce.choices.Choice` (a string enum), so that a misspelt mode
raises instead of silently selecting another one.
"""

from __future__ import annotations

from cforce.choices import Choice


class StartKind(Choice):
    """How the motion starts: the initial conditions of the transcribed problem."""

    REST = "rest"
    """At rest at ``q0`` (speeds zero, the spring holding gravity), as a cold solve."""
    STATE = "state"
    """From a given state, fixed by the bounds of the first node, as a re-solve."""


class Scheme(Choice):
    """The transcription of the dynamics (:mod:`safe_brachistochrone.ocp.transcription`)."""

    MULTIPLE_SHOOTING = "multiple_shooting"
    """Direct multiple shooting, each interval integrated by RK4 substeps of the ODE."""
    HERMITE_SIMPSON = "hermite_simpson"
    """Hermite-Simpson collocation with the link accelerations as variables; needs the
    plant's inverse-dynamics residual (no mass-matrix inverse in the graph)."""


class Solver(Choice):
    """The NLP solver a caller picks for :meth:`SafeBrachistochrone.solve` and ``resolve``."""

    IPOPT = "ipopt"
    """IPOPT, interior point (MUMPS)."""
    SQPMETHOD = "sqpmethod"
    """CasADi's ``sqpmethod`` with OSQP as its QP solver."""

    @classmethod
    def unknown(cls, value: object) -> str:
        """The message for a name that is not a solver."""
        return f"solver must be 'ipopt' or 'sqpmethod', got {value!r}"


class SolverProfile(Choice):
    """A solver with one set of options (:mod:`safe_brachistochrone.ocp.solver_options`)."""

    IPOPT = "ipopt"
    """IPOPT from a primal guess, adaptive barrier: the cold solve."""
    IPOPT_WARM = "ipopt-warm"
    """IPOPT from a given primal point with a small initial barrier: the warm re-solve."""
    IPOPT_PRIMAL = "ipopt-primal"
    """IPOPT from a primal point near the optimum without its multipliers (the re-solve on
    a finer collocation mesh): a small initial barrier, the point kept near its bounds."""
    SQP = "sqpmethod"
    """SQP with OSQP, up to 20 steps, OSQP's polishing on: the robust re-solve."""
    SQP_FAST = "sqpmethod-fast"
    """SQP with OSQP, up to 4 steps, no polishing: the warm path of a re-solve."""

    @property
    def solver(self) -> Solver:
        """The solver this profile configures."""
        if self in (SolverProfile.IPOPT, SolverProfile.IPOPT_WARM, SolverProfile.IPOPT_PRIMAL):
            return Solver.IPOPT
        return Solver.SQPMETHOD

    @property
    def plugin(self) -> str:
        """The CasADi ``nlpsol`` plugin name (``"ipopt"`` or ``"sqpmethod"``)."""
        return self.solver.value
