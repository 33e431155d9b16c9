"""The parameter form: the schema's groups as form rows, and form text back to parameters.

Every row comes from :data:`drillstring.params.SCHEMA` (path, unit, allowed range,
description, provenance); a value typed in the form is refused with the schema's own
message (:meth:`drillstring.params.Field.check`), and the relations between fields with
the messages of :class:`drillstring.ParameterError`.  No web framework here: the app's
layout renders these rows.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from drillstring import DrillStringParams, ParameterError
from drillstring.params import FIELDS, SCHEMA, Field

__all__ = ["SLIDERS", "FormRow", "form_groups", "parse_value", "text_of", "read_form", "FormResult",
           "slider_position", "load_case"]

#: the parameters people move most, with a slider over this span (the typed value may go
#: anywhere the schema allows): (low, high) in the field's unit
SLIDERS: dict[str, tuple[float, float]] = {
    "mud.k_f": (0.0, 10.0),                    # schema [0, 50]; the calibrated 1.99 in the middle
    "mud.n_f": (0.0, 1.0),                     # Table 2: 0..1
    "mud.tau_y": (0.0, 15.0),                  # Table 2: 3..7 Pa, twice its top
    "geometry.pipe_length": (200.0, 3000.0),   # Table 1: 1200 m
    "geometry.collar_length": (50.0, 400.0),   # Table 1: 200 m
    "bit.wear_flat_length": (0.0, 5e-3),       # Table 1: 1.2 mm (bit wear)
}
#: groups shown open: the ones with sliders
OPEN_GROUPS = ("mud", "geometry", "bit")


@dataclass(frozen=True)
class FormRow:
    """One schema field as a form row: ``slider`` is (low, high, step) or None."""

    path: str
    label: str
    unit: str
    kind: str                      # "float", "int", "bool" or "choice"
    choices: tuple[str, ...]
    allowed: str                   # the schema's range in words
    description: str
    provenance: str
    slider: tuple[float, float, float] | None


def _row(field: Field) -> FormRow:
    kind = ("bool" if field.kind is bool else "choice" if field.kind is str
            else "int" if field.kind is int else "float")
    span = SLIDERS.get(field.path)
    slider = None if span is None else (span[0], span[1], (span[1] - span[0]) / 200.0)
    return FormRow(field.path, field.name, field.unit, kind, field.choices, field.range_text(),
                   field.description, field.provenance, slider)


def form_groups() -> list[tuple[str, str, bool, list[FormRow]]]:
    """(group name, description, shown open, rows) for every schema group."""
    return [(g.name, g.description, g.name in OPEN_GROUPS, [_row(f) for f in g.fields]) for g in SCHEMA]


def text_of(value: Any) -> Any:
    """A parameter value as the form shows it (numbers as text, flags and choices as is)."""
    if isinstance(value, bool) or isinstance(value, str):
        return value
    if isinstance(value, int):
        return str(value)
    return f"{float(value):.12g}"


def parse_value(path: str, raw: Any) -> tuple[Any, str | None]:
    """The form's ``raw`` entry for ``path`` as a value, and the schema's message if it is
    not allowed (then the value is None)."""
    field = FIELDS[path]
    value = raw
    if field.kind in (float, int) and isinstance(raw, str):
        text = raw.strip()
        try:
            value = float(text)
        except ValueError:
            value = text            # the schema's check names it: "must be a finite number in ..."
        else:
            if field.kind is int and math.isfinite(value) and value.is_integer():
                value = int(value)
    elif field.kind is bool and isinstance(raw, (list, tuple)):
        value = bool(raw)           # a checklist: ticked or not
    problem = field.check(value)
    return (None, problem) if problem else (value, None)


def slider_position(path: str, raw: Any) -> float | None:
    """Where the slider of ``path`` goes for the entry ``raw``: None when the entry is not
    allowed or lies outside the slider's span (the slider stays)."""
    value, problem = parse_value(path, raw)
    lo, hi = SLIDERS[path]
    return None if problem or not lo <= value <= hi else float(value)


@dataclass
class FormResult:
    """What the form says: ``params`` when every entry and relation is allowed, else None;
    ``field_errors`` path -> the schema's message; ``problems`` every message, one a line."""

    params: DrillStringParams | None
    field_errors: dict[str, str]
    problems: list[str]


def read_form(entries: Mapping[str, Any], base: DrillStringParams | None = None) -> FormResult:
    """Parameters from the form's entries (path -> raw value) on top of ``base``."""
    values, errors = {}, {}
    for path, raw in entries.items():
        value, problem = parse_value(path, raw)
        if problem:
            errors[path] = problem
        else:
            values[path] = value
    if errors:
        return FormResult(None, errors, list(errors.values()))
    base = base if base is not None else DrillStringParams()
    try:
        return FormResult(base.replace(**values), {}, [])
    except ParameterError as exc:   # relations between fields (diameters, the friction-only load)
        named = {p.split(" ", 1)[0]: p for p in exc.problems if p.split(" ", 1)[0] in FIELDS}
        return FormResult(None, named, list(exc.problems))


def load_case(name: str, text: str) -> DrillStringParams:
    """A case file's parameters (the upload's ``name`` in messages; a real well's
    ``[well]`` and ``[[string.components]]`` ride along, the form edits the schema's
    groups); ParameterError else."""
    return DrillStringParams.from_toml_text(text, source=name)
