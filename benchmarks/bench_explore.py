"""Benchmark of the explorer's live chart: a 60 x 60 chart recomputed on a change.

Runs in one process, each best of ``--repeat`` runs, every run with a new k_f (so nothing
is cached):

1. the baseline: the reference analysis (``analysis.analyze_points``, eigenvalues of the
   compressed map) on the 60 x 60 grid, without boundaries;
2. ``compute_chart`` on that grid, as the ``chart`` command computes it (fast path and the
   refined W0 and low-speed boundaries);
3. the explorer's update: ``Explorer.chart`` plus the plotly figure of the page and its
   JSON (what the server sends);
4. the whole callback through the app: a POST to Dash's update endpoint (Flask's test
   client: the request, the callback, the response), the form's parameters changed;

and the ratios.  No timing is asserted (the issue asks under 1 s on this machine: the
line says whether it is); the exit status is 1 only if the app's boundary differs from
``compute_chart``'s.

Usage: ``python benchmarks/bench_explore.py [--n 60] [--repeat 5]``
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from drillstring import DrillStringParams
from drillstring_stability import compute_chart
from drillstring_stability.analysis import analyze_points
from drillstring_stability.explore.figures import chart_figure
from drillstring_stability.explore.session import ChartRequest, Explorer


def best(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for k in range(repeat):
        t0 = time.perf_counter()
        out = fn(k)
        times.append(time.perf_counter() - t0)
    return min(times), out


def k_f(k: int) -> DrillStringParams:
    return DrillStringParams(**{"mud.k_f": 1.5 + 0.01 * k})


def callback_payload(app, values: dict) -> dict:
    """The request the page sends when the parameters change (the chart callback)."""
    req = app.explorer.request
    outputs = [{"id": "chart", "property": "figure"}, {"id": "chart-info", "property": "children"}]
    inputs = [{"id": "params", "property": "data", "value": values},
              {"id": "omega-range", "property": "value", "value": list(req.omega)},
              {"id": "wob-range", "property": "value", "value": [req.wob[0] / 1e3, req.wob[1] / 1e3]},
              {"id": "grid", "property": "value", "value": req.n},
              {"id": "point", "property": "data", "value": None}]
    return {"output": "..chart.figure...chart-info.children..", "outputs": outputs, "inputs": inputs,
            "changedPropIds": ["params.data"], "state": []}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=60, help="grid points per axis (default 60)")
    ap.add_argument("--repeat", type=int, default=5, help="runs per measurement, best is reported")
    args = ap.parse_args(argv)
    request = ChartRequest(n=args.n)
    omega, wob = request.grids()
    O, W = np.meshgrid(omega, wob)
    compute_chart(DrillStringParams(), omega[:4], wob[:4])            # JIT load (cached on disk)
    analyze_points(DrillStringParams(), O.ravel()[:4], W.ravel()[:4])

    t_ref, _ = best(lambda k: analyze_points(k_f(k), O.ravel(), W.ravel()), args.repeat)
    t_chart, ref = best(lambda k: compute_chart(k_f(k), omega, wob), args.repeat)

    explorer = Explorer(DrillStringParams(), request)

    def update(k):
        chart = explorer.chart(k_f(k + 100), request)
        return chart, json.dumps(chart_figure(chart, explorer.previous))

    t_update, (chart, text) = best(update, args.repeat)

    from drillstring_stability.explore.app import create_app
    app = create_app(DrillStringParams(), request)
    client = app.server.test_client()

    def post(k):
        r = client.post("/_dash-update-component", json=callback_payload(app, k_f(k + 200).to_dict()))
        assert r.status_code == 200, r.status_code
        return r.get_data()

    t_http, body = best(post, args.repeat)
    page = json.loads(body)["response"]["chart"]["figure"]
    shown = {t["name"]: t for t in page["data"]}["W0 boundary"]["y"]
    app_chart = app.explorer.current
    same = np.allclose(np.array([np.nan if v is None else v for v in shown], float) * 1e3,
                       app_chart.upper_boundary, rtol=1e-13, equal_nan=True)
    same &= bool(np.array_equal(compute_chart(app_chart.params, omega, wob).upper_boundary,
                                app_chart.upper_boundary, equal_nan=True))

    k = args.n * args.n
    print(f"explorer chart {args.n} x {args.n} = {k} points, p = {request.p}, defaults with k_f changed per run; "
          f"best of {args.repeat}")
    print(f"1. baseline, reference analyze_points (no boundaries): {t_ref:.3f} s")
    print(f"2. compute_chart (the `chart` command, boundaries refined): {t_chart:.3f} s")
    print(f"3. explorer update (chart + figure + JSON, {len(text) / 1e3:.0f} kB): {t_update:.3f} s")
    print(f"4. the app's callback over HTTP (Flask test client): {t_http:.3f} s")
    print(f"ratios: baseline / explorer update = {t_ref / t_update:.1f} x, explorer update / compute_chart = "
          f"{t_update / t_chart:.2f}, HTTP callback / compute_chart = {t_http / t_chart:.2f}")
    print(f"a {args.n} x {args.n} chart on a change in under 1 s: {'yes' if t_http < 1.0 else 'no'} "
          f"({t_http:.3f} s through the app)")
    print(f"the app's W0 boundary is compute_chart's: {'OK' if same else 'FAILED'}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
