"""The explorer's callbacks: form -> parameters -> chart; a click -> the nonlinear run; the
controller comparison, the report and the other exports.  The work itself lives in the
modules without a web framework (:mod:`.form`, :mod:`.session`, :mod:`.point_run`,
:mod:`.rig_compare`, :mod:`.exports`, :mod:`.figures`)."""
from __future__ import annotations

import base64
import math

from dash import ALL, MATCH, Input, Output, State, ctx, dcc, html, no_update

from drillstring import DrillStringParams, ParameterError

from . import exports
from .figures import chart_figure, point_figure, rig_figure
from .form import load_case, read_form, slider_position, text_of
from .jobs import JobRunner
from .point_run import run_at
from .rig_compare import compare_controllers
from .session import ChartRequest, Explorer

__all__ = ["register"]


def register(app, explorer: Explorer, runner: JobRunner) -> None:
    _form_callbacks(app)
    _chart_callbacks(app, explorer)
    _job_callbacks(app, explorer, runner)
    _export_callbacks(app, explorer)


# --------------------------------------------------------------------------------------
# the form
# --------------------------------------------------------------------------------------
def _form_callbacks(app) -> None:
    @app.callback(Output({"type": "field", "path": MATCH}, "value"),
                  Output({"type": "slider", "path": MATCH}, "value"),
                  Input({"type": "field", "path": MATCH}, "value"),
                  Input({"type": "slider", "path": MATCH}, "value"),
                  prevent_initial_call=True)
    def sync_slider(text, slider):
        if ctx.triggered_id["type"] == "slider":
            return text_of(float(slider)), no_update
        position = slider_position(ctx.triggered_id["path"], text)
        return no_update, no_update if position is None else position

    @app.callback(Output({"type": "error", "path": ALL}, "children"),
                  Output({"type": "field", "path": ALL}, "className"),
                  Output("params", "data"), Output("form-problems", "children"),
                  Input({"type": "field", "path": ALL}, "value"),
                  State({"type": "field", "path": ALL}, "className"))
    def read(values, classes):
        paths = [i["id"]["path"] for i in ctx.inputs_list[0]]
        result = read_form(dict(zip(paths, values)))
        errors = [result.field_errors.get(p, "") for p in paths]
        marked = [_mark(c, p in result.field_errors) for c, p in zip(classes, paths)]
        if result.params is None:
            return errors, marked, no_update, [html.Div(p) for p in result.problems] + [
                html.Div("the chart shows the last allowed parameters")]
        return errors, marked, result.params.to_dict(), ""

    @app.callback(Output({"type": "field", "path": ALL}, "value", allow_duplicate=True),
                  Output("case-message", "children"),
                  Input("upload-case", "contents"), State("upload-case", "filename"),
                  prevent_initial_call=True)
    def upload(contents, filename):
        paths = [o["id"]["path"] for o in ctx.outputs_list[0]]
        text = base64.b64decode(contents.split(",", 1)[1]).decode("utf-8", errors="replace")
        try:
            params = load_case(filename, text)
        except ParameterError as exc:
            return [no_update] * len(paths), [html.Div(f"{filename}: not loaded")] + [
                html.Div(p) for p in exc.problems]
        return [_form_value(params[p]) for p in paths], f"loaded {filename}"


def _mark(classes, bad: bool) -> str:
    kept = [c for c in (classes or "").split() if c != "invalid"]
    return " ".join(kept + (["invalid"] if bad else []))


def _form_value(value):
    if isinstance(value, bool):
        return ["on"] if value else []
    return text_of(value)


# --------------------------------------------------------------------------------------
# the chart
# --------------------------------------------------------------------------------------
def chart_request(omega_range, wob_range_kn, grid) -> ChartRequest:
    n = int(grid) if isinstance(grid, (int, float)) and math.isfinite(grid) and float(grid).is_integer() else grid
    return ChartRequest(omega=(float(omega_range[0]), float(omega_range[1])),
                        wob=(float(wob_range_kn[0]) * 1e3, float(wob_range_kn[1]) * 1e3), n=n)


def _chart_callbacks(app, explorer: Explorer) -> None:
    @app.callback(Output("chart", "figure"), Output("chart-info", "children"),
                  Input("params", "data"), Input("omega-range", "value"), Input("wob-range", "value"),
                  Input("grid", "value"), Input("point", "data"))
    def chart(values, omega_range, wob_range, grid, point):
        request = chart_request(omega_range, wob_range, grid)
        problems = request.problems()
        if problems:
            return no_update, " ".join(problems)
        ch = explorer.chart(DrillStringParams(values), request)
        marker = None if not point else (point["omega"], point["wob"])
        return chart_figure(ch, explorer.previous, marker), _chart_info(ch)


def _chart_info(chart) -> str:
    ub = chart.upper_boundary
    w0 = chart.upper_boundary_at(20.0)
    parts = [f"computed in {chart.elapsed:.2f} s"]
    if math.isfinite(w0):
        parts.append(f"W0 boundary at 20 rad/s: {w0 / 1e3:.4g} kN")
    if any(math.isfinite(x) for x in ub):
        parts.append(f"highest W0 boundary {max(x for x in ub if math.isfinite(x)) / 1e3:.4g} kN")
    return "; ".join(parts)


# --------------------------------------------------------------------------------------
# jobs: the point run, the rig comparison, the report
# --------------------------------------------------------------------------------------
def _job_callbacks(app, explorer: Explorer, runner: JobRunner) -> None:
    @app.callback(Output("point", "data"), Output("poll", "disabled", allow_duplicate=True),
                  Input("chart", "clickData"), State("params", "data"), State("disturbance", "value"),
                  prevent_initial_call=True)
    def click(data, values, disturbance):
        p = (data or {}).get("points") or []
        if not p or p[0].get("x") is None or p[0].get("y") is None:
            return no_update, no_update
        omega, wob = float(p[0]["x"]), float(p[0]["y"]) * 1e3
        runner.start("point", run_at, DrillStringParams(values), omega, wob, disturbance,
                     info={"omega": omega, "wob": wob})
        return {"omega": omega, "wob": wob}, False

    @app.callback(Output("poll", "disabled", allow_duplicate=True),
                  Input("compare", "n_clicks"), State("point", "data"), State("params", "data"),
                  prevent_initial_call=True)
    def compare(_, point, values):
        runner.start("rig", compare_controllers, DrillStringParams(values), point["omega"], point["wob"],
                     info=dict(point))
        return False

    @app.callback(Output("poll", "disabled", allow_duplicate=True),
                  Input("export-report", "n_clicks"), State("params", "data"), prevent_initial_call=True)
    def report(_, values):
        from .child import run_in_child

        runner.start("report", lambda progress: run_in_child(progress, exports.report_zip, values,
                                                             label="report"))
        return False

    @app.callback(Output("job-message", "children", allow_duplicate=True), Input("cancel", "n_clicks"),
                  prevent_initial_call=True)
    def cancel(_):
        runner.cancel()
        return "cancelling"

    @app.callback(Output("job-progress", "value"), Output("job-message", "children"),
                  Output("cancel", "disabled"), Output("compare", "disabled"),
                  Output("poll", "disabled"), Output("shown-job", "data"),
                  Output("point-summary", "children"), Output("point-traces", "figure"),
                  Output("rig-summary", "children"), Output("rig-traces", "figure"),
                  Output("download-report", "data"),
                  Input("poll", "n_intervals"), State("shown-job", "data"), State("point", "data"))
    def poll(_, shown, point):
        snap = runner.snapshot()
        idle = not point
        if snap is None:
            return "0", "", True, idle, True, shown, *([no_update] * 5)
        running = snap["state"] == "running"
        status = (no_update if running or snap["id"] == shown else snap["id"])
        results = [no_update] * 5
        if snap["state"] == "done" and snap["id"] != shown:
            results = _render(snap["kind"], runner.result_of(snap["id"]))
        return (str(snap["fraction"]), _job_text(snap), not running, idle or running,
                not running, status, *results)


def _job_text(snap: dict) -> str:
    what = {"point": "nonlinear run", "rig": "controller comparison", "report": "report"}[snap["kind"]]
    if snap["state"] == "running":
        return f"{what}: {snap['message']} ({snap['elapsed']:.1f} s)"
    if snap["state"] == "failed":
        return f"{what} failed: {snap['error']}"
    return f"{what} {snap['state']} ({snap['elapsed']:.1f} s)"


def _render(kind: str, result) -> list:
    """(point summary, point traces, rig summary, rig traces, report download)."""
    if kind == "point":
        return [_point_summary(result), point_figure(result), no_update, no_update, no_update]
    if kind == "rig":
        return [no_update, no_update, _rig_summary(result), rig_figure(result), no_update]
    return [no_update] * 4 + [dcc.send_bytes(result, "report_default.zip")]


def _value(id_: str, value: float, text: str) -> html.Span:
    return html.Span(text, id=id_, **{"data-value": repr(float(value))})


def _point_summary(run: dict) -> html.Div:
    s, gr = run["summary"], run["growth_rate"]
    stable = gr < 0
    rows = [("Omega", _value("point-omega", run["omega"], f"{run['omega']:.6g} rad/s")),
            ("W0", _value("point-wob", run["wob"], f"{run['wob']:.6g} N")),
            ("severity", _value("point-severity", s["severity"], f"{s['severity']:.6g}")),
            ("stick-slip", "yes" if run["stick_slip"] else "no"),
            ("stick fraction", f"{s['stick_fraction']:.3g}"),
            ("mean bit speed", f"{s['mean_bit_speed']:.4g} rad/s"),
            ("mean ROP", f"{s['mean_rop'] * 3600:.4g} m/h"),
            ("peak surface torque", f"{s['peak_surface_torque'] / 1e3:.4g} kN.m"),
            ("linear growth rate", _value("point-growth", gr, f"{gr:.4g} 1/s "
                                          f"({'stable' if stable else 'unstable'})")),
            ("bistable", "yes" if stable and run["stick_slip"] else "no")]
    return html.Table([html.Tr([html.Th(k), html.Td(v)]) for k, v in rows], className="summary")


def _rig_summary(comparison: dict) -> html.Table:
    head = html.Tr([html.Th(h) for h in ("controller", "severity", "stick fraction", "mean ROP (m/h)",
                                         "peak surface torque (kN.m)")])
    rows = []
    for c, r in comparison["controllers"].items():
        s = r["summary"]
        rows.append(html.Tr([html.Td(c), html.Td(_value(f"rig-severity-{c}", s["severity"], f"{s['severity']:.4g}")),
                             html.Td(f"{s['stick_fraction']:.3g}"), html.Td(f"{s['mean_rop_m_per_h']:.4g}"),
                             html.Td(f"{s['peak_surface_torque'] / 1e3:.4g}")]))
    return html.Table([head, *rows], className="summary")


# --------------------------------------------------------------------------------------
# exports
# --------------------------------------------------------------------------------------
def _export_callbacks(app, explorer: Explorer) -> None:
    @app.callback(Output("download-case", "data"), Input("save-case", "n_clicks"),
                  State("params", "data"), prevent_initial_call=True)
    def save_case(_, values):
        return dcc.send_string(exports.case_toml(DrillStringParams(values)), "case.toml")

    @app.callback(Output("download-png", "data"), Input("export-png", "n_clicks"), prevent_initial_call=True)
    def png(_):
        return dcc.send_bytes(exports.chart_png(explorer.current, explorer.previous), "chart.png")

    @app.callback(Output("download-csv", "data"), Input("export-csv", "n_clicks"), prevent_initial_call=True)
    def csv(_):
        return dcc.send_bytes(exports.chart_csv(explorer.current)[0], "chart.csv")

    @app.callback(Output("download-boundary", "data"), Input("export-boundary", "n_clicks"),
                  prevent_initial_call=True)
    def boundary(_):
        return dcc.send_bytes(exports.chart_csv(explorer.current)[1], "boundary.csv")
