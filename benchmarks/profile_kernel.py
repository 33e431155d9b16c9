"""Where the time of the compiled kernel goes, at the defaults in the stick-slip run.

    python benchmarks/profile_kernel.py

Takes the default run from rest to t = 2 s (the bit slipping, delay ~0.11 s) and times,
as CPU time per call (best of several, so the load of a shared machine counts less):
one integrator step (``kernel.advance``), one right-hand side (``kernel.rhs``) and the
same with the axial and torsional mud switched off in a copy of the packed model (the
difference is the mud quadrature), the delay search alone, the mud law over the mud
nodes (sqrt path n_f = 0.5 and the pow path), the push into the history, and the
per-call Python of ``Simulator.step`` (1 ms and 50 ms calls).  docs/model.md "Speed"
quotes its output.
"""
from __future__ import annotations

import time

import numpy as np

from drillstring import DrillStringParams, kernel
from drillstring._jit import njit
from drillstring.delay_buffer import buffer_find_delay_hinted
from drillstring.laws import hb_stress
from drillstring.simulator import Simulator


def best(fn, repeats: int = 5) -> float:
    out = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        out = min(out, time.process_time() - t0)
    return out


@njit
def _rhs_loop(n, t, z, th, u, m, times, values, meta, hint, dz, info, scratch):
    acc = 0.0
    for _ in range(n):
        kernel.rhs(t, z, th, u, m, times, values, meta, hint, dz, info, scratch)
        acc += dz[0]
    return acc


@njit
def _delay_loop(n, times, values, meta, hint, t, angle, speed, pos, vel, gap, out):
    acc = 0.0
    for _ in range(n):
        buffer_find_delay_hinted(times, values, meta, hint, t, angle, speed, pos, vel, gap, out)
        acc += out[0]
    return acc


@njit
def _mud_law_loop(n, rates, tau_y, k_f, n_f, reg):
    acc = 0.0
    for k in range(n):
        for q in range(rates.shape[0]):
            acc += hb_stress(rates[q] + k * 1e-12, tau_y, k_f, n_f, reg[q])
    return acc


def main() -> None:
    params = DrillStringParams()
    sim = Simulator(params)
    for _ in range(40):
        sim.step(0.05)
    state = sim.get_state()
    m = sim.model
    nq = m.w_nodes.shape[0]
    steps = 5000
    u = sim._u.copy()

    def advance():
        sim.set_state(state)
        kernel.advance(sim.z, sim.theta, sim.time, sim.time_step, steps, u, m, sim.times, sim.values, sim.meta,
                       sim.hint, sim._info, sim._work)

    t_step = best(advance) / steps
    sim.set_state(state)
    dz, info, scratch = np.zeros_like(sim.z), np.zeros(len(kernel.INFO_FIELDS)), np.zeros(64)
    args = (sim.time, sim.z, sim.theta[0], u)
    rest = (sim.times, sim.values, sim.meta, sim.hint, dz, info, scratch)
    n = 100_000

    def rhs_cost(model):
        _rhs_loop(10, *args, model, *rest)
        return best(lambda: _rhs_loop(n, *args, model, *rest)) / n

    t_rhs = rhs_cost(m)
    delay = info[kernel.I_DELAY]
    sc = m.scalars.copy()
    sc[kernel.S_MUD_AXIAL] = 0.0
    t_no_axial = rhs_cost(m._replace(scalars=sc))
    sc = sc.copy()
    sc[kernel.S_MUD_TORSIONAL] = 0.0
    t_no_mud = rhs_cost(m._replace(scalars=sc))
    dargs = (sim.times, sim.values, sim.meta, sim.hint, sim.time, info[kernel.I_BIT_ANGLE], info[kernel.I_BIT_SPEED],
             info[kernel.I_BIT_POS], info[kernel.I_BIT_VEL], m.scalars[kernel.S_GAP_ANGLE], np.zeros(4))
    _delay_loop(10, *dargs)
    t_delay = best(lambda: _delay_loop(n, *dargs)) / n
    rates = np.linspace(0.5, 30.0, 2 * nq)
    reg = np.concatenate([m.rate_reg, m.rate_reg])
    _mud_law_loop(1, rates, 5.0, 1.99, 0.5, reg)
    law_sqrt = best(lambda: _mud_law_loop(n // 10, rates, 5.0, 1.99, 0.5, reg)) / (n // 10)
    law_pow = best(lambda: _mud_law_loop(n // 10, rates, 5.0, 1.99, 0.7, reg)) / (n // 10)

    def calls(dt, count):
        def run():
            sim.set_state(state)
            for _ in range(count):
                sim.step(dt)
        return best(run, 3) / count

    ns = 1e9
    print(f"defaults: {params.simulation.integrator} at {params.simulation.time_step * 1e3:g} ms, "
          f"{nq // 2} mud nodes per section, state at t = 2 s (slipping, delay {delay:.3f} s)")
    print(f"integrator step (kernel.advance)       : {t_step * ns:7.0f} ns")
    print(f"right-hand side (kernel.rhs)           : {t_rhs * ns:7.0f} ns")
    print(f"  axial mud quadrature                 : {(t_rhs - t_no_axial) * ns:7.0f} ns")
    print(f"  torsional mud quadrature             : {(t_no_axial - t_no_mud) * ns:7.0f} ns")
    print(f"  delay search (alone)                 : {t_delay * ns:7.0f} ns")
    print(f"  the rest (kinematics, bit-rock, stick, modal algebra): "
          f"{(t_no_mud - t_delay) * ns:5.0f} ns")
    print(f"mud law over {2 * nq} nodes: sqrt path (n_f = 0.5) {law_sqrt * ns:5.0f} ns, "
          f"pow path (n_f = 0.7) {law_pow * ns:5.0f} ns")
    one_ms = calls(1e-3, 3000)
    print(f"Simulator.step(1 ms) : {one_ms * 1e6:7.1f} us per call, of which about "
          f"{(one_ms - t_step) * 1e6:4.1f} us besides its one integrator step (argument unboxing, "
          f"input checks, Python; the step's first right-hand side is carried from the step before)")
    print(f"Simulator.step(50 ms): {calls(0.05, 100) * 1e6:7.1f} us per call (50 steps from the same state)")

if __name__ == "__main__":
    main()
