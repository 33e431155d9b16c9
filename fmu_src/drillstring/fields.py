"""The schema's declaration types: :class:`Field` (one parameter: unit, default, allowed
range, provenance) and :class:`Group`.  Their own module, so that every part of the schema
(:mod:`drillstring.params`, :mod:`drillstring.well`) declares its fields with them without
importing each other."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from value_ranges import ValueRange   # the check and its message, shared with rig_control

__all__ = ["Field", "Group", "group"]


@dataclass(frozen=True)
class Field(ValueRange):
    """One parameter: name inside its group, SI unit, default and allowed range.

    ``low``/``high`` bound the value (``None``: unbounded); ``low_open``/``high_open``
    exclude the bound itself.  ``kind`` is ``float``, ``int``, ``bool`` or ``str``; a
    ``str`` field takes one of its ``choices`` (a mode switch).
    ``structural`` fields change the size of the model (fixed in the FMU).
    """

    name: str
    unit: str
    default: Any
    description: str
    provenance: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    kind: type = float
    structural: bool = False
    group: str = ""
    choices: tuple[str, ...] = ()

    @property
    def path(self) -> str:
        return f"{self.group}.{self.name}"

    def check(self, value: Any) -> str | None:
        """Return a problem message for ``value`` (naming the parameter, the value, its
        unit and the allowed range), or None when it is allowed."""
        return self.value_problem(self.path, value)


@dataclass(frozen=True)
class Group:
    name: str
    description: str
    fields: tuple[Field, ...]


def group(name: str, description: str, *fields: Field) -> Group:
    """A :class:`Group` of ``fields``, each told its group's name."""
    return Group(name, description, tuple(Field(**{**f.__dict__, "group": name}) for f in fields))
