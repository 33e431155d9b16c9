"""FMU speed at its default experiment: FMPy + drillstring.fmu against drillstring.simulate.

    python benchmarks/bench_fmu.py [drillstring.fmu]     (make bench; build first: make fmu)

Prints, from one process, the simulated seconds per wall-clock second of the FMU under
FMPy (whole simulate_fmu call: extraction, instantiation, initialization, stepping, free)
and of the same run through the Python API, and the FMU's overhead in percent; then the
FMU with the fixed 1 ms bs3 (the default before issue 14) and the ratio.  Best of three
runs each; the first FMU run (numba cache load) is shown separately.
"""
import sys
import time

from fmpy import read_model_description, simulate_fmu
from rigsim.structure import choice_codes


def main(fmu: str = "drillstring.fmu", repeats: int = 3):
    md = read_model_description(fmu)
    exp = md.defaultExperiment
    start, stop = float(exp.startTime or 0.0), float(exp.stopTime)
    step = float(exp.stepSize)
    while (stop - start) / step > 1000:   # FMPy's rule for the default output interval
        step *= 2
    print(f"default experiment: {start}..{stop} s, communication step {step} s "
          f"({round((stop - start) / step)} steps)")

    # the default ("auto": bs3_adaptive) beside the fixed 1 ms bs3 (the default before issue 14),
    # alternating; simulation.integrator is an Integer code (docs/fmu.md)
    codes = next((choice_codes(v.description) for v in md.modelVariables if v.name == "simulation.integrator"), {})
    fmu_times, fixed_times = [], []
    for k in range(repeats + 1):
        t0 = time.perf_counter()
        result = simulate_fmu(fmu, output=["bit_speed", "wob"])
        fmu_times.append(time.perf_counter() - t0)
        if "bs3" in codes and k > 0:
            t0 = time.perf_counter()
            simulate_fmu(fmu, output=["bit_speed", "wob"], start_values={"simulation.integrator": codes["bs3"]})
            fixed_times.append(time.perf_counter() - t0)
    first, fmu_best = fmu_times[0], min(fmu_times[1:])

    # the same run through the Python API (the FMU's bundled drillstring is the same code)
    from drillstring import DrillStringParams
    from drillstring.simulator import simulate

    params = DrillStringParams()
    api_times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        api = simulate(params, stop - start, output_interval=step)
        api_times.append(time.perf_counter() - t0)
    api_best = min(api_times)

    # (bs3_adaptive ends a step on each communication point, simulate() steps on across them)
    same = abs(api.bit_speed[-1] - result["bit_speed"][-1]) <= 0.01
    span = stop - start
    print(f"FMU under FMPy    : {fmu_best:.3f} s wall -> {span / fmu_best:6.1f} simulated s per wall s "
          f"(first run, loading the numba cache: {first:.3f} s -> {span / first:.1f})")
    print(f"drillstring.simulate: {api_best:.3f} s wall -> {span / api_best:6.1f} simulated s per wall s")
    print(f"FMU overhead over the Python API: {100 * (fmu_best / api_best - 1):+.1f} %  "
          f"(floors: >= 100 simulated s per s, <= +20 %); final bit speed within 0.01 rad/s: {same}")
    if fixed_times:
        fixed_best = min(fixed_times)
        print(f"FMU with the fixed 1 ms bs3 (simulation.integrator = {codes['bs3']}): {span / fixed_best:6.1f} "
              f"simulated s per wall s; the default is {fixed_best / fmu_best:.2f} x as fast")


if __name__ == "__main__":
    main(*sys.argv[1:])
