"""The well and the string of a real-well case: schema, TOML form and validation.

A *case* adds two tables to the parameter file: ``[well]`` (the survey, the casing shoe,
the hole, the wall friction, the mud density, bit and hole depth) and ``[string]`` (the
string as components from the bit up).  Without them the model is the paper's vertical
two-section string (``geometry.*``), bit for bit.  With them, :class:`DrillStringParams`
holds a validated :class:`Well` and :class:`DrillString` (``params.well``,
``params.string``, resolved components in ``params.components``).

TOML form (SI units, except inclination and azimuth in degrees as surveys give them)::

    [well]
    survey = [[0, 0, 0], [1500, 0, 0], [2100, 60, 0], [3000, 60, 0]]   # md m, inc deg, azi deg
    casing_shoe_depth = 1000.0
    hole_diameter = 0.2159
    cased_friction_static = 0.40
    cased_friction_kinetic = 0.22
    open_friction_static = 0.45
    open_friction_kinetic = 0.25
    mud_density = 1200.0
    bit_depth = 2500.0
    hole_depth = 2505.0

    [[string.components]]          # from the bit up
    name = "drill collars"
    length = 230.0
    outer_diameter = 0.14605
    inner_diameter = 0.0714375

    [[string.components]]          # the top one: no length, stretched to the surface
    name = "drill pipe"
    outer_diameter = 0.127
    inner_diameter = 0.1086104

The survey may also be written as ``[[well.survey]]`` tables with keys ``md``,
``inclination``, ``azimuth``.  A component's steel constants (``youngs_modulus``,
``shear_modulus``, ``density``) default to the ``[material]`` group of the same file, so
the case's steel is declared once; ``linear_mass`` (kg/m, e.g. with tool joints) defaults
to density * steel area, ``contact_diameter`` (the diameter touching the wall, e.g. the
tool joints') to the outer diameter.

Why separate dataclasses and not more groups of :data:`drillstring.params.SCHEMA`: the
survey and the components are lists whose length the file chooses, and every field of
``SCHEMA`` becomes a scalar FMI parameter of ``drillstring.fmu`` (how the FMU takes a case
is issue 13 point 5).  The fields of a row are still declared once, as
:class:`drillstring.params.Field` objects with unit, default, range and provenance
(:data:`WELL_SCHEMA`), and checked by the same :class:`value_ranges.ValueRange` code;
each message names the row, e.g. ``string.components[1].inner_diameter``.

Plain Python (no numpy): it is imported by :mod:`drillstring.params` and imports only
:mod:`drillstring.fields` and :mod:`drillstring.sections` of the package.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass, fields as dc_fields
from typing import Any, Mapping

from .fields import Field, group   # the schema's declaration types (shared with drillstring.params)
from .sections import annulus_area, polar_moment

__all__ = ["REQUIRED", "WELL_SCHEMA", "WELL_FIELDS", "SurveyStation", "Component", "Well", "DrillString",
           "ResolvedComponent", "parse_case", "case_to_toml", "LENGTH_TOLERANCE"]


class _Required:
    """Default of a field that has none: the file must give it."""

    def __repr__(self) -> str:
        return "required"


REQUIRED = _Required()

# the top component's given length must reach from the bit to the surface within this (m)
LENGTH_TOLERANCE = 1e-6


def _declare():
    F, _group = Field, group

    POS = dict(low=0.0, low_open=True)
    NONNEG = dict(low=0.0)
    FRICTION = dict(low=0.0, high=2.0)
    return (
        _group(
            "well", "The well: survey, casing, hole, wall friction (soft-string contact), mud density",
            F("survey", "m, deg, deg", REQUIRED,
              "Survey stations (measured depth, inclination, azimuth), depth increasing from md = 0 at "
              "the surface; the path between stations is the minimum-curvature arc",
              "the case file", kind=list),
            F("casing_shoe_depth", "m", 0.0,
              "Measured depth of the casing shoe: above it the string rubs on casing, below it on the "
              "open hole", "assumed (0: open hole from the surface)", **NONNEG),
            F("hole_diameter", "m", None,
              "Diameter of the open hole (and the casing's inner diameter) the string turns in; "
              "missing: geometry.borehole_diameter", "the case file (default: geometry.borehole_diameter)",
              **POS),
            F("cased_friction_static", "1", 0.30,
              "Static (breakaway) wall friction factor inside the casing", "assumed (typical soft-string "
              "value; Johancsik et al. 1984 fitted 0.25-0.40)", **FRICTION),
            F("cased_friction_kinetic", "1", 0.25,
              "Kinetic (sliding, rotating) wall friction factor inside the casing",
              "assumed (typical soft-string value)", **FRICTION),
            F("open_friction_static", "1", 0.40,
              "Static (breakaway) wall friction factor in the open hole", "assumed (typical soft-string value)",
              **FRICTION),
            F("open_friction_kinetic", "1", 0.30,
              "Kinetic (sliding, rotating) wall friction factor in the open hole",
              "assumed (typical soft-string value)", **FRICTION),
            F("mud_density", "kg/m3", 1000.0,
              "Density of the mud inside and around the string (buoyancy factor 1 - rho_mud/rho_steel)",
              "assumed (water)", low=0.0, high=3000.0),
            F("bit_depth", "m", REQUIRED, "Measured depth of the bit (the string's length)", "the case file",
              **POS),
            F("hole_depth", "m", None,
              "Measured depth of the hole bottom (>= bit_depth; the bit is off bottom by the "
              "difference); missing: bit_depth (on bottom)", "the case file (default: bit_depth)", **POS),
        ),
        _group(
            "well.survey", "One survey station (a row [md, inclination, azimuth] or a [[well.survey]] table)",
            F("md", "m", REQUIRED, "Measured depth along the hole", "the case file", **NONNEG),
            F("inclination", "deg", REQUIRED, "Inclination from the vertical (0 down, 90 horizontal)",
              "the case file", low=0.0, high=180.0),
            F("azimuth", "deg", REQUIRED, "Azimuth clockwise from north", "the case file", low=0.0, high=360.0,
              high_open=True),
        ),
        _group(
            "string.components", "One component of the string ([[string.components]], from the bit up)",
            F("name", "", REQUIRED, "Name of the component (e.g. 'drill collars')", "the case file", kind=str),
            F("length", "m", None,
              "Length; missing only for the top component, which is stretched to the surface "
              "(bit_depth minus the others' lengths)", "the case file", **POS),
            F("outer_diameter", "m", REQUIRED, "Outer diameter of the body", "the case file", **POS),
            F("inner_diameter", "m", REQUIRED, "Inner diameter of the body (< outer_diameter)", "the case file",
              **NONNEG),
            F("linear_mass", "kg/m", None,
              "Mass per length in air (e.g. with tool joints); missing: density * pi (OD^2 - ID^2)/4",
              "the case file (default: the body's steel)", **POS),
            F("contact_diameter", "m", None,
              "Diameter that touches the wall (e.g. the tool joints'); sets the friction torque's "
              "radius; missing: outer_diameter", "the case file (default: outer_diameter)", **POS),
            F("youngs_modulus", "Pa", None, "Young's modulus E; missing: material.youngs_modulus",
              "the case file (default: [material])", **POS),
            F("shear_modulus", "Pa", None, "Shear modulus G; missing: material.shear_modulus",
              "the case file (default: [material])", **POS),
            F("density", "kg/m3", None, "Steel density; missing: material.density",
              "the case file (default: [material])", **POS),
        ),
    )


WELL_SCHEMA = None          # filled by _init() at the module's end
WELL_FIELDS: dict = {}


# --------------------------------------------------------------------------------------
# validated dataclasses (values as given; None = take the documented default)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SurveyStation:
    md: float            # m
    inclination: float   # deg
    azimuth: float       # deg


@dataclass(frozen=True)
class Component:
    name: str
    outer_diameter: float
    inner_diameter: float
    length: float | None = None
    linear_mass: float | None = None
    contact_diameter: float | None = None
    youngs_modulus: float | None = None
    shear_modulus: float | None = None
    density: float | None = None


@dataclass(frozen=True)
class Well:
    survey: tuple[SurveyStation, ...]
    bit_depth: float
    casing_shoe_depth: float = 0.0
    hole_diameter: float | None = None
    cased_friction_static: float = 0.30
    cased_friction_kinetic: float = 0.25
    open_friction_static: float = 0.40
    open_friction_kinetic: float = 0.30
    mud_density: float = 1000.0
    hole_depth: float | None = None

    @property
    def bottom(self) -> float:
        """Measured depth of the hole bottom (m): hole_depth, or bit_depth when not given."""
        return self.bit_depth if self.hole_depth is None else self.hole_depth

    def friction(self, md: float, kinetic: bool = True) -> float:
        """Wall friction factor at measured depth ``md``: cased above the shoe, open below."""
        if md < self.casing_shoe_depth:
            return self.cased_friction_kinetic if kinetic else self.cased_friction_static
        return self.open_friction_kinetic if kinetic else self.open_friction_static


@dataclass(frozen=True)
class DrillString:
    components: tuple[Component, ...]   # from the bit up


@dataclass(frozen=True)
class ResolvedComponent:
    """A component with every default applied and its place along the string."""

    name: str
    length: float               # m
    md_bottom: float            # measured depth of its lower end (m)
    md_top: float               # of its upper end (m)
    outer_diameter: float       # m
    inner_diameter: float       # m
    area: float                 # steel area (m2)
    polar_moment: float         # J = pi (OD^4 - ID^4)/32 (m4)
    linear_mass: float          # kg/m in air
    contact_radius: float       # m
    youngs_modulus: float       # Pa
    shear_modulus: float        # Pa
    density: float              # kg/m3
    buoyancy_factor: float      # 1 - rho_mud/density


# --------------------------------------------------------------------------------------
# parsing and validation: every problem named, all at once
# --------------------------------------------------------------------------------------
def _unknown(path: str, key: str, known) -> str:
    close = difflib.get_close_matches(key, list(known), n=1, cutoff=0.5)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"{path}.{key}: unknown key{hint}; allowed: {', '.join(known)}"


def _fmt(x: float) -> str:
    return f"{x:.10g}"


def _coerce(field, value):
    if field.kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def _read_table(path: str, group: str, data: Any, problems: list[str]) -> dict[str, Any] | None:
    """Check every key of one table against the fields of ``group``: returns the values
    (missing optional keys -> their defaults), or None after appending a problem for each bad,
    unknown or missing key."""
    if not isinstance(data, Mapping):
        problems.append(f"{path}: must be a table of keys (got {data!r})")
        return None
    fields = {f.name: f for f in WELL_SCHEMA_BY_GROUP[group].fields}
    out: dict[str, Any] = {}
    ok = True
    for key in data:
        if key not in fields:
            problems.append(_unknown(path, key, fields))
            ok = False
    for name, f in fields.items():
        if f.kind is list:
            continue
        if name not in data:
            if f.default is REQUIRED:
                problems.append(f"{path}.{name}: missing ({f.description}; {f.unit or 'no unit'}, "
                                f"{f.range_text()})")
                ok = False
            else:
                out[name] = f.default
            continue
        value = _coerce(f, data[name])
        msg = f.value_problem(f"{path}.{name}", value)
        if f.kind is str and msg is None and not value.strip():
            msg = f"{path}.{name} = {value!r}: must be a non-empty string"
        if msg:
            problems.append(msg)
            ok = False
        else:
            out[name] = value
    return out if ok else _Partial(out)


class _Partial(dict):
    """The valid values of a table that also had problems (enough for the relations
    between them to be checked too; never turned into a dataclass)."""


def _parse_survey(raw: Any, problems: list[str]) -> list[SurveyStation] | None:
    if raw is REQUIRED or raw is None:
        problems.append("well.survey: missing (rows [md m, inclination deg, azimuth deg] from md = 0, "
                        "or [[well.survey]] tables)")
        return None
    if not isinstance(raw, (list, tuple)) or len(raw) < 2:
        problems.append(f"well.survey = {raw!r}: must be a list of at least 2 stations "
                        f"[md m, inclination deg, azimuth deg]")
        return None
    stations, ok = [], True
    for i, row in enumerate(raw):
        path = f"well.survey[{i}]"
        if isinstance(row, Mapping):
            table = row
        elif isinstance(row, (list, tuple)):
            if len(row) != 3:
                problems.append(f"{path} = {list(row)!r}: must be [md m, inclination deg, azimuth deg] "
                                f"(3 numbers, got {len(row)})")
                ok = False
                continue
            table = dict(zip(("md", "inclination", "azimuth"), row))
        else:
            problems.append(f"{path} = {row!r}: must be [md, inclination, azimuth] or a table")
            ok = False
            continue
        values = _read_table(path, "well.survey", table, problems)
        if values is None or isinstance(values, _Partial):
            ok = False
            continue
        stations.append(SurveyStation(**values))
    if not ok:
        return None
    if stations[0].md != 0.0:
        problems.append(f"well.survey[0].md = {stations[0].md!r} m: the survey must start at the "
                        f"surface, md = 0 m")
    for i in range(1, len(stations)):
        if not stations[i].md > stations[i - 1].md:
            problems.append(f"well.survey[{i}].md = {stations[i].md!r} m: the survey must increase in "
                            f"depth (well.survey[{i - 1}].md = {stations[i - 1].md!r} m)")
    return stations


def parse_case(data: Mapping[str, Any] | None, material: Mapping[str, Any] | None,
               borehole_diameter: float | None, problems: list[str]):
    """``data``: the mapping with keys ``well`` and ``string`` (TOML tables, or :class:`Well` /
    :class:`DrillString` objects); ``material``: the valid ``material.*`` values (None when
    they have problems of their own).  Appends every problem to ``problems``; returns
    ``(well, string, components)`` or ``(None, None, ())`` when there is no case or a problem."""
    if not data:
        return None, None, ()
    well_raw, string_raw = data.get("well"), data.get("string")
    n_before = len(problems)
    if well_raw is None:
        problems.append("[well]: missing: a [string] needs the well it hangs in (survey, bit_depth, ...)")
    if string_raw is None:
        problems.append("[string]: missing: a [well] needs its string ([[string.components]] from the bit up)")
    well = _parse_well(well_raw, problems) if well_raw is not None else None
    string = _parse_string(string_raw, problems) if string_raw is not None else None
    if well is not None and string is not None:
        _relations(well, string, borehole_diameter, material, problems)
    if len(problems) > n_before or well is None or string is None or material is None:
        return None, None, ()
    return well, string, resolve_components(well, string, material)


def as_table(obj) -> Any:
    if isinstance(obj, (Well, DrillString, Component, SurveyStation)):
        d = {f.name: getattr(obj, f.name) for f in dc_fields(obj)}
        if isinstance(obj, Well):
            d["survey"] = [as_table(s) for s in obj.survey]
        if isinstance(obj, DrillString):
            d["components"] = [as_table(c) for c in obj.components]
        return {k: v for k, v in d.items() if v is not None}
    return obj


def _parse_well(raw: Any, problems: list[str]) -> Well | None:
    raw = as_table(raw)
    if not isinstance(raw, Mapping):
        problems.append(f"[well]: must be a table (got {raw!r})")
        return None
    values = _read_table("well", "well", raw, problems)
    stations = _parse_survey(raw.get("survey", REQUIRED), problems)
    if values is None:
        return None
    v = values             # the relations between the valid values are checked even if others are bad
    bad = len(problems)
    has = lambda *names: all(n in v for n in names)  # noqa: E731
    bottom = None
    if has("bit_depth", "hole_depth"):
        bottom = v["bit_depth"] if v["hole_depth"] is None else v["hole_depth"]
        if v["hole_depth"] is not None and v["bit_depth"] > v["hole_depth"]:
            problems.append(f"well.bit_depth = {v['bit_depth']!r} m: the bit is deeper than the hole "
                            f"(well.hole_depth = {v['hole_depth']!r} m); allowed: bit_depth <= hole_depth")
    if bottom is not None and has("casing_shoe_depth") and v["casing_shoe_depth"] > bottom:
        problems.append(f"well.casing_shoe_depth = {v['casing_shoe_depth']!r} m: below the hole bottom "
                        f"({_fmt(bottom)} m); allowed: [0, {_fmt(bottom)}] m")
    if bottom is not None and stations and bottom > stations[-1].md:
        problems.append(f"well.hole_depth = {_fmt(bottom)} m: deeper than the survey's last station "
                        f"(well.survey[{len(stations) - 1}].md = {stations[-1].md!r} m); add a "
                        f"(projected) station at or below the hole bottom")
    for where in ("cased", "open"):
        if has(f"{where}_friction_static", f"{where}_friction_kinetic"):
            s, k = v[f"{where}_friction_static"], v[f"{where}_friction_kinetic"]
            if k > s:
                problems.append(f"well.{where}_friction_kinetic = {k!r}: must not exceed well.{where}_friction_static "
                                f"= {s!r} (the static factor is the breakaway one)")
    if len(problems) > bad or isinstance(values, _Partial) or stations is None:
        return None
    return Well(survey=tuple(stations), **{k: val for k, val in v.items()})


def _parse_string(raw: Any, problems: list[str]) -> DrillString | None:
    raw = as_table(raw)
    if not isinstance(raw, Mapping):
        problems.append(f"[string]: must be a table (got {raw!r})")
        return None
    ok = True
    for key in raw:
        if key != "components":
            problems.append(_unknown("string", key, ["components"]))
            ok = False
    comps = raw.get("components")
    if not isinstance(comps, (list, tuple)) or not comps:
        problems.append("string.components: missing: at least one [[string.components]] table "
                        "(name, length, outer_diameter, inner_diameter), from the bit up")
        return None
    out = []
    for i, c in enumerate(comps):
        path = f"string.components[{i}]"
        values = _read_table(path, "string.components", c, problems)
        if values is None:
            ok = False
            continue
        if isinstance(values, _Partial):
            ok = False
        if "inner_diameter" in values and "outer_diameter" in values and \
                values["inner_diameter"] >= values["outer_diameter"]:
            problems.append(f"{path}.inner_diameter = {values['inner_diameter']!r} m: must be below "
                            f"{path}.outer_diameter = {values['outer_diameter']!r} m ({values.get('name', '?')!r})")
            ok = False
        if "length" in values and values["length"] is None and i != len(comps) - 1:
            problems.append(f"{path}.length: missing ({values.get('name', '?')!r}); only the top component may "
                            f"omit it (it is stretched to the surface); a length in (0, inf) m")
            ok = False
        if ok:
            out.append(Component(**values))
    return DrillString(tuple(out)) if ok else None


def _relations(well: Well, string: DrillString, borehole_diameter, material, problems: list[str]) -> None:
    """Checks between the well and the string (each names both sides)."""
    hole = well.hole_diameter if well.hole_diameter is not None else borehole_diameter
    comps = string.components
    if hole is not None:
        for i, c in enumerate(comps):
            path = f"string.components[{i}]"
            for key in ("outer_diameter", "contact_diameter"):
                d = getattr(c, key)
                if d is not None and d >= hole:
                    problems.append(f"{path}.{key} = {d!r} m ({c.name!r}): must be below the hole diameter "
                                    f"well.hole_diameter = {_fmt(hole)} m")
    below = sum(c.length for c in comps[:-1])
    top = comps[-1]
    bottom = well.bottom
    if top.length is None:
        if below > bottom:
            problems.append(f"string.components: the components below the top one are {_fmt(below)} m long: "
                            f"the string is longer than the hole (well.hole_depth = {_fmt(bottom)} m)")
        elif below >= well.bit_depth:
            problems.append(f"string.components: the components below the top one ({top.name!r}) are "
                            f"{_fmt(below)} m long, not less than well.bit_depth = {well.bit_depth!r} m: "
                            f"nothing is left for the top component to reach the surface")
    else:
        total = below + top.length
        if total > bottom + LENGTH_TOLERANCE:
            problems.append(f"string.components: the string is {_fmt(total)} m long: longer than the hole "
                            f"(well.hole_depth = {_fmt(bottom)} m)")
        elif abs(total - well.bit_depth) > LENGTH_TOLERANCE:
            problems.append(f"string.components: the string is {_fmt(total)} m long but reaches from the bit "
                            f"(well.bit_depth = {well.bit_depth!r} m) to the surface; omit the top "
                            f"component's length ({top.name!r}) to stretch it to the surface")
    if material is not None:
        for i, c in enumerate(comps):
            rho = c.density if c.density is not None else material["material.density"]
            if not well.mud_density < rho:
                src = f"string.components[{i}].density" if c.density is not None else "material.density"
                problems.append(f"well.mud_density = {well.mud_density!r} kg/m3: must be below the steel "
                                f"density of string.components[{i}] ({c.name!r}: {src} = {rho!r} kg/m3); "
                                f"a string lighter than the mud floats")


def resolve_components(well: Well, string: DrillString, material: Mapping[str, Any]
                       ) -> tuple[ResolvedComponent, ...]:
    """The components with every default applied, placed from the bit (md = bit_depth) up."""
    out = []
    md = well.bit_depth
    comps = string.components
    for i, c in enumerate(comps):
        length = c.length if c.length is not None else md     # the top one: up to the surface
        if i == len(comps) - 1:
            length = md                                       # exactly to md = 0
        rho = c.density if c.density is not None else material["material.density"]
        E = c.youngs_modulus if c.youngs_modulus is not None else material["material.youngs_modulus"]
        G = c.shear_modulus if c.shear_modulus is not None else material["material.shear_modulus"]
        area = annulus_area(c.outer_diameter, c.inner_diameter)
        out.append(ResolvedComponent(
            name=c.name, length=length, md_bottom=md, md_top=md - length,
            outer_diameter=c.outer_diameter, inner_diameter=c.inner_diameter, area=area,
            polar_moment=polar_moment(c.outer_diameter, c.inner_diameter),
            linear_mass=c.linear_mass if c.linear_mass is not None else rho * area,
            contact_radius=0.5 * (c.contact_diameter if c.contact_diameter is not None else c.outer_diameter),
            youngs_modulus=E, shear_modulus=G, density=rho, buoyancy_factor=1.0 - well.mud_density / rho))
        md -= length
    return tuple(out)


# --------------------------------------------------------------------------------------
# TOML
# --------------------------------------------------------------------------------------
def case_to_toml(well: Well, string: DrillString, value_text) -> list[str]:
    """The ``[well]`` and ``[[string.components]]`` tables as given (defaults omitted where
    they are derived), with unit and provenance comments; ``value_text`` formats a value."""
    wf = {f.name: f for f in WELL_SCHEMA_BY_GROUP["well"].fields}
    lines = [f"[well]  # {WELL_SCHEMA_BY_GROUP['well'].description}",
             "# survey rows: [md m, inclination deg, azimuth deg]",
             "survey = [" + ", ".join(f"[{value_text(s.md)}, {value_text(s.inclination)}, "
                                      f"{value_text(s.azimuth)}]" for s in well.survey) + "]"]
    for name, f in wf.items():
        if name == "survey":
            continue
        v = getattr(well, name)
        if v is not None:
            lines.append(f"{name} = {value_text(v)}" + (f"  # {f.unit}" if f.unit not in ("", "1") else ""))
    lines.append("")
    cf = {f.name: f for f in WELL_SCHEMA_BY_GROUP["string.components"].fields}
    for i, c in enumerate(string.components):
        where = "the bit" if i == 0 else ("the top, stretched to the surface" if c.length is None else "")
        lines.append("[[string.components]]" + (f"  # {where}" if where else ""))
        for name, f in cf.items():
            v = getattr(c, name)
            if v is not None:
                lines.append(f"{name} = {value_text(v)}" + (f"  # {f.unit}" if f.unit else ""))
        lines.append("")
    return lines


WELL_SCHEMA_BY_GROUP: dict = {}


def _init() -> None:
    global WELL_SCHEMA
    WELL_SCHEMA = _declare()
    WELL_SCHEMA_BY_GROUP.update({g.name: g for g in WELL_SCHEMA})
    WELL_FIELDS.update({f.path: f for g in WELL_SCHEMA for f in g.fields})


_init()
