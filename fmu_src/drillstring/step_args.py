"""The arrays of one compiled step, passed as one table of addresses: an FMU's doStep
unboxes one small array, not 43 arrays.

A call from Python into compiled code unboxes every array argument (about 50 ns each
here): :func:`drillstring.kernel.step_held` takes 14 arrays and the 29 of the
:class:`~drillstring.kernel.KernelModel`, so 2.2 us of a 3.1 us 1 ms step went to the call
boundary (measured with a compiled function of the same signature that returns at
once).  Binding them in a numba ``StructRef`` removes the unboxing but adds it back as
reference counting (every field read increfs its arrays: the step was no faster).  So
:func:`address_table` records each array's data address and shape once (rebuilt
whenever the simulator replaces an array: set_state, a grown history, bound outputs),
and :func:`step_bound` rebuilds them inside compiled code as ``carray`` views (no
reference counts: the views own nothing) and runs ``step_held`` on them, the same
compiled physics.  The table holds raw addresses: the caller keeps the arrays alive
while it uses the table (:class:`drillstring.simulator.Simulator` keeps the tuple it
was built from).  Without numba the table is the tuple of arrays itself and the very
same function runs as plain Python.
"""
from __future__ import annotations

import numpy as np

from . import kernel
from ._jit import JIT_ENABLED, njit

__all__ = ["ARRAYS", "address_table", "step_bound"]

#: (name, dtype kind "f" float64 / "i" int64, ndim) of every array step_held takes, in
#: its order (the model's fields as ``model.<field>``); step_bound's views follow it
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
    ('times', 'f', 1),
    ('values', 'f', 2),
    ('meta', 'i', 1),
    ('hint', 'f', 1),
    ('info', 'f', 1),
    ('work', 'f', 2),
    ('out_index', 'i', 1),
    ('out', 'f', 1),
)


def address_table(arrays) -> np.ndarray:
    """(address, rows, columns) of each array of ``arrays`` (ARRAYS order, the model's 29
    in place of ``model.*``); checks dtype, dimension and contiguity against ARRAYS."""
    if not JIT_ENABLED:
        return tuple(arrays)
    if len(arrays) != len(ARRAYS):
        raise ValueError(f"{len(arrays)} arrays for the {len(ARRAYS)} of ARRAYS")
    table = np.zeros((len(ARRAYS), 3), dtype=np.int64)
    for k, ((name, kind, ndim), a) in enumerate(zip(ARRAYS, arrays)):
        dtype = np.float64 if kind == "f" else np.int64
        if not isinstance(a, np.ndarray) or a.dtype != dtype or a.ndim != ndim or not a.flags.c_contiguous:
            raise TypeError(f"step array {name}: expected a C-contiguous {np.dtype(dtype)} array of {ndim} "
                            f"dimension(s), got {type(a).__name__} {getattr(a, 'dtype', '')} {getattr(a, 'shape', '')}")
        table[k] = (a.ctypes.data, a.shape[0], a.shape[1] if ndim == 2 else 1)
    return table


if JIT_ENABLED:
    from numba import types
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
    def step_bound(table, jump_start, time_step, dt, t_end, origin, omega_top, hook_load, top_drive_torque,
                   block_velocity):
        """:func:`drillstring.kernel.step_held` on the arrays of :func:`address_table`."""
        m = kernel.KernelModel(
            _f1(table, 6),
        _f2(table, 7),
        _f2(table, 8),
        _f1(table, 9),
        _f1(table, 10),
        _f1(table, 11),
        _f1(table, 12),
        _f1(table, 13),
        _f1(table, 14),
        _f1(table, 15),
        _f1(table, 16),
        _f1(table, 17),
        _f2(table, 18),
        _f2(table, 19),
        _f2(table, 20),
        _f2(table, 21),
        _f2(table, 22),
        _f2(table, 23),
        _f2(table, 24),
        _f2(table, 25),
        _f2(table, 26),
        _f2(table, 27),
        _f1(table, 28),
        _f1(table, 29),
        _f1(table, 30),
        _f1(table, 31),
        _f1(table, 32),
        _f1(table, 33),
        _f1(table, 34))
        return kernel.step_held(_f1(table, 0), _f1(table, 1), _f1(table, 2), _f1(table, 3), _f1(table, 4), _f1(table, 5), m,
                                _f1(table, 35), _f2(table, 36), _i1(table, 37), _f1(table, 38),
                                _f1(table, 39), _f2(table, 40), _i1(table, 41), _f1(table, 42),
                                jump_start, time_step, dt, t_end, origin, omega_top, hook_load, top_drive_torque,
                                block_velocity)
else:
    def step_bound(table, jump_start, time_step, dt, t_end, origin, omega_top, hook_load, top_drive_torque,
                   block_velocity):
        """:func:`drillstring.kernel.step_held` on the arrays of :func:`address_table` (plain Python)."""
        state, model, rest = table[:6], kernel.KernelModel(*table[6:6 + len(kernel.KernelModel._fields)]), \
            table[6 + len(kernel.KernelModel._fields):]
        return kernel.step_held(*state, model, *rest, jump_start, time_step, dt, t_end, origin, omega_top, hook_load,
                                top_drive_torque, block_velocity)
