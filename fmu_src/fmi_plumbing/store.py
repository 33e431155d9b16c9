"""``Store``: the values of an FMU instance that its native FMI layer reads and writes.

One owner for each value an FMI call moves every step: the inputs (the value each
holds now and whether the master set it) and the outputs live here and nowhere else.
The arrays are plain ``array.array`` buffers (standard library only: the controller
FMUs need no numpy), so the project's native FMI 2.0 layer (``fmu_src/native``) holds
pointers into them and serves ``fmi2SetReal``/``fmi2GetReal``/``fmi2GetBoolean`` of
inputs and outputs without entering Python, while :class:`~fmi_plumbing.slave.PlumbedSlave`
reads and writes the same memory from Python.  The buffers never change size once a
store exists (the native layer holds them exported), and the per-vr lookup tables are
fixed when the slave registers its variables.

Layout (``fmu_src/native/fmi2_bridge.c`` checks each array's item size):

* ``inputs`` (``d``): the value each input holds now, input order (Booleans 0.0/1.0);
* ``input_set`` (``b``): 1 where the master set that input;
* ``outputs`` (``d``): the outputs, output order (Booleans 0.0/1.0, Integers as floats);
* ``flags`` (``i``): ``flags[FAST_SET]`` = 1 while the layer may write finite Real
  inputs straight into ``inputs`` (initialized, no input non-finite);
  ``flags[FAST_GET]`` = 1 while ``outputs`` (and ``inputs``) are current, so the layer
  may answer gets from them; ``flags[FAST_STEP]`` = 1 while the layer may step by
  calling ``fast_step`` itself; ``flags[REFUSED]`` = 1 after a refused or failed step
  (fmi2Terminated), 0 after a step done;
* ``clock`` (``d``): ``[the FMU's time, the start time]``;
* ``fast_step`` (``q``): ``[address, context]`` of a C function ``int64 step(int64
  *context, double t_end, double dt, double start_time, double *inputs, double *result)``
  that does a doStep of ``dt`` ending at ``t_end`` without Python (0: done; 1: stopped
  early, ``result`` for the slave's ``fmi2_finish_step``; 2: refused, take the Python
  path), or ``[0, 0]``; ``step_result`` (``d``, 3): its result;
* ``input_slot``, ``real_output_slot``, ``boolean_output_slot`` (``i``): for each
  valueReference, the slot of that Real input / Real output / Boolean output, or -1.
"""
from __future__ import annotations

from array import array

__all__ = ["Store", "FAST_SET", "FAST_GET", "FAST_STEP", "REFUSED"]

#: indices in :attr:`Store.flags`
FAST_SET = 0
FAST_GET = 1
FAST_STEP = 2
REFUSED = 3
N_FLAGS = 4


class Store:
    """Input and output values of one slave instance, shared with the native layer.

    Parameters
    ----------
    n_vr : int
        Number of valueReferences (0 .. n_vr - 1).
    inputs, outputs : sequence of (valueReference, type name)
        The input and output variables, in their order (``"real"``, ``"boolean"``, ...).
    """

    __slots__ = ("inputs", "input_set", "outputs", "flags", "input_slot", "real_output_slot",
                 "boolean_output_slot", "clock", "fast_step", "step_result")

    def __init__(self, n_vr: int, inputs, outputs):
        inputs, outputs = list(inputs), list(outputs)
        self.inputs = array("d", [0.0] * len(inputs))
        self.input_set = array("b", [0] * len(inputs))
        self.outputs = array("d", [0.0] * len(outputs))
        self.flags = array("i", [0] * N_FLAGS)
        self.input_slot = array("i", [-1] * n_vr)
        self.real_output_slot = array("i", [-1] * n_vr)
        self.boolean_output_slot = array("i", [-1] * n_vr)
        self.clock = array("d", [0.0, 0.0])
        self.fast_step = array("q", [0, 0])
        self.step_result = array("d", [0.0, 0.0, 0.0])
        for k, (vr, kind) in enumerate(inputs):
            if kind == "real":
                self.input_slot[vr] = k
        for k, (vr, kind) in enumerate(outputs):
            if kind == "real":
                self.real_output_slot[vr] = k
            elif kind == "boolean":
                self.boolean_output_slot[vr] = k

    def set_outputs(self, values) -> None:
        """Write a sequence of output values (output order; Booleans become 0.0/1.0)."""
        out = self.outputs
        if len(values) != len(out):
            raise ValueError(f"{len(values)} output values for {len(out)} outputs")
        for k, x in enumerate(values):
            out[k] = x
