"""System structure of an SSP: components, connections and parameter values.

The SSD is read with :func:`fmpy.ssp.ssd.read_ssd` (schema-validated); this module only
gathers what a master needs from it: each component's FMU and model description, the
connections between FMU variables, and the parameter values bound to each component
(inline ``ssd:ParameterValues`` or ``.ssv`` files, grouped by parameter-set name).
"""
from __future__ import annotations

import math
import re
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "SystemStructureError",
    "Variable",
    "Component",
    "Connection",
    "ParameterValue",
    "SystemStructure",
    "load_system",
    "parse_value",
    "choice_codes",
    "split_name",
    "variables_of",
]


class SystemStructureError(ValueError):
    """An SSP that cannot be run as given.

    Parameters
    ----------
    source : str
        The SSP (or system) the problems were found in.
    problems : list of str
        Every problem found, each naming the component and variable.
    """

    def __init__(self, source: str, problems: list[str]):
        self.source = source
        self.problems = list(problems)
        n = len(self.problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{source}: {n} problem{'s' if n != 1 else ''} found before the run:\n{lines}")


@dataclass(frozen=True)
class Variable:
    """One FMI 2.0 scalar variable, as its model description declares it."""

    name: str
    value_reference: int
    type: str  # "Real" | "Integer" | "Boolean" | "String" | "Enumeration"
    causality: str
    variability: str
    unit: str | None
    start: Any
    min: float | None
    max: float | None
    description: str | None = None


@dataclass
class Component:
    """An FMU instance of the system.

    Attributes
    ----------
    name : str
        Instance name (the SSD component name).
    source : str
        The ``source`` attribute in the SSD (path inside the SSP).
    fmu_path : pathlib.Path or None
        The extracted FMU, None if the SSP does not contain it.
    model_description : fmpy.model_description.ModelDescription or None
        None if the FMU is missing or unreadable (see ``load_problem``).
    variables : dict
        Variable name -> :class:`Variable`.
    connectors : dict
        SSD connector name -> kind ("input", "output", "parameter", ...).
    """

    name: str
    source: str
    fmu_path: Path | None
    model_description: Any = None
    variables: dict[str, Variable] = field(default_factory=dict)
    connectors: dict[str, str] = field(default_factory=dict)
    load_problem: str | None = None

    def inputs(self) -> list[Variable]:
        """Variables of causality input."""
        return [v for v in self.variables.values() if v.causality == "input"]

    def outputs(self) -> list[Variable]:
        """Variables of causality output."""
        return [v for v in self.variables.values() if v.causality == "output"]


@dataclass(frozen=True)
class Connection:
    """A connection from an output of one component to an input of another."""

    start_component: str
    start_variable: str
    end_component: str
    end_variable: str
    factor: float = 1.0
    offset: float = 0.0

    @property
    def start(self) -> str:
        return f"{self.start_component}.{self.start_variable}"

    @property
    def end(self) -> str:
        return f"{self.end_component}.{self.end_variable}"


@dataclass(frozen=True)
class ParameterValue:
    """A value given to a component variable by the SSD/SSV or by the caller."""

    component: str
    variable: str
    type: str | None  # SSV type ("Real", ...) or None for a caller's Python value
    value: Any  # str as written in the SSV, or a Python value
    unit: str | None
    origin: str  # e.g. "parameter set 'rig' (resources/pi.ssv)" or "caller"


def split_name(name: str, instances) -> tuple[str, str]:
    """``"instance.variable"`` as ``(instance, variable)``, the instance being the longest
    of ``instances`` that ``name`` starts with (followed by a dot): instance names may
    contain dots (``"rig.a"``) and so may variable names (``"top_drive.mode"``). A name
    that starts with none of them is split at its first dot (so that a check can say
    which instance it does not know).
    """
    name = str(name)
    known = [i for i in instances if name.startswith(f"{i}.") and len(name) > len(i) + 1]
    if known:
        inst = max(known, key=len)
        return inst, name[len(inst) + 1:]
    inst, _, var = name.partition(".")
    return inst, var


_CODES = re.compile(r"\(codes: (\d+ = [^,()]+(?:, \d+ = [^,()]+)*)\)")


def choice_codes(description: str | None) -> dict[str, int]:
    """Name -> code of a mode-like Integer parameter, from its description.

    The project's FMUs declare a parameter that takes one of a few names (``top_drive.mode``:
    ``speed`` or ``torque``) as an Integer whose description ends with its codes,
    ``(codes: 0 = speed, 1 = torque)`` (``fmi_plumbing.variables.codes_text``); empty for
    any other description.
    """
    found = _CODES.findall(description or "")
    if not found:
        return {}
    out = {}
    for item in found[-1].split(", "):
        code, _, name = item.partition(" = ")
        out[name.strip()] = int(code)
    return out


def parse_value(var: Variable, value: Any) -> tuple[Any, str | None]:
    """Convert ``value`` to the Python value of ``var``'s FMI type.

    An Integer whose description lists codes (:func:`choice_codes`) also takes the name
    of a code (``"torque"`` -> 1).

    Returns
    -------
    (value, problem)
        ``problem`` is None if the value is acceptable for the type, else a sentence.
    """
    t = var.type
    if t == "Integer" and isinstance(value, str):
        codes = choice_codes(var.description)
        if codes and not value.strip().lstrip("+-").isdigit():
            if value.strip() in codes:
                return codes[value.strip()], None
            listed = ", ".join(f"{c} = {n}" for n, c in codes.items())
            return None, f"{value!r} is none of the choices of {var.name} (Integer codes: {listed})"
    try:
        if t == "Real":
            if isinstance(value, bool):
                return None, "a Boolean given to a Real"
            x = float(value)
            if not math.isfinite(x):
                return None, f"{value!r} is not a finite number"
            return x, None
        if t in ("Integer", "Enumeration"):
            if isinstance(value, bool):
                return None, "a Boolean given to an Integer"
            if isinstance(value, float):
                if not value.is_integer():
                    return None, f"{value!r} is not an integer"
                return int(value), None
            return int(str(value).strip()), None
        if t == "Boolean":
            if isinstance(value, (bool, int)) and value in (0, 1):
                return bool(value), None
            s = str(value).strip().lower()
            if s in ("true", "1"):
                return True, None
            if s in ("false", "0"):
                return False, None
            return None, f"{value!r} is not a Boolean (true/false)"
        if t == "String":
            if not isinstance(value, str):
                return None, f"{value!r} is not a string"
            return value, None
    except (TypeError, ValueError):
        return None, f"{value!r} is not a valid {t}"
    return None, f"variables of type {t} are not supported"


@dataclass
class SystemStructure:
    """The system of an SSP, ready for validation and a master.

    Use :func:`load_system`; call :meth:`close` (or use it as a context manager) to
    delete the extracted files.

    Attributes
    ----------
    name : str
        The SSD's name.
    path : pathlib.Path
        The SSP file.
    components : list of Component
        In SSD order.
    connections : list of Connection
        In SSD order.
    parameter_sets : dict
        Parameter-set name -> list of :class:`ParameterValue` (all components).
    """

    name: str
    path: Path
    directory: Path
    components: list[Component]
    connections: list[Connection]
    parameter_sets: dict[str, list[ParameterValue]]
    problems: list[str] = field(default_factory=list)
    _tmp: Any = None

    def component(self, name: str) -> Component:
        """The component called ``name`` (KeyError if none)."""
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(f"no component {name!r} in {self.path.name} (components: "
                       f"{', '.join(c.name for c in self.components)})")

    def select_parameter_set(self, name: str | None = None) -> tuple[str | None, list[ParameterValue]]:
        """The parameter set a run applies.

        ``name=None``: the only set if there is exactly one, none if there is none;
        an SSP with several sets needs a name (as Ecos' ``--parameterSet``).
        """
        if name is None:
            if not self.parameter_sets:
                return None, []
            if len(self.parameter_sets) == 1:
                (only,) = self.parameter_sets
                return only, list(self.parameter_sets[only])
            raise SystemStructureError(str(self.path), [
                f"the SSD has {len(self.parameter_sets)} parameter sets "
                f"({', '.join(sorted(self.parameter_sets))}): name the one to apply"])
        if name not in self.parameter_sets:
            raise SystemStructureError(str(self.path), [
                f"no parameter set {name!r} (the SSD has: "
                f"{', '.join(sorted(self.parameter_sets)) or 'none'})"])
        return name, list(self.parameter_sets[name])

    def close(self) -> None:
        """Delete the extracted SSP."""
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def variables_of(md) -> dict[str, Variable]:
    """Name -> :class:`Variable` of every variable of a model description."""
    out = {}
    for v in md.modelVariables:
        unit = v.unit
        if unit is None and v.declaredType is not None:
            unit = getattr(v.declaredType, "unit", None)

        def num(x):
            try:
                return None if x is None else float(x)
            except (TypeError, ValueError):
                return None

        out[v.name] = Variable(
            name=v.name, value_reference=int(v.valueReference), type=v.type,
            causality=v.causality, variability=v.variability, unit=unit or None,
            start=v.start, min=num(v.min), max=num(v.max), description=v.description)
    return out


def load_system(ssp_path: str | Path) -> SystemStructure:
    """Read an SSP (zip with ``SystemStructure.ssd``) and its FMUs' model descriptions.

    Problems that make the SSP unusable as a whole (not a zip, schema-invalid SSD)
    raise :class:`SystemStructureError`; per-component problems (missing or unreadable
    FMU) are collected in ``SystemStructure.problems`` for :func:`rigsim.validation.validate`.
    """
    from fmpy import read_model_description
    from fmpy.ssp.ssd import Component as SsdComponent, find_components, read_ssd

    path = Path(ssp_path)
    if not path.is_file():
        raise SystemStructureError(str(path), [f"no such SSP file: {path}"])
    if not zipfile.is_zipfile(path):
        raise SystemStructureError(str(path), [f"{path.name} is not an SSP (zip) archive"])
    try:
        ssd = read_ssd(str(path), validate=True)
    except Exception as exc:  # fmpy raises plain Exception on schema errors
        raise SystemStructureError(str(path), [f"SystemStructure.ssd: {exc}"]) from exc

    tmp = Path(tempfile.mkdtemp(prefix="rigsim_ssp_"))
    with zipfile.ZipFile(path) as zf:
        zf.extractall(tmp)

    problems: list[str] = []
    components: list[Component] = []
    parameter_sets: dict[str, list[ParameterValue]] = {}
    for element in ssd.system.elements:
        if not isinstance(element, SsdComponent):
            problems.append(f"element {element.name!r}: only FMU components are supported "
                            f"(nested systems and signal dictionaries are not)")
    for c in find_components(ssd.system):
        fmu = tmp / c.source
        comp = Component(name=c.name, source=c.source, fmu_path=fmu if fmu.is_file() else None,
                         connectors={k.name: k.kind for k in c.connectors})
        if comp.fmu_path is None:
            comp.load_problem = f"component {c.name!r}: its FMU {c.source!r} is not in the SSP"
        else:
            try:
                md = read_model_description(str(fmu), validate=False)
                comp.model_description = md
                comp.variables = variables_of(md)
                if md.fmiVersion != "2.0" or md.coSimulation is None:
                    comp.load_problem = (f"component {c.name!r}: {c.source} is not an FMI 2.0 "
                                         f"co-simulation FMU (fmiVersion {md.fmiVersion})")
            except Exception as exc:
                comp.load_problem = f"component {c.name!r}: cannot read {c.source}: {exc}"
        if comp.load_problem:
            problems.append(comp.load_problem)
        components.append(comp)
        for binding in c.parameterBindings:
            if binding.prefix:
                problems.append(f"component {c.name!r}: parameter bindings with a prefix "
                                f"({binding.prefix!r}) are not supported")
            origin_file = f" ({binding.source})" if binding.source else ""
            for pset in binding.parameterValues:
                set_name = pset.name or ""
                for p in pset.parameters:
                    parameter_sets.setdefault(set_name, []).append(ParameterValue(
                        component=c.name, variable=p.name, type=p.type, value=p.value,
                        unit=p.unit, origin=f"parameter set {set_name!r}{origin_file}"))
            if binding.parameterMapping:
                problems.append(f"component {c.name!r}: parameter mappings are not supported")

    connections = []
    for k in ssd.system.connections:
        t = getattr(k, "linearTransformation", None)
        connections.append(Connection(
            start_component=k.startElement, start_variable=k.startConnector,
            end_component=k.endElement, end_variable=k.endConnector,
            factor=float(t.factor) if t is not None else 1.0,
            offset=float(t.offset) if t is not None else 0.0))

    return SystemStructure(name=ssd.name, path=path, directory=tmp, components=components,
                           connections=connections, parameter_sets=parameter_sets,
                           problems=problems, _tmp=tmp)
