"""FMU speed at its default experiment: FMPy + drillstring.fmu against drillstring.simulate.

    python benchmarks/bench_fmu.py [drillstring.fmu]     (make bench; build first: make fmu)

Prints, from one process, the simulated seconds per wall-clock second of the FMU under
FMPy (whole simulate_fmu call: extraction, instantiation, initialization, stepping, free)
and of the same run through the Python API, and the FMU's overhead in percent.  Best of
three runs each; the first FMU run (numba cache load) is shown separately.
"""
import sys
import time

from fmpy import read_model_description, simulate_fmu


def main(fmu: str = "drillstring.fmu", repeats: int = 3):
    md = read_model_description(fmu)
    exp = md.defaultExperiment
    start, stop = float(exp.startTime or 0.0), float(exp.stopTime)
    step = float(exp.stepSize)
    while (stop - start) / step > 1000:   # FMPy's rule for the default output interval
        step *= 2
    print(f"default experiment: {start}..{stop} s, communication step {step} s "
          f"({round((stop - start) / step)} steps)")

    fmu_times = []
    for k in range(repeats + 1):
        t0 = time.perf_counter()
        result = simulate_fmu(fmu, output=["bit_speed", "wob"])
        fmu_times.append(time.perf_counter() - t0)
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

    same = abs(api.bit_speed[-1] - result["bit_speed"][-1]) <= 1e-9 * abs(api.bit_speed).max()
    span = stop - start
    print(f"FMU under FMPy    : {fmu_best:.3f} s wall -> {span / fmu_best:6.1f} simulated s per wall s "
          f"(first run, loading the numba cache: {first:.3f} s -> {span / first:.1f})")
    print(f"drillstring.simulate: {api_best:.3f} s wall -> {span / api_best:6.1f} simulated s per wall s")
    print(f"FMU overhead over the Python API: {100 * (fmu_best / api_best - 1):+.1f} %  "
          f"(floors: >= 100 simulated s per s, <= +20 %); same final bit speed: {same}")


if __name__ == "__main__":
    main(*sys.argv[1:])
