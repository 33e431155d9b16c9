"""The convergence study of bs3_adaptive's defaults (docs/model.md 'Adaptive steps').

    python benchmarks/adaptive_convergence.py [--t-end 60]

At the issue's three points (default; 45 rad/s 100 kN; 15 rad/s 60 kN), 60 s from rest:
the largest bit-speed difference on the 10 ms output grid against the fixed bs3 at 0.1 ms
(the issue's reference), the stick-slip period's relative difference and the severity's
difference over the second half, for the defaults, looser and tighter tolerances, a longer
step bound, a wider and a narrower axial band, and the fixed 1 ms bs3; then the CPU
real-time factor of the default point's run (best of 3).  Nothing is asserted here: the
floors are held by tests/test_adaptive.py.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tests"))

from drillstring import DrillStringParams  # noqa: E402
from drillstring.simulator import simulate  # noqa: E402
from drillstring_stability.severity import summarize  # noqa: E402
from test_adaptive import POINTS, REFERENCE, period  # noqa: E402

VARIANTS = {
    "defaults (rtol 1e-4, atol 1e-6, max 20 ms, axial band 1e-4 m/s)": {},
    "rtol 1e-3, atol 1e-5": {"simulation.relative_tolerance": 1e-3, "simulation.absolute_tolerance": 1e-5},
    "rtol 1e-5, atol 1e-7": {"simulation.relative_tolerance": 1e-5, "simulation.absolute_tolerance": 1e-7},
    "max step 50 ms": {"simulation.max_time_step": 0.05},
    "axial band 1e-3 m/s": {"friction.axial_stick_band": 1e-3},
    "axial band 1e-5 m/s": {"friction.axial_stick_band": 1e-5},
    "fixed bs3 1 ms": {"simulation.integrator": "bs3"},
}


def cpu_rate(p, t_end: float) -> float:
    best = float("inf")
    for _ in range(3):
        t0 = time.process_time()
        simulate(p, t_end)
        best = min(best, time.process_time() - t0)
    return t_end / best


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=60.0)
    args = ap.parse_args(argv)
    t_end, half = args.t_end, args.t_end / 2
    refs = {}
    for name, (changes, _) in POINTS.items():
        p = DrillStringParams(**changes)
        refs[name] = simulate(p.replace(**REFERENCE), t_end)
    print("| settings | " + " | ".join(f"{name}: max dw (rad/s) / period / severity" for name in POINTS)
          + " | x real time (default point, CPU) |")
    print("| --- " * (len(POINTS) + 2) + "|")
    for label, change in VARIANTS.items():
        cells = []
        for name, (changes, _) in POINTS.items():
            p = DrillStringParams(**changes, **change)
            ref = refs[name]
            if "friction.axial_stick_band" in change:   # the reference with the same law
                ref = simulate(p.replace(**REFERENCE), t_end)
            run = simulate(p, t_end)
            dw = float(np.abs(run.bit_speed - ref.bit_speed).max())
            dp = period(run, half) / period(ref, half) - 1.0
            ds = summarize(run, half)["severity"] - summarize(ref, half)["severity"]
            cells.append(f"{dw:.4f} / {100 * dp:+.4f} % / {ds:+.5f}")
        rate = cpu_rate(DrillStringParams(**change), t_end)
        print(f"| {label} | " + " | ".join(cells) + f" | {rate:.0f}x |", flush=True)


if __name__ == "__main__":
    main()
