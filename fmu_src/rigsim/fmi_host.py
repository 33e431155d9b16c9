"""Hosting FMI 2.0 co-simulation FMUs on FMPy: the callbacks for ``FMU2Slave.instantiate``
(one set-up for the rig's master and the test harnesses that host an FMU), the instances
of a master (:class:`FmuInstance`, loaded by :func:`load_instances`), their logs and
extracted files. Imports fmpy only, neither drillstring nor rig_control, so that an FMU's
bundled copies are the ones it runs; uses FMPy's public names only."""
from __future__ import annotations

import shutil
from collections import deque
from ctypes import POINTER, byref, c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path

from fmpy.fmi1 import FMICallException

__all__ = ["fmi2_callbacks", "STATUS", "status_name", "InstanceLogs", "FmuFiles", "FmuInstance",
           "CheckedFunction", "FmiCallError", "load_instances"]


def fmi2_callbacks(logger):
    """``fmi2CallbackFunctions`` with ``logger(env, instance_name, status, category,
    message)`` (bytes; FMPy's logger proxy formats the C varargs of the message first,
    where this FMPy has it) and FMPy's ``calloc``/``free``.

    Keep the returned structure alive as long as the instances given it (it holds the
    ctypes callbacks).
    """
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE)

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    try:
        from fmpy.logging import addLoggerProxy
    except ImportError:  # pragma: no cover - fmpy without its logging proxy
        return callbacks
    addLoggerProxy(byref(callbacks))  # formats the C varargs of the message
    return callbacks


# -- the instances of a master ------------------------------------------------------------
#: FMI 2.0 status names by code
STATUS = ["fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending"]


def status_name(code) -> str:
    """``fmi2Discard`` for 2, ...; ``status 9`` for a code FMI does not define."""
    return STATUS[code] if isinstance(code, int) and 0 <= code < len(STATUS) else f"status {code}"


class InstanceLogs:
    """The messages each instance logs (newest last, at most ``keep``), by instance name.

    ``logger`` is the ``fmi2CallbackLogger`` to give :func:`fmi2_callbacks`; a message of
    an instance not added with :meth:`add` is dropped.
    """

    def __init__(self, keep: int = 200):
        self.keep = keep
        self._logs: dict[str, deque] = {}

    def add(self, name: str) -> deque:
        """The (new, empty) log of instance ``name``."""
        self._logs[name] = deque(maxlen=self.keep)
        return self._logs[name]

    def logger(self, env, instance_name, status, category, message) -> None:
        name = instance_name.decode("utf-8", "replace") if instance_name else "?"
        log = self._logs.get(name)
        if log is not None:
            text = message.decode("utf-8", "replace") if message else ""
            log.append((status, f"[{status_name(status)}] {text}"))


class FmuFiles:
    """Each FMU file extracted once (``fmpy.extract``); :meth:`close` removes them."""

    def __init__(self):
        self._dirs: dict[Path, str] = {}

    def unzip_directory(self, fmu_path) -> str:
        from fmpy import extract
        path = Path(fmu_path)
        if path not in self._dirs:
            self._dirs[path] = extract(str(path))
        return self._dirs[path]

    def close(self) -> None:
        dirs, self._dirs = self._dirs, {}
        for d in dirs.values():
            shutil.rmtree(d, ignore_errors=True)


_PROTOTYPES = {
    "fmi2GetReal": (POINTER(c_uint), c_size_t, POINTER(c_double)),
    "fmi2SetReal": (POINTER(c_uint), c_size_t, POINTER(c_double)),
    "fmi2GetInteger": (POINTER(c_uint), c_size_t, POINTER(c_int)),
    "fmi2SetInteger": (POINTER(c_uint), c_size_t, POINTER(c_int)),
    "fmi2GetBoolean": (POINTER(c_uint), c_size_t, POINTER(c_int)),
    "fmi2SetBoolean": (POINTER(c_uint), c_size_t, POINTER(c_int)),
    "fmi2DoStep": (c_double, c_double, c_int),
}


class FmiCallError(FMICallException):
    """An FMI call of instance ``instance`` returned fmi2Discard, fmi2Error or fmi2Fatal
    (``.function``, ``.status`` as FMPy's own)."""

    def __init__(self, function: str, status: int, instance: str):
        super().__init__(function=function, status=status)
        self.instance = instance


class CheckedFunction:
    """An FMI function of one instance's library: a status above fmi2Warning raises
    :class:`FmiCallError`."""

    __slots__ = ("f", "function", "instance")

    def __init__(self, f, function: str, instance: str):
        self.f, self.function, self.instance = f, function, instance

    def __call__(self, *args):
        status = self.f(*args)
        if status > 1:
            raise FmiCallError(self.function, status, self.instance)
        return status


class FmuInstance:
    """One FMI 2.0 co-simulation instance: its life cycle through ``fmpy.fmi2.FMU2Slave``'s
    public methods; the exchange calls (get/set Real, Integer, Boolean; doStep) as
    :class:`CheckedFunction` s of the FMU's library (``FMU2Slave.dll``, each with its own
    prototype), called with the instance pointer as :attr:`component`.

    Parameters
    ----------
    name : str
        Instance name.
    source : str
        Where the FMU is (for messages).
    unzip_directory : str
        The extracted FMU.
    model_description : fmpy.model_description.ModelDescription
    log : collections.deque
        Where the instance's messages go (:meth:`InstanceLogs.add`).
    """

    def __init__(self, name: str, source: str, unzip_directory: str, model_description, log):
        from fmpy.fmi2 import FMU2Slave

        self.name = name
        self.source = source
        self.log = log
        self.fmu = FMU2Slave(guid=model_description.guid, unzipDirectory=unzip_directory,
                             modelIdentifier=model_description.coSimulation.modelIdentifier,
                             instanceName=name)
        self.component = None
        self.get_real, self.set_real = self._function("fmi2GetReal"), self._function("fmi2SetReal")
        self.get_integer, self.set_integer = self._function("fmi2GetInteger"), self._function("fmi2SetInteger")
        self.get_boolean, self.set_boolean = self._function("fmi2GetBoolean"), self._function("fmi2SetBoolean")
        self.do_step = self._function("fmi2DoStep")

    def _function(self, name: str) -> CheckedFunction:
        f = self.fmu.dll[name]            # a fresh function pointer: FMPy's keep their prototypes
        f.argtypes = (c_void_p,) + _PROTOTYPES[name]
        f.restype = c_int
        return CheckedFunction(f, name, self.name)

    def instantiate(self, callbacks, t_start: float, t_end: float) -> None:
        """``fmi2Instantiate`` (logging on) and ``fmi2SetupExperiment``."""
        self.fmu.instantiate(callbacks=callbacks, loggingOn=True)
        self.component = self.fmu.component
        self.fmu.setupExperiment(startTime=t_start, stopTime=t_end)

    def set_value(self, fmi_type: str, value_reference: int, value) -> None:
        """Set one variable of ``fmi_type`` (Real, Integer, Enumeration, Boolean, String)."""
        vr = [value_reference]
        setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
                  "Enumeration": self.fmu.setInteger, "Boolean": self.fmu.setBoolean,
                  "String": self.fmu.setString}[fmi_type]
        setter(vr, [value])

    def messages(self, min_status: int = 0) -> list[str]:
        """The logged messages of status ``min_status`` or higher (oldest first)."""
        return [m for s, m in self.log if s >= min_status]

    def close(self) -> None:
        """``fmi2Terminate`` and ``fmi2FreeInstance`` (errors ignored: it is going)."""
        if self.component is None:
            return
        for call in (self.fmu.terminate, self.fmu.freeInstance):
            try:
                call()
            except Exception:  # noqa: BLE001 - an instance that failed may refuse either
                pass
        self.component = None


def load_instances(components, logs: InstanceLogs, files: FmuFiles) -> list[FmuInstance]:
    """An :class:`FmuInstance` of each :class:`~rigsim.structure.Component`, in order (not
    yet instantiated)."""
    return [FmuInstance(c.name, c.source, files.unzip_directory(c.fmu_path), c.model_description,
                        logs.add(c.name)) for c in components]
