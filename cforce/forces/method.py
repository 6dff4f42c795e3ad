"""The four C-forces of Section III, chosen by name: static, cluster-COG, MD, PD.

The command lines, the scenario files and the closed loop name a method by a
string; :meth:`Method.parse` turns it into a :class:`Method` at that boundary,
and a misspelt name raises :class:`~cforce.errors.InvalidInputError` listing the
valid ones. A :class:`Method` is a ``str`` (its value), so it prints and
compares as the name.
"""

from __future__ import annotations

from cforce.choices import Choice
from cforce.forces.base import CForce
from cforce.forces.cog import COGCForce
from cforce.forces.md import MDCForce
from cforce.forces.pd import PDCForce
from cforce.forces.static import StaticCForce


class Method(Choice):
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
    def what(cls) -> str:
        """``"C-force method"``."""
        return "C-force method"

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
