"""The four C-forces of Section III, chosen by name: static, cluster-COG, MD, PD.

The command lines, the scenario files and the closed loop name a method by a
string; :meth:`Method.parse` turns it into a :class:`Method` at that boundary,
and a misspelt name raises :class:`~cforce.errors.InvalidInputError` listing the
valid ones. A :class:`Method` is a ``str`` (its value), so it prints and
compares as the name.
"""

from __future__ import annotations

from enum import StrEnum

from cforce.errors import InvalidInputError
from cforce.forces.base import CForce
from cforce.forces.cog import COGCForce
from cforce.forces.md import MDCForce
from cforce.forces.pd import PDCForce
from cforce.forces.static import StaticCForce


class Method(StrEnum):
    """A repulsive C-force of :mod:`cforce.forces`, by its short name."""

    STATIC = "static"
    COG = "cog"
    MD = "md"
    PD = "pd"

    @property
    def force_class(self) -> type[CForce]:
        """The :class:`~cforce.forces.CForce` subclass implementing the method."""
        return METHODS[self.value]

    @classmethod
    def parse(cls, value: Method | str) -> Method:
        """``value`` as a :class:`Method`; a name that is not one raises InvalidInputError."""
        if isinstance(value, cls):
            return value
        try:
            return cls(value)
        except ValueError:
            names = ", ".join(m.value for m in cls)
            raise InvalidInputError(
                f"unknown C-force method {value!r}; known: {names}", name="method", value=value
            ) from None

    @classmethod
    def parse_many(cls, value: Method | str) -> tuple[Method, ...]:
        """``"all"`` as every method in order, any other name as that one method."""
        if value == "all":
            return tuple(cls)
        return (cls.parse(value),)


METHODS: dict[str, type[CForce]] = {
    "static": StaticCForce,
    "cog": COGCForce,
    "md": MDCForce,
    "pd": PDCForce,
}
"""The C-force class of each method name, in the order of :class:`Method`."""
