"""Write an SSP: ``SystemStructure.ssd``, one ``.ssv`` per component, the FMUs, zipped.

The files follow SSP 1.0 (validated by ``fmpy.ssp.ssd.read_ssd``) and the conventions
Ecos' SSP loader relies on:

- the literal namespace prefixes ``ssd:``, ``ssc:``, ``ssv:`` (Ecos matches element
  names with their prefix);
- parameter values in ``resources/<component>.ssv`` files bound to each component by a
  ``ssd:ParameterBinding`` without prefix, all in one ``ssv:ParameterSet`` whose name is
  the set's name: Ecos merges the sets of all components by that name and applies one
  only when asked (``ecos simulate --parameterSet NAME``);
- every connector typed (``ssc:Real unit=...``, ``ssc:Boolean`` ...) from the FMU's
  model description, units defined in ``ssd:Units`` from the FMUs' UnitDefinitions.

Portability (``portable=True``, the default): every value bound is Real, Integer or
Boolean (OMSimulator imports only those from an ``.ssv``: a String there is skipped with
"Unknown ParameterBinding-type" and the FMU silently keeps its default); a String is
refused with the parameter named.  A name given for a mode-like Integer parameter (its
description lists the codes, :func:`rigsim.structure.choice_codes`) is written as its
code (``top_drive.mode = "torque"`` -> ``<ssv:Integer value="1"/>``).  With
``step_size`` the system carries OMSimulator's annotation (``ssc:Annotation
type="org.openmodelica"``: a weakly coupled system under its fixed-step master
``oms-ma``; OMSimulator takes the system type only from it, other tools ignore it).

The writer records what it is told; :func:`rigsim.validation.validate` judges it.
"""
from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

from .structure import split_name

__all__ = ["SspWriter"]

NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')
#: OMSimulator's namespace for its annotations (as its own SSD export writes it)
OMS_NS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
PORTABLE_TYPES = ("Real", "Integer", "Boolean")


def _value_text(type_: str, value) -> str:
    if type_ == "Real":
        x = float(value)
        if not math.isfinite(x):
            return repr(str(value))  # written as given; validation reports it
        return repr(x)
    if type_ == "Boolean":
        if isinstance(value, str):
            return value
        return "true" if value else "false"
    if type_ in ("Integer", "Enumeration"):
        return str(int(value)) if not isinstance(value, str) else value
    return str(value)


@dataclass
class _Comp:
    name: str
    fmu: Path
    md: object
    parameters: dict = field(default_factory=dict)


class SspWriter:
    """Build an SSP file.

    Parameters
    ----------
    name : str
        The system's name.
    parameter_set : str
        Name of the (single) parameter set the ``.ssv`` files make up.
    description : str
        The system's ``description`` attribute.
    step_size : float, optional
        Communication step [s] of OMSimulator's fixed-step master (its annotation is
        written only with a step).
    portable : bool
        Refuse String values (see the module documentation); False allows them (Ecos and
        rigsim read them; OMSimulator skips them).

    Examples
    --------
    >>> w = SspWriter("rig")                                    # doctest: +SKIP
    >>> w.add_component("drillstring", "drillstring.fmu", {"top_drive.mode": "torque"})
    >>> w.add_component("controller", "pi.fmu", {"kp": 8000.0})
    >>> w.connect("drillstring.surface_speed", "controller.surface_speed")
    >>> w.connect("controller.top_drive_torque", "drillstring.top_drive_torque")
    >>> w.write("rig_pi.ssp")
    """

    def __init__(self, name: str, parameter_set: str = "parameters", description: str = "",
                 step_size: float | None = None, portable: bool = True):
        self.name = name
        self.parameter_set = parameter_set
        self.description = description
        if step_size is not None and not (math.isfinite(float(step_size)) and float(step_size) > 0.0):
            raise ValueError(f"step_size = {step_size!r} s: must be a finite number > 0")
        self.step_size = None if step_size is None else float(step_size)
        self.portable = portable
        self.components: list[_Comp] = []
        self.connections: list[tuple[str, str, str, str]] = []
        self.default_experiment: tuple[float, float] | None = None

    def add_component(self, name: str, fmu_path, parameters: dict | None = None) -> None:
        """Add an FMU instance with parameter values ``{variable: value}``."""
        from fmpy import read_model_description
        fmu = Path(fmu_path)
        md = read_model_description(str(fmu), validate=False)
        self.components.append(_Comp(name, fmu, md, dict(parameters or {})))

    def set_parameters(self, component: str, values: dict) -> None:
        """Add or change parameter values of a component."""
        for c in self.components:
            if c.name == component:
                c.parameters.update(values)
                return
        raise KeyError(f"no component {component!r}")

    def connect(self, start: str, end: str) -> None:
        """Connect ``"instance.output"`` to ``"instance.input"`` (the instance: the longest
        name of the components added so far that the text starts with, see
        :func:`rigsim.structure.split_name`)."""
        names = [c.name for c in self.components]
        sc, sv = split_name(start, names)
        ec, ev = split_name(end, names)
        self.connections.append((sc, sv, ec, ev))

    # -- XML ----------------------------------------------------------------------------
    @staticmethod
    def _vars(md):
        return {v.name: v for v in md.modelVariables}

    def _connectors(self, c: _Comp) -> list[str]:
        variables = self._vars(c.md)
        names = []
        for v in c.md.modelVariables:
            if v.causality in ("input", "output"):
                names.append(v.name)
        for sc, sv, ec, ev in self.connections:  # also those the FMU lacks: validation says so
            if sc == c.name and sv not in names:
                names.append(sv)
            if ec == c.name and ev not in names:
                names.append(ev)
        lines = []
        for n in names:
            v = variables.get(n)
            kind = v.causality if v is not None else "inout"
            if v is None:
                typ = "<ssc:Real/>"
            elif v.type == "Real":
                unit = v.unit or (getattr(v.declaredType, "unit", None) if v.declaredType else None)
                typ = f"<ssc:Real unit={quoteattr(unit)}/>" if unit else "<ssc:Real/>"
            else:
                typ = f"<ssc:{'Integer' if v.type == 'Enumeration' else v.type}/>"
            lines.append(f'          <ssd:Connector name={quoteattr(n)} kind="{kind}">{typ}</ssd:Connector>')
        return lines

    def _units(self) -> list[str]:
        seen = {}
        for c in self.components:
            for u in getattr(c.md, "unitDefinitions", []) or []:
                if u.name in seen:
                    continue
                b = u.baseUnit
                attrs = []
                if b is not None:
                    for key in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"):
                        val = getattr(b, key, 0)
                        if val:
                            attrs.append(f'{key}="{int(val)}"')
                    if getattr(b, "factor", 1.0) not in (1, 1.0):
                        attrs.append(f'factor="{float(b.factor)!r}"')
                    if getattr(b, "offset", 0.0) not in (0, 0.0):
                        attrs.append(f'offset="{float(b.offset)!r}"')
                seen[u.name] = f'    <ssc:Unit name={quoteattr(u.name)}><ssc:BaseUnit {" ".join(attrs)}/></ssc:Unit>'
        return list(seen.values())

    def _typed(self, c: _Comp) -> list[tuple[str, str, object, object]]:
        """(name, SSV type, value, model variable) of each value of ``c``: a choice's name
        as its code; ValueError naming every String when portable."""
        from .structure import choice_codes

        variables = self._vars(c.md)
        out, strings, unknown = [], [], []
        for name, value in c.parameters.items():
            v = variables.get(name)
            if v is not None:
                typ = "Integer" if v.type == "Enumeration" else v.type
            elif isinstance(value, bool):
                typ = "Boolean"
            elif isinstance(value, (int, float)):
                typ = "Real"
            else:
                typ = "String"
            codes = choice_codes(v.description) if typ == "Integer" and v is not None else {}
            if codes and isinstance(value, str) and not value.strip().lstrip("+-").isdigit():
                if value.strip() not in codes:
                    listed = ", ".join(f"{k} = {n}" for n, k in codes.items())
                    unknown.append(f"{c.name}.{name} = {value!r} is none of its choices (Integer codes: {listed})")
                value = codes.get(value.strip(), value)
            if typ == "String" and self.portable:
                strings.append(f"{c.name}.{name} = {value!r}")
            out.append((name, typ, value, v))
        problems = unknown + ([f"String value(s) {', '.join(strings)}: a portable SSP binds only "
                               f"{', '.join(PORTABLE_TYPES)} values (OMSimulator skips a String and the FMU "
                               "keeps its default); give the FMU a Real/Integer form of it, or "
                               "SspWriter(..., portable=False)"] if strings else [])
        if problems:
            raise ValueError(f"SSP {self.name!r}: " + "; ".join(problems))
        return out

    def _ssv(self, c: _Comp) -> str:
        rows = []
        for name, typ, value, v in self._typed(c):
            unit = ""
            if typ == "Real" and v is not None and v.unit:
                unit = f" unit={quoteattr(v.unit)}"
            rows.append(f'    <ssv:Parameter name={quoteattr(name)}><ssv:{typ} '
                        f'value={quoteattr(_value_text(typ, value))}{unit}/></ssv:Parameter>')
        body = "\n".join(rows)
        return ('<?xml version="1.0" encoding="UTF-8"?>\n'
                f'<ssv:ParameterSet {NS} version="1.0" name={quoteattr(self.parameter_set)}>\n'
                f'  <ssv:Parameters>\n{body}\n  </ssv:Parameters>\n</ssv:ParameterSet>\n')

    def ssd(self) -> str:
        """The ``SystemStructure.ssd`` text."""
        comps = []
        for c in self.components:
            lines = [f'      <ssd:Component name={quoteattr(c.name)} '
                     f'type="application/x-fmu-sharedlibrary" source={quoteattr("resources/" + c.fmu.name)}>',
                     "        <ssd:Connectors>", *self._connectors(c), "        </ssd:Connectors>"]
            if c.parameters:
                lines += ["        <ssd:ParameterBindings>",
                          f'          <ssd:ParameterBinding type="application/x-ssp-parameter-set" '
                          f'source={quoteattr(self._ssv_name(c))}/>',
                          "        </ssd:ParameterBindings>"]
            lines.append("      </ssd:Component>")
            comps.append("\n".join(lines))
        conns = [f'      <ssd:Connection startElement={quoteattr(sc)} startConnector={quoteattr(sv)} '
                 f'endElement={quoteattr(ec)} endConnector={quoteattr(ev)}/>'
                 for sc, sv, ec, ev in self.connections]
        parts = ['<?xml version="1.0" encoding="UTF-8"?>',
                 f'<ssd:SystemStructureDescription {NS}'
                 + (f" xmlns:oms={quoteattr(OMS_NS)}" if self.step_size is not None else "")
                 + f' version="1.0" name={quoteattr(self.name)}>',
                 f'  <ssd:System name={quoteattr(self.name)}'
                 + (f' description={quoteattr(self.description)}' if self.description else "") + ">",
                 "    <ssd:Elements>", *comps, "    </ssd:Elements>"]
        if conns:
            parts += ["    <ssd:Connections>", *conns, "    </ssd:Connections>"]
        if self.step_size is not None:
            parts += ["    <ssd:Annotations>",
                      '      <ssc:Annotation type="org.openmodelica">',
                      "        <oms:Annotations>",
                      "          <oms:SimulationInformation>",
                      f'            <oms:FixedStepMaster description="oms-ma" stepSize="{self.step_size!r}"/>',
                      "          </oms:SimulationInformation>",
                      "        </oms:Annotations>",
                      "      </ssc:Annotation>",
                      "    </ssd:Annotations>"]
        parts.append("  </ssd:System>")
        units = self._units()
        if units:
            parts += ["  <ssd:Units>", *units, "  </ssd:Units>"]
        if self.default_experiment is not None:
            t0, t1 = self.default_experiment
            parts.append(f'  <ssd:DefaultExperiment startTime="{t0!r}" stopTime="{t1!r}"/>')
        parts.append("</ssd:SystemStructureDescription>")
        return "\n".join(parts) + "\n"

    @staticmethod
    def _ssv_name(c: _Comp) -> str:
        return f"resources/{c.name}.ssv"

    def write(self, ssp_path) -> Path:
        """Write the SSP zip (the FMUs are stored once per file name)."""
        path = Path(ssp_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fmus = {}
        for c in self.components:
            other = fmus.setdefault(c.fmu.name, c.fmu)
            if other.resolve() != c.fmu.resolve():
                raise ValueError(f"two different FMUs named {c.fmu.name}: {other} and {c.fmu}")
        for c in self.components:
            self._typed(c)  # refuses Strings of a portable SSP before anything is written
        tmp = path.with_suffix(path.suffix + ".tmp")
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", self.ssd())
            for c in self.components:
                if c.parameters:
                    zf.writestr(self._ssv_name(c), self._ssv(c))
            for name, fmu in fmus.items():
                zf.write(fmu, f"resources/{name}", compress_type=zipfile.ZIP_STORED)
        tmp.replace(path)
        return path
