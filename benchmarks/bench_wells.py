"""Real-time factor of a real well in ``drillstring.simulate``: Well A's off-bottom start-up
to 60 rpm (issue 13's number: at least 200x), beside the paper's default case run in the
same process (so that the load of a shared machine cancels in the ratio).

    python benchmarks/bench_wells.py [--t-end 60] [--repeats 3]

Measured, best of ``--repeats`` each, alternating:

* ``wellA``: ``examples/cases/well_a.toml`` at the resolution the convergence tests pick
  (tests/test_well_dynamics.py: the 3 Hz mode cut-off against 8 Hz, 3 axial and 5
  torsional modes; wall contact and mud at nodes 100 m apart at most; off bottom the
  2.5 ms step against 0.25 ms, ``OFF_BOTTOM_STEP``: no bit-rock contact to resolve), bit
  5 m off bottom, the surface speed ramped from rest to 60 rpm in 5 s and held
  (``simulate(..., omega_top=ramp)``, 10 ms outputs), ``t_end`` seconds;
* ``wellA-1ms``: the same at the schema's 1 ms step (the step drilling needs);
* ``wellA-held``: at 60 rpm held from t = 0 (one compiled loop, no Python per output
  interval), 2.5 ms;
* ``wellA-adapt``: the ramp with ``simulation.integrator = "bs3_adaptive"`` (the error-
  controlled steps of docs/model.md 'Adaptive steps', schema tolerances);
* ``paper``: ``simulate(DrillStringParams(), t_end)`` at the fixed 1 ms bs3 step, the
  kernel's reference case (``bench_kernel.py``; the default integrator is now 'auto').

The peer's mechanics core (DrillPyze) ran Well A at about 190x real time at 10 m cells
with coupled friction, measured on this machine (issue 13).
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
WELL_A = ROOT / "examples" / "cases" / "well_a.toml"
PEER_REAL_TIME = 190.0
OFF_BOTTOM_STEP = 2.5e-3    # s (test_off_bottom_start_up_converges_in_the_time_step)


def best(run, repeats: int) -> float:
    wall = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        wall = min(wall, time.perf_counter() - t0)
    return wall


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--t-end", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    from drillstring import DrillStringParams, modal_basis, simulate

    omega = 2.0 * math.pi
    fine = DrillStringParams.from_toml(WELL_A).replace(**{"operating.omega": omega,
                                                          "simulation.integrator": "bs3"})   # fixed steps
    well = fine.replace(**{"simulation.time_step": OFF_BOTTOM_STEP})
    adaptive = fine.replace(**{"simulation.integrator": "bs3_adaptive"})   # error-controlled (issue 14)
    basis = modal_basis(well)
    ramp = lambda t: min(t / 5.0, 1.0) * omega  # noqa: E731
    cases = {
        "wellA": lambda: simulate(well, args.t_end, omega_top=ramp),
        "wellA-1ms": lambda: simulate(fine, args.t_end, omega_top=ramp),
        "wellA-held": lambda: simulate(well, args.t_end),
        "wellA-adapt": lambda: simulate(adaptive, args.t_end, omega_top=ramp),
        "paper": lambda: simulate(DrillStringParams(**{"simulation.integrator": "bs3"}), args.t_end),
    }
    for run in cases.values():      # compile and warm up
        run()
    walls = {name: math.inf for name in cases}
    for _ in range(args.repeats):
        for name, run in cases.items():
            walls[name] = min(walls[name], best(run, 1))
    r = cases["wellA"]()
    last = r.time > r.time[-1] - 20.0
    print(f"Well A: {basis.n_axial} axial + {basis.n_torsional} torsional modes (cut-off "
          f"{well.modes.frequency_cutoff:g} Hz), {len(basis.mud_x)} contact/mud nodes, "
          f"step {well.simulation.time_step * 1e3:g} ms off bottom; last 20 s: bit speed "
          f"{r.bit_speed[last].min():.2f}..{r.bit_speed[last].max():.2f} rad/s")
    for name, wall in walls.items():
        print(f"  {name:<11s} {args.t_end / wall:7.0f}x real time   ({wall * 1e3:7.1f} ms for {args.t_end:g} s)")
    ratio = walls["paper"] / walls["wellA"]
    print(f"  Well A / paper speed: {ratio:.2f};  Well A against the peer's {PEER_REAL_TIME:.0f}x: "
          f"{args.t_end / walls['wellA'] / PEER_REAL_TIME:.2f}")
    np.testing.assert_array_equal(np.isfinite(r.bit_speed), True)


if __name__ == "__main__":
    main()
