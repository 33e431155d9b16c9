"""The files the commands and reports write beside their data: one module both use (the
command line, :mod:`drillstring_stability.cli`, and the reports,
:mod:`drillstring_stability.report`, import this, not each other)."""
from __future__ import annotations

import importlib
import sys
from pathlib import Path

__all__ = ["save_plot", "write_severity"]


def save_plot(out: Path, name: str, written: list, module: str, function: str, result) -> None:
    """``out/name`` from ``drillstring_stability.<module>.<function>(result)``, added to
    ``written``; without matplotlib a warning instead (the data files are written)."""
    try:
        from .plotting import save_figure

        plot = getattr(importlib.import_module(f".{module}", __package__), function)
        save_figure(plot(result), out / name)
        written.append(name)
    except ImportError as exc:
        print(f"warning: no {name} (matplotlib missing: {exc})", file=sys.stderr)


def write_severity(smap, out: Path, plot: bool = True) -> list[str]:
    """severity.csv, severity.json and (with matplotlib) severity.png in ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    smap.to_csv(out / "severity.csv")
    smap.to_json(out / "severity.json")
    written = ["severity.csv", "severity.json", "results.jsonl"]
    if plot:
        save_plot(out, "severity.png", written, "severity_plot", "plot_severity", smap)
    return written

