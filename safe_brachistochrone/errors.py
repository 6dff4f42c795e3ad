"""The exceptions of :mod:`safe_brachistochrone`: a branch of :mod:`cforce.errors`' tree.

The whole tree (see :mod:`cforce.errors`)::

    cforce.errors.CForceError
    +-- InvalidInputError (also a ValueError)    name, value    (cforce's class, re-exported)
    +-- ModelError                               name, path     (cforce's class, re-exported)
    +-- cforce.errors.CacheError                 path
    +-- SafeBrachistochroneError
        +-- NonFiniteStateError (also a FloatingPointError)   name, value
        +-- InfeasibleProblem                                 bound
        +-- SolverError                                       solver

:class:`InvalidInputError` and :class:`ModelError` *are* the classes of
:mod:`cforce.errors`: an error raised by ``cforce`` code the closed loop calls
is caught by ``except safe_brachistochrone.errors.InvalidInputError``.
:class:`SafeBrachistochroneError` roots only the errors that exist in this
package alone; catch :class:`~cforce.errors.CForceError` for all of them.
Fields are keyword-only and optional, as in :mod:`cforce.errors`.
"""

from __future__ import annotations

from cforce.errors import CForceError, InvalidInputError, ModelError

__all__ = [
    "InfeasibleProblem",
    "InvalidInputError",
    "ModelError",
    "NonFiniteStateError",
    "SafeBrachistochroneError",
    "SolverError",
]


class SafeBrachistochroneError(CForceError):
    """Base class of the errors only :mod:`safe_brachistochrone` raises."""


class NonFiniteStateError(SafeBrachistochroneError, FloatingPointError):
    """A simulated or given state became NaN or infinite.

    Args:
        message: which state, when.
        name: the state variable (e.g. ``"q"``, ``"theta"``).
        value: its non-finite value.
    """

    def __init__(self, message: str = "", *, name: str | None = None, value: object = None) -> None:
        super().__init__(message)
        self.name = name
        self.value = value


class InfeasibleProblem(SafeBrachistochroneError):
    """An optimal control problem has no solution; the message names the binding bound.

    Args:
        message: why the problem has no solution.
        bound: the bound that cannot be met (e.g. ``"sigma_max"``, ``"HIC"``).
    """

    def __init__(self, message: str = "", *, bound: str | None = None) -> None:
        super().__init__(message)
        self.bound = bound


class SolverError(SafeBrachistochroneError):
    """A numerical solver failed for a reason other than infeasibility.

    Args:
        message: how it failed.
        solver: the solver's name (e.g. ``"ipopt"``) or its return status.
    """

    def __init__(self, message: str = "", *, solver: str | None = None) -> None:
        super().__init__(message)
        self.solver = solver
