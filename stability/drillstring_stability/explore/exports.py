"""What the explorer exports, as bytes for a download: the case as TOML, the chart as PNG
(the ``chart`` command's plot), chart.csv and boundary.csv (the ``chart`` command's files),
and the report of ``report --study default`` for the current parameters (a zip)."""
from __future__ import annotations

import io
import sys
import tempfile
import threading
import zipfile
from pathlib import Path

from drillstring import DrillStringParams

from ..chart import StabilityChart

__all__ = ["case_toml", "chart_png", "chart_csv", "report_zip"]

_PLOT_LOCK = threading.Lock()   # pyplot keeps global state: one figure at a time


def case_toml(params: DrillStringParams) -> str:
    return params.to_toml()


def chart_png(chart: StabilityChart, previous: StabilityChart | None = None) -> bytes:
    """The chart as ``chart`` plots it (with the previous chart's boundaries when given)."""
    import matplotlib
    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")     # the server's threads draw off screen
    from ..plotting import plot_chart, plot_charts, save_figure

    with _PLOT_LOCK, tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "chart.png"
        if previous is None:
            ax = plot_chart(chart)
        else:
            ax = plot_charts([chart, previous], labels=["current", "previous"])
        save_figure(ax, path)
        return path.read_bytes()


def chart_csv(chart: StabilityChart) -> tuple[bytes, bytes]:
    """(chart.csv, boundary.csv) as the ``chart`` command writes them, byte for byte."""
    with tempfile.TemporaryDirectory() as tmp:
        chart_path, boundary_path = chart.to_csv(Path(tmp))
        return chart_path.read_bytes(), boundary_path.read_bytes()


def report_zip(values: dict) -> bytes:
    """``report --study default`` for the parameters ``values`` (report.md, report.html,
    its images and data), zipped.  Runs in the explorer's child process (:mod:`.child`)."""
    import matplotlib
    matplotlib.use("Agg")
    from ..report import build_report

    params = DrillStringParams(values)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "report"
        build_report("default", out, progress=True, params=params, log=None)
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
            for path in sorted(out.rglob("*")):
                if path.is_file():
                    zf.write(path, Path("report") / path.relative_to(out))
        return buf.getvalue()
