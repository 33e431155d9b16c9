"""The compiled drivers of the integrators: an FMU's doStep (:func:`step_held`), output
intervals with held inputs (:func:`advance_intervals`, :func:`adaptive_intervals`) and with
timed inputs (:func:`step_schedule`; :func:`adaptive_schedule` for both).

The fixed schemes (``bs3``, ``rk4``: :func:`drillstring.kernel.advance`) split a call of
length dt into :func:`substeps` equal steps; ``bs3_adaptive``
(:func:`drillstring.adaptive.advance_adaptive`) steps by its error control, ends exactly
at each doStep's end (several steps inside a doStep, or one cut short), and outside the
FMU samples the dense output at the output grid: it ends a step only where the inputs
change.
"""
from __future__ import annotations

import math

from ._jit import njit
from .adaptive import C_T, advance_adaptive
from .kernel import ADAPTIVE, S_INTEGRATOR, S_TORQUE_MODE, STATUS_OK, U_BLOCK_VELOCITY, U_HOOK_LOAD, U_OMEGA_TOP, \
    U_TOP_DRIVE_TORQUE, W_CTRL, advance

__all__ = ["substeps", "set_inputs", "step_held", "advance_intervals", "step_schedule", "adaptive_schedule"]


@njit(_nrt=False)
def set_inputs(z, omega_prev, top_projection, u, m, jump_start, omega_top, hook_load, top_drive_torque,
               block_velocity):
    """Hold the inputs in ``u``; in speed mode a jump of the surface speed from
    ``omega_prev[0]`` moves the torsional modal speeds ``z[jump_start:...]`` by
    ``-top_projection * jump`` (the bit's speed stays continuous)."""
    u[U_OMEGA_TOP] = omega_top
    u[U_HOOK_LOAD] = hook_load
    u[U_TOP_DRIVE_TORQUE] = top_drive_torque
    u[U_BLOCK_VELOCITY] = block_velocity
    jump = omega_top - omega_prev[0]
    if jump != 0.0 and not m.scalars[S_TORQUE_MODE] > 0.0:
        for i in range(top_projection.shape[0]):
            z[jump_start + i] = z[jump_start + i] - top_projection[i] * jump
        omega_prev[0] = omega_top


@njit(_nrt=False)
def substeps(dt, time_step):
    """Number of equal internal steps of a call of length ``dt``: ceil(dt / h), at least 1
    (the rule of :meth:`drillstring.simulator.Simulator.step`)."""
    n = int(math.ceil(dt / time_step - 1e-9))
    return n if n > 1 else 1


@njit(_nrt=False)
def step_held(z, theta, clock, omega_prev, top_projection, u, m, times, values, meta, hint, info, work, out_index,
              out, jump_start, time_step, dt, t_end, origin, omega_top, hook_load, top_drive_torque,
              block_velocity):
    """One :meth:`drillstring.simulator.Simulator.step` in one compiled call (an FMU's doStep).

    The inputs (already checked) are held in ``u``.  In speed mode a jump of the surface
    speed from ``omega_prev[0]`` moves the torsional modal speeds ``z[jump_start:...]`` by
    ``-top_projection * jump`` (the bit's speed stays continuous).  The step length is
    ``t_end - (origin + clock[0])`` when ``t_end`` is a number and that is > 0 (a step that
    ends exactly on a master's communication point), else ``dt``; it takes
    :func:`substeps` equal internal steps of :func:`advance` (the fixed schemes) or
    error-controlled steps ending exactly at its end (``bs3_adaptive``, see
    :func:`_held_adaptive`).  On success ``clock[0]`` moves by the step length and
    ``out[k] = info[out_index[k]]`` (the outputs).

    Returns (status, steps_done, step_length); on a non-zero status of a fixed scheme
    ``clock[0]`` is unchanged and the state is the one after ``steps_done`` internal steps
    (the caller finishes the step, e.g. after growing the delay buffer).
    """
    if t_end == t_end:
        length = t_end - (origin + clock[0])
        if length > 0.0:
            dt = length
    set_inputs(z, omega_prev, top_projection, u, m, jump_start, omega_top, hook_load, top_drive_torque,
               block_velocity)
    if m.scalars[S_INTEGRATOR] == ADAPTIVE:
        return _held_adaptive(z, theta, clock, u, m, times, values, meta, hint, info, work, out_index, out, dt)
    n_sub = substeps(dt, time_step)
    t0 = clock[0]
    st, done = advance(z, theta, t0, dt / n_sub, n_sub, u, m, times, values, meta, hint, info, work)
    if st != STATUS_OK:
        return st, done, dt
    clock[0] = t0 + dt
    for k in range(out_index.shape[0]):
        out[k] = info[out_index[k]]
    return STATUS_OK, n_sub, dt


@njit(_nrt=False)
def advance_intervals(z, theta, clock, lengths, k0, u, m, times, values, meta, hint, info, work, time_step,
                      record, progress):
    """Advance through the output intervals of ``lengths[k0], lengths[k0 + 1], ...`` seconds
    from ``clock[0]`` with the inputs ``u`` held, as repeated :meth:`Simulator.step` calls
    would (same internal steps, same arithmetic), copying ``info`` into ``record[k + 1]``
    after interval k.

    ``progress`` (2,) receives [intervals completed, steps done in the interval that
    stopped]; returns the status of :func:`advance` (on a non-zero status the state is
    the one after those steps, ``clock[0]`` the start of that interval, and the caller
    finishes the interval itself, e.g. after growing the delay buffer).
    """
    k = k0
    n_end = lengths.shape[0]
    while k < n_end:
        t0 = clock[0]
        dt = lengths[k]
        n_sub = substeps(dt, time_step)
        h = dt / n_sub
        st, done = advance(z, theta, t0, h, n_sub, u, m, times, values, meta, hint, info, work)
        if st != STATUS_OK:
            progress[0] = k
            progress[1] = done
            return st
        clock[0] = t0 + dt
        for i in range(info.shape[0]):
            record[k + 1, i] = info[i]
        k += 1
    progress[0] = k
    progress[1] = 0
    return STATUS_OK


@njit(_nrt=False)
def step_schedule(z, theta, clock, omega_prev, top_projection, u, m, times, values, meta, hint, info, work,
                  out_index, out, jump_start, time_step, lengths, inputs, k0, record, progress):
    """:func:`step_held` for the intervals ``lengths[k0:]`` with the inputs ``inputs[k]``
    (rows of [omega_top, hook_load, top_drive_torque, block_velocity], checked by the
    caller) held over interval k, copying ``info`` into ``record[k + 1]``: the calls of
    :meth:`drillstring.simulator.Simulator.step` that :func:`drillstring.simulator.simulate`
    makes for inputs given as functions of time, in one compiled loop.

    ``progress`` (3,) receives [intervals completed, internal steps done and step length
    of the interval that stopped]; returns the status of :func:`step_held` (on a non-zero
    status ``clock[0]`` is the start of that interval and the caller finishes it).
    """
    k = k0
    while k < lengths.shape[0]:
        st, done, length = step_held(z, theta, clock, omega_prev, top_projection, u, m, times, values, meta, hint,
                                     info, work, out_index, out, jump_start, time_step, lengths[k], math.nan, 0.0,
                                     inputs[k, 0], inputs[k, 1], inputs[k, 2], inputs[k, 3])
        if st != STATUS_OK:
            progress[0] = k
            progress[1] = done
            progress[2] = length
            return st
        for i in range(info.shape[0]):
            record[k + 1, i] = info[i]
        k += 1
    progress[0] = k
    return STATUS_OK


@njit(_nrt=False)
def _held_adaptive(z, theta, clock, u, m, times, values, meta, hint, info, work, out_index, out, dt):
    """:func:`step_held`'s step by the adaptive scheme: from clock[0] to exactly clock[0]
    + dt.  On a non-zero status clock[0] is the time the state reached and the returned
    length the rest of the step (the caller grows the history and finishes it)."""
    t0 = clock[0]
    grid = work[W_CTRL, 0:0]       # no output grid inside a doStep: the outputs are the end's
    st, done = advance_adaptive(z, theta, t0, t0 + dt, u, m, times, values, meta, hint, info, work, grid, 0,
                                work[0:0])
    if st != STATUS_OK:
        clock[0] = work[W_CTRL, C_T]
        return st, 0, t0 + dt - clock[0]
    clock[0] = t0 + dt
    for k in range(out_index.shape[0]):
        out[k] = info[out_index[k]]
    return STATUS_OK, 0, dt


@njit(_nrt=False)
def adaptive_schedule(z, theta, clock, omega_prev, top_projection, u, m, times, values, meta, hint, info, work,
                      jump_start, grid, inputs, k0, record, progress):
    """:func:`step_schedule` by the adaptive scheme: interval k (ending at grid[k]) with
    the inputs ``inputs[k]`` held; a run of intervals with the same inputs is one
    stretch of free steps with the dense output sampled at its grid points (the steps
    end where the inputs change).  ``progress[0]``: the next grid index; on a non-zero
    status clock[0] is the time the state reached (the caller grows the history and calls
    again from there and from that index)."""
    k = k0
    n = grid.shape[0]
    while k < n:
        j = k
        while j + 1 < n and inputs[j + 1, 0] == inputs[k, 0] and inputs[j + 1, 1] == inputs[k, 1] \
                and inputs[j + 1, 2] == inputs[k, 2] and inputs[j + 1, 3] == inputs[k, 3]:
            j += 1
        set_inputs(z, omega_prev, top_projection, u, m, jump_start, inputs[k, 0], inputs[k, 1], inputs[k, 2],
                   inputs[k, 3])
        st, k = advance_adaptive(z, theta, clock[0], grid[j], u, m, times, values, meta, hint, info, work, grid, k,
                                 record)
        clock[0] = work[W_CTRL, C_T]
        if st != STATUS_OK:
            progress[0] = k
            return st
    progress[0] = k
    return STATUS_OK
