#!/usr/bin/env python
"""Run the drilling rig (drill string + top-drive speed controller + autodriller) as an SSP.

    python examples/rig/run_rig.py --controller soft_speed --scenario drill --t-end 60 --out out/rig_soft
    python examples/rig/run_rig.py --controller pi --scenario drill --omega 40 --wob 60e3 --advisor on \\
        --start steady --t-end 300 --out out/rig_advisor

Builds what is missing (drillstring.fmu, the controller FMUs), writes the rig variant as
``DIR/rig.ssp`` (layout: :mod:`rigsim.rig`; set-points default to the schema's operating
point), runs it with the FMPy master (:func:`rigsim.run_ssp`) or the Ecos engine, and
writes

* ``DIR/result.csv``: time, bit_speed, surface_speed, surface_torque, top_drive_torque,
  wob, measured_hook_load, block_velocity, stuck, off_bottom, speed_setpoint,
  wob_setpoint, growth_rate (the FMU's stability margin output);
* ``DIR/summary.json``: stick-slip severity (max - min)/(2 mean) of the bit speed, stick
  fraction and mean ROP over the last 20 s, peak surface torque, and with the advisor
  the request, the advised point and the ROP lost against the request;
* ``DIR/rig.png`` (and with the advisor ``DIR/setpoint_path.png``: the set-points' path
  on the stability chart).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "build"))

COLUMNS = {  # result.csv column -> rig variable
    "bit_speed": "drillstring.bit_speed", "surface_speed": "drillstring.surface_speed",
    "surface_torque": "drillstring.surface_torque", "top_drive_torque": "controller.top_drive_torque",
    "wob": "drillstring.wob", "measured_hook_load": "drillstring.measured_hook_load",
    "block_velocity": "autodriller.block_velocity", "stuck": "drillstring.stuck",
    "off_bottom": "drillstring.off_bottom", "speed_setpoint": "controller.speed_setpoint",
    "wob_setpoint": "autodriller.wob_setpoint", "growth_rate": "drillstring.growth_rate",
}
WINDOW = 20.0  # s: the summary's window at the end of the run


def parse_args(argv=None):
    from rigsim.rig import CONTROLLERS, SCENARIOS

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--controller", choices=CONTROLLERS, default="soft_speed")
    ap.add_argument("--scenario", choices=SCENARIOS, default="drill")
    ap.add_argument("--omega", type=float, default=None, help="speed set-point, rad/s (default operating.omega)")
    ap.add_argument("--wob", type=float, default=None, help="WOB set-point, N (default operating.wob)")
    ap.add_argument("--t-end", type=float, default=60.0, help="end time, s")
    ap.add_argument("--step", type=float, default=0.01, help="communication step, s")
    ap.add_argument("--engine", choices=("fmpy", "ecos"), default="fmpy")
    ap.add_argument("--coupling", choices=("jacobi", "gauss_seidel"), default="jacobi")
    ap.add_argument("--advisor", choices=("on", "off"), default=None,
                    help="the driller requests --omega/--wob at t = 0 while the string drills at the "
                         "schema's operating point; on: a stability advisor steers the request")
    ap.add_argument("--start", choices=("rest", "steady"), default=None,
                    help="drill scenario: the bit at rest at t = 0 (default) or steady drilling (the "
                         "default with --advisor: the driller asks for a new point while drilling)")
    ap.add_argument("--params", type=Path, default=None, help="TOML of drill-string schema values")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    problems = []
    if not (args.t_end > 0 and math.isfinite(args.t_end)):
        problems.append(f"--t-end {args.t_end!r} s: must be a finite number > 0")
    if not (args.step > 0 and math.isfinite(args.step)):
        problems.append(f"--step {args.step!r} s: must be a finite number > 0")
    if args.engine == "ecos" and args.coupling != "jacobi":
        problems.append("--coupling gauss_seidel: the Ecos engine steps Jacobi only")
    if problems:
        ap.error("; ".join(problems))
    if args.start is None:
        args.start = "steady" if args.advisor is not None else "rest"
    return args


def string_params(args):
    from drillstring import DrillStringParams

    base = DrillStringParams.from_toml(args.params) if args.params else DrillStringParams()
    if base.well is not None:   # the rig's string FMU is the paper's string (issue 13 point 5)
        from drillstring.model import refuse_well_case
        refuse_well_case(base)
    changes = {}
    if args.start == "steady":
        changes["simulation.bit_speed_perturbation"] = 0.0
    return base.replace(**changes) if changes else base


def summarize(time, cols, params, omega_req, wob_req, advisor: bool) -> dict:
    from drillstring.model import steady_state

    last = time >= time[-1] - WINDOW - 1e-9
    speed = cols["bit_speed"][last]
    depth = cols["bit_depth"]
    span = time[last][-1] - time[last][0]
    rop = (depth[last][-1] - depth[last][0]) / span if span > 0 else math.nan
    summary = {
        "window": [float(time[last][0]), float(time[-1])],
        "severity": float((speed.max() - speed.min()) / (2.0 * speed.mean())),
        "stick_fraction": float(np.mean(cols["stuck"][last] > 0.5)),
        "mean_rop": float(rop), "mean_rop_m_per_h": float(rop * 3600.0),
        "peak_surface_torque": float(np.abs(cols["surface_torque"]).max()),
        "mean_wob": float(cols["wob"][last].mean()),
        "mean_bit_speed": float(speed.mean()),
        "request": {"omega": omega_req, "wob": wob_req},
    }
    if advisor:
        requested = steady_state(params.replace(**{"operating.omega": omega_req, "operating.wob": wob_req}))
        summary["advised"] = {"omega": float(cols["speed_setpoint"][-1]), "wob": float(cols["wob_setpoint"][-1])}
        summary["requested_rop"] = float(requested.penetration_rate)
        summary["rop_loss"] = float(1.0 - rop / requested.penetration_rate)
    return summary


def write_csv(path: Path, time, cols) -> None:
    names = [c for c in COLUMNS if c in cols]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time"] + names)
        for k in range(len(time)):
            w.writerow([repr(float(time[k]))] + [repr(float(cols[c][k])) for c in names])


def plot(out: Path, time, cols, title: str) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    ax[0].plot(time, cols["bit_speed"], label="bit speed", lw=0.8)
    ax[0].plot(time, cols["surface_speed"], label="surface speed", lw=0.8)
    ax[0].plot(time, cols["speed_setpoint"], "k--", label="speed set-point", lw=0.8)
    ax[0].set_ylabel("rad/s")
    ax[1].plot(time, cols["surface_torque"] / 1e3, label="surface torque", lw=0.8)
    ax[1].plot(time, cols["top_drive_torque"] / 1e3, label="motor torque", lw=0.8)
    ax[1].set_ylabel("kN.m")
    ax[2].plot(time, cols["wob"] / 1e3, label="WOB", lw=0.8)
    ax[2].plot(time, cols["wob_setpoint"] / 1e3, "k--", label="WOB set-point", lw=0.8)
    ax[2].set_ylabel("kN")
    ax[3].plot(time, cols["block_velocity"] * 1e3, label="block velocity (down +)", lw=0.8)
    ax[3].set_ylabel("mm/s")
    ax[3].set_xlabel("time (s)")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="upper right")
    ax[0].set_title(title)
    fig.tight_layout()
    path = out / "rig.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_setpoint_path(out: Path, params, cols, omega_req, wob_req) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from drillstring_stability import compute_chart
    from drillstring_stability.plotting import plot_chart

    chart = compute_chart(params, np.linspace(5.0, 60.0, 45), np.linspace(10e3, 80e3, 36))
    fig, ax = plt.subplots(figsize=(8, 6))
    plot_chart(chart, ax=ax)
    ax.plot(cols["speed_setpoint"], cols["wob_setpoint"] / 1e3, "r-", lw=2, label="advised set-points")
    ax.plot([omega_req], [wob_req / 1e3], "rx", ms=10, mew=2, label="driller's request")
    ax.plot([cols["speed_setpoint"][-1]], [cols["wob_setpoint"][-1] / 1e3], "ro", label="advised point")
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    path = out / "setpoint_path.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_in_subprocess(ssp: Path, out: Path, args) -> tuple[np.ndarray, dict, float]:
    """Run the SSP with ``python -m rigsim run`` in a fresh process (the FMUs' bundled
    packages, not this process's imports) and read its CSV back."""
    import os
    import subprocess

    csv_path = out / "rigsim.csv"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    cmd = [sys.executable, "-m", "rigsim", "run", str(ssp), "--t-end", repr(args.t_end), "--step",
           repr(args.step), "--coupling", args.coupling, "--engine", args.engine, "--out", str(csv_path)]
    proc = subprocess.run(cmd, cwd=out, env=env, stdout=subprocess.PIPE, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"the co-simulation stopped (exit {proc.returncode}); see the message above")
    data = np.genfromtxt(csv_path, delimiter=",", names=True, deletechars="", dtype=float)
    names = data.dtype.names
    values = {n: np.asarray(data[n]) for n in names}
    factor = math.nan
    for line in proc.stdout.splitlines():
        if "x real time" in line:
            factor = float(line.split("rows, ")[1].split("x real time")[0])
    return values[names[0]], values, factor


def main(argv=None) -> int:
    args = parse_args(argv)
    from build_rig import ensure_fmus
    from rigsim.rig import write_rig_ssp

    params = string_params(args)
    omega = params.operating.omega if args.omega is None else args.omega
    wob = params.operating.wob if args.wob is None else args.wob
    advisor = args.advisor == "on"
    # a driller's request (--advisor on|off): the string starts at the schema's operating
    # point and the request comes at t = 0; otherwise the string starts at the set-points
    start = (params.operating.omega, params.operating.wob) if args.advisor is not None else None
    out = args.out.resolve()   # the co-simulation runs in a subprocess started in it
    out.mkdir(parents=True, exist_ok=True)
    fmus = ensure_fmus(ROOT / "out" / "rig", ROOT / "drillstring.fmu", advisor=advisor)
    ssp = write_rig_ssp(out / "rig.ssp", args.controller, fmus, scenario=args.scenario,
                        params=params.replace(**{"stability.update_interval": 1.0}),
                        omega=omega, wob=wob, advisor=advisor, start=start)
    time, result, factor = run_in_subprocess(ssp, out, args)
    cols = {c: result[v] for c, v in COLUMNS.items() if v in result}
    cols["bit_depth"] = result["drillstring.bit_depth"]
    write_csv(out / "result.csv", time, cols)
    summary = summarize(time, cols, params, omega, wob, advisor)
    summary.update({"controller": args.controller, "scenario": args.scenario, "engine": args.engine,
                    "coupling": args.coupling, "step": args.step, "t_end": args.t_end,
                    "advisor": args.advisor or "none", "start": args.start, "real_time_factor": factor})
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    title = (f"{args.controller}, {args.scenario}, request {omega:g} rad/s / {wob / 1e3:g} kN"
             f"{', advisor ' + args.advisor if args.advisor else ''}: severity {summary['severity']:.3f}")
    plot(out, time, cols, title)
    if advisor:
        # the chart the advisor steered by: the string as the rig runs it (its PI speed loop)
        from drillstring import DrillStringParams
        from rigsim.rig import rig_parameters

        rig_string = rig_parameters(args.controller, args.scenario, params, omega, wob, advisor=True,
                                    start=start)["drillstring"]
        plot_setpoint_path(out, DrillStringParams(rig_string), cols, omega, wob)
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
