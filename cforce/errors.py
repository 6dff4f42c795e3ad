"""The exceptions of :mod:`cforce` and :mod:`safe_brachistochrone`: one tree, rooted at CForceError.

The tree (``safe_brachistochrone.errors`` adds the branch on the right)::

    CForceError
    +-- InvalidInputError (also a ValueError)    name, value
    +-- CacheError                               path
    +-- ModelError                               name, path
    +-- safe_brachistochrone.errors.SafeBrachistochroneError
        +-- NonFiniteStateError (also a FloatingPointError)   name, value
        +-- InfeasibleProblem                                 bound
        +-- SolverError                                       solver

:class:`InvalidInputError` and :class:`ModelError` exist once, here;
:mod:`safe_brachistochrone.errors` re-exports the same classes, so a
``cforce`` error raised inside ``safe_brachistochrone`` code is caught by
``except safe_brachistochrone.errors.InvalidInputError``. ``except
CForceError`` catches every error of both packages; the command-line tools
turn exactly this tree into exit code 2 (any other exception is a bug and
shows its traceback).

Each error carries the data its message talks about as keyword-only
attributes, all optional (``None`` when the raise site did not give it), so
``raise InvalidInputError("...")`` stays valid. The message is the only
positional argument, which keeps the errors picklable with their fields.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["CForceError", "CacheError", "InvalidInputError", "ModelError"]


class CForceError(Exception):
    """Base class of every error raised by :mod:`cforce` and :mod:`safe_brachistochrone`.

    Args:
        message: what went wrong, naming the bad value.
    """

    def __init__(self, message: str = "") -> None:
        super().__init__(message)

    @property
    def message(self) -> str:
        """The message the error was raised with."""
        return str(self.args[0]) if self.args else ""


class InvalidInputError(CForceError, ValueError):
    """An argument has the wrong shape, type or value; the message names it.

    Args:
        message: what is wrong.
        name: the argument, option or field that is wrong (e.g. ``"eps"``).
        value: the offending value as given.
    """

    def __init__(self, message: str = "", *, name: str | None = None, value: object = None) -> None:
        super().__init__(message)
        self.name = name
        self.value = value


class CacheError(CForceError):
    """An on-disk cache (atlas file) is stale, corrupt or of another format.

    Args:
        message: what is wrong with the file.
        path: the cache file.
    """

    def __init__(self, message: str = "", *, path: str | Path | None = None) -> None:
        super().__init__(message)
        self.path = None if path is None else Path(path)


class ModelError(CForceError):
    """A robot, scene or actuator description is missing, broken or physically out of range.

    Args:
        message: what is wrong with the description.
        name: the model or the part of it at fault (a scene, a joint, a collision object).
        path: the description's file, when it comes from one.
    """

    def __init__(
        self, message: str = "", *, name: str | None = None, path: str | Path | None = None
    ) -> None:
        super().__init__(message)
        self.name = name
        self.path = None if path is None else Path(path)
