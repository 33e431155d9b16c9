"""The explorer's page (Dash components): the parameter form, the chart and its ranges,
the point panel with its job progress, the exports.  Ids are the ones the callbacks
(:mod:`.callbacks`) and the browser test use."""
from __future__ import annotations

from dash import dcc, html

from drillstring import DrillStringParams

from .form import FormRow, form_groups, text_of
from .session import MAX_GRID, ChartRequest

__all__ = ["page", "field_id", "OMEGA_SPAN", "WOB_SPAN_KN", "POLL_MS"]

OMEGA_SPAN = (1.0, 120.0)        # rad/s: the Omega range slider's extent
WOB_SPAN_KN = (1.0, 150.0)       # kN: the W0 range slider's extent
POLL_MS = 250                    # how often the page asks for a job's progress


def field_id(kind: str, path: str) -> dict:
    return {"type": kind, "path": path}


def _entry(row: FormRow, value):
    fid = field_id("field", row.path)
    if row.kind == "bool":
        return dcc.Checklist(id=fid, options=[{"label": " on", "value": "on"}],
                             value=["on"] if value else [], inline=True)
    if row.kind == "choice":
        return dcc.Dropdown(id=fid, options=list(row.choices), value=value, clearable=False,
                            className="choice")
    return dcc.Input(id=fid, type="text", value=text_of(value), debounce=True, className="number",
                     inputMode="decimal" if row.kind == "float" else "numeric")


def _row(row: FormRow, value) -> html.Div:
    parts = [html.Label(row.label, htmlFor=row.path, className="name"), _entry(row, value),
             html.Span(row.unit, className="unit"), html.Span(row.allowed, className="allowed")]
    if row.slider is not None:
        lo, hi, step = row.slider
        parts.append(dcc.Slider(id=field_id("slider", row.path), min=lo, max=hi, step=step,
                                value=min(max(float(value), lo), hi), marks=None, allow_direct_input=False,
                                tooltip={"placement": "bottom"}, updatemode="mouseup",
                                className="slider"))
    parts.append(html.Div(id=field_id("error", row.path), className="error"))
    parts.append(html.Div(f"{row.description}. Source: {row.provenance}", className="provenance"))
    return html.Div(parts, className="field", title=f"{row.path}: {row.description}")


def _form(params: DrillStringParams) -> html.Div:
    groups = []
    for name, description, is_open, rows in form_groups():
        groups.append(html.Details([html.Summary([html.B(name), f" - {description}"]),
                                    *[_row(r, params[r.path]) for r in rows]],
                                   open=is_open, className="group"))
    return html.Div([
        html.Div([dcc.Upload(html.Button("Load case (TOML)"), id="upload-case", accept=".toml"),
                  html.Button("Save case (TOML)", id="save-case"), dcc.Download(id="download-case")],
                 className="buttons"),
        html.Div(id="case-message", className="message"),
        html.Div(id="form-problems", className="problems"),
        *groups], className="form")


def _ranges(request: ChartRequest) -> html.Div:
    return html.Div([
        html.Label("Omega range (rad/s)"),
        dcc.RangeSlider(id="omega-range", min=OMEGA_SPAN[0], max=OMEGA_SPAN[1], step=0.5,
                        value=list(request.omega), marks=None, tooltip={"placement": "bottom"},
                        updatemode="mouseup"),
        html.Label("W0 range (kN)"),
        dcc.RangeSlider(id="wob-range", min=WOB_SPAN_KN[0], max=WOB_SPAN_KN[1], step=0.5,
                        value=[request.wob[0] / 1e3, request.wob[1] / 1e3], marks=None,
                        tooltip={"placement": "bottom"}, updatemode="mouseup"),
        html.Label(f"grid points per axis (2-{MAX_GRID})"),
        dcc.Input(id="grid", type="number", min=2, max=MAX_GRID, step=1, value=request.n, debounce=True),
    ], className="ranges")


def _exports() -> html.Div:
    buttons = [("export-png", "chart.png"), ("export-csv", "chart.csv"),
               ("export-boundary", "boundary.csv"), ("export-report", "report (default study)")]
    return html.Div([html.Span("Export: ")]
                    + [html.Button(label, id=i) for i, label in buttons]
                    + [dcc.Download(id=f"download-{i.split('-', 1)[1]}") for i, _ in buttons],
                    className="buttons")


def _placeholder(text: str) -> dict:
    return {"data": [], "layout": {"xaxis": {"visible": False}, "yaxis": {"visible": False},
                                   "annotations": [{"text": text, "showarrow": False, "font": {"size": 14}}]}}


def _point_panel() -> html.Div:
    return html.Div([
        html.H3("One point, deep"),
        html.P("Click the chart: the nonlinear model runs 60 s there (severity as "
               "`python -m drillstring_stability severity` computes it)."),
        dcc.RadioItems(id="disturbance", inline=True, value="rest",
                       options=[{"label": " bit at rest at t = 0", "value": "rest"},
                                {"label": " steady drilling, bit 1 % faster", "value": "small"}]),
        html.Div([html.Button("Compare the rig's controllers here", id="compare", disabled=True),
                  html.Button("Cancel", id="cancel", disabled=True)], className="buttons"),
        html.Div([html.Progress(id="job-progress", value="0", max="1"),
                  html.Span(id="job-message", className="message")], id="job", className="job"),
        html.Div(id="point-summary"),
        dcc.Graph(id="point-traces", figure=_placeholder("click a point of the chart"),
                  style={"height": "480px"}, config={"displaylogo": False}),
        html.Div(id="rig-summary"),
        dcc.Graph(id="rig-traces", figure=_placeholder("then compare the rig's controllers there"),
                  style={"height": "480px"}, config={"displaylogo": False}),
    ], className="point")


def page(params: DrillStringParams, request: ChartRequest) -> html.Div:
    return html.Div([
        html.H2("drillstring stability explorer"),
        html.Div([
            _form(params),
            html.Div([_ranges(request),
                      dcc.Loading(dcc.Graph(id="chart", style={"height": "620px"},
                                            config={"displaylogo": False}), delay_show=1000),
                      html.Div(id="chart-info", className="message"),
                      _exports()], className="chart"),
            _point_panel(),
        ], className="columns"),
        dcc.Store(id="params", data=params.to_dict()),
        dcc.Store(id="point", data=None),
        dcc.Store(id="shown-job", data=0),
        dcc.Interval(id="poll", interval=POLL_MS, disabled=True),
    ])
