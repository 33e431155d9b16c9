"""Set-point source: time tables of top-drive speed, WOB and manual hoist velocity.

A scenario is data, not code.  Each table is a string ``"t0 v0; t1 v1; ..."`` (times in s,
values in SI units), times non-decreasing; the value is interpolated linearly between
points and held beyond the ends.  Two points at the same time make a step: before that
time the first value applies, from it on the second.  Example: spin up to 20 rad/s over
10 s, then drill at 44 kN from 15 s::

    speed_table = "0 0; 10 20"
    wob_table   = "0 0; 15 0; 15 44000"
    hoist_table = "0 0"

The outputs at ``t + dt`` are the tables evaluated at ``t + dt`` (the law's clock is its
state, so outputs still depend on the state only).

**The FMU (``rig_setpoints.fmu``) takes the tables as Real breakpoints**, so that every
SSP tool can set them (OMSimulator imports only Real, Integer and Boolean values from an
``.ssv``): for each table ``<table>`` (``speed_table``, ``wob_table``, ``hoist_table``)
an Integer ``<table>_points`` (1 .. :data:`MAX_POINTS`, the breakpoints in use) and Reals
``<table>_t1 .. <table>_t16`` (s) and ``<table>_v1 .. <table>_v16`` (the table's unit);
breakpoints beyond ``<table>_points`` are ignored.  ``speed_table = "0 0; 10 20"`` is
``speed_table_points = 2, speed_table_t1 = 0, speed_table_v1 = 0, speed_table_t2 = 10,
speed_table_v2 = 20``.  :meth:`SetpointSource.fmi_values` converts tables to these values,
:meth:`SetpointSource.settings_from_fmi` back; Python users keep the strings.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from typing import Any, Mapping

from .base import ControlLaw, ControlSettingError, Port, Setting

__all__ = ["SetpointSource", "parse_table", "interpolate", "MAX_POINTS"]

#: breakpoints per table at the FMI boundary (``<table>_t1 .. <table>_t16``)
MAX_POINTS = 16


def parse_table(text: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Parse ``"t0 v0; t1 v1; ..."`` into (times, values); ValueError saying what is wrong.

    Commas are accepted as separators inside an entry (``"0, 20; 10, 30"``).
    """
    if not isinstance(text, str):
        raise ValueError(f"must be a string 't0 v0; t1 v1; ...', got {type(text).__name__}")
    entries = [e.strip() for e in text.split(";")]
    if entries and entries[-1] == "":
        entries.pop()                              # a trailing ';' is fine
    if not entries:
        raise ValueError("is empty: give at least one 'time value' pair, e.g. '0 20'")
    times, values = [], []
    for k, entry in enumerate(entries, 1):
        parts = entry.replace(",", " ").split()
        if len(parts) != 2:
            raise ValueError(f"entry {k} {entry!r} is not a 'time value' pair")
        try:
            t, v = float(parts[0]), float(parts[1])
        except ValueError:
            raise ValueError(f"entry {k} {entry!r}: time and value must be numbers") from None
        if not (math.isfinite(t) and math.isfinite(v)):
            raise ValueError(f"entry {k} {entry!r}: time and value must be finite")
        if times and t < times[-1]:
            raise ValueError(f"entry {k} {entry!r}: time {t:g} s is before the previous {times[-1]:g} s "
                             "(times must be non-decreasing)")
        if len(times) >= 2 and t == times[-1] == times[-2]:
            raise ValueError(f"entry {k} {entry!r}: more than two points at time {t:g} s")
        times.append(t)
        values.append(v)
    return tuple(times), tuple(values)


def interpolate(times: tuple[float, ...], values: tuple[float, ...], t: float) -> float:
    """Linear interpolation in a parsed table, held beyond the ends; at a step the later value."""
    i = bisect_right(times, t)
    if i == 0:
        return values[0]
    if i == len(times):
        return values[-1]
    t0, t1 = times[i - 1], times[i]
    v0, v1 = values[i - 1], values[i]
    return v0 + (v1 - v0) * (t - t0) / (t1 - t0)     # t0 <= t < t1, so t1 > t0


_TABLES = (("speed_table", "speed_setpoint", "rad/s"), ("wob_table", "wob_setpoint", "N"),
           ("hoist_table", "hoist_velocity", "m/s"))
_WHAT = {"speed_table": "speed set-point", "wob_table": "WOB set-point", "hoist_table": "manual hoist velocity"}


def _table_text(times, values) -> str:
    return "; ".join(f"{t!r} {v!r}" for t, v in zip(times, values))


def _breakpoint_parameters(key: str, unit: str, default: str) -> tuple[Setting, ...]:
    """The FMI face of one table: ``<key>_points`` and ``<key>_t<k>``, ``<key>_v<k>``."""
    times, values = parse_table(default)
    what = _WHAT[key]
    out = [Setting(f"{key}_points", "", len(times), f"{what} table: number of breakpoints in use "
                   f"({key}_t1/{key}_v1 .. {key}_t<n>/{key}_v<n>; the rest are ignored)",
                   low=1, high=MAX_POINTS, kind=int)]
    for k in range(1, MAX_POINTS + 1):
        t = times[k - 1] if k <= len(times) else 0.0
        v = values[k - 1] if k <= len(times) else 0.0
        out.append(Setting(f"{key}_t{k}", "s", float(t), f"{what} table: time of breakpoint {k} "
                           "(non-decreasing; two equal times make a step)"))
        out.append(Setting(f"{key}_v{k}", unit, float(v), f"{what} table: value at breakpoint {k}"))
    return tuple(out)


class SetpointSource(ControlLaw):
    """Time tables of the driller's set-points (no inputs)."""

    name = "setpoints"
    description = "Set-point source: time tables of speed, WOB and hoist velocity, linear interpolation"
    inputs = ()
    outputs = (
        Port("speed_setpoint", "rad/s", "Top-drive speed set-point"),
        Port("wob_setpoint", "N", "Weight-on-bit set-point (<= 0: manual hoisting)"),
        Port("hoist_velocity", "m/s", "Manual block velocity command (positive down)"),
    )
    settings = (
        Setting("speed_table", "rad/s", "0 20", "Speed set-point table 't0 v0; t1 v1; ...' (s, rad/s); "
                "default the schema's operating.omega", kind=str),
        Setting("wob_table", "N", "0 44000", "WOB set-point table (s, N); default the schema's "
                "operating.wob", kind=str),
        Setting("hoist_table", "m/s", "0 0", "Manual hoist velocity table (s, m/s, positive down)",
                kind=str),
    )
    state_names = ("time",)

    # -- the FMU's face: Real breakpoints ----------------------------------------------
    @classmethod
    def fmi_parameters(cls) -> tuple[Setting, ...]:
        cached = cls.__dict__.get("_fmi_parameters")
        if cached is None:
            cached = tuple(p for s in cls.settings
                           for p in _breakpoint_parameters(s.name, s.unit, s.default))
            cls._fmi_parameters = cached
        return cached

    @classmethod
    def settings_from_fmi(cls, values: Mapping[str, Any]) -> dict[str, Any]:
        """The tables from the breakpoint parameters; ControlSettingError naming every bad
        one (count, value, a time before the previous one, three at one time)."""
        known = {p.name: p for p in cls.fmi_parameters()}
        full = {name: p.default for name, p in known.items()}
        full.update({k: v for k, v in values.items() if k in known})
        problems = [f"{cls.name}.{k}: unknown parameter; known: <table>_points, <table>_t<k>, <table>_v<k> "
                    f"for {', '.join(s.name for s in cls.settings)}, k = 1 .. {MAX_POINTS}"
                    for k in values if k not in known]
        tables = {}
        for s in cls.settings:
            key = s.name
            count = known[f"{key}_points"]
            p = count.check(cls.name, full[count.name])
            if p is not None:
                problems.append(p)
                continue
            n = int(full[count.name])
            times, vals, ok = [], [], True
            for k in range(1, n + 1):
                tn, vn = f"{key}_t{k}", f"{key}_v{k}"
                for name in (tn, vn):
                    p = known[name].check(cls.name, full[name])
                    if p is not None:
                        problems.append(p)
                        ok = False
                if not ok:
                    continue
                t = float(full[tn])
                if times and t < times[-1]:
                    problems.append(f"{cls.name}.{tn} = {t!r} s is before {key}_t{k - 1} = {times[-1]!r} s "
                                    "(breakpoint times must be non-decreasing)")
                    ok = False
                elif len(times) >= 2 and t == times[-1] == times[-2]:
                    problems.append(f"{cls.name}.{tn} = {t!r} s: a third breakpoint at the time of "
                                    f"{key}_t{k - 2} and {key}_t{k - 1} (a step takes two)")
                    ok = False
                times.append(t)
                vals.append(float(full[vn]))
            if ok:
                tables[key] = _table_text(times, vals)
        if problems:
            raise ControlSettingError(cls.name, problems)
        return tables

    @classmethod
    def fmi_values(cls, settings: Mapping[str, Any]) -> dict[str, Any]:
        """The breakpoint parameters of tables (missing tables: the defaults); only the
        breakpoints in use are given.  ControlSettingError for a bad table or one of more
        than :data:`MAX_POINTS` breakpoints."""
        problems = cls.check_settings(settings)
        if problems:
            raise ControlSettingError(cls.name, problems)
        out = {}
        for s in cls.settings:
            times, values = parse_table(settings.get(s.name, s.default))
            if len(times) > MAX_POINTS:
                problems.append(f"{cls.name}.{s.name} has {len(times)} breakpoints: its FMU takes at most "
                                f"{MAX_POINTS} ({s.name}_t1 .. {s.name}_t{MAX_POINTS})")
                continue
            out[f"{s.name}_points"] = len(times)
            for k, (t, v) in enumerate(zip(times, values), 1):
                out[f"{s.name}_t{k}"] = t
                out[f"{s.name}_v{k}"] = v
        if problems:
            raise ControlSettingError(cls.name, problems)
        return out

    @classmethod
    def _check_values(cls, values: dict[str, Any], bad: set[str]) -> list[str]:
        problems = []
        for key, _, unit in _TABLES:
            if key in bad:
                continue
            try:
                parse_table(values[key])
            except ValueError as e:
                problems.append(f"{cls.name}.{key} = {values[key]!r} ({unit} over s): {e}")
        return problems

    def _prepare(self) -> None:
        self._tables = tuple((out, *parse_table(self.settings[key])) for key, out, _ in _TABLES)

    def _start(self, t0: float) -> None:
        self._x["time"] = t0

    def _advance(self, t: float, dt: float, inputs: Mapping[str, Any]) -> None:
        self._x["time"] = t + dt

    def value_at(self, t: float) -> dict[str, float]:
        """The set-points at time ``t`` (s)."""
        return {out: interpolate(times, values, t) for out, times, values in self._tables}

    def _outputs(self) -> dict[str, float]:
        return self.value_at(self._x["time"])
