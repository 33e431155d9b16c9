"""Per-round cost of drillstring.fmu in the project's C host (a non-Python master) at a 1 ms step.

    python benchmarks/bench_fmu_c_host.py [drillstring.fmu] [--seconds 10] [--repeats 3] [--cpu N] [--fmpy]

The C host (``tests/c_host/fmi2_host.c``, built here into a temporary folder) times, with
``clock_gettime(CLOCK_MONOTONIC)``, rounds of setReal(``omega_top``) + doStep +
getReal(all 11 Real outputs), the loop of ``bench_fmu_step.py`` without FMPy's ctypes:

* input held (set every round to the same value), and
* input changed every round (+1e-5 rad/s per round, as in a rig).

It runs in the environment ``tests/chost.py: host_env`` gives for the FMU's library:
today (pythonfmu 0.7) libpython preloaded and the venv first on PATH; with the project's
native FMI layer a clean ``HOME`` + ``PATH=/usr/bin:/bin``.  The same script measures both.
``--fmpy`` also runs ``bench_fmu_step.py``'s FMPy loop on the same FMU for the ratio.

A separate script rather than a ``--c-host`` part of ``bench_fmu_step.py``: that script
loads the FMU into its own interpreter (and then imports the bundled ``drillstring``
for the model-only figures), while this one only compiles and starts a C process; it
needs a C compiler and nothing of the FMU's Python, and it is the figure that changes
when the native layer replaces pythonfmu's library.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import chost  # noqa: E402

INPUT = "omega_top"
CHANGE = 1e-5  # rad/s per round when the input moves (bench_fmu_step.py's)


def c_host_rounds(host: Path, fmu: chost.ExtractedFmu, h: float, rounds: int, repeats: int, change: float,
                  warmup: int = 200) -> tuple[float, float]:
    """(best, median) seconds per round of setReal + doStep + getReal(all Real outputs)."""
    outs = ",".join(str(fmu.vr(n)) for n in fmu.real_outputs())
    r = chost.run_host(host, fmu, "--step", repr(h), "--out", outs, "--csv", "/dev/null", "--bench", str(rounds),
                       "--bench-input", str(fmu.vr(INPUT)), "--bench-change", repr(change),
                       "--bench-repeats", str(repeats), "--bench-warmup", str(warmup))
    if r.returncode != 0:
        raise SystemExit(f"the C host failed:\n{r}")
    return r.value("us_per_round") * 1e-6, r.value("median_us_per_round") * 1e-6


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("fmu", nargs="?", default=str(ROOT / "drillstring.fmu"))
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per timed loop")
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--repeats", type=int, default=3, help="timed loops per case: best and median are printed")
    ap.add_argument("--cpu", type=int, default=None, help="pin this process and the host to one CPU")
    ap.add_argument("--fmpy", action="store_true", help="also time bench_fmu_step.py's FMPy loop")
    a = ap.parse_args(argv)
    if a.cpu is not None:
        os.sched_setaffinity(0, {a.cpu})  # inherited by the host
    h, rounds = a.step, int(round(a.seconds / a.step))
    with tempfile.TemporaryDirectory() as tmp:
        try:
            host = chost.build_host(tmp)
            fmu = chost.extract_fmu(a.fmu, Path(tmp) / "fmu")
            fmu.env()
        except chost.HostUnavailable as exc:
            print(f"bench_fmu_c_host: skipped: {exc}")
            return
        n_out = len(fmu.real_outputs())
        env = "clean (native FMI layer)" if fmu.native else "LD_PRELOAD libpython + venv on PATH (pythonfmu)"
        held = c_host_rounds(host, fmu, h, rounds, a.repeats, 0.0)
        moving = c_host_rounds(host, fmu, h, rounds, a.repeats, CHANGE)
    print(f"C host, communication step {h * 1e3:g} ms, {rounds} rounds per loop (setReal {INPUT} + doStep + "
          f"getReal of all {n_out} Real outputs), best of {a.repeats}; environment: {env}")

    def line(label: str, t: tuple) -> None:
        print(f"{label:34s}: {t[0] * 1e6:8.2f} us per round -> {h / t[0]:7.1f}x real time "
              f"(median {t[1] * 1e6:.2f} us, {h / t[1]:.1f}x)")

    line("C host, input held", held)
    line("C host, input moving", moving)
    if a.fmpy:
        import bench_fmu_step

        bench_fmu_step.loop(Path(a.fmu), 0.2, h, input_name=INPUT)  # numba cache load
        f_held, _ = bench_fmu_step.repeated(a.repeats, Path(a.fmu), a.seconds, h, input_name=INPUT)
        f_moving, _ = bench_fmu_step.repeated(a.repeats, Path(a.fmu), a.seconds, h, input_name=INPUT,
                                              change=CHANGE)
        line("FMPy, input held", f_held)
        line("FMPy, input moving", f_moving)
        print(f"C host / FMPy time per round: held {held[0] / f_held[0]:.2f}, moving {moving[0] / f_moving[0]:.2f}")


if __name__ == "__main__":
    main()
