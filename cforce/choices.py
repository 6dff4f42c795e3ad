"""Named choices: string enums that a misspelt name cannot slip past.

A mode of the program (a C-force method, a stiffness law, a joint model, a
solver) is a :class:`Choice`: a :class:`~enum.StrEnum`, so that it prints and
compares as its name, whose :meth:`Choice.parse` turns a name given on the
command line or in a file into a member and refuses any other name with an
:class:`~cforce.errors.InvalidInputError` that lists the valid ones.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Self

from cforce.errors import InvalidInputError


class Choice(StrEnum):
    """A string enum whose :meth:`parse` refuses an unknown name by name."""

    @classmethod
    def what(cls) -> str:
        """What the choice is, as an error message names it (a subclass may say it better)."""
        return cls.__name__

    @classmethod
    def unknown(cls, value: object) -> str:
        """The message for a ``value`` that names no member."""
        return f"unknown {cls.what()} {value!r}; known: {', '.join(m.value for m in cls)}"

    @classmethod
    def parse(cls, value: str | Self) -> Self:
        """``value`` as a member (a member, or its name as text); another value raises."""
        try:
            return cls(value)
        except ValueError:
            raise InvalidInputError(cls.unknown(value), name=cls.what(), value=value) from None
