"""Allowed values of a parameter and the message for one that is not allowed.

One implementation for the drill-string schema (:class:`drillstring.params.Field`) and
the controller laws' settings (:class:`rig_control.base.Setting`). Plain Python, no
numpy: the controller FMUs ship it beside ``rig_control``, and ``drillstring.fmu``
beside ``drillstring``.
"""
from __future__ import annotations

import math
from typing import Any

__all__ = ["ValueRange", "unit_text"]


def unit_text(unit: str) -> str:
    """`` <unit>`` to follow a value in a message; nothing for a dimensionless one."""
    return f" {unit}" if unit not in ("", "1") else ""


class ValueRange:
    """Mixin of a frozen dataclass with the attributes ``low``, ``high`` (``None``:
    unbounded), ``low_open``, ``high_open`` (the bound itself excluded), ``kind``
    (``float``, ``int``, ``bool`` or ``str``), ``choices`` (the values a ``str`` takes; empty:
    any string) and ``unit``."""

    def range_text(self) -> str:
        """The allowed values in words, e.g. ``a finite number in (0, inf)``."""
        if self.kind is bool:
            return "true or false"
        if self.kind is str:
            return ("one of " + ", ".join(repr(c) for c in self.choices)) if self.choices else "a string"
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        left = "(" if (self.low_open or self.low is None) else "["
        right = ")" if (self.high_open or self.high is None) else "]"
        what = "an integer" if self.kind is int else "a finite number"
        return f"{what} in {left}{lo}, {hi}{right}"

    def value_problem(self, name: str, value: Any) -> str | None:
        """The problem with ``value`` in one sentence that names ``name``, the value, its
        unit and what is allowed, or None when it is allowed."""
        unit = unit_text(self.unit)
        head = f"{name} = {value!r}{unit}"
        if self.kind is bool:
            return None if isinstance(value, bool) else f"{head}: must be true or false"
        if self.kind is str:
            ok = isinstance(value, str) and (not self.choices or value in self.choices)
            return None if ok else f"{head}: must be {self.range_text()}"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{head}: must be {self.range_text()}"
        if not math.isfinite(value):
            return f"{head}: must be {self.range_text()} (got a non-finite number)"
        if self.kind is int and not float(value).is_integer():
            return f"{head}: must be {self.range_text()}"
        too_low = self.low is not None and (value <= self.low if self.low_open else value < self.low)
        too_high = self.high is not None and (value >= self.high if self.high_open else value > self.high)
        if too_low or too_high:
            return f"{head}: allowed is {self.range_text()}{unit}"
        return None
