"""A slot: one component of a running master, its :class:`~rigsim.fmi_host.FmuInstance`
bound to its part of the :class:`~rigsim.plan.ExchangePlan` and the master's value vectors.

The coupling algorithms (:mod:`rigsim.algorithms`) step slots through three calls:
``set_inputs()`` (from the value vectors), ``do_step(t, h)``, ``get_outputs()`` (into the
value vectors, in place).
"""
from __future__ import annotations

import ctypes
from ctypes import POINTER, c_double, c_int, c_uint

import numpy as np

__all__ = ["Slot"]


def _ptr(arr: np.ndarray, ctype, offset: int = 0):
    return ctypes.cast(arr.ctypes.data + offset * arr.itemsize, POINTER(ctype))


def _vrs(values) -> ctypes.Array:
    return (c_uint * len(values))(*values)


class Slot:
    """One component in the master (see the module documentation).

    Parameters
    ----------
    instance : rigsim.fmi_host.FmuInstance
        Instantiated.
    exchange : rigsim.plan.SlotExchange
    real, ints : numpy.ndarray
        The master's Real (float64) and Integer/Boolean (int32) value vectors.
    """

    def __init__(self, instance, exchange, real: np.ndarray, ints: np.ndarray):
        self.instance = instance
        self.name = instance.name
        self.source = instance.source
        self.real, self.ints = real, ints
        c = instance.component
        vrs, first = exchange.real_outputs
        getters = {"Integer": instance.get_integer, "Boolean": instance.get_boolean}
        setters = {"Integer": instance.set_integer, "Boolean": instance.set_boolean}
        # each call with its arguments bound: (function, component, vrs, n, pointer)
        self.output_calls = []
        if vrs:
            self.output_calls.append((instance.get_real, c, _vrs(vrs), len(vrs), _ptr(real, c_double, first)))
        for typ, (vrs_i, first_i) in exchange.int_outputs.items():
            self.output_calls.append((getters[typ], c, _vrs(vrs_i), len(vrs_i), _ptr(ints, c_int, first_i)))
        links = exchange.real_inputs
        self.n_real_in = len(links)
        self.real_in_vr = _vrs([k.target_vr for k in links])
        self.real_in_src = np.array([k.source_index for k in links], dtype=np.intp)
        self.real_in_factor = np.array([k.factor for k in links], dtype=float)
        self.real_in_offset = np.array([k.offset for k in links], dtype=float)
        self.real_in_identity = bool(np.all(self.real_in_factor == 1.0) and np.all(self.real_in_offset == 0.0))
        self.real_in = np.zeros(len(links))
        self.real_in_ptr = _ptr(self.real_in, c_double)
        self.set_real = instance.set_real
        # integer-like inputs by FMI type: (setter, component, vrs, n, sources, buffer, pointer)
        self.int_in = []
        for typ, ks in exchange.int_inputs.items():
            buf = np.zeros(len(ks), dtype=np.int32)
            self.int_in.append((setters[typ], c, _vrs([k.target_vr for k in ks]), len(ks),
                                np.array([k.source_index for k in ks], dtype=np.intp), buf, _ptr(buf, c_int)))
        self._do_step = instance.do_step
        self.component = c

    def _set_int_inputs(self) -> None:
        for setter, c, vr, n, src, buf, ptr in self.int_in:
            np.take(self.ints, src, out=buf)
            setter(c, vr, n, ptr)

    def set_inputs(self) -> None:
        """Set every connected input from the value vectors."""
        if self.n_real_in:
            if self.real_in_identity:
                np.take(self.real, self.real_in_src, out=self.real_in)
            else:
                np.multiply(self.real[self.real_in_src], self.real_in_factor, out=self.real_in)
                self.real_in += self.real_in_offset
            self.set_real(self.component, self.real_in_vr, self.n_real_in, self.real_in_ptr)
        self._set_int_inputs()

    def set_finite_inputs(self) -> None:
        """Initialization mode: set only the Real inputs whose source value is finite (FMUs
        may report NaN for outputs they compute at ``exitInitializationMode``)."""
        if self.n_real_in:
            vals = self.real[self.real_in_src] * self.real_in_factor + self.real_in_offset
            ok = np.isfinite(vals)
            if ok.any():
                vrs = [vr for vr, good in zip(self.real_in_vr, ok) if good]
                self.instance.fmu.setReal(vrs, [float(x) for x in vals[ok]])
        self._set_int_inputs()

    def do_step(self, t: float, h: float) -> None:
        self._do_step(self.component, t, h, 1)

    def get_outputs(self) -> None:
        """Get every output into its place in the value vectors."""
        for getter, c, vr, n, ptr in self.output_calls:
            getter(c, vr, n, ptr)
