"""The contract every rig-control law follows (plain Python, no numpy).

A law is a small discrete-time system: named input :class:`Port` s, output ports, fixed
:class:`Setting` s (FMI parameters) and a state of plain floats.  The host (a Python loop,
an FMI slave, a co-simulation master) drives it as::

    law = LAWS["pi"](kp=..., ki=..., torque_limit=...)   # validates, ControlSettingError
    y = law.initial_outputs(inputs_at_t0, t0=0.0)         # outputs at the start time
    y = law.step(t, dt, inputs_at_t)                      # outputs valid at t + dt

``step`` advances the state over ``[t, t + dt]`` with the inputs held at their values at
``t`` (zero-order hold, a sampled-data controller) and returns the outputs valid at
``t + dt``.  Outputs are functions of the state only (no direct feedthrough), so an FMI
wrapper declares every output with ``dependencies=""``; the laws of this package also
compute their initial outputs from their settings alone (``initial_outputs`` validates the
inputs but does not use them), so initial unknowns have no dependencies either.

Bad input never passes silently: settings are checked at construction, all problems at
once (:class:`ControlSettingError`); inputs and the step size are checked at every call,
all problems at once (:class:`ControlInputError`); a non-finite input is an error, not a NaN
output.  ``get_state``/``set_state`` exchange JSON-able plain data (FMI state
serialization).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping

from value_ranges import ValueRange, unit_text   # the check and its message, shared with drillstring.params

__all__ = ["Port", "Setting", "ControlSettingError", "ControlInputError", "ControlLaw",
           "STATE_FORMAT"]

#: Version tag of the dictionaries returned by :meth:`ControlLaw.get_state`.
STATE_FORMAT = 1


@dataclass(frozen=True)
class Port:
    """An input or output of a law.

    Parameters
    ----------
    name : str
        Variable name (also the FMI variable name).
    unit : str
        SI unit (``"1"`` for dimensionless).
    description : str
        What the signal is, in words.
    start : float
        Value an FMI wrapper gives the variable before the first exchange.
    kind : type
        ``float`` or ``bool``.
    """

    name: str
    unit: str
    description: str
    start: float = 0.0
    kind: type = float

    def check(self, law: str, value: Any) -> str | None:
        """Return a problem message for the input ``value``, or None when it is allowed."""
        head = f"{law}: input {self.name} = {value!r}{unit_text(self.unit)}"
        if self.kind is bool:
            return None if isinstance(value, bool) else f"{head}: must be true or false"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{head}: must be a finite number"
        if not math.isfinite(value):
            return f"{head}: must be a finite number"
        return None


@dataclass(frozen=True)
class Setting(ValueRange):
    """A fixed parameter of a law.

    ``low``/``high`` bound a number (``None``: unbounded); ``low_open``/``high_open``
    exclude the bound itself.  ``kind`` is ``float``, ``int``, ``bool`` or ``str``;
    a ``str`` setting with ``choices`` must be one of them.  Laws add cross-setting and
    format checks (e.g. parsing a time table) in :meth:`ControlLaw._check_values`.
    """

    name: str
    unit: str
    default: float | int | bool | str
    description: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    kind: type = float
    choices: tuple[str, ...] = ()

    def check(self, law: str, value: Any) -> str | None:
        """Return a problem message naming law, setting, value, unit and range, or None."""
        return self.value_problem(f"{law}.{self.name}", value)


class ControlSettingError(ValueError):
    """Invalid settings of a law; ``problems`` lists one message per bad setting."""

    def __init__(self, law: str, problems: list[str]):
        self.law = law
        self.problems = list(problems)
        lines = "\n  - ".join(self.problems)
        super().__init__(f"{len(self.problems)} invalid setting(s) of control law {law!r}:\n  - {lines}")


class ControlInputError(ValueError):
    """Invalid inputs or step size given to a law; ``problems`` lists all of them."""

    def __init__(self, law: str, problems: list[str]):
        self.law = law
        self.problems = list(problems)
        lines = "\n  - ".join(self.problems)
        super().__init__(f"{len(self.problems)} invalid input(s) to control law {law!r}:\n  - {lines}")


class ControlLaw:
    """Base class of a rig-control law (see the module docstring for the contract).

    Subclasses declare ``name``, ``description``, ``inputs``, ``outputs``, ``settings``
    and ``state_names`` and implement :meth:`_reset_state`, :meth:`_advance` and
    :meth:`_outputs`; they may add cross-setting checks in :meth:`_check_values` and
    derived constants in :meth:`_prepare`.  Validated settings are in ``self.settings``
    (a dict, defaults filled in); the state is ``self._x`` (dict name -> float).
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    inputs: ClassVar[tuple[Port, ...]] = ()
    outputs: ClassVar[tuple[Port, ...]] = ()
    settings: ClassVar[tuple[Setting, ...]] = ()
    state_names: ClassVar[tuple[str, ...]] = ()

    # -- settings -------------------------------------------------------------------
    def __init__(self, **settings: Any):
        problems = self.check_settings(settings)
        if problems:
            raise ControlSettingError(self.name, problems)
        values = {s.name: s.default for s in type(self).settings}
        values.update(settings)
        for s in type(self).settings:     # ints given for floats become floats
            if s.kind is float:
                values[s.name] = float(values[s.name])
            elif s.kind is int:
                values[s.name] = int(values[s.name])
        self.settings: dict[str, Any] = values
        self._input_names = tuple(p.name for p in self.inputs)
        self._prepare()
        self._x: dict[str, float] = {}
        self.reset()

    @classmethod
    def setting(cls, name: str) -> Setting:
        """The :class:`Setting` called ``name`` (KeyError naming the known ones)."""
        for s in cls.settings:
            if s.name == name:
                return s
        raise KeyError(f"control law {cls.name!r} has no setting {name!r}; "
                       f"known: {', '.join(s.name for s in cls.settings)}")

    @classmethod
    def check_settings(cls, values: Mapping[str, Any]) -> list[str]:
        """Return every problem of ``values`` (missing names take their defaults); empty if fine."""
        known = {s.name: s for s in cls.settings}
        problems = [f"{cls.name}.{k}: unknown setting; known: {', '.join(known)}"
                    for k in values if k not in known]
        full = {s.name: s.default for s in cls.settings}
        full.update({k: v for k, v in values.items() if k in known})
        bad = set()
        for s in cls.settings:
            p = s.check(cls.name, full[s.name])
            if p is not None:
                problems.append(p)
                bad.add(s.name)
        problems.extend(cls._check_values(full, bad))
        return problems

    @classmethod
    def _check_values(cls, values: dict[str, Any], bad: set[str]) -> list[str]:
        """Cross-setting and format checks; ``bad`` names settings that already failed."""
        return []

    # -- the settings at the FMI boundary (the law's FMU) ----------------------------
    @classmethod
    def fmi_parameters(cls) -> tuple[Setting, ...]:
        """The FMU's parameters: the settings themselves (default), or, for a law with a
        setting that is no FMI Real/Integer/Boolean (``setpoints``' tables), another face
        of them, converted by :meth:`settings_from_fmi` and :meth:`fmi_values`."""
        return cls.settings

    @classmethod
    def settings_from_fmi(cls, values: Mapping[str, Any]) -> dict[str, Any]:
        """The law's settings from the values of :meth:`fmi_parameters` (ControlSettingError
        naming every bad FMI parameter)."""
        return {s.name: values[s.name] for s in cls.settings if s.name in values}

    @classmethod
    def fmi_values(cls, settings: Mapping[str, Any]) -> dict[str, Any]:
        """Values of :meth:`fmi_parameters` that give the law these ``settings`` (missing
        ones: defaults; ControlSettingError if they cannot be given to the FMU)."""
        return dict(settings)

    def _prepare(self) -> None:
        """Derive constants from ``self.settings`` (called once after validation)."""

    # -- life cycle -----------------------------------------------------------------
    def reset(self) -> None:
        """Return the state to its initial value (as just after construction)."""
        self._x = {k: 0.0 for k in self.state_names}
        self._reset_state()

    def _reset_state(self) -> None:
        """Set the initial state in ``self._x`` (default: all zeros)."""

    def check_inputs(self, inputs: Mapping[str, Any]) -> None:
        """Raise :class:`ControlInputError` listing every missing, unknown or bad input."""
        problems = []
        for p in self.inputs:
            if p.name not in inputs:
                problems.append(f"{self.name}: input {p.name} [{p.unit}] is missing")
            else:
                msg = p.check(self.name, inputs[p.name])
                if msg is not None:
                    problems.append(msg)
        extra = [k for k in inputs if k not in self._input_names]
        if extra:
            known = ", ".join(self._input_names) or "none"
            problems.extend(f"{self.name}: unknown input {k!r}; known: {known}" for k in extra)
        if problems:
            raise ControlInputError(self.name, problems)

    def _fast_check(self, inputs: Mapping[str, Any]) -> None:
        # the hot path: a full check only when something is off
        try:
            for k in self._input_names:
                v = inputs[k]
                if v - v != 0.0:          # NaN or inf
                    raise ValueError
            if len(inputs) != len(self._input_names):
                raise ValueError
        except (KeyError, TypeError, ValueError):
            self.check_inputs(inputs)

    def initial_outputs(self, inputs: Mapping[str, Any], t0: float | None = None) -> dict[str, float]:
        """Outputs at the start time ``t0`` (s; ``inputs`` are checked, not used).

        ``t0`` matters only to laws whose outputs follow the clock (``setpoints``): it
        sets their clock to the start time (None: keep it, 0 after :meth:`reset`).
        """
        self._fast_check(inputs)
        if t0 is not None:
            if isinstance(t0, bool) or not isinstance(t0, (int, float)) or not math.isfinite(t0):
                raise ControlInputError(self.name, [f"{self.name}: start time t0 = {t0!r} s: must be a finite number"])
            self._start(float(t0))
        return self._outputs()

    def _start(self, t0: float) -> None:
        """Set the clock of a time-driven law to the start time (default: nothing)."""

    def step(self, t: float, dt: float, inputs: Mapping[str, Any]) -> dict[str, float]:
        """Advance over ``[t, t + dt]`` with ``inputs`` held; return the outputs at ``t + dt``."""
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0) or isinstance(dt, bool):
            problems = [f"{self.name}: step size dt = {dt!r} s: must be a finite number > 0"]
            try:
                self.check_inputs(inputs)
            except ControlInputError as e:
                problems.extend(e.problems)
            raise ControlInputError(self.name, problems)
        if not (isinstance(t, (int, float)) and math.isfinite(t)):
            raise ControlInputError(self.name, [f"{self.name}: time t = {t!r} s: must be a finite number"])
        self._fast_check(inputs)
        self._advance(float(t), float(dt), inputs)
        return self._outputs()

    def _advance(self, t: float, dt: float, inputs: Mapping[str, Any]) -> None:
        raise NotImplementedError

    def _outputs(self) -> dict[str, float]:
        raise NotImplementedError

    # -- state ----------------------------------------------------------------------
    def get_state(self) -> dict:
        """The state as JSON-able plain data (law name, format version, floats)."""
        return {"law": self.name, "format": STATE_FORMAT, "state": dict(self._x)}

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore a state from :meth:`get_state` (ValueError naming what is wrong)."""
        problems = []
        if not isinstance(state, Mapping):
            raise ValueError(f"{self.name}: state must be a dict from get_state(), got {type(state).__name__}")
        if state.get("law") != self.name:
            problems.append(f"state is of law {state.get('law')!r}, not {self.name!r}")
        if state.get("format") != STATE_FORMAT:
            problems.append(f"state format {state.get('format')!r}, expected {STATE_FORMAT}")
        x = state.get("state")
        if not isinstance(x, Mapping):
            problems.append("state['state'] must be a dict of floats")
        else:
            if set(x) != set(self.state_names):
                problems.append(f"state variables {sorted(x)} do not match {sorted(self.state_names)}")
            for k, v in x.items():
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    problems.append(f"state variable {k} = {v!r}: must be a finite number")
        if problems:
            raise ValueError(f"{self.name}: cannot restore state: " + "; ".join(problems))
        self._x = {k: float(x[k]) for k in self.state_names}

    def __repr__(self) -> str:
        items = ", ".join(f"{k}={v!r}" for k, v in self.settings.items())
        return f"{type(self).__name__}({items})"
