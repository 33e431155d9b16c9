"""The explorer's figures as plotly figure dictionaries (no plotting library is imported:
the browser's plotly.js draws them).  Omega in rad/s across, W0 in kN up, as in
:mod:`drillstring_stability.plotting`.  Traces are named, so the app's test reads them
back from the page."""
from __future__ import annotations

import math

import numpy as np

from ..chart import StabilityChart

__all__ = ["chart_figure", "point_figure", "rig_figure", "TRACE_NAMES"]

TRACE_NAMES = {"field": "growth rate", "upper": "W0 boundary", "low": "low-speed boundary",
               "prev_upper": "previous W0 boundary", "prev_low": "previous low-speed boundary",
               "point": "selected point"}


def _list(a) -> list:
    """Numbers for JSON: NaN becomes null (a gap in a line)."""
    return [None if not math.isfinite(x) else x for x in np.asarray(a, float).ravel().tolist()]


def _rows(a) -> list:
    return [_list(r) for r in np.asarray(a, float)]


#: growth rates are drawn on a signed log scale: sign(g) log10(1 + |g| / G0)
G0 = 1e-4   # 1/s


def _signed_log(g: np.ndarray) -> np.ndarray:
    return np.sign(g) * np.log10(1.0 + np.abs(g) / G0)


def _colorbar() -> dict:
    ticks = [-1.0, -1e-1, -1e-2, -1e-3, 0.0, 1e-3, 1e-2, 1e-1, 1.0]
    return {"title": {"text": "growth rate (1/s)<br>blue: stable"},
            "tickvals": _list(_signed_log(np.array(ticks))), "ticktext": [f"{t:g}" for t in ticks]}


def _field(chart: StabilityChart) -> dict:
    g = chart.growth_rate
    z = _signed_log(g)
    finite = z[np.isfinite(z)]
    lim = float(np.max(np.abs(finite))) if finite.size else 1.0
    hover = np.where(chart.ok, np.vectorize(lambda x: f"{x:.4g} 1/s")(np.nan_to_num(g)), chart.status)
    return {"type": "heatmap", "name": TRACE_NAMES["field"], "x": _list(chart.omega),
            "y": _list(chart.wob / 1e3), "z": _rows(z), "zmid": 0.0, "zmin": -lim, "zmax": lim,
            "colorscale": "RdBu", "reversescale": False, "customdata": hover.tolist(),
            "colorbar": _colorbar(),
            "hovertemplate": "Omega %{x:.4g} rad/s<br>W0 %{y:.4g} kN<br>growth rate %{customdata}"
                             "<extra></extra>"}


def _boundaries(chart: StabilityChart, previous: bool) -> list[dict]:
    style = ({"color": "rgba(60,60,60,0.45)", "width": 2, "dash": "dot"} if previous
             else {"color": "black", "width": 3})
    prefix = "prev_" if previous else ""
    upper = {"type": "scatter", "mode": "lines", "name": TRACE_NAMES[prefix + "upper"],
             "x": _list(chart.omega), "y": _list(chart.upper_boundary / 1e3), "line": style,
             "hovertemplate": "W0 boundary %{y:.5g} kN at %{x:.4g} rad/s<extra></extra>"}
    low = {"type": "scatter", "mode": "lines", "name": TRACE_NAMES[prefix + "low"],
           "x": _list(chart.low_speed_boundary), "y": _list(chart.wob / 1e3),
           "line": {**style, "dash": "dot" if previous else "dash"},
           "hovertemplate": "low-speed boundary %{x:.5g} rad/s at %{y:.4g} kN<extra></extra>"}
    return [upper, low]


def chart_figure(chart: StabilityChart, previous: StabilityChart | None = None,
                 point: tuple[float, float] | None = None) -> dict:
    """The growth-rate field (blue: stable, red: unstable), the refined W0 and low-speed
    boundaries, the previous chart's boundaries faded, the selected point."""
    data = [_field(chart), *_boundaries(chart, previous=False)]
    if previous is not None:
        data += _boundaries(previous, previous=True)
    if point is not None:
        data.append({"type": "scatter", "mode": "markers", "name": TRACE_NAMES["point"],
                     "x": [point[0]], "y": [point[1] / 1e3],
                     "marker": {"symbol": "x", "size": 12, "color": "gold", "line": {"width": 2}}})
    counts = chart.counts()
    title = (f"{counts['stable']} stable of {counts['points']} points; "
             f"{len(chart.omega)} x {len(chart.wob)} grid, computed in {chart.elapsed:.2f} s")
    return {"data": data, "layout": {
        "title": {"text": title, "font": {"size": 13}, "x": 0.02, "xanchor": "left"},
        "xaxis": {"title": {"text": "nominal rotary speed Omega (rad/s)"}, "range": _span(chart.omega)},
        "yaxis": {"title": {"text": "nominal weight on bit W0 (kN)"}, "range": _span(chart.wob / 1e3)},
        "legend": {"orientation": "h", "y": -0.18}, "margin": {"l": 60, "r": 20, "t": 50, "b": 40},
        "uirevision": "chart", "clickmode": "event"}}


def _span(a) -> list[float]:
    a = np.asarray(a, float)
    half = 0.5 * (a[1] - a[0]) if a.size > 1 else 0.5
    return [float(a[0] - half), float(a[-1] + half)]


def _subplots(rows: list[tuple[str, list[dict]]], title: str) -> dict:
    """Stacked panels sharing the time axis: ``rows`` of (y label, traces)."""
    n = len(rows)
    gap = 0.06
    height = (1.0 - gap * (n - 1)) / n
    data, layout = [], {"title": {"text": title, "font": {"size": 13}, "x": 0.02, "xanchor": "left"},
                        "showlegend": True, "legend": {"orientation": "h", "y": -0.14},
                        "margin": {"l": 60, "r": 20, "t": 50, "b": 50}}
    for k, (label, traces) in enumerate(rows):
        axis = "" if k == 0 else str(k + 1)
        top = 1.0 - k * (height + gap)
        layout[f"yaxis{axis}"] = {"title": {"text": label}, "domain": [top - height, top]}
        layout[f"xaxis{axis}"] = {"anchor": f"y{axis}", "matches": "x" if k else None,
                                  "showticklabels": k == n - 1,
                                  "title": {"text": "time (s)"} if k == n - 1 else None}
        data += [{**t, "xaxis": f"x{axis}", "yaxis": f"y{axis}"} for t in traces]
    return {"data": data, "layout": layout}


def _line(name, x, y, scale=1.0, **style) -> dict:
    return {"type": "scattergl", "mode": "lines", "name": name, "x": x,
            "y": (np.asarray(y, float) * scale).tolist(), "line": {"width": 1, **style}}


def point_figure(run: dict) -> dict:
    """Bit speed, WOB and torques of the nonlinear run at one point."""
    t, tr = run["time"], run["traces"]
    s = run["summary"]
    title = (f"{run['omega']:.4g} rad/s, {run['wob'] / 1e3:.4g} kN: severity {s['severity']:.4g}"
             f"{' (stick-slip)' if run['stick_slip'] else ''}")
    return _subplots([
        ("bit speed (rad/s)", [_line("bit speed", t, tr["bit_speed"])]),
        ("WOB (kN)", [_line("WOB", t, tr["wob"], 1e-3)]),
        ("torque (kN.m)", [_line("torque on bit", t, tr["tob"], 1e-3),
                           _line("surface torque", t, tr["surface_torque"], 1e-3)]),
    ], title)


def rig_figure(comparison: dict) -> dict:
    """Bit speed, surface torque and WOB of each controller's rig run."""
    rows = {"bit_speed": ("bit speed (rad/s)", 1.0), "surface_torque": ("surface torque (kN.m)", 1e-3),
            "wob": ("WOB (kN)", 1e-3)}
    panels = []
    for key, (label, scale) in rows.items():
        panels.append((label, [
            {**_line(c, r["time"], r["traces"][key], scale), "legendgroup": c, "showlegend": key == "bit_speed"}
            for c, r in comparison["controllers"].items()]))
    return _subplots(panels, f"the rig at {comparison['omega']:.4g} rad/s, {comparison['wob'] / 1e3:.4g} kN "
                             f"(drill scenario, bit at rest at t = 0)")
