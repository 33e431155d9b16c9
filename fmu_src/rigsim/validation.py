"""Checks of a system before a run: every problem at once, each naming component and variable.

:func:`validate` checks the structure against the FMUs' model descriptions:

- every connection joins an existing output (start) to an existing input (end) of
  existing components, of the same type, and with the same declared unit;
- no input is driven by two connections;
- every FMU input is connected or given a value (parameter set or caller);
- every parameter value names an existing, settable variable, parses as the
  variable's type, is finite, and lies within its declared ``min``/``max``; an SSV
  unit, where given, equals the declared one.

The master adds the FMUs' own verdict on their parameters (messages logged at
initialization, see :mod:`rigsim.master`) to the same kind of error.
"""
from __future__ import annotations

from .structure import ParameterValue, SystemStructure, SystemStructureError, parse_value, split_name

__all__ = ["find_problems", "validate", "resolve_parameters"]

_SETTABLE = {"parameter", "input"}


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def resolve_parameters(system: SystemStructure, parameter_set: str | None = None,
                       parameters: dict | None = None) -> list[ParameterValue]:
    """The parameter values a run applies: the SSD's set, then the caller's on top.

    Parameters
    ----------
    parameters : dict, optional
        ``{"instance.variable": value}``; the instance is the longest component name
        the key starts with (:func:`~rigsim.structure.split_name`: instance and variable
        names may both contain dots, ``"rig.a.top_drive.mode"``).
    """
    _, values = system.select_parameter_set(parameter_set)
    merged: dict[tuple[str, str], ParameterValue] = {(v.component, v.variable): v for v in values}
    names = [c.name for c in system.components]
    for key, value in (parameters or {}).items():
        comp, var = split_name(key, names)
        merged[(comp, var)] = ParameterValue(component=comp, variable=var, type=None,
                                             value=value, unit=None, origin="caller")
    return list(merged.values())


def find_problems(system: SystemStructure, values: list[ParameterValue]) -> list[str]:
    """All problems of ``system`` run with parameter ``values`` (empty list: fine)."""
    problems = list(system.problems)
    comps = {c.name: c for c in system.components}
    seen = set()
    used = {(k.start_component, k.start_variable) for k in system.connections}
    used |= {(k.end_component, k.end_variable) for k in system.connections}
    for c in system.components:
        if c.name in seen:
            problems.append(f"component {c.name!r} is declared twice")
        seen.add(c.name)
        if c.model_description is not None:
            for conn_name, kind in c.connectors.items():
                if conn_name not in c.variables and (c.name, conn_name) not in used:
                    problems.append(f"component {c.name!r}: SSD connector {conn_name!r} "
                                    f"({kind}) is not a variable of {c.source}")

    def lookup(comp_name, var_name, role):
        comp = comps.get(comp_name)
        if comp is None:
            problems.append(f"connection {role} {comp_name}.{var_name}: no component "
                            f"{comp_name!r} (components: {', '.join(comps) or 'none'})")
            return None
        if comp.model_description is None:
            return None
        var = comp.variables.get(var_name)
        if var is None:
            problems.append(f"connection {role} {comp_name}.{var_name}: {comp.source} "
                            f"has no variable {var_name!r}")
        return var

    driven: dict[tuple[str, str], str] = {}
    for k in system.connections:
        src = lookup(k.start_component, k.start_variable, "start")
        dst = lookup(k.end_component, k.end_variable, "end")
        if src is not None and src.causality not in ("output",):
            problems.append(f"connection {k.start} -> {k.end}: the start {k.start} has "
                            f"causality {src.causality!r}, not 'output'")
        if dst is not None and dst.causality != "input":
            problems.append(f"connection {k.start} -> {k.end}: the end {k.end} has "
                            f"causality {dst.causality!r}, not 'input'")
        if src is not None and dst is not None:
            if src.type != dst.type:
                problems.append(f"connection {k.start} -> {k.end}: type {src.type} to {dst.type}")
            elif src.type == "String":
                problems.append(f"connection {k.start} -> {k.end}: String connections are "
                                f"not supported")
            if (k.factor, k.offset) == (1.0, 0.0) and (src.unit or dst.unit) and src.unit != dst.unit:
                problems.append(f"connection {k.start} -> {k.end}: unit mismatch, "
                                f"{k.start} is in {src.unit or 'no unit'} and {k.end} in "
                                f"{dst.unit or 'no unit'}")
        key = (k.end_component, k.end_variable)
        if key in driven:
            problems.append(f"input {k.end} is driven by two connections "
                            f"(from {driven[key]} and {k.start})")
        driven[key] = k.start

    given = {}
    for p in values:
        comp = comps.get(p.component)
        where = f"parameter {p.component}.{p.variable} = {p.value!r} ({p.origin})"
        if comp is None:
            problems.append(f"{where}: no component {p.component!r} "
                            f"(components: {', '.join(comps) or 'none'})")
            continue
        if comp.model_description is None:
            continue
        var = comp.variables.get(p.variable)
        if var is None:
            problems.append(f"{where}: {comp.source} has no variable {p.variable!r}")
            continue
        if var.causality not in _SETTABLE or var.variability == "constant":
            problems.append(f"{where}: {p.variable} has causality {var.causality!r} and "
                            f"variability {var.variability!r}; only parameters and inputs "
                            f"can be given values")
            continue
        if p.type is not None and p.type != var.type:
            problems.append(f"{where}: the SSV gives a {p.type}, the FMU declares a {var.type}")
            continue
        value, why = parse_value(var, p.value)
        unit = f" {var.unit}" if var.unit else ""
        if why:
            problems.append(f"{where}: {why}")
            continue
        if p.unit and var.unit and p.unit != var.unit:
            problems.append(f"{where}: given in {p.unit}, the FMU declares {var.unit}")
        if var.type in ("Real", "Integer"):
            lo, hi = var.min, var.max
            if (lo is not None and value < lo) or (hi is not None and value > hi):
                allowed = (f"[{_fmt(lo) if lo is not None else '-inf'}, "
                           f"{_fmt(hi) if hi is not None else 'inf'}]{unit}")
                problems.append(f"{where}: {p.variable} = {_fmt(value)}{unit} is outside "
                                f"its declared range {allowed}")
        if var.causality == "input":
            given[(p.component, p.variable)] = p
        if (p.component, p.variable) in driven and var.causality == "input":
            problems.append(f"{where}: input {p.component}.{p.variable} is also connected "
                            f"(from {driven[(p.component, p.variable)]})")

    for c in system.components:
        for v in c.inputs():
            if (c.name, v.name) not in driven and (c.name, v.name) not in given:
                problems.append(f"input {c.name}.{v.name}"
                                f"{f' [{v.unit}]' if v.unit else ''} is left unconnected "
                                f"(no connection and no value in the parameter set)")
    return problems


def validate(system: SystemStructure, values: list[ParameterValue]) -> None:
    """Raise :class:`SystemStructureError` listing every problem, if there is any."""
    problems = find_problems(system, values)
    if problems:
        raise SystemStructureError(str(system.path), problems)
