"""The exceptions of :mod:`safe_brachistochrone`, rooted at :class:`SafeBrachistochroneError`."""

from __future__ import annotations


class SafeBrachistochroneError(Exception):
    """Base class of every error raised by :mod:`safe_brachistochrone`."""


class InvalidInputError(SafeBrachistochroneError, ValueError):
    """An argument has the wrong shape, type or value; the message names it."""


class ModelError(SafeBrachistochroneError):
    """A robot or actuator description is missing, broken or physically out of range."""


class NonFiniteStateError(SafeBrachistochroneError, FloatingPointError):
    """A simulated or given state became NaN or infinite."""


class InfeasibleProblem(SafeBrachistochroneError):
    """An optimal control problem has no solution; the message names the binding bound."""


class SolverError(SafeBrachistochroneError):
    """A numerical solver failed for a reason other than infeasibility."""
