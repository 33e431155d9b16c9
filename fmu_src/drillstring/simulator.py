"""Nonlinear time simulation: :class:`Simulator` (what the FMU wraps) and :func:`simulate`.

The simulator integrates the compiled right-hand side of :mod:`drillstring.kernel` with
classical RK4.  A call to :meth:`Simulator.step` of length ``dt`` takes
``ceil(dt / h)`` equal internal steps (h = ``simulation.time_step``), so communication
steps that are multiples of h reproduce the same internal grid: the trajectory does not
depend on the communication step.  Inputs are held over a step (zero-order hold).  A jump
of the surface speed is applied as an impulse on the torsional modal speeds that keeps
the bit's speed continuous (the step reaches the bit through the string; with few modes
a projection of the whole velocity field would make the bit jump, even backwards), the top
boundary condition's one other place besides :func:`drillstring.kernel.top_speed`.

Delay history: a :mod:`drillstring.delay_buffer` ring sized for ``simulation.max_delay``
(at one sample per internal step) and pre-filled with steady drilling.  While the bit
sticks, samples are thinned to one per ``kernel.STICK_SAMPLE_INTERVAL`` (50 ms; the angle
stands still), so the default ring holds a stop of about 18 minutes.  When the delay
still needs history the ring would overwrite, its capacity doubles, up to 16 times the
initial one (about 5 hours of stick at the defaults); beyond that the step fails with
:class:`SimulationError` naming the longest delay held.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import kernel
from .delay_buffer import (HINT_SIZE, buffer_allocate, buffer_capacity, buffer_grow, buffer_push_counted,
                           hint_allocate)
from .model import modal_basis, steady_state
from .params import DrillStringParams, ParameterError
from .signals import OUTPUTS

__all__ = ["Simulator", "SimulationError", "SimulationResult", "simulate", "MAX_BUFFER_GROWTH"]

MAX_BUFFER_GROWTH = 16


class SimulationError(RuntimeError):
    """The integration cannot continue (blow-up, delay history exhausted)."""


class Simulator:
    """Step-wise nonlinear simulation of one drill string (the FMU's model).

    Parameters
    ----------
    params : DrillStringParams
        Validated parameters; the operating point sets the steady state the modal
        coordinates are measured from and the nominal inputs.
    """

    def __init__(self, params: DrillStringParams):
        if not isinstance(params, DrillStringParams):
            raise TypeError(f"params must be a DrillStringParams, got {type(params).__name__}")
        self.params = params
        self.basis = modal_basis(params)
        self.steady = steady_state(params, self.basis)
        self.model = kernel.pack_model(self.basis, self.steady, params)
        nx, nt = self.basis.n_axial, self.basis.n_torsional
        self._n = 1 + nx + nt
        self._nx, self._nt = nx, nt
        self.time_step = params.simulation.time_step
        # response of the modal speeds to a unit jump of the surface speed: the bit's speed
        # stays continuous (a step at the top reaches the bit through the string, not at
        # once), with the least modal kinetic energy: M2^-1 psi(L) / (psi(L) M2^-1 psi(L))
        m2_inv_psi = self.model.M2_inv @ self.basis.psi_bit
        self._top_projection = m2_inv_psi / (self.basis.psi_bit @ m2_inv_psi)
        self._initial_capacity = int(buffer_capacity(params.simulation.max_delay, self.time_step))
        self._work = np.zeros((6, max(2 * self._n, 4 + nx + nt + 4)))
        self._info = np.zeros(len(kernel.INFO_FIELDS))
        self._failed = ""
        self._nominal = np.array([self.steady.omega, self.steady.hook_load])
        self._reset_state()

    # --- construction of the initial state ---------------------------------------------
    def _reset_state(self) -> None:
        n, nx = self._n, self._nx
        self.z = np.zeros(2 * n)
        p = self.params.simulation
        if p.bit_speed_perturbation:
            # bit speed Omega (1 + perturbation) at t = 0, along the torsional mode shapes
            psi_bit = self.basis.psi_bit
            kick = p.bit_speed_perturbation * self.steady.omega
            self.z[n + 1 + nx:] = kick * psi_bit / (psi_bit @ psi_bit)
        self.z[n] = p.bit_velocity_perturbation
        self.theta = np.zeros(1)
        self._time = np.zeros(1)
        self._omega_prev = np.array([self.steady.omega])
        cap = self._initial_capacity
        self.times, self.values, self.meta = buffer_allocate(cap)
        self.hint = hint_allocate(0)
        # steady drilling before t = 0: bit angle Omega t, bit position V0 t (Eqs. 27, 57)
        omega, v0 = self.steady.omega, self.steady.penetration_rate
        for k in range(cap - 1, 0, -1):
            t = -k * self.time_step
            buffer_push_counted(self.times, self.values, self.meta, self.hint, t, omega * t, omega, v0 * t, v0)
        # the t = 0 sample carries the initial disturbance
        self._evaluate(self.steady.omega, self.steady.hook_load)
        buffer_push_counted(self.times, self.values, self.meta, self.hint, 0.0, self._info[kernel.I_BIT_ANGLE],
                    self._info[kernel.I_BIT_SPEED], self._info[kernel.I_BIT_POS],
                    self._info[kernel.I_BIT_VEL])

    def _evaluate(self, omega_top: float, hook_load: float) -> None:
        dz = np.zeros_like(self.z)
        status = kernel.rhs(self._time[0], self.z, self.theta[0], omega_top, hook_load, self.model,
                            self.times, self.values, self.meta, self.hint, dz, self._info, self._work[5])
        if status != 0:
            raise SimulationError(kernel.STATUS_TEXT[status])

    # --- public API ---------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self._time[0])

    @property
    def nominal_omega_top(self) -> float:
        """Surface speed of the operating point, operating.omega (rad/s)."""
        return float(self._nominal[0])

    @property
    def nominal_hook_load(self) -> float:
        """Hook load implied by operating.wob: H0 = M g - W0 - steady mud drag (N)."""
        return float(self._nominal[1])

    def set_operating_point(self, omega: float, wob: float) -> None:
        """Change the nominal operating point during a run (the FMU's tunable parameters).

        Only the values the inputs hold when they are not given change (surface speed
        ``omega``, and the hook load implied by the weight on bit ``wob``); the modal
        coordinates keep the initial steady state as their origin, so the state and the
        physics are untouched and the string drifts to the new operating point.

        Raises
        ------
        ParameterError
            if the new operating point is invalid (e.g. wob below sigma a l).
        """
        target = self.params.replace(**{"operating.omega": omega, "operating.wob": wob})
        st = steady_state(target, self.basis)
        self._nominal[:] = (st.omega, st.hook_load)

    @property
    def longest_delay(self) -> float:
        """Longest delay the history currently holds (s)."""
        return len(self.times) * self.time_step

    def check_inputs(self, omega_top: float, hook_load: float, dt: float | None = None) -> list[str]:
        """Problems with step inputs (empty when they are acceptable)."""
        problems = []
        weight = self.basis.mass * self.params.material.gravity
        if not (isinstance(omega_top, (int, float)) and math.isfinite(omega_top) and abs(omega_top) <= 1000.0):
            problems.append(f"omega_top = {omega_top!r} rad/s: must be a finite number in [-1000, 1000]")
        if not (isinstance(hook_load, (int, float)) and math.isfinite(hook_load)
                and -weight <= hook_load <= 2.0 * weight):
            problems.append(f"hook_load = {hook_load!r} N: must be a finite number in "
                            f"[-M g, 2 M g] = [{-weight:.6g}, {2 * weight:.6g}] N")
        if dt is not None and not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            problems.append(f"dt = {dt!r} s: the step size must be a finite number > 0")
        return problems

    def step(self, dt: float, omega_top: float | None = None, hook_load: float | None = None) -> None:
        """Advance by ``dt`` seconds with the inputs held (None: the nominal value).

        Raises
        ------
        ValueError
            for a non-positive or non-finite ``dt`` or non-finite / out-of-range inputs.
        SimulationError
            when the integration blows up or the delay history cannot be extended; the
            simulator then refuses further steps (restore a saved state or reset).
        """
        omega_top = self.nominal_omega_top if omega_top is None else float(omega_top)
        hook_load = self.nominal_hook_load if hook_load is None else float(hook_load)
        problems = self.check_inputs(omega_top, hook_load, dt)
        if problems:
            raise ValueError("; ".join(problems))
        if self._failed:
            raise SimulationError(f"the simulation failed earlier ({self._failed}); restore a state or reset")
        jump = omega_top - self._omega_prev[0]
        if jump != 0.0:
            # the bit speed is continuous through a jump of the surface speed
            self.z[self._n + 1 + self._nx:] -= self._top_projection * jump
            self._omega_prev[0] = omega_top
        n_sub = max(1, math.ceil(dt / self.time_step - 1e-9))
        h = dt / n_sub
        t0 = self._time[0]
        done_total = 0
        while done_total < n_sub:
            status, done = kernel.advance(self.z, self.theta, t0 + done_total * h, h, n_sub - done_total,
                                          omega_top, hook_load, self.model, self.times, self.values,
                                          self.meta, self.hint, self._info, self._work)
            done_total += done
            if status in (kernel.STATUS_GROW, kernel.STATUS_HISTORY):
                if status == kernel.STATUS_HISTORY or \
                        len(self.times) >= MAX_BUFFER_GROWTH * self._initial_capacity:
                    self._fail(f"at t = {t0 + done_total * h:.6g} s: {kernel.STATUS_TEXT[status]}: the "
                               f"delay ({self._info[kernel.I_DELAY]:.6g} s) exceeds what the history holds "
                               f"({len(self.times)} samples, at most {MAX_BUFFER_GROWTH} x the "
                               f"{self._initial_capacity} sized for simulation.max_delay = "
                               f"{self.params.simulation.max_delay:g} s)")
                self.times, self.values, self.meta = buffer_grow(self.times, self.values, self.meta,
                                                                 2 * len(self.times))
            elif status != kernel.STATUS_OK:
                self._fail(f"at t = {t0 + done_total * h:.6g} s: {kernel.STATUS_TEXT[status]}")
        self._time[0] = t0 + dt

    def _fail(self, reason: str) -> None:
        self._failed = reason
        raise SimulationError(reason)

    def outputs(self) -> dict:
        """Output values (signals.OUTPUTS names) at the current time."""
        i = self._info
        k = kernel
        return {
            "bit_speed": float(i[k.I_BIT_SPEED]),
            "bit_velocity": float(i[k.I_BIT_VEL]),
            "wob": float(i[k.I_WOB]),
            "tob": float(i[k.I_TOB]),
            "depth_of_cut": float(i[k.I_DEPTH]),
            "delay": float(i[k.I_DELAY]),
            "surface_torque": float(i[k.I_SURFACE_TORQUE]),
            "bit_depth": float(i[k.I_BIT_POS]),
            "stuck": bool(i[k.I_STUCK] > 0.5),
            "off_bottom": bool(i[k.I_OFF] > 0.5),
        }

    def get_state(self) -> dict[str, np.ndarray]:
        """Complete state as plain arrays (copies): restoring it continues bitwise identically."""
        return {
            "z": self.z.copy(), "theta": self.theta.copy(), "time": self._time.copy(),
            "omega_prev": self._omega_prev.copy(), "info": self._info.copy(),
            "buffer_times": self.times.copy(), "buffer_values": self.values.copy(),
            "buffer_meta": self.meta.copy(), "buffer_hint": self.hint.copy(),
            "nominal": self._nominal.copy(),
        }

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` (validated for shapes and finiteness)."""
        expect = {"z": self.z.shape, "theta": (1,), "time": (1,), "omega_prev": (1,),
                  "info": self._info.shape}
        problems = []
        for key, shape in expect.items():
            arr = np.asarray(state.get(key)) if key in state else None
            if arr is None or arr.shape != shape or not np.all(np.isfinite(arr)):
                problems.append(f"state[{key!r}]: expected a finite array of shape {shape}")
        for key in ("buffer_times", "buffer_values", "buffer_meta"):
            if key not in state:
                problems.append(f"state[{key!r}] missing")
        if problems:
            raise ValueError("invalid simulator state: " + "; ".join(problems))
        times = np.array(state["buffer_times"], dtype=np.float64)
        values = np.array(state["buffer_values"], dtype=np.float64)
        meta = np.array(state["buffer_meta"], dtype=np.int64)
        if values.shape != (len(times), 4) or meta.shape != (2,) or not (0 <= meta[1] <= len(times)):
            raise ValueError("invalid simulator state: inconsistent delay buffer arrays")
        self.z = np.array(state["z"], dtype=np.float64)
        self.theta = np.array(state["theta"], dtype=np.float64)
        self._time = np.array(state["time"], dtype=np.float64)
        self._omega_prev = np.array(state["omega_prev"], dtype=np.float64)
        self._info = np.array(state["info"], dtype=np.float64)
        self.times, self.values, self.meta = times, values, meta
        hint = np.array(state.get("buffer_hint", ()), dtype=np.float64)
        if hint.shape != (HINT_SIZE,) or not np.all(np.isfinite(hint[[0, 1, 3, 4]])):
            hint = hint_allocate(int(meta[1]))   # no (valid) hint: the search rescans, same result
        self.hint = hint
        if "nominal" in state:
            nominal = np.array(state["nominal"], dtype=np.float64)
            if nominal.shape == (2,) and np.all(np.isfinite(nominal)):
                self._nominal = nominal
        self._failed = ""   # a restored state is consistent: stepping may go on from it


@dataclass
class SimulationResult:
    """Time series of a :func:`simulate` run: ``time`` and one array per output name."""

    time: np.ndarray
    outputs: dict[str, np.ndarray]
    params: DrillStringParams
    steady: object = field(repr=False, default=None)

    def __getattr__(self, name):
        outputs = self.__dict__.get("outputs", {})
        if name in outputs:
            return outputs[name]
        raise AttributeError(name)

    def to_csv(self, path) -> None:
        names = list(self.outputs)
        data = np.column_stack([self.time] + [np.asarray(self.outputs[k], dtype=float) for k in names])
        np.savetxt(path, data, delimiter=",", header=",".join(["time"] + names), comments="")


def simulate(params: DrillStringParams, t_end: float, *, output_interval: float = 0.01,
             omega_top=None, hook_load=None, progress: bool = False) -> SimulationResult:
    """Simulate from steady drilling (plus the configured disturbance) to ``t_end``.

    Parameters
    ----------
    params : DrillStringParams
    t_end : float
        End time (s), > 0.
    output_interval : float
        Communication/output step (s); the internal step is ``simulation.time_step``.
    omega_top, hook_load : None, float or callable(t) -> float
        Inputs held over each output interval (None: the operating point's values).
    progress : bool
        Show a tqdm progress bar (if tqdm is installed).
    """
    problems = []
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
        problems.append(f"t_end = {t_end!r} s: must be a finite number > 0")
    if not (isinstance(output_interval, (int, float)) and math.isfinite(output_interval) and output_interval > 0):
        problems.append(f"output_interval = {output_interval!r} s: must be a finite number > 0")
    if problems:
        raise ValueError("; ".join(problems))
    sim = Simulator(params)
    n_out = max(1, int(round(t_end / output_interval)))
    times = np.linspace(0.0, n_out * output_interval, n_out + 1)
    data = {s.name: np.zeros(n_out + 1, dtype=bool if s.kind is bool else float) for s in OUTPUTS}

    def value(source, t, nominal):
        if source is None:
            return nominal
        return float(source(t)) if callable(source) else float(source)

    def record(k):
        for name, v in sim.outputs().items():
            data[name][k] = v

    record(0)
    bar = None
    if progress:
        try:
            from tqdm import tqdm
            bar = tqdm(total=n_out, unit="step", desc="simulate")
        except ImportError:
            bar = None
    for k in range(n_out):
        t = times[k]
        sim.step(times[k + 1] - t, value(omega_top, t, sim.nominal_omega_top),
                 value(hook_load, t, sim.nominal_hook_load))
        record(k + 1)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return SimulationResult(times, data, params, sim.steady)
