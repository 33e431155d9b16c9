"""Benchmark of the severity map on the three backends, and the cost model of a run.

In one process:

1. the cost of one run (CPU seconds, robust on a shared machine): ``simulate`` real-time factor at the default experiment (30 s
   from rest), the share of building the Simulator (modal basis cached, steady state,
   kernel packing, history pre-fill), and how a run's cost grows with T and with the
   number of modes;
2. an N x N severity map (default 20 x 20, Omega 5-60 rad/s, W0 10-80 kN, runs of 30 s
   from rest) serially, on 2 local processes and on a Dask LocalCluster of 2 worker
   processes (start-up timed apart), with the ratios serial / parallel and a check that
   the three maps are bitwise identical, and the CPU seconds the runs used (the cores the
   study really got: on a shared machine the wall-clock ratio is limited by other load);
3. the task overhead of each backend at 10^4 points: 10^4 no-op items through the same
   chunking, against the work of 10^4 runs spread over the workers.

4. with ``--integrators``: the map (``--n``, ``--t-end``) on the local processes with the
   default ``bs3_adaptive`` and with the fixed 1 ms ``bs3``, alternating, the ratio, and
   the 100 x 100 map's time estimated from it (issue 14: under 5 minutes on 2 workers).

No timing is asserted; the exit status is 1 only if the maps differ.

Usage: ``python benchmarks/bench_severity.py [--n 20] [--t-end 30] [--workers 2] [--no-dask]
[--integrators [--only-integrators]]``
"""
from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from drillstring import DrillStringParams  # noqa: E402
from drillstring.simulator import Simulator, simulate  # noqa: E402
from drillstring_stability import executors  # noqa: E402
from drillstring_stability.severity import SUMMARY_FIELDS, RunSettings, severity_map  # noqa: E402


def noop_chunk(chunk):
    return [None for _ in chunk]


def best(f, repeat=3):
    """Least CPU seconds of ``repeat`` calls (CPU time: the machine may be shared)."""
    times = []
    for _ in range(repeat):
        t = time.process_time()
        f()
        times.append(time.process_time() - t)
    return min(times)


def cost_model(t_end: float) -> float:
    p = DrillStringParams()
    simulate(p, 1.0)                                   # load the compiled kernels
    run = best(lambda: simulate(p, t_end))
    print(f"cost model (CPU seconds, best of a few):\none run: simulate({t_end:g} s) from rest at the "
          f"defaults: {run:.3f} s ({t_end / run:.0f}x real time, output every 0.01 s)")
    pts = [p.replace(**{"operating.omega": 10.0 + k, "operating.wob": 30e3 + 500 * k}) for k in range(20)]
    t = time.process_time()
    for q in pts:
        Simulator(q)
    build = (time.process_time() - t) / len(pts)
    print(f"  building a Simulator (new operating point, modal basis cached): {build * 1e3:.1f} ms "
          f"= {100 * build / run:.1f} % of the run")
    for T in (15.0, 30.0, 60.0):
        print(f"  T = {T:4g} s: {best(lambda: simulate(p, T), 2):.3f} s")
    for nx, nt in ((1, 1), (4, 1), (8, 1), (16, 1), (4, 2), (8, 4)):
        q = p.replace(**{"modes.n_axial": nx, "modes.n_torsional": nt})
        simulate(q, 0.5)
        print(f"  {nx} axial + {nt} torsional modes: {best(lambda: simulate(q, t_end), 2):.3f} s")
    return run


def bits(m):
    return [m.values[k].tobytes() for k in SUMMARY_FIELDS] + [m.status.tobytes()]


def timed_map(label, params, omega, wob, settings, backend):
    t = time.perf_counter()
    m = severity_map(params, omega, wob, settings, executor=backend)
    el = time.perf_counter() - t
    cpu = m.meta["cpu_seconds"]
    print(f"{label:<36s} {el:8.1f} s   ({1e3 * el / m.status.size:.0f} ms per point; runs used "
          f"{cpu:.1f} CPU s = {cpu / el:.2f} cores on average, load average {os.getloadavg()[0]:.2f})")
    return m, el


def overhead(backend, run_cost: float, n: int = 10_000) -> None:
    items = list(range(n))
    size = executors.chunk_size_for(n, backend.workers, backend.kind)
    t = time.perf_counter()
    executors.run_chunked(noop_chunk, items, backend)
    el = time.perf_counter() - t
    work = n * run_cost / backend.workers
    print(f"  {backend.description}: {n} no-op items in {len(executors.make_chunks(items, size))} "
          f"chunks of {size}: {el:.2f} s = {100 * el / work:.2f} % of {n} runs' work "
          f"({work:.0f} s on {backend.workers} workers)")


def integrators(n: int, t_end: float, workers: int, repeats: int = 2) -> None:
    """The n x n map with bs3_adaptive (default) and the fixed 1 ms bs3, alternating on
    ``workers`` local processes; the 100 x 100 estimate scales the time by (100 / n)^2."""
    adaptive = DrillStringParams()
    fixed = adaptive.replace(**{"simulation.integrator": "bs3"})
    omega, wob = np.linspace(5.0, 60.0, n), np.linspace(10e3, 80e3, n)
    settings = RunSettings(t_end=t_end)
    best = {"bs3": math.inf, "bs3_adaptive": math.inf}
    maps = {}
    with executors.process_backend(workers) as pool:
        executors.run_chunked(noop_chunk, list(range(workers)), pool, chunk_size=1)
        for _ in range(repeats):
            for name, p in (("bs3", fixed), ("bs3_adaptive", adaptive)):
                maps[name], el = timed_map(f"{n} x {n} map, {name}", p, omega, wob, settings, pool)
                best[name] = min(best[name], el)
    scale = (100.0 / n) ** 2
    diff = np.nanmax(np.abs(maps["bs3"].values["severity"] - maps["bs3_adaptive"].values["severity"]))
    print(f"{n} x {n} map of {t_end:g} s runs on {workers} processes, best of {repeats}: fixed bs3 "
          f"{best['bs3']:.1f} s, bs3_adaptive {best['bs3_adaptive']:.1f} s, ratio "
          f"{best['bs3'] / best['bs3_adaptive']:.2f}; 100 x 100 estimated {best['bs3'] * scale / 60:.1f} min "
          f"and {best['bs3_adaptive'] * scale / 60:.1f} min; max |severity difference| {diff:.4f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20, help="points per axis (default 20)")
    ap.add_argument("--t-end", type=float, default=30.0, help="run length in s (default 30)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--integrators", action="store_true", help="bs3_adaptive against the fixed bs3 (issue 14)")
    ap.add_argument("--only-integrators", action="store_true")
    args = ap.parse_args(argv)
    if args.integrators or args.only_integrators:
        integrators(args.n, args.t_end, args.workers)
        if args.only_integrators:
            return 0
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f}")
    run_cost = cost_model(args.t_end)

    p = DrillStringParams()
    omega, wob = np.linspace(5.0, 60.0, args.n), np.linspace(10e3, 80e3, args.n)
    settings = RunSettings(t_end=args.t_end)
    print(f"\nseverity map {args.n} x {args.n}, runs of {args.t_end:g} s from rest "
          f"(load average {os.getloadavg()[0]:.2f})")
    ref, t_serial = timed_map("serial", p, omega, wob, settings, executors.serial_backend())
    ok = True
    with executors.process_backend(args.workers) as pool:
        t = time.perf_counter()
        executors.run_chunked(noop_chunk, list(range(args.workers)), pool, chunk_size=1)
        print(f"{'(process pool start-up)':<36s} {time.perf_counter() - t:8.1f} s")
        m, t_pool = timed_map(f"{args.workers} local processes", p, omega, wob, settings, pool)
        same = bits(m) == bits(ref)
        ok &= same
        print(f"  speed-up serial / processes: {t_serial / t_pool:.2f}x; bitwise identical: {same}")
        pool_backend_overhead = pool
        print("task overhead at 10^4 points:")
        overhead(pool_backend_overhead, run_cost)
    if not args.no_dask:
        try:
            t = time.perf_counter()
            cluster = executors.local_dask_backend(args.workers)
            executors.run_chunked(noop_chunk, list(range(args.workers)), cluster, chunk_size=1)
            print(f"{'(LocalCluster start-up)':<36s} {time.perf_counter() - t:8.1f} s")
        except executors.BackendError as exc:
            print(f"no Dask benchmark: {exc}")
        else:
            with cluster:
                m, t_dask = timed_map(f"Dask LocalCluster ({args.workers} processes)", p, omega, wob,
                                      settings, cluster)
                same = bits(m) == bits(ref)
                ok &= same
                print(f"  speed-up serial / LocalCluster: {t_serial / t_dask:.2f}x; bitwise identical: {same}")
                print("task overhead at 10^4 points:")
                overhead(cluster, run_cost)
    print(f"\n{ref.summary()}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
