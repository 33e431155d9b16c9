"""``PlumbedSlave``: the FMI 2.0 co-simulation plumbing every pythonfmu slave shares.

A slave subclasses :class:`PlumbedSlave`, declares its variables (:class:`Var`:
parameters, inputs, outputs, with units) and maps them onto a plain-Python model
through a few hooks (:meth:`PlumbedSlave.build_model`, :meth:`~PlumbedSlave.step_model`,
:meth:`~PlumbedSlave.model_state`, ...).  The base class owns everything FMI:

* the life-cycle phases ``instantiated -> initialization -> initialized -> terminated``
  (nothing in pythonfmu checks them): fixed parameters are refused after
  initialization, steps before it, after ``fmi2Terminate`` and after a failed step;
  a step must start at the FMU's time (within 1e-9 max(1, |t|)) and have a finite size
  > 0, and ends exactly at ``currentCommunicationPoint + communicationStepSize``;
* inputs held over each step; an input the master never set holds
  :meth:`~PlumbedSlave.unset_input`; setting an input, before initialization, to exactly
  its declared start value does not count as setting it (masters that apply every start
  value);
* error reporting: every message goes through the FMI logger, and error-status ones
  also once per text to stderr (pythonfmu drops log messages when the host did not
  instantiate with ``loggingOn``); ``DRILLSTRING_FMU_STDERR=0`` turns the echo off;
* no exception ever leaves a callback (pythonfmu 0.7 turns any into ``fmi2Fatal`` and
  its handler leaves dangling pointers): each catches, logs and returns a safe value.
  ``fmi2Error`` cannot be returned at all (pythonfmu ignores the return value of every
  callback but ``do_step``), so a refused initialization is logged with status
  ``fmi2Error`` and every following ``fmi2DoStep`` returns ``fmi2Discard``;
* FMU state: the variable values, phase and clock plus the model's state, serialized
  data-only (:mod:`fmi_plumbing.state`);
* the modelDescription fixes (:mod:`fmi_plumbing.model_description`).

``fmi2Reset`` re-runs ``__init__``: all state lives in the instance, and ``__init__``
stays cheap (the builder instantiates the class to read start values).
"""
from __future__ import annotations

import math
import os
import sys
import traceback
from operator import itemgetter

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from .model_description import finish_model_description
from .state import STATE_MAGIC, state_from_bytes, state_to_bytes
from .variables import CAST as _CAST, FALLBACK as _FALLBACK
from .variables import InitializationError, StepFailed, StepRefused, Var, same_value

__all__ = ["PlumbedSlave", "Var", "InitializationError", "StepRefused", "StepFailed"]

_INF = math.inf
_FMU_TYPE = {"real": Real, "integer": Integer, "boolean": Boolean, "string": String}
_STDERR_SWITCH = "DRILLSTRING_FMU_STDERR"


class PlumbedSlave(Fmi2Slave):
    """Base class of the project's pythonfmu slaves (see the module docstring).

    Class attributes a subclass sets: ``fmi_variables`` (tuple of :class:`Var`),
    ``fmu_name`` (used in messages, e.g. ``"drillstring.fmu"``), ``description``,
    ``default_experiment``, optionally ``bundled_packages`` (names of packages shipped in
    resources whose origin is checked) and ``fixed_parameter_hint`` (appended to the
    refusal of a fixed parameter after initialization).
    """

    fmu_name = "pythonfmu slave"
    fmi_variables: tuple[Var, ...] = ()
    bundled_packages: tuple[str, ...] = ()
    fixed_parameter_hint = "fmi2Reset and initialize again"
    #: True: step_model gets the inputs as a list in input_names order, not a dict
    inputs_as_list = False
    author = "drillstring project"

    #: pythonfmu CoSimulation capability flags forced in the modelDescription
    capabilities = {
        "needsExecutionTool": True,  # a Python 3 with the packages of resources/requirements.txt
        "canHandleVariableCommunicationStepSize": True,
        "canInterpolateInputs": False,
        "canBeInstantiatedOnlyOncePerProcess": False,
        "canGetAndSetFMUstate": True,
        "canSerializeFMUstate": True,
    }

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._declared = {v.name: v for v in self.fmi_variables}
        self._params = tuple(v for v in self.fmi_variables if v.causality == "parameter")
        self._input_vars = tuple(v for v in self.fmi_variables if v.causality == "input")
        self._output_vars = tuple(v for v in self.fmi_variables if v.causality == "output")
        # the hot path (every step): plain tuples
        self._input_names = tuple(v.name for v in self._input_vars)
        self._output_names = tuple(v.name for v in self._output_vars)
        self._output_casts = tuple((v.name, _CAST[v.type_name]) for v in self._output_vars)
        self._values = {v.name: v.start for v in self._params}
        # inputs by position (input_names order): the value set, whether it was set, and
        # the value each holds now (set, or unset_input as last refreshed); the names of
        # the inputs holding a non-finite Real
        self._input_index = {name: k for k, name in enumerate(self._input_names)}
        self._inputs = [_FALLBACK[v.type_name] for v in self._input_vars]
        self._input_set = [False] * len(self._input_vars)
        self._input_now = list(self._inputs)
        self._nonfinite = set()
        self._outputs = {v.name: _FALLBACK[v.type_name] for v in self._output_vars}
        self._output_seq = None        # outputs as a list in _output_names order (the hot path)
        self._outputs_stale = False    # _outputs is older than _output_seq
        self._phase = "instantiated"   # -> initialization -> initialized -> terminated
        self._t0 = 0.0                 # start time (fmi2SetupExperiment)
        self._time = 0.0               # the FMU's clock once initialized
        self._ready = False            # the model was built at initialization
        self._init_error = None        # why initialization failed
        self._failure = None           # why the model cannot continue
        self._meta: dict[int, Var] = {}  # valueReference -> Var
        self._echoed = set()           # error texts already written to stderr
        for v in self.fmi_variables:
            self._register(v)
        self._real_output_by_vr = {vr: v.name for vr, v in self._meta.items()
                                   if v.causality == "output" and v.type_name == "real"}
        position = {name: k for k, name in enumerate(self._output_names)}
        self._real_output_pos = {vr: position[name] for vr, name in self._real_output_by_vr.items()}
        self._real_input_slot = {vr: self._input_index[v.name] for vr, v in self._meta.items()
                                 if v.causality == "input" and v.type_name == "real"}
        self._pickers = {}             # tuple of valueReferences -> (itemgetter, one value?) of the outputs
        self._check_bundled_packages()

    # --- hooks a slave implements ------------------------------------------------------
    def preview_outputs(self) -> dict:
        """Outputs before initialization ends, from the current parameters (default: none).

        Masters (Ecos, FMPy's) read outputs in initialization mode and pass them on to
        connected inputs: they must be finite.  A slave returns what its model would
        give at the start time; missing or non-finite values read 0.0 / False.
        """
        return {}

    def _output_now(self, name: str):
        if self._ready or self._phase not in ("instantiated", "initialization"):
            return self._current_outputs()[name]
        key = tuple(self._values.items())
        cache = getattr(self, "_preview_cache", None)
        if cache is None or cache[0] != key:
            try:
                values = dict(self.preview_outputs() or {})
            except Exception:  # noqa: BLE001 - invalid parameters: no preview, finite fallbacks
                values = {}
            preview = {}
            for v in self._output_vars:
                x = values.get(v.name)
                if v.type_name == "boolean":
                    preview[v.name] = bool(x) if x is not None else False
                else:
                    ok = isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                    preview[v.name] = x if ok else _CAST[v.type_name](0)
            cache = self._preview_cache = (key, preview)
        return cache[1][name]

    def build_model(self) -> dict:
        """Build the model from ``self._values`` at the end of initialization.

        Returns the outputs at the start time.  Raise :class:`InitializationError` to
        refuse the parameters; any other exception is logged with its traceback.
        """
        raise NotImplementedError

    def step_model(self, t: float, h: float, inputs: dict | list) -> dict | list:
        """Advance over [t, t + h] with ``inputs`` held; return the outputs at t + h.

        ``inputs``: the values the inputs hold, a dict by name; a slave that sets
        :attr:`inputs_as_list` gets them as a list in :attr:`input_names` order instead
        (the per-step path; do not keep or change it).  The outputs: a dict by name, or a
        list in output order whose Real entries are Python floats (the per-step path;
        Booleans may be 0.0 / 1.0 there, they are cast when read).

        ``t`` and ``h`` are the master's ``currentCommunicationPoint`` (checked to be the
        FMU's time within 1e-9 max(1, |t|)) and ``communicationStepSize`` (finite, > 0);
        the FMU's clock is then ``t + h``.  Raise :class:`StepRefused` or
        :class:`StepFailed` (see there).
        """
        raise NotImplementedError

    def model_state(self) -> tuple[dict, dict]:
        """(JSON-able metadata, numeric arrays) of the built model, for an FMU state."""
        return {}, {}

    def restore_model(self, meta: dict, arrays: dict) -> None:
        """Rebuild or reuse the model for ``self._values`` and restore ``meta``/``arrays``."""
        raise NotImplementedError

    def drop_model(self) -> None:
        """Forget the model (restoring a state taken before initialization)."""

    def tune(self, name: str, value) -> None:
        """A tunable parameter set after initialization; raise ValueError to refuse it
        (``self._values`` still holds the old value)."""

    def unset_input(self, name: str):
        """Value of an input the master never set (default: its declared start).

        Read again when initialization ends, after a tuned parameter and after a restored
        state (:meth:`refresh_inputs`); a slave whose value changes at other times calls
        :meth:`refresh_inputs` itself."""
        return self.declared_input_start(name)

    def declared_input_start(self, name: str):
        """The start value the modelDescription declares for an input."""
        return self._declared[name].start

    # --- public helpers -------------------------------------------------------------------
    @property
    def phase(self) -> str:
        return self._phase

    @property
    def ready(self) -> bool:
        """True once the model is built (initialization succeeded)."""
        return self._ready

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the inputs, in the order of the list :meth:`step_model` gets."""
        return self._input_names

    def input_value(self, name: str):
        """The value an input holds now (set by the master, or :meth:`unset_input`)."""
        k = self._input_index[name]
        if self._input_set[k]:
            return self._inputs[k]
        return self.unset_input(name)

    def input_values(self) -> dict:
        """The values all inputs hold now, by name."""
        return {n: self.input_value(n) for n in self._input_names}

    def refresh_inputs(self) -> None:
        """Read :meth:`unset_input` again for every input the master has not set (once the
        model is built; the per-step list of the values inputs hold)."""
        if self._ready:
            now = [self._inputs[k] if self._input_set[k] else self.unset_input(n)
                   for k, n in enumerate(self._input_names)]
        else:  # before initialization (a restored early state): only the values set count
            now = [self._inputs[k] if self._input_set[k] else 0.0 for k in range(len(self._input_names))]
        self._input_now = now
        self._nonfinite = {v.name for v, x in zip(self._input_vars, now)
                           if v.type_name == "real" and not (isinstance(x, float) and math.isfinite(x))}

    def output_values(self) -> dict:
        outputs = self._current_outputs()
        return {n: cast(outputs[n]) for n, cast in self._output_casts}

    def error_messages(self, min_status: Fmi2Status = Fmi2Status.error) -> list[str]:
        """Messages of the log queue (not yet sent to the host) at or above a status."""
        return [m.msg for m in self.log_queue if int(m.status) >= int(min_status)]

    # --- registration ------------------------------------------------------------------
    def _register(self, v: Var) -> None:
        kind = v.type_name
        unit_text = f" [{v.unit}]" if v.unit not in ("", "1") else ""
        desc = f"{v.description}{unit_text}"
        discrete = Fmi2Variability.discrete
        if v.causality == "parameter":
            getter = lambda n=v.name, to_fmi=v.to_fmi: to_fmi(self._values[n])  # noqa: E731 - a choice's code
            attrs = dict(causality=Fmi2Causality.parameter, initial=Fmi2Initial.exact,
                         variability=Fmi2Variability.tunable if v.tunable else Fmi2Variability.fixed)
        elif v.causality == "input":
            getter = lambda n=v.name: self.input_value(n)  # noqa: E731
            attrs = dict(causality=Fmi2Causality.input,
                         variability=Fmi2Variability.continuous if kind == "real" else discrete)
        elif v.causality == "output":
            getter = lambda n=v.name: self._output_now(n)  # noqa: E731
            attrs = dict(causality=Fmi2Causality.output, initial=Fmi2Initial.calculated,
                         variability=Fmi2Variability.continuous if kind == "real" else discrete)
        else:
            raise ValueError(f"{v.name}: causality {v.causality!r} (parameter, input or output)")
        var = _FMU_TYPE[kind](v.name, description=desc, getter=getter, setter=None, **attrs)
        self.register_variable(var, nested=False)
        self._meta[var.value_reference] = v

    def _check_bundled_packages(self) -> None:
        """Warn when a bundled package comes from outside any FMU's resources.

        At run time resources/ is first on sys.path, but a module imported before the FMU
        loaded wins.  A copy from another FMU of this project (same name, same build) is
        expected in a rig; an installed package is not."""
        if not self.bundled_packages:
            return
        here = os.path.dirname(os.path.abspath(getattr(sys.modules.get(type(self).__module__), "__file__", "")
                                               or "."))
        if not os.path.isfile(os.path.join(here, "slavemodule.txt")):
            return  # not running from an FMU (build time, tests of the source tree)
        for name in self.bundled_packages:
            mod = sys.modules.get(name)
            path = os.path.abspath(getattr(mod, "__file__", "") or "") if mod else ""
            root = os.path.dirname(os.path.dirname(path))
            if path and not os.path.isfile(os.path.join(root, "slavemodule.txt")):
                self.log(f"the {name} package in use is {path}, not a copy bundled in an FMU's resources "
                         f"({here}): it was imported before the FMU loaded", Fmi2Status.warning)

    # --- logging -----------------------------------------------------------------------
    def _error(self, msg: str, status: Fmi2Status = Fmi2Status.error) -> None:
        self.log(msg, status)
        # pythonfmu 0.7 drops every log message when the host instantiated without
        # loggingOn (FMPy's default): errors also go to stderr, once per text
        if status in (Fmi2Status.error, Fmi2Status.fatal) and msg not in self._echoed \
                and os.environ.get(_STDERR_SWITCH, "1") != "0":
            self._echoed.add(msg)
            try:
                sys.stderr.write(f"{self.fmu_name} [{self.instance_name}] error: {msg}\n")
                sys.stderr.flush()
            except Exception:  # noqa: BLE001 - no stderr in some hosts
                pass

    def _crash(self, where: str) -> None:
        self._error(f"{where}: unexpected {traceback.format_exc()}")

    # --- setters and getters -----------------------------------------------------------
    def _set_value(self, vr: int, kind: str, value) -> None:
        v = self._meta[vr]
        name = v.name
        if v.type_name != kind:
            self._error(f"set{kind.capitalize()}: variable {name!r} (valueReference {vr}) is "
                        f"{v.type_name}, not {kind}; value ignored")
            return
        try:
            value = v.from_fmi(value)  # the cast; a choice's code -> its name
        except ValueError as exc:  # a code out of range: kept as set, so that initialization refuses it
            self._error(f"set{kind.capitalize()}: {exc}")
            value = _CAST[kind](value)
        if v.causality == "parameter":
            if self._phase in ("instantiated", "initialization"):
                self._values[name] = value
            elif v.tunable and self._ready:
                try:
                    self.tune(name, value)
                except ValueError as exc:
                    self._error(f"{name} = {value!r} refused (kept {self._values[name]!r}): {exc}")
                    return
                self._values[name] = value
                self.refresh_inputs()
            elif not same_value(value, self._values[name]):
                self._error(f"{name} is a fixed parameter: it cannot change after initialization "
                            f"(kept {self._values[name]!r}, ignored {value!r}); {self.fixed_parameter_hint}")
        elif v.causality == "input":
            if kind == "real" and not math.isfinite(value):
                self._error(f"input {name} = {value!r} is not finite: the next doStep will be "
                            f"refused until a finite value is set")
            k = self._input_index[name]
            before_init = self._phase in ("instantiated", "initialization")
            if before_init and not self._input_set[k] and same_value(value, self.declared_input_start(name)):
                # a master applying every start value: not an override
                return
            self._inputs[k] = self._input_now[k] = value
            self._input_set[k] = True
            if kind == "real" and not math.isfinite(value):
                self._nonfinite.add(name)
            else:
                self._nonfinite.discard(name)
        else:
            self._error(f"{name} is an output: it cannot be set (value {value!r} ignored)")

    def _set(self, kind, vrs, values):
        for vr, value in zip(vrs, values):
            self._set_one(kind, vr, value)

    def _set_one(self, kind, vr, value) -> None:
        try:
            if vr not in self._meta:
                self._error(f"set{kind.capitalize()}: no variable with valueReference {vr}")
                return
            self._set_value(vr, kind, value)
        except Exception:  # noqa: BLE001
            self._crash(f"set{kind.capitalize()}(valueReference {vr})")

    def _get(self, kind, vrs):
        if self._ready and kind == "real":
            # outputs after initialization, read straight from their store (a step's list:
            # get_real's pickers); anything else takes the checked path below
            try:
                names = self._real_output_by_vr
                outputs = self._current_outputs()
                return [float(outputs[names[vr]]) for vr in vrs]
            except (KeyError, TypeError, ValueError):
                pass
        out = []
        for vr in vrs:
            try:
                v = self._meta.get(vr)
                if v is None or v.type_name != kind:
                    what = f"is {v.type_name}" if v else "does not exist"
                    self._error(f"get{kind.capitalize()}: valueReference {vr} {what}")
                    out.append(_FALLBACK[kind])
                    continue
                out.append(_CAST[kind](self.vars[vr].getter()))
            except Exception:  # noqa: BLE001
                self._crash(f"get{kind.capitalize()}(valueReference {vr})")
                out.append(_FALLBACK[kind])
        return out

    def set_real(self, vrs, values):
        # the hot path (every step): a finite float for a Real input once initialized goes
        # straight to its slot; anything else takes the checked path of _set_value
        try:
            fast = self._phase == "initialized" and not self._nonfinite
            slots, inputs, now, is_set = self._real_input_slot, self._inputs, self._input_now, self._input_set
            for vr, value in zip(vrs, values):
                k = slots.get(vr, -1) if fast else -1
                if k >= 0 and type(value) is float and value - value == 0.0:
                    inputs[k] = now[k] = value
                    is_set[k] = True
                else:
                    self._set_one("real", vr, value)
                    fast = fast and not self._nonfinite
        except Exception:  # noqa: BLE001
            self._crash("setReal")

    def set_integer(self, vrs, values):
        self._set("integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("boolean", vrs, values)

    def set_string(self, vrs, values):
        self._set("string", vrs, values)

    def get_real(self, vrs):
        # the hot path (every step): Real outputs of a step's list, picked by one
        # itemgetter per request (cached); anything else takes the checked path of _get
        seq = self._output_seq
        if seq is not None:
            try:
                key = tuple(vrs)
                picker = self._pickers.get(key)
                if picker is None:
                    picker = self._picker(key)
                if picker is not False:
                    pick, single = picker
                    return [pick(seq)] if single else list(pick(seq))
            except Exception:  # noqa: BLE001
                pass
        return self._get("real", vrs)

    def _picker(self, key: tuple):
        """(itemgetter, one value?) of the Real outputs ``key``, or False if one is not."""
        pos = self._real_output_pos
        picker = (itemgetter(*[pos[vr] for vr in key]), len(key) == 1) \
            if key and all(vr in pos for vr in key) else False
        if len(self._pickers) < 64:
            self._pickers[key] = picker
        return picker

    def get_integer(self, vrs):
        return self._get("integer", vrs)

    def get_boolean(self, vrs):
        return self._get("boolean", vrs)

    def get_string(self, vrs):
        return self._get("string", vrs)

    # --- life cycle --------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        try:
            if self._phase != "instantiated":
                self._error("fmi2SetupExperiment is only allowed before initialization (ignored)")
            elif not math.isfinite(start_time):
                self._error(f"fmi2SetupExperiment: start time {start_time!r} is not finite (ignored)")
            else:
                self._t0 = float(start_time)
        except Exception:  # noqa: BLE001
            self._crash("fmi2SetupExperiment")

    def enter_initialization_mode(self):
        try:
            if self._phase == "instantiated":
                self._phase = "initialization"
            else:
                self._error(f"fmi2EnterInitializationMode in phase {self._phase!r} (ignored)")
        except Exception:  # noqa: BLE001
            self._crash("fmi2EnterInitializationMode")

    def exit_initialization_mode(self):
        try:
            if self._phase not in ("instantiated", "initialization"):
                self._error(f"fmi2ExitInitializationMode in phase {self._phase!r} (ignored)")
                return
            self._phase = "initialized"
            self._time = self._t0
            try:
                outputs = self.build_model()
            except InitializationError as exc:
                self._init_error = str(exc)
                self._error(f"{self.fmu_name} instance {self.instance_name!r}: initialization failed: {exc}")
                return
            except Exception as exc:  # noqa: BLE001 - SimulationError, ValueError, ...
                self._init_error = f"{type(exc).__name__}: {exc}"
                self._error(f"{self.fmu_name} instance {self.instance_name!r}: initialization failed: the model "
                            f"could not be built: {self._init_error}\n{traceback.format_exc()}")
                return
            self._ready = True
            self._store_outputs(outputs)
            self.refresh_inputs()
        except Exception:  # noqa: BLE001
            self._init_error = "unexpected error (see the log)"
            self._crash("fmi2ExitInitializationMode")

    def _current_outputs(self) -> dict:
        """The outputs as a dict (built from the list a step stored, when it stored one)."""
        if self._outputs_stale:
            self._outputs = dict(zip(self._output_names, self._output_seq))
            self._outputs_stale = False
        return self._outputs

    def _store_outputs(self, values) -> None:
        # cast when read (getters, FMU state), not at every step.  ``values``: a dict by
        # name, or (the hot path of a model that has them so) a list in _output_names order
        if isinstance(values, list):
            if len(values) != len(self._output_names):
                raise StepFailed(f"the model gave {len(values)} outputs, expected {len(self._output_names)}")
            self._output_seq = values
            self._outputs_stale = True
            return
        self._output_seq = None
        self._outputs_stale = False
        self._outputs = {name: values[name] for name in self._output_names}

    def do_step(self, current_time, step_size):
        # the hot path: one condition for a well-formed step of a ready model (NaN and inf
        # fail every comparison), the messages only when it is not
        try:
            now = self._time
            tolerance = 1e-9 * (now if now > 1.0 else (-now if now < -1.0 else 1.0))   # 1e-9 max(1, |now|)
            if not (self._ready and self._failure is None and not self._nonfinite and self._phase != "terminated"
                    and 0.0 < step_size < _INF and -tolerance <= current_time - now <= tolerance):
                return self._refuse_step(current_time, step_size)
            inputs = self._input_now if self.inputs_as_list else dict(zip(self._input_names, self._input_now))
            outputs = self.step_model(current_time, step_size, inputs)
            self._time = current_time + step_size  # the master's next communication point
            self._store_outputs(outputs)
            return True
        except StepRefused as exc:
            self._error(f"doStep refused: {exc}", Fmi2Status.discard)
            return False
        except StepFailed as exc:
            self._failure = str(exc)
            self._error(f"doStep from t = {current_time!r} s failed: {exc}")
            return False
        except Exception:  # noqa: BLE001
            self._failure = "unexpected error in doStep (see the log)"
            self._crash("fmi2DoStep")
            return False

    def _refuse_step(self, current_time, step_size) -> bool:
        """Log why a doStep cannot run (the checks of the hot path, one by one); False."""
        if not self._ready:
            if self._init_error is not None:
                self._error(f"doStep refused: initialization failed: {self._init_error}")
            else:
                self._error(f"doStep refused in phase {self._phase!r}: call fmi2ExitInitializationMode first")
            return False
        if self._phase == "terminated":
            self._error("doStep refused: the FMU was terminated (fmi2Reset to start again)")
            return False
        if self._failure is not None:
            self._error(f"doStep refused: an earlier step failed ({self._failure}); restore a saved "
                        "state with fmi2SetFMUstate or fmi2Reset")
            return False
        if not (math.isfinite(step_size) and step_size > 0.0):
            self._error(f"doStep refused: communicationStepSize = {step_size!r} must be a finite "
                        "number > 0", Fmi2Status.discard)
            return False
        if self._nonfinite:
            bad = [f"{n} = {self._input_now[k]!r}" for k, n in enumerate(self._input_names) if n in self._nonfinite]
            self._error(f"doStep refused: non-finite input(s) {', '.join(bad)}", Fmi2Status.discard)
            return False
        now = self._time
        self._error(f"doStep refused: currentCommunicationPoint = {current_time!r} s is not the "
                    f"FMU's time {now!r} s (steps must follow each other; use "
                    "fmi2SetFMUstate to go back)", Fmi2Status.discard)
        return False

    def terminate(self):
        try:
            self._phase = "terminated"
        except Exception:  # noqa: BLE001
            self._crash("fmi2Terminate")

    # --- FMU state ---------------------------------------------------------------------
    def _get_fmu_state(self):
        try:
            meta = {
                "values": dict(self._values),
                "inputs": dict(zip(self._input_names, self._inputs)),
                "input_set": dict(zip(self._input_names, self._input_set)),
                "outputs": {n: cast(o[n]) for o in (self._current_outputs(),) for n, cast in self._output_casts},
                "phase": self._phase, "t0": self._t0, "time": self._time,
                "init_error": self._init_error, "failure": self._failure, "ready": self._ready,
            }
            model_meta, arrays = self.model_state() if self._ready else ({}, {})
            meta["model"] = model_meta
            return {"meta": meta, "arrays": dict(arrays)}
        except Exception:  # noqa: BLE001
            self._crash("fmi2GetFMUstate")
            return {"invalid": "the state could not be captured (see the log)"}

    def _set_fmu_state(self, state):
        try:
            self._restore(state)
        except Exception:  # noqa: BLE001
            self._failure = "fmi2SetFMUstate failed (see the log)"
            self._crash("fmi2SetFMUstate")

    def _restore(self, state):
        if not isinstance(state, dict) or "invalid" in state or "meta" not in state:
            why = state.get("invalid") if isinstance(state, dict) else "not a state of this FMU"
            self._failure = f"fmi2SetFMUstate got an unusable state: {why}"
            self._error(f"{self._failure}; doStep is refused until a valid state is set or fmi2Reset")
            return
        meta, arrays = state["meta"], state["arrays"]
        values = meta["values"]
        names = {v.name for v in self._params}
        if set(values) != names:
            self._failure = (f"fmi2SetFMUstate: the state belongs to another set of parameters "
                             f"(missing {sorted(names - set(values))}, unknown {sorted(set(values) - names)})")
            self._error(self._failure)
            return
        self._values = {v.name: v.kind(values[v.name]) for v in self._params}  # names, not codes
        if meta["ready"]:
            self.restore_model(meta["model"], arrays)
        else:
            self.drop_model()
        self._ready = bool(meta["ready"])
        self._inputs = [_CAST[v.type_name](meta["inputs"][v.name]) for v in self._input_vars]
        self._input_set = [bool(meta["input_set"][v.name]) for v in self._input_vars]
        self._outputs = {v.name: _CAST[v.type_name](meta["outputs"][v.name]) for v in self._output_vars}
        self._output_seq = None
        self._outputs_stale = False
        self._phase = str(meta["phase"])
        self._t0 = float(meta["t0"])
        self._time = float(meta["time"])
        self._init_error = meta["init_error"]
        self._failure = meta["failure"]
        self.refresh_inputs()

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        if not isinstance(state, dict) or "meta" not in state:
            return STATE_MAGIC  # an unusable state serialises to an unusable state
        try:
            return state_to_bytes(state)
        except Exception:  # noqa: BLE001 - static: no logger; the restore will report it
            return STATE_MAGIC

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        try:
            return state_from_bytes(data)
        except Exception as exc:  # noqa: BLE001 - an exception here would be fmi2Fatal
            return {"invalid": f"the serialized state cannot be read: {exc}"}

    # --- modelDescription ----------------------------------------------------------------
    def to_xml(self, model_options=None):
        """pythonfmu's modelDescription made valid (see
        :func:`fmi_plumbing.model_description.finish_model_description`); build time only."""
        options = dict(model_options or {})
        options.update(self.capabilities)
        root = super().to_xml(options)
        return finish_model_description(root, self._meta, self.vars, self.capabilities)
