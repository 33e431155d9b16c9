"""Fixed-step co-simulation master on ``fmpy.fmi2.FMU2Slave``.

Life cycle (same order as Ecos' ``simulation::init``, so that both engines start from
the same values):

1. instantiate every component (``loggingOn``, a logger that keeps each instance's
   messages), ``setupExperiment(t0, t_end)``, apply the parameter values;
2. ``enterInitializationMode``; as many rounds as there are components of: set every
   connected input from the outputs, get every output (outputs an FMU does not know
   before ``exitInitializationMode`` and reports as NaN are not passed on: the input
   keeps its start value); ``exitInitializationMode``;
   get every output. A component that logged an error by then stops the run before its
   first step (:class:`~rigsim.structure.SystemStructureError` naming it);
3. fixed communication steps of size ``h`` at ``t_k = t0 + k h``, coupled by a
   :class:`~rigsim.algorithms.Coupling`. Observers (:mod:`rigsim.observers`) are told
   after initialization (values at ``t0``) and after every step (values *at* ``t_k``);
   the :class:`~rigsim.observers.Recorder` among them keeps the result's rows.

Pieces: the FMUs are loaded by :mod:`rigsim.fmi_host`, the exchange is planned by
:mod:`rigsim.plan` (from the system alone), each component is a :class:`~rigsim.slots.Slot`,
the coupling steps the slots, the observers watch.

A step that returns fmi2Discard, fmi2Error or fmi2Fatal, or outputs that are not
finite, stop the run with :class:`CoSimulationError` carrying the component's logged
reason and the rows recorded so far (all finite).
"""
from __future__ import annotations

import math
import time as _time

import numpy as np
from fmpy.fmi1 import FMICallException

from .algorithms import make_coupling
from .fmi_host import STATUS, FmuFiles, InstanceLogs, fmi2_callbacks, load_instances, status_name
from .observers import ProgressBar, Recorder, RunView
from .plan import build_plan
from .result import CoSimulationError, RigResult, build_result
from .slots import Slot
from .structure import ParameterValue, SystemStructure, SystemStructureError, parse_value
from .timegrid import communication_steps

__all__ = ["Master", "RigResult", "CoSimulationError", "STATUS"]


def _log_text(instance, min_status: int = 0) -> str:
    msgs = instance.messages(min_status)
    return (": " + " | ".join(msgs[-5:])) if msgs else ""


class Master:
    """A fixed-step master for the system of an SSP.

    Parameters
    ----------
    system : SystemStructure
        From :func:`rigsim.structure.load_system`, already validated.
    values : list of ParameterValue
        Parameter values to apply (see :func:`rigsim.validation.resolve_parameters`).
    step : float
        Communication step [s], > 0.
    coupling : str or Coupling
        ``"jacobi"`` (default) or ``"gauss_seidel"`` (SSD order) or a
        :class:`~rigsim.algorithms.GaussSeidel` with a stated order.
    """

    def __init__(self, system: SystemStructure, values: list[ParameterValue], step: float,
                 coupling="jacobi"):
        if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
            raise ValueError(f"communication step {step!r} s: must be a finite number > 0")
        self.system = system
        self.values = values
        self.step_size = float(step)
        self.coupling = make_coupling(coupling)
        self.plan = None
        self.real = self.ints = None
        self._instances = []
        self._slots: list[Slot] = []
        self._files = FmuFiles()
        self._logs = InstanceLogs()
        self._callbacks = None
        self._t0 = self._t_end = math.nan

    # -- initialization (steps 1-2) -----------------------------------------------------
    def _load(self) -> None:
        """Load and instantiate every component, in stepping order."""
        order = self.coupling.order([c.name for c in self.system.components])
        self.plan = build_plan(self.system, order)
        self._callbacks = fmi2_callbacks(self._logs.logger)
        comps = [self.system.components[i] for i in order]
        for instance in load_instances(comps, self._logs, self._files):
            self._instances.append(instance)
            instance.instantiate(self._callbacks, self._t0, self._t_end)

    def _apply_values(self) -> None:
        problems = []
        by = {i.name: i for i in self._instances}
        for p in self.values:
            instance = by[p.component]
            var = self.system.component(p.component).variables[p.variable]
            value, _ = parse_value(var, p.value)
            try:
                instance.set_value(var.type, var.value_reference, value)
            except Exception as exc:
                problems.append(f"parameter {p.component}.{p.variable} = {p.value!r}: the FMU "
                                f"refused it ({exc}){_log_text(instance)}")
        if problems:
            raise SystemStructureError(str(self.system.path), problems)

    def _bind(self) -> None:
        """The value vectors and a slot of each instance on them."""
        self.real = np.zeros(self.plan.n_real)
        self.ints = np.zeros(self.plan.n_int, dtype=np.int32)
        self._slots = [Slot(inst, self.plan.slot(i), self.real, self.ints)
                       for i, inst in enumerate(self._instances)]

    def _check_logs(self, stage: str) -> None:
        problems = []
        for inst in self._instances:
            bad = inst.messages(3)
            if bad:
                text = " | ".join(bad[-5:]).replace("\n", "\n      ")
                problems.append(f"component {inst.name!r} ({inst.source}) reported at {stage}: "
                                + text)
        if problems:
            raise SystemStructureError(str(self.system.path), problems)

    def _exchange_initial_values(self) -> None:
        """Initialization mode: as many rounds of (set inputs, get outputs) as components."""
        for _ in range(len(self._slots)):
            for s in self._slots:
                s.set_finite_inputs()
            for s in self._slots:
                s.get_outputs()

    def _exit_initialization(self) -> None:
        refused = []     # every component's refusal at once (each names its parameters)
        for inst in self._instances:
            try:
                inst.fmu.exitInitializationMode()
            except FMICallException as exc:
                refused.append(exc)
        if refused:
            self._check_logs("initialization")     # the components' own messages
            raise refused[0]
        for s in self._slots:
            s.get_outputs()
        self._check_logs("initialization")
        for s in self._slots:
            s.set_inputs()

    def initialize(self, t0: float, t_end: float) -> None:
        """Instantiate, parameterize and initialize all components (step 1-2 above)."""
        self._t0, self._t_end = float(t0), float(t_end)
        stage = "instantiate"
        try:
            self._load()
            self._apply_values()
            self._bind()
            stage = "enterInitializationMode"
            for inst in self._instances:
                inst.fmu.enterInitializationMode()
            stage = "initialization (exchange of outputs)"
            self._exchange_initial_values()
            stage = "exitInitializationMode"
            self._exit_initialization()
        except FMICallException as exc:
            problems = [f"{stage}: {exc}"]
            for inst in self._instances:
                text = _log_text(inst, 2)
                if text:
                    problems.append(f"component {inst.name!r} ({inst.source}) logged{text}")
            self.terminate()
            raise SystemStructureError(str(self.system.path), problems) from exc
        except BaseException:
            self.terminate()
            raise

    # -- stepping (step 3) --------------------------------------------------------------
    def _result(self, recorder, wall) -> RigResult:
        return build_result(self.plan, recorder, engine="fmpy", coupling=self.coupling.name,
                            step=self.step_size, wall_time=wall, ssp=str(self.system.path))

    def _failure(self, slot, t, status, recorder, wall) -> CoSimulationError:
        """The error of a run ``slot`` stopped at ``t`` (the instances are terminated)."""
        inst = slot.instance
        reason = _log_text(inst, 1) or ": (the FMU logged no reason)"
        result = self._result(recorder, wall)
        self.terminate()
        return CoSimulationError(
            f"component {slot.name!r} ({slot.source}) stopped the run at t = {t:.6g} s "
            f"(step {self.step_size:g} s) with {status}{reason}",
            component=slot.name, time=t, status=status, log=[m for _, m in inst.log], result=result)

    def _call_failure(self, exc, t, recorder, wall) -> CoSimulationError:
        status = status_name(getattr(exc, "status", None))
        if getattr(exc, "function", None):
            status = f"{status} from {exc.function}"
        by = {s.name: s for s in self._slots}
        slot = by.get(getattr(exc, "instance", None)) or self._first_complaining()
        return self._failure(slot, t, status, recorder, wall)

    def _first_complaining(self) -> Slot:
        for s in self._slots:
            if s.instance.messages(2):
                return s
        return self._slots[0]

    def _non_finite(self, t, recorder, wall) -> CoSimulationError:
        bad = [o for o in self.plan.real_outputs if not math.isfinite(self.real[o.index])]
        slot = self._slots[bad[0].slot]
        return self._failure(slot, t, f"non-finite output ({', '.join(o.name for o in bad)})",
                             recorder, wall)

    def _step_all(self, observers, recorder, t0, n_steps, start) -> None:
        slots, V = self._slots, self.real
        step = self.coupling.step
        h = self.step_size
        for k in range(n_steps):
            t = t0 + k * h
            t_next = t0 + (k + 1) * h
            try:
                step(slots, t, t_next - t)
            except FMICallException as exc:
                raise self._call_failure(exc, t, recorder, _time.perf_counter() - start) from None
            total = V.sum()
            if total - total != 0.0:  # NaN or inf somewhere
                raise self._non_finite(t, recorder, _time.perf_counter() - start)
            for o in observers:
                o.step_complete(k + 1, t_next)

    def run(self, t_end: float | None = None, record_every: int = 1, progress=None,
            observers=()) -> RigResult:
        """Step from the start time to ``t_end`` and return the samples.

        Parameters
        ----------
        record_every : int
            Sample every n-th communication point (and the first one).
        progress : bool or None
            tqdm progress bar: True/False, None = on long runs only.
        observers : sequence of rigsim.observers.Observer
            Told of the run as well (after the recorder and the bar).
        """
        t0 = self._t0
        t_end = self._t_end if t_end is None else float(t_end)
        n_steps = communication_steps(t0, t_end, self.step_size)
        recorder = Recorder(record_every)
        watching = [recorder, ProgressBar(enabled=progress), *observers]
        view = RunView(self.plan, self.real, self.ints, t0, t_end, self.step_size, n_steps)
        for o in watching:
            o.initialized(view)
        start = _time.perf_counter()
        error = None
        try:
            self._step_all(watching, recorder, t0, n_steps, start)
        except BaseException as exc:
            error = exc
            raise
        finally:
            for o in watching:
                o.finished(error)
        return self._result(recorder, _time.perf_counter() - start)

    def terminate(self) -> None:
        """Terminate and free every instance, remove the extracted FMUs (idempotent)."""
        instances, self._instances, self._slots = self._instances, [], []
        for inst in instances:
            inst.close()
        self._files.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.terminate()
