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
   :class:`~rigsim.algorithms.Coupling`. Outputs are sampled after initialization
   (row at ``t0``) and after every step (row at ``t_k``: values *at* ``t_k``).

A step that returns fmi2Discard, fmi2Error or fmi2Fatal, or outputs that are not
finite, stop the run with :class:`CoSimulationError` carrying the component's logged
reason and the rows recorded so far (all finite).
"""
from __future__ import annotations

import ctypes
import math
import time as _time
from collections import deque
from ctypes import POINTER, c_double, c_int, c_uint
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy.fmi1 import FMICallException

from .algorithms import make_coupling
from .fmi_host import fmi2_callbacks
from .observers import ProgressBar, Recorder
from .structure import ParameterValue, SystemStructure, SystemStructureError, parse_value
from .timegrid import communication_steps

__all__ = ["Master", "RigResult", "CoSimulationError", "STATUS"]

STATUS = ["fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending"]


class CoSimulationError(RuntimeError):
    """A run stopped by a component.

    Attributes
    ----------
    component : str
        Instance that failed.
    time : float
        Communication point at which its step started.
    status : str
        FMI status name (``fmi2Discard`` ...) or ``"non-finite output"``.
    log : list of str
        The component's logged messages (newest last).
    result : RigResult or None
        The rows recorded before the failure.
    """

    def __init__(self, message, component=None, time=None, status=None, log=(), result=None):
        super().__init__(message)
        self.component = component
        self.time = time
        self.status = status
        self.log = list(log)
        self.result = result


@dataclass
class RigResult:
    """Samples of a co-simulation.

    Attributes
    ----------
    time : numpy.ndarray
        Sample times [s].
    values : dict
        ``"instance.variable"`` -> array over ``time`` (Booleans as 0/1 floats).
    units : dict
        ``"instance.variable"`` -> declared unit ("" if none).
    engine, coupling : str
        Which engine and coupling produced it.
    step : float
        Communication step [s].
    wall_time : float
        Seconds spent stepping (initialization excluded).
    """

    time: np.ndarray
    values: dict
    units: dict = field(default_factory=dict)
    engine: str = "fmpy"
    coupling: str = "jacobi"
    step: float = float("nan")
    wall_time: float = float("nan")
    ssp: str = ""

    @property
    def names(self) -> list[str]:
        """Variable names, ``instance.variable``."""
        return list(self.values)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.values[name]
        except KeyError:
            raise KeyError(f"no variable {name!r} in the result (have: "
                           f"{', '.join(self.values)})") from None

    def __contains__(self, name):
        return name in self.values

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second of stepping."""
        span = float(self.time[-1] - self.time[0]) if len(self.time) else 0.0
        return span / self.wall_time if self.wall_time > 0 else float("nan")

    def to_csv(self, path, names=None):
        """Write the result as CSV (see :func:`rigsim.observers.write_csv`)."""
        from .observers import write_csv
        return write_csv(self, path, names)


def _ptr(arr: np.ndarray, ctype, offset: int = 0):
    return ctypes.cast(arr.ctypes.data + offset * arr.itemsize, POINTER(ctype))


class _CallFailed(FMICallException):
    """An FMI call of one component returned fmi2Discard, fmi2Error or fmi2Fatal."""

    def __init__(self, function, status, slot):
        super().__init__(function=function, status=status)
        self.slot = slot


class _Checked:
    """A raw FMI function of one component; a status > fmi2Warning raises _CallFailed."""

    __slots__ = ("f", "name", "slot")

    def __init__(self, f, name, slot):
        self.f, self.name, self.slot = f, name, slot

    def __call__(self, *args):
        status = self.f(*args)
        if status > 1:
            raise _CallFailed(self.name, status, self.slot)
        return status


class _Slot:
    """One component in the master: its FMU, buffers and exchange plan."""

    def __init__(self, master, comp, fmu):
        self.name = comp.name
        self.comp = comp
        self.fmu = fmu
        self.log = deque(maxlen=200)
        self.master = master

    # plan: set after all slots exist
    def plan(self, V, B, real_out, int_out, real_in, int_in):
        f = self.fmu
        self.c = f.component
        raw = getattr(f, "_functions", {})  # fmpy's ctypes functions, without its wrapper

        def fn(name):
            g = raw.get(name)
            return _Checked(g, name, self) if g is not None else getattr(f, name)  # else: fmpy's wrapper

        self._get_real = fn("fmi2GetReal")
        self._set_real = fn("fmi2SetReal")
        self._do = fn("fmi2DoStep")
        get_int, get_bool = fn("fmi2GetInteger"), fn("fmi2GetBoolean")
        set_int, set_bool = fn("fmi2SetInteger"), fn("fmi2SetBoolean")
        self.n_ro = len(real_out)
        if self.n_ro:
            vrs, off = zip(*real_out)
            self.ro_vr = (c_uint * self.n_ro)(*vrs)
            self.ro_ptr = _ptr(V, c_double, off[0])
        # integer-like outputs grouped by FMI type (Integer, Boolean)
        self.io = []
        for typ, items in int_out.items():
            vrs, off = zip(*items)
            getter = get_int if typ == "Integer" else get_bool
            self.io.append((getter, (c_uint * len(vrs))(*vrs), len(vrs), _ptr(B, c_int, off[0])))
        self.n_ri = len(real_in)
        if self.n_ri:
            vrs, src, fac, ofs = zip(*real_in)
            self.ri_vr = (c_uint * self.n_ri)(*vrs)
            self.ri_src = np.array(src, dtype=np.intp)
            self.ri_fac = np.array(fac)
            self.ri_ofs = np.array(ofs)
            self.ri_identity = bool(np.all(self.ri_fac == 1.0) and np.all(self.ri_ofs == 0.0))
            self.ri_buf = np.zeros(self.n_ri)
            self.ri_ptr = _ptr(self.ri_buf, c_double)
        self.ii = []
        for typ, items in int_in.items():
            vrs, src = zip(*items)
            setter = set_int if typ == "Integer" else set_bool
            buf = np.zeros(len(vrs), dtype=np.int32)
            self.ii.append((setter, (c_uint * len(vrs))(*vrs), len(vrs),
                            np.array(src, dtype=np.intp), buf, _ptr(buf, c_int)))
        self.V, self.B = V, B

    def set_inputs(self):
        if self.n_ri:
            if self.ri_identity:
                np.take(self.V, self.ri_src, out=self.ri_buf)
            else:
                np.multiply(self.V[self.ri_src], self.ri_fac, out=self.ri_buf)
                self.ri_buf += self.ri_ofs
            self._set_real(self.c, self.ri_vr, self.n_ri, self.ri_ptr)
        for setter, vr, n, src, buf, ptr in self.ii:
            np.take(self.B, src, out=buf)
            setter(self.c, vr, n, ptr)

    def set_finite_inputs(self):
        """Initialization mode: set only the inputs whose source value is finite (FMUs
        may report NaN for outputs they compute at ``exitInitializationMode``)."""
        if self.n_ri:
            vals = self.V[self.ri_src] * self.ri_fac + self.ri_ofs
            ok = np.isfinite(vals)
            if ok.any():
                vrs = [vr for vr, good in zip(self.ri_vr, ok) if good]
                self.fmu.setReal(vrs, [float(x) for x in vals[ok]])
        for setter, vr, n, src, buf, ptr in self.ii:
            np.take(self.B, src, out=buf)
            setter(self.c, vr, n, ptr)

    def do_step(self, t, h):
        self._do(self.c, t, h, 1)

    def get_outputs(self):
        if self.n_ro:
            self._get_real(self.c, self.ro_vr, self.n_ro, self.ro_ptr)
        for getter, vr, n, ptr in self.io:
            getter(self.c, vr, n, ptr)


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
        self._slots: list[_Slot] = []
        self._extracted: dict[Path, str] = {}
        self._callbacks = None

    # -- life cycle ---------------------------------------------------------------------
    def _logger(self, env, instance_name, status, category, message):
        name = instance_name.decode("utf-8", "replace") if instance_name else "?"
        text = message.decode("utf-8", "replace") if message else ""
        label = STATUS[status] if 0 <= status < len(STATUS) else f"status {status}"
        slot = self._by_name.get(name)
        entry = f"[{label}] {text}"
        if slot is not None:
            slot.log.append((status, entry))
        else:
            self._orphan_log.append((status, entry))

    def _instantiate(self, t0, t_end):
        from fmpy import extract
        from fmpy.fmi2 import FMU2Slave

        self._by_name = {}
        self._orphan_log = deque(maxlen=200)
        cb = fmi2_callbacks(self._logger)
        self._callbacks = cb

        order = self.coupling.order([c.name for c in self.system.components])
        comps = [self.system.components[i] for i in order]
        for comp in comps:
            if comp.fmu_path not in self._extracted:
                self._extracted[comp.fmu_path] = extract(str(comp.fmu_path))
            md = comp.model_description
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._extracted[comp.fmu_path],
                            modelIdentifier=md.coSimulation.modelIdentifier,
                            instanceName=comp.name)
            slot = _Slot(self, comp, fmu)
            self._by_name[comp.name] = slot
            self._slots.append(slot)
            fmu.instantiate(callbacks=cb, loggingOn=True)
            slot.instantiated = True
            fmu.setupExperiment(startTime=t0, stopTime=t_end)

    def _apply_values(self):
        problems = []
        by = {s.name: s for s in self._slots}
        for p in self.values:
            slot = by[p.component]
            var = slot.comp.variables[p.variable]
            value, _ = parse_value(var, p.value)
            f = slot.fmu
            try:
                vr = [var.value_reference]
                if var.type == "Real":
                    f.setReal(vr, [value])
                elif var.type in ("Integer", "Enumeration"):
                    f.setInteger(vr, [value])
                elif var.type == "Boolean":
                    f.setBoolean(vr, [value])
                elif var.type == "String":
                    f.setString(vr, [value])
            except Exception as exc:
                problems.append(f"parameter {p.component}.{p.variable} = {p.value!r}: the FMU "
                                f"refused it ({exc}){self._log_text(slot)}")
        if problems:
            raise SystemStructureError(str(self.system.path), problems)

    @staticmethod
    def _log_text(slot, min_status=0):
        msgs = [m for s, m in slot.log if s >= min_status]
        return (": " + " | ".join(msgs[-5:])) if msgs else ""

    def _plan(self):
        index = {}
        real_outs, int_outs = [], []
        for s in self._slots:
            for v in s.comp.outputs():
                if v.type == "Real":
                    index[(s.name, v.name)] = ("R", len(real_outs))
                    real_outs.append((s, v))
                elif v.type in ("Integer", "Boolean", "Enumeration"):
                    int_outs.append((s, v))
        # integer-like outputs: Integer block then Boolean block per slot, contiguous
        int_list = []
        for s in self._slots:
            for typ in ("Integer", "Boolean"):
                for s2, v in int_outs:
                    t = "Integer" if v.type == "Enumeration" else v.type
                    if s2 is s and t == typ:
                        index[(s.name, v.name)] = ("I", len(int_list))
                        int_list.append((s, v, typ))
        V = np.zeros(len(real_outs))
        B = np.zeros(len(int_list), dtype=np.int32)
        self.V, self.B = V, B
        self._real_names = [f"{s.name}.{v.name}" for s, v in real_outs]
        self._int_names = [f"{s.name}.{v.name}" for s, v, _ in int_list]
        units = {f"{s.name}.{v.name}": v.unit or "" for s, v in real_outs}
        units.update({n: "" for n in self._int_names})
        self._units = units
        self._inputs = []  # (name, kind, index, factor, offset)
        for s in self._slots:
            ro = [(v.value_reference, i) for i, (s2, v) in enumerate(real_outs) if s2 is s]
            io = {}
            for i, (s2, v, typ) in enumerate(int_list):
                if s2 is s:
                    io.setdefault(typ, []).append((v.value_reference, i))
            ri, ii = [], {}
            for k in self.system.connections:
                if k.end_component != s.name:
                    continue
                dst = s.comp.variables[k.end_variable]
                kind, i = index[(k.start_component, k.start_variable)]
                name = k.end
                if dst.type == "Real":
                    ri.append((dst.value_reference, i, k.factor, k.offset))
                    self._inputs.append((name, kind, i, k.factor, k.offset, dst.unit or ""))
                else:
                    typ = "Integer" if dst.type in ("Integer", "Enumeration") else "Boolean"
                    ii.setdefault(typ, []).append((dst.value_reference, i))
                    self._inputs.append((name, kind, i, 1.0, 0.0, ""))
            s.plan(V, B, ro, io, ri, ii)

    def _check_logs(self, stage):
        problems = []
        for s in self._slots:
            bad = [m for st, m in s.log if st >= 3]
            if bad:
                text = " | ".join(bad[-5:]).replace("\n", "\n      ")
                problems.append(f"component {s.name!r} ({s.comp.source}) reported at {stage}: "
                                + text)
        if problems:
            raise SystemStructureError(str(self.system.path), problems)

    def initialize(self, t0: float, t_end: float) -> None:
        """Instantiate, parameterize and initialize all components (step 1-2 above)."""
        from fmpy.fmi1 import FMICallException

        self._t0, self._t_end = float(t0), float(t_end)
        try:
            self._instantiate(self._t0, self._t_end)
            self._apply_values()
            self._plan()
            stage = "enterInitializationMode"
            for s in self._slots:
                s.fmu.enterInitializationMode()
            stage = "initialization (exchange of outputs)"
            for _ in range(len(self._slots)):
                for s in self._slots:
                    s.set_finite_inputs()
                for s in self._slots:
                    s.get_outputs()
            stage = "exitInitializationMode"
            refused = []     # every component's refusal at once (each names its parameters)
            for s in self._slots:
                try:
                    s.fmu.exitInitializationMode()
                except FMICallException as exc:
                    refused.append((s, exc))
            if refused:
                self._check_logs("initialization")     # the components' own messages
                raise refused[0][1]
            for s in self._slots:
                s.get_outputs()
            self._check_logs("initialization")
            for s in self._slots:
                s.set_inputs()
        except FMICallException as exc:
            problems = [f"{stage}: {exc}"]
            for s in self._slots:
                text = self._log_text(s, 2)
                if text:
                    problems.append(f"component {s.name!r} ({s.comp.source}) logged{text}")
            self.terminate()
            raise SystemStructureError(str(self.system.path), problems) from exc
        except BaseException:
            self.terminate()
            raise

    def _result(self, recorder, wall):
        t, R, I = recorder.rows()
        values = {}
        for j, n in enumerate(self._real_names):
            values[n] = R[:, j].copy()
        for j, n in enumerate(self._int_names):
            values[n] = I[:, j].astype(float)
        units = dict(self._units)
        for name, kind, i, fac, ofs, unit in self._inputs:
            src = R[:, i] if kind == "R" else I[:, i].astype(float)
            values[name] = src * fac + ofs if (fac, ofs) != (1.0, 0.0) else src.copy()
            units[name] = unit
        return RigResult(time=t.copy(), values=values, units=units, engine="fmpy",
                         coupling=self.coupling.name, step=self.step_size, wall_time=wall,
                         ssp=str(self.system.path))

    def _fail(self, slot, t, exc_or_status, recorder, wall):
        status = exc_or_status
        if not isinstance(status, str):
            code = getattr(exc_or_status, "status", None)
            status = STATUS[code] if isinstance(code, int) and 0 <= code < len(STATUS) else str(exc_or_status)
            function = getattr(exc_or_status, "function", None)
            if function:
                status = f"{status} from {function}"
        log = [m for _, m in slot.log]
        reason = self._log_text(slot, 1) or ": (the FMU logged no reason)"
        result = self._result(recorder, wall)
        self.terminate()
        raise CoSimulationError(
            f"component {slot.name!r} ({slot.comp.source}) stopped the run at t = {t:.6g} s "
            f"(step {self.step_size:g} s) with {status}{reason}",
            component=slot.name, time=t, status=status, log=log, result=result)

    def run(self, t_end: float | None = None, record_every: int = 1, progress=None) -> RigResult:
        """Step from the start time to ``t_end`` and return the samples.

        Parameters
        ----------
        record_every : int
            Sample every n-th communication point (and the first one).
        progress : bool or None
            tqdm progress bar: True/False, None = on long runs only.
        """
        from fmpy.fmi1 import FMICallException

        t0 = self._t0
        t_end = self._t_end if t_end is None else float(t_end)
        h = self.step_size
        n_steps = communication_steps(t0, t_end, h)
        record_every = int(record_every)
        if record_every < 1:
            raise ValueError(f"record_every = {record_every}: must be >= 1")
        rec = Recorder(n_steps // record_every + 1, len(self.V), len(self.B))
        rec.record(t0, self.V, self.B)
        bar = ProgressBar(t0, t_end, n_steps, enabled=progress)
        slots = self._slots
        V, B = self.V, self.B
        step = self.coupling.step
        every_bar = max(1, n_steps // 200)
        start = _time.perf_counter()
        k = 0
        t = t0
        try:
            for k in range(n_steps):
                t = t0 + k * h
                t_next = t0 + (k + 1) * h
                try:
                    step(slots, t, t_next - t)
                except FMICallException as exc:
                    failing = getattr(exc, "slot", None) or self._guess_failing(exc)
                    self._fail(failing, t, exc, rec, _time.perf_counter() - start)
                total = V.sum()
                if total - total != 0.0:  # NaN or inf somewhere
                    self._non_finite(t, rec, _time.perf_counter() - start)
                if (k + 1) % record_every == 0:
                    rec.record(t_next, V, B)
                if (k + 1) % every_bar == 0:
                    bar.update(t_next)
        finally:
            bar.close()
        wall = _time.perf_counter() - start
        return self._result(rec, wall)

    def _guess_failing(self, exc):
        for s in self._slots:
            if any(st >= 2 for st, _ in s.log):
                return s
        return self._slots[0]

    def _non_finite(self, t, rec, wall):
        bad = [n for n, x in zip(self._real_names, self.V) if not math.isfinite(x)]
        comp = bad[0].split(".", 1)[0]
        slot = self._by_name[comp]
        self._fail(slot, t, f"non-finite output ({', '.join(bad)})", rec, wall)

    def terminate(self) -> None:
        """Terminate and free every instance (idempotent)."""
        slots, self._slots = self._slots, []
        for s in slots:
            try:
                s.fmu.terminate()
            except Exception:
                pass
            try:
                s.fmu.freeInstance()
            except Exception:
                pass
        import shutil
        for d in self._extracted.values():
            shutil.rmtree(d, ignore_errors=True)
        self._extracted = {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.terminate()
