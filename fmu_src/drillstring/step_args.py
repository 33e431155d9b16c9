"""The arrays of one compiled step as one table of addresses, and the step itself as a
C function: an FMU's doStep unboxes one small array from Python, or runs no Python.

A call from Python into compiled code unboxes every array argument: :func:`drillstring.
stepping.step_held` takes 14 arrays and the 31 of the :class:`~drillstring.kernel.
KernelModel`.  Binding them in a numba ``StructRef`` removes the unboxing but adds it
back as reference counting (every field read increfs its arrays: no faster).  So
:func:`address_table` records each array's data address and shape once, in a table the
simulator keeps for its whole life and refills in place whenever it replaces an array
(set_state, a grown history, bound outputs), and the compiled code rebuilds the arrays
as ``carray`` views (no reference counts: the views own nothing):

* :func:`step_bound` (from Python): ``step_held`` on the table's arrays, the same
  compiled physics (0.4 us less per 1 ms step than 45 array arguments);
* :data:`fast_step` (a C function, numba ``cfunc``): the input checks of
  ``Simulator.step_to`` and the step, callable by the native FMI layer without Python:
  ``int64 fast_step(int64 *table, double t_end, double dt, double *inputs, double *result)``
  returns 0 (stepped: outputs written, clock moved), 1 (the kernel stopped early:
  ``result`` holds status, internal steps done, step length; Python finishes the step) or
  2 (an input or the step size out of range: nothing done; Python refuses the step with
  its messages).

Row 0 of the table is a header: (jump_start, address of the float64 parameters
``[time_step, hook_low, hook_high]``, 0).  The table holds raw addresses: the caller
keeps the arrays alive while the table is in use (:class:`drillstring.simulator.
Simulator` keeps the tuple it was built from).  Without numba the table is (jump_start, params, the
arrays) and :func:`step_bound` runs as plain Python; there is no C function.
"""
from __future__ import annotations

import math

import numpy as np

from . import kernel, stepping
from ._jit import JIT_ENABLED, njit

__all__ = ["ARRAYS", "address_table", "step_bound", "fast_step_address", "INPUT_LIMITS"]

#: (name, dtype kind "f" float64 / "i" int64, ndim) of every array step_held takes, in
#: its order (the model's fields as ``model.<field>``); the table's rows 1.. follow it
ARRAYS = (
    ('z', 'f', 1),
    ('theta', 'f', 1),
    ('clock', 'f', 1),
    ('omega_prev', 'f', 1),
    ('top_projection', 'f', 1),
    ('u', 'f', 1),
    ('model.scalars', 'f', 1),
    ('model.eta', 'f', 2),
    ('model.psi', 'f', 2),
    ('model.w_nodes', 'f', 1),
    ('model.perimeter', 'f', 1),
    ('model.radius', 'f', 1),
    ('model.inv_gap', 'f', 1),
    ('model.rate_reg', 'f', 1),
    ('model.eta_bit', 'f', 1),
    ('model.eta_top', 'f', 1),
    ('model.psi_bit', 'f', 1),
    ('model.dpsi_top', 'f', 1),
    ('model.M1_inv', 'f', 2),
    ('model.C1', 'f', 2),
    ('model.C2', 'f', 2),
    ('model.K1', 'f', 2),
    ('model.K2', 'f', 2),
    ('model.M2_inv', 'f', 2),
    ('model.C3', 'f', 2),
    ('model.C4', 'f', 2),
    ('model.K4', 'f', 2),
    ('model.K5', 'f', 2),
    ('model.int_eta_inertia', 'f', 1),
    ('model.int_eta_curvature', 'f', 1),
    ('model.int_psi_inertia', 'f', 1),
    ('model.int_psi_curvature', 'f', 1),
    ('model.axial_mud_ref', 'f', 1),
    ('model.torsional_mud_ref', 'f', 1),
    ('model.node_work', 'f', 1),
    ('model.contact', 'f', 2),
    ('model.eta_slope', 'f', 2),
    ('times', 'f', 1),
    ('values', 'f', 2),
    ('meta', 'i', 1),
    ('hint', 'f', 1),
    ('info', 'f', 1),
    ('work', 'f', 2),
    ('out_index', 'i', 1),
    ('out', 'f', 1),
)

#: |omega_top| rad/s, |top_drive_torque| N.m, |block_velocity| m/s accepted by a step
#: (Simulator.check_inputs says why; the hook-load range is the simulator's own)
INPUT_LIMITS = (1000.0, 1e7, 10.0)


def address_table(arrays, jump_start: int, params: np.ndarray, table: np.ndarray | None = None):
    """The table of ``arrays`` (ARRAYS order, the model's 31 in place of ``model.*``),
    filled into ``table`` when given (its address stays the same); checks dtype,
    dimension and contiguity against ARRAYS.  ``params``: float64 ``[time_step,
    hook_low, hook_high]`` (kept alive by the caller)."""
    if not JIT_ENABLED:
        return (jump_start, params, tuple(arrays))
    if len(arrays) != len(ARRAYS):
        raise ValueError(f"{len(arrays)} arrays for the {len(ARRAYS)} of ARRAYS")
    if table is None:
        table = np.zeros((len(ARRAYS) + 1, 3), dtype=np.int64)
    if params.dtype != np.float64 or params.shape != (3,):
        raise TypeError("params: expected float64 [time_step, hook_low, hook_high]")
    table[0] = (jump_start, params.ctypes.data, 0)
    for k, ((name, kind, ndim), a) in enumerate(zip(ARRAYS, arrays)):
        dtype = np.float64 if kind == "f" else np.int64
        if not isinstance(a, np.ndarray) or a.dtype != dtype or a.ndim != ndim or not a.flags.c_contiguous:
            raise TypeError(f"step array {name}: expected a C-contiguous {np.dtype(dtype)} array of {ndim} "
                            f"dimension(s), got {type(a).__name__} {getattr(a, 'dtype', '')} {getattr(a, 'shape', '')}")
        table[k + 1] = (a.ctypes.data, a.shape[0], a.shape[1] if ndim == 2 else 1)
    return table


if JIT_ENABLED:
    from numba import cfunc, types
    from numba.extending import intrinsic
    from numba.np.numpy_support import carray

    @intrinsic
    def _f64_pointer(typingctx, address):
        """An int64 address as a float64 pointer."""
        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))
        return types.CPointer(types.float64)(types.int64), codegen

    @intrinsic
    def _i64_pointer(typingctx, address):
        """An int64 address as an int64 pointer."""
        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.int64)))
        return types.CPointer(types.int64)(types.int64), codegen

    @njit
    def _f1(table, k):
        return carray(_f64_pointer(table[k, 0]), table[k, 1])

    @njit
    def _f2(table, k):
        return carray(_f64_pointer(table[k, 0]), (table[k, 1], table[k, 2]))

    @njit
    def _i1(table, k):
        return carray(_i64_pointer(table[k, 0]), table[k, 1])

    @njit
    def step_bound(table, dt, t_end, origin, omega_top, hook_load, top_drive_torque, block_velocity):
        """:func:`drillstring.stepping.step_held` on the arrays of :func:`address_table`."""
        m = kernel.KernelModel(
            _f1(table, 7),
            _f2(table, 8),
            _f2(table, 9),
            _f1(table, 10),
            _f1(table, 11),
            _f1(table, 12),
            _f1(table, 13),
            _f1(table, 14),
            _f1(table, 15),
            _f1(table, 16),
            _f1(table, 17),
            _f1(table, 18),
            _f2(table, 19),
            _f2(table, 20),
            _f2(table, 21),
            _f2(table, 22),
            _f2(table, 23),
            _f2(table, 24),
            _f2(table, 25),
            _f2(table, 26),
            _f2(table, 27),
            _f2(table, 28),
            _f1(table, 29),
            _f1(table, 30),
            _f1(table, 31),
            _f1(table, 32),
            _f1(table, 33),
            _f1(table, 34),
            _f1(table, 35),
            _f2(table, 36),
            _f2(table, 37))
        params = carray(_f64_pointer(table[0, 1]), 3)
        return stepping.step_held(_f1(table, 1), _f1(table, 2), _f1(table, 3), _f1(table, 4), _f1(table, 5), _f1(table, 6), m,
                                _f1(table, 38), _f2(table, 39), _i1(table, 40), _f1(table, 41),
                                _f1(table, 42), _f2(table, 43), _i1(table, 44), _f1(table, 45),
                                table[0, 0], params[0], dt, t_end, origin, omega_top, hook_load, top_drive_torque,
                                block_velocity)

    _LIMITS = INPUT_LIMITS

    @cfunc(types.int64(types.CPointer(types.int64), types.float64, types.float64, types.float64,
                       types.CPointer(types.float64), types.CPointer(types.float64)), cache=True)
    def fast_step(table_address, t_end, dt, origin, inputs, result):
        """The step of Simulator.step_to without Python (see the module docstring)."""
        table = carray(table_address, (46, 3))
        params = carray(_f64_pointer(table[0, 1]), 3)
        w, hl, tq, bv = inputs[0], inputs[1], inputs[2], inputs[3]
        if not (-_LIMITS[0] <= w <= _LIMITS[0] and params[1] <= hl <= params[2]
                and -_LIMITS[1] <= tq <= _LIMITS[1] and -_LIMITS[2] <= bv <= _LIMITS[2]
                and 0.0 < dt < math.inf):
            return 2
        status, done, length = step_bound(table, dt, t_end, origin, w, hl, tq, bv)
        result[0] = status
        result[1] = done
        result[2] = length
        return 0 if status == kernel.STATUS_OK else 1

    def fast_step_address() -> int:
        """Address of :data:`fast_step` (for the native FMI layer)."""
        return fast_step.address
else:
    def step_bound(table, dt, t_end, origin, omega_top, hook_load, top_drive_torque, block_velocity):
        """:func:`drillstring.stepping.step_held` on the arrays of :func:`address_table` (plain Python)."""
        jump_start, params, arrays = table
        n_model = len(kernel.KernelModel._fields)
        model = kernel.KernelModel(*arrays[6:6 + n_model])
        return stepping.step_held(*arrays[:6], model, *arrays[6 + n_model:], jump_start, params[0], dt, t_end, origin,
                                omega_top, hook_load, top_drive_torque, block_velocity)

    def fast_step_address() -> int:
        """No C function without numba: 0."""
        return 0
