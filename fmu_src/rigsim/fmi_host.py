"""FMI 2.0 callbacks for FMPy's ``FMU2Slave.instantiate``: one set-up for the rig's master
and the test harnesses that host an FMU (imports fmpy only, neither drillstring nor
rig_control, so that an FMU's bundled copies are the ones it runs)."""
from __future__ import annotations

from ctypes import byref

__all__ = ["fmi2_callbacks"]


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
