"""The exchange plan of a system: which value goes where, built from a
:class:`~rigsim.structure.SystemStructure` alone (no FMU is loaded).

A master holds two value vectors: every Real output of every component (``real``) and
every Integer/Boolean output (``int``, Enumerations as Integers). The plan says

- for each output, its slot (the component's place in stepping order), value reference,
  FMI type and place in its vector (:class:`Output`);
- for each connection, the source slot and value reference, the target slot and value
  reference, the source's place in its vector and the linear transformation
  (:class:`Link`).

A slot's outputs are contiguous in each vector (Real outputs in slot order; per slot the
Integer block, then the Boolean block), so that one FMI call gets them all into place.
Instance and variable are kept as a pair everywhere: names with dots need no splitting.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from .structure import SystemStructure

__all__ = ["Output", "Link", "SlotExchange", "ExchangePlan", "build_plan", "int_type"]


def int_type(fmi_type: str) -> str:
    """The FMI call type of an integer-like variable: Enumerations are set as Integers."""
    return "Integer" if fmi_type == "Enumeration" else fmi_type


@dataclass(frozen=True)
class Output:
    """An output of a component and its place in the master's value vectors."""

    slot: int             # the component's place in stepping order
    component: str
    variable: str
    value_reference: int
    fmi_type: str         # "Real", "Integer" or "Boolean"
    index: int            # place in the Real vector (Real) or the Integer/Boolean vector
    unit: str = ""

    @property
    def name(self) -> str:
        return f"{self.component}.{self.variable}"

    @property
    def real(self) -> bool:
        return self.fmi_type == "Real"


@dataclass(frozen=True)
class Link:
    """A connection resolved: source slot and value reference to target slot and value
    reference, with the source's place in its value vector."""

    source_slot: int
    source_vr: int
    target_slot: int
    target_vr: int
    fmi_type: str         # of the target: "Real", "Integer" or "Boolean"
    source_index: int     # in the Real vector (Real) or the Integer/Boolean vector
    source: tuple[str, str]   # (instance, variable)
    target: tuple[str, str]
    factor: float = 1.0
    offset: float = 0.0
    unit: str = ""        # the target's declared unit

    @property
    def real(self) -> bool:
        return self.fmi_type == "Real"

    @property
    def target_name(self) -> str:
        return f"{self.target[0]}.{self.target[1]}"


@dataclass(frozen=True)
class SlotExchange:
    """What one slot gets and sets in one exchange.

    ``real_outputs``: value references, their first place in the Real vector (contiguous);
    ``int_outputs``: FMI type -> (value references, first place in the Integer vector);
    ``real_inputs``: the Real links into the slot; ``int_inputs``: FMI type -> links.
    """

    slot: int
    name: str
    real_outputs: tuple[tuple[int, ...], int]
    int_outputs: dict[str, tuple[tuple[int, ...], int]]
    real_inputs: tuple[Link, ...]
    int_inputs: dict[str, tuple[Link, ...]]


@dataclass(frozen=True)
class ExchangePlan:
    """Outputs and links of a system in stepping order (see the module documentation)."""

    components: tuple[str, ...]
    real_outputs: tuple[Output, ...]
    int_outputs: tuple[Output, ...]
    links: tuple[Link, ...]

    @property
    def n_real(self) -> int:
        return len(self.real_outputs)

    @property
    def n_int(self) -> int:
        return len(self.int_outputs)

    def output(self, component: str, variable: str) -> Output:
        """The output ``variable`` of ``component`` (KeyError if it is none)."""
        for o in self.real_outputs + self.int_outputs:
            if (o.component, o.variable) == (component, variable):
                return o
        raise KeyError(f"no output {component}.{variable} in the plan")

    def slot(self, i: int) -> SlotExchange:
        """The exchange of slot ``i``."""
        reals = [o for o in self.real_outputs if o.slot == i]
        ints: dict[str, list[Output]] = {}
        for o in self.int_outputs:
            if o.slot == i:
                ints.setdefault(o.fmi_type, []).append(o)
        into = [k for k in self.links if k.target_slot == i]
        int_inputs: dict[str, list[Link]] = {}
        for k in into:
            if not k.real:
                int_inputs.setdefault(k.fmi_type, []).append(k)
        return SlotExchange(
            slot=i, name=self.components[i],
            real_outputs=(tuple(o.value_reference for o in reals), reals[0].index if reals else 0),
            int_outputs={t: (tuple(o.value_reference for o in os_), os_[0].index) for t, os_ in ints.items()},
            real_inputs=tuple(k for k in into if k.real),
            int_inputs={t: tuple(ks) for t, ks in int_inputs.items()})


def build_plan(system: SystemStructure, order: Sequence[int] | None = None) -> ExchangePlan:
    """The exchange plan of a validated ``system``, its components stepped in ``order``
    (indices into ``system.components``; default SSD order)."""
    order = list(range(len(system.components))) if order is None else list(order)
    comps = [system.components[i] for i in order]
    reals: list[Output] = []
    for slot, c in enumerate(comps):
        for v in c.outputs():
            if v.type == "Real":
                reals.append(Output(slot, c.name, v.name, v.value_reference, "Real", len(reals),
                                    v.unit or ""))
    ints: list[Output] = []
    for slot, c in enumerate(comps):
        for typ in ("Integer", "Boolean"):
            for v in c.outputs():
                if v.type in ("Integer", "Boolean", "Enumeration") and int_type(v.type) == typ:
                    ints.append(Output(slot, c.name, v.name, v.value_reference, typ, len(ints)))
    where = {(o.component, o.variable): o for o in reals + ints}
    links = []
    for slot, c in enumerate(comps):
        for k in system.connections:
            if k.end_component != c.name:
                continue
            dst = c.variables[k.end_variable]
            src = where[(k.start_component, k.start_variable)]
            real = dst.type == "Real"
            links.append(Link(
                source_slot=src.slot, source_vr=src.value_reference, target_slot=slot,
                target_vr=dst.value_reference,
                fmi_type="Real" if real else ("Integer" if dst.type in ("Integer", "Enumeration") else "Boolean"),
                source_index=src.index, source=(k.start_component, k.start_variable),
                target=(k.end_component, k.end_variable),
                factor=k.factor if real else 1.0, offset=k.offset if real else 0.0,
                unit=(dst.unit or "") if real else ""))
    return ExchangePlan(components=tuple(c.name for c in comps), real_outputs=tuple(reals),
                        int_outputs=tuple(ints), links=tuple(links))
