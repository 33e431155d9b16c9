"""``python -m drillrig report [--params FILE]``: the controllers' reflection coefficient at w1
and closed-loop damping of the first torsional mode (:mod:`drillrig.report`)."""
from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m drillrig", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    rep = sub.add_parser("report", help="reflection and first-mode damping of each controller")
    rep.add_argument("--params", default=None, help="TOML of drill-string schema values")
    a = ap.parse_args(argv)
    from drillstring import DrillStringParams, ParameterError

    try:
        params = DrillStringParams.from_toml(a.params) if a.params else DrillStringParams()
    except (OSError, ParameterError, ValueError) as exc:
        ap.exit(2, f"{ap.prog}: error: --params {a.params}: {exc}\n")
    from .report import format_report

    print(format_report(params))
    return 0


if __name__ == "__main__":
    sys.exit(main())
