"""Command line: ``python -m rigsim check X.ssp`` and ``python -m rigsim run X.ssp``.

``check`` validates the SSP and initializes every FMU with the FMPy master (no step):
every problem, each naming component and variable, or "ok". Exit status 2 on problems.
``run`` runs it (``--engine fmpy|ecos``) and writes a CSV.
"""
from __future__ import annotations

import argparse
import json
import os
import sys


def _parameters(items):
    out = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--set {item!r}: expected instance.variable=value")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def check(ssp, parameters=None, parameter_set=None, t_end=1.0) -> None:
    """Validate and initialize (no step); raises SystemStructureError."""
    from . import load_system, resolve_parameters, validate
    from .master import Master

    with load_system(ssp) as system:
        values = resolve_parameters(system, parameter_set, parameters)
        validate(system, values)
        master = Master(system, values, step=t_end)
        master.initialize(0.0, t_end)
        master.terminate()


def main(argv=None) -> int:
    from . import CoSimulationError, SystemStructureError, run_ssp

    ap = argparse.ArgumentParser(prog="python -m rigsim", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("check", help="validate and initialize an SSP")
    r = sub.add_parser("run", help="run an SSP and write a CSV")
    for p in (c, r):
        p.add_argument("ssp")
        p.add_argument("--set", action="append", metavar="INST.VAR=VALUE", help="parameter value")
        p.add_argument("--parameter-set")
    c.add_argument("--json", action="store_true", help="problems as a JSON list on stdout")
    r.add_argument("--t-end", type=float, required=True)
    r.add_argument("--step", type=float, required=True)
    r.add_argument("--coupling", default="jacobi")
    r.add_argument("--engine", default="fmpy", choices=("fmpy", "ecos"))
    r.add_argument("--out", default="result.csv")
    a = ap.parse_args(argv)
    try:
        if a.cmd == "check":
            check(a.ssp, _parameters(a.set), a.parameter_set)
            print(f"{a.ssp}: ok")
            return 0
        res = run_ssp(a.ssp, a.t_end, a.step, coupling=a.coupling, parameters=_parameters(a.set),
                      engine=a.engine, parameter_set=a.parameter_set, progress=True)
        res.to_csv(a.out)
        print(f"{a.out}: {len(res.time)} rows, {res.real_time_factor:.1f}x real time ({res.engine})")
        return 0
    except (SystemStructureError, CoSimulationError) as exc:
        if a.cmd == "check" and a.json:
            print("RIGSIM-PROBLEMS " + json.dumps(getattr(exc, "problems", [str(exc)])))
        print(exc, file=sys.stderr)
        return 2


if __name__ == "__main__":
    code = main()
    # leave without exit-time destructors: FMUs on pythonfmu 0.7's own library corrupt the
    # heap there (docs/fmu.md), which would turn a finished check into a crash
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
