"""Real-time factor of ``drillstring.simulate`` at the default experiment against the
kernel as it was before the speed work (fixed 1 ms RK4), both run in this one process.

    python benchmarks/bench_kernel.py [--t-end 50] [--repeats 3] [--baseline COMMIT]

The baseline is the ``drillstring`` package of git commit ``BASELINE_COMMIT`` (the
kernel of issue 7 item 4's "today": about 170x real time), extracted with ``git show``
into a temporary directory and imported under the name ``drillstring_baseline`` (its
imports are relative, so it is the old code unchanged; numba compiles it once, into that
directory).  Runs alternate between the two (best of ``--repeats`` each) so that the
load of a shared machine cancels in the ratio.  Measured: ``simulate(DrillStringParams(),
50 s)`` at the output intervals 0.05 s (the FMU's DefaultExperiment) and 0.01 s, and
``Simulator.step`` calls of 1 ms (an FMU at a 1 ms communication step, the slave's
kernel share), and the bit-speed difference of the two codes over the run.
Without git (or with ``--baseline none``) the baseline is today's code with the
settings of the baseline (16 mud nodes per section).

Then the default integrator (``bs3_adaptive``, issue 14) beside the fixed 1 ms ``bs3`` of
today's code, alternating in this process: ``simulate()`` of the default case for
``--adaptive-t-end`` (60 s) from rest, and an FMU's path (``Simulator.advance_to``) at the
communication steps 10 ms and 50 ms; wall and CPU time, best of ``--repeats``.
"""
from __future__ import annotations

import argparse
import importlib
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

BASELINE_COMMIT = "2e75995"   # main before the kernel speed work (issue 7 item 4)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def load_baseline(commit: str):
    """The drillstring package of ``commit`` as module ``drillstring_baseline`` (or None)."""
    try:
        names = subprocess.run(["git", "-C", ROOT, "ls-tree", "--name-only", f"{commit}:fmu_src/drillstring"],
                               capture_output=True, text=True, check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        return None
    target = os.path.join(tempfile.gettempdir(), f"drillstring_baseline_{commit}")
    pkg = os.path.join(target, "drillstring_baseline")
    os.makedirs(pkg, exist_ok=True)
    for name in names:
        if name.endswith(".py"):
            text = subprocess.run(["git", "-C", ROOT, "show", f"{commit}:fmu_src/drillstring/{name}"],
                                  capture_output=True, text=True, check=True).stdout
            path = os.path.join(pkg, name)
            if not os.path.exists(path) or open(path).read() != text:
                with open(path, "w") as handle:
                    handle.write(text)
    sys.path.insert(0, target)
    try:
        return importlib.import_module("drillstring_baseline")
    finally:
        sys.path.remove(target)


def best_time(run, repeats: int) -> tuple[float, float, object]:
    """Best wall and best CPU time of ``repeats`` calls, and the last result."""
    wall = cpu = float("inf")
    out = None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = run()
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return wall, cpu, out


def step_rate(package, n_calls: int = 5000, dt: float = 1e-3) -> float:
    """Simulated seconds per wall second of ``Simulator.step(dt)`` calls from rest."""
    sim = package.simulator.Simulator(package.DrillStringParams())
    sim.step(dt)
    t0 = time.perf_counter()
    for _ in range(n_calls):
        sim.step(dt)
    return n_calls * dt / (time.perf_counter() - t0)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=50.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--baseline", default=BASELINE_COMMIT, help="git commit of the baseline, or 'none'")
    ap.add_argument("--adaptive-t-end", type=float, default=60.0)
    ap.add_argument("--adaptive-only", action="store_true", help="only bs3_adaptive against the fixed bs3")
    args = ap.parse_args(argv)
    if args.adaptive_only:
        adaptive_against_fixed(args.adaptive_t_end, args.repeats)
        return

    import drillstring
    import drillstring.simulator
    from drillstring import DrillStringParams

    base = None if args.baseline == "none" else load_baseline(args.baseline)
    if base is None:
        base_params = DrillStringParams(**{"modes.mud_quadrature_nodes": 16})
        base_simulate = drillstring.simulator.simulate
        label = "today's code, 16 mud nodes per section (git baseline unavailable)"
    else:
        importlib.import_module("drillstring_baseline.simulator")
        base_params = base.DrillStringParams()
        base_simulate = base.simulator.simulate
        label = f"drillstring at {args.baseline} (fixed 1 ms RK4, before the speed work)"
    params = DrillStringParams()
    new_simulate = drillstring.simulator.simulate
    # compile / load the caches first
    base_simulate(base_params, 0.2, output_interval=0.05)
    new_simulate(params, 0.2, output_interval=0.05)

    t_end = args.t_end
    print(f"default experiment: DrillStringParams() defaults, {t_end:g} s from the bit at rest (stick-slip), "
          f"simulation.time_step = {params.simulation.time_step * 1e3:g} ms")
    print(f"baseline: {label}")
    for interval in (0.05, 0.01):
        base_wall = base_cpu = new_wall = new_cpu = float("inf")
        for _ in range(args.repeats):     # alternate: the machine's load cancels in the ratio
            wb, cb, rb = best_time(lambda: base_simulate(base_params, t_end, output_interval=interval), 1)
            wn, cn, rn = best_time(lambda: new_simulate(params, t_end, output_interval=interval), 1)
            base_wall, base_cpu = min(base_wall, wb), min(base_cpu, cb)
            new_wall, new_cpu = min(new_wall, wn), min(new_cpu, cn)
        diff = np.abs(rn.bit_speed - rb.bit_speed).max()
        print(f"output interval {interval:g} s: baseline {t_end / base_wall:7.1f} x real time, "
              f"now {t_end / new_wall:7.1f} x real time, ratio {base_wall / new_wall:5.2f} "
              f"(CPU time: {t_end / base_cpu:6.1f}x, {t_end / new_cpu:6.1f}x, ratio {base_cpu / new_cpu:5.2f}); "
              f"max |bit speed now - baseline| = {diff:.4f} rad/s")
    rb = max(step_rate(base if base is not None else drillstring) for _ in range(args.repeats))
    rn = max(step_rate(drillstring) for _ in range(args.repeats))
    print(f"Simulator.step(1 ms) calls: baseline {rb:6.1f} x real time ({1e3 / rb:.1f} us per call), "
          f"now {rn:6.1f} x real time ({1e3 / rn:.1f} us per call), ratio {rn / rb:5.2f}")
    adaptive_against_fixed(args.adaptive_t_end, args.repeats)


def fmu_path(params, t_end: float, dt: float):
    """What an FMU's doSteps cost: ``Simulator.advance_to`` at the communication step dt."""
    from drillstring.simulator import Simulator

    sim = Simulator(params)
    nom = sim.nominal_inputs
    inputs = (nom["omega_top"], nom["hook_load"], nom["top_drive_torque"], nom["block_velocity"])
    for k in range(int(round(t_end / dt))):
        sim.advance_to((k + 1) * dt, dt, *inputs)
    return sim


def adaptive_against_fixed(t_end: float, repeats: int) -> None:
    """bs3_adaptive (the default) beside the fixed 1 ms bs3, alternating (issue 14's numbers)."""
    from drillstring import DrillStringParams
    from drillstring.simulator import simulate

    adaptive = DrillStringParams().replace(**{"simulation.integrator": "bs3_adaptive"})   # (an FMU's "auto" may differ)
    fixed = adaptive.replace(**{"simulation.integrator": "bs3"})
    cases = [("simulate(), output every 10 ms", lambda p: simulate(p, t_end))] + [
        (f"FMU path, communication step {dt * 1e3:g} ms", lambda p, dt=dt: fmu_path(p, t_end, dt)) for dt in (0.01, 0.05)]
    print(f"\nbs3_adaptive (default) against the fixed 1 ms bs3, {t_end:g} s of the default case from rest:")
    for label, run in cases:
        run(adaptive)      # compiled (or loaded from the cache) before timing
        run(fixed)
        best = {"fixed": (float("inf"), float("inf")), "adaptive": (float("inf"), float("inf"))}
        for _ in range(repeats):
            for name, p in (("fixed", fixed), ("adaptive", adaptive)):
                wall, cpu, _ = best_time(lambda: run(p), 1)
                best[name] = (min(best[name][0], wall), min(best[name][1], cpu))
        (fw, fc), (aw, ac) = best["fixed"], best["adaptive"]
        print(f"  {label}: fixed {t_end / fw:7.0f} x real time (CPU {t_end / fc:6.0f}x), adaptive "
              f"{t_end / aw:7.0f} x (CPU {t_end / ac:6.0f}x), ratio {fw / aw:5.2f} (CPU {fc / ac:5.2f})")


if __name__ == "__main__":
    main()
