"""Plots of stability charts (matplotlib is imported inside the functions only).

Axes: nominal rotary speed Omega (rad/s) horizontally, nominal weight on bit W0 (kN)
vertically.  Without a display the Agg backend is selected before pyplot is imported.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

__all__ = ["plot_chart", "plot_charts", "plot_growth_rate", "save_figure"]

_STATUS_MARKERS = {"no cutting": ("x", "0.35"), "not finite": ("s", "red")}


def _pyplot():
    """pyplot, with the Agg backend when there is no display (and pyplot is not loaded yet)."""
    import matplotlib
    if "matplotlib.pyplot" not in sys.modules:
        headless = (sys.platform.startswith("linux") and not os.environ.get("DISPLAY")
                    and not os.environ.get("WAYLAND_DISPLAY"))
        if headless and not os.environ.get("MPLBACKEND"):
            matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _axes(ax, figsize=(7.0, 5.0)):
    if ax is not None:
        return ax
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=figsize, layout="constrained")
    return ax


def _label_axes(ax, title=None):
    ax.set_xlabel(r"nominal rotary speed $\Omega$ (rad/s)")
    ax.set_ylabel(r"nominal weight on bit $W_0$ (kN)")
    if title:
        ax.set_title(title)


def _boundary_lines(ax, chart, color, label=None, lw=1.8):
    """Upper boundary (solid) and low-speed boundary (dashed); returns the line handles."""
    handles = []
    ub = chart.upper_boundary
    if np.isfinite(ub).any():
        (h,) = ax.plot(chart.omega, ub / 1e3, "-", color=color, lw=lw, label=label)
        handles.append(h)
        label = None
    lb = chart.low_speed_boundary
    if np.isfinite(lb).any():
        (h,) = ax.plot(lb, chart.wob / 1e3, "--", color=color, lw=lw, label=label)
        handles.append(h)
    return handles


def _singular_points(ax, chart, legend=True):
    for status, (marker, color) in _STATUS_MARKERS.items():
        m = chart.status == status
        if m.any():
            W, O = np.meshgrid(chart.wob, chart.omega, indexing="ij")
            ax.plot(O[m], W[m] / 1e3, marker, ms=3, color=color, ls="none",
                    label=f"{status} ({int(m.sum())} points)" if legend else None)
    other = ~np.isin(chart.status, ["ok", *_STATUS_MARKERS])
    if other.any():
        W, O = np.meshgrid(chart.wob, chart.omega, indexing="ij")
        ax.plot(O[other], W[other] / 1e3, "d", ms=3, color="magenta", ls="none",
                label=f"other status ({int(other.sum())} points)" if legend else None)


def _shade_stable(ax, chart, color="tab:green", alpha=0.25, dots=True):
    g = chart.growth_rate
    if not np.isfinite(g).any() or not chart.stable.any():
        return
    if len(chart.omega) >= 2 and len(chart.wob) >= 2:
        gg = np.where(np.isfinite(g), g, np.nanmax(np.abs(g)))   # not-ok points: not stable
        ax.contourf(chart.omega, chart.wob / 1e3, gg, levels=[-np.inf, 0.0], colors=[color],
                    alpha=alpha)
    if dots:
        st = chart.stable
        W, O = np.meshgrid(chart.wob, chart.omega, indexing="ij")
        ax.plot(O[st], W[st] / 1e3, ".", ms=2, color=color, alpha=0.8, ls="none")


def plot_chart(chart, ax=None, title=None, show_points=True, color="tab:blue"):
    """One chart: stable region shaded, refined boundaries, singular points marked.

    Returns the matplotlib Axes (``ax.figure`` is the figure).
    """
    ax = _axes(ax)
    from matplotlib.patches import Patch
    _shade_stable(ax, chart)
    _boundary_lines(ax, chart, color)
    if show_points:
        _singular_points(ax, chart)
    handles, labels = ax.get_legend_handles_labels()
    from matplotlib.lines import Line2D
    extra = [Patch(color="tab:green", alpha=0.35, label="stable (grid)")]
    if np.isfinite(chart.upper_boundary).any():
        extra.append(Line2D([], [], color=color, ls="-", label="upper W0 boundary (refined)"))
    if np.isfinite(chart.low_speed_boundary).any():
        extra.append(Line2D([], [], color=color, ls="--", label="low-speed boundary (refined)"))
    ax.legend(handles=extra + handles, fontsize=8, loc="upper right")
    ax.set_xlim(chart.omega[0], chart.omega[-1])
    ax.set_ylim(min(0.0, chart.wob[0] / 1e3), chart.wob[-1] / 1e3)
    p = chart.params
    from .chart import mode_counts
    _label_axes(ax, title or f"{chart.name} ({mode_counts(p)}, p = {chart.p})\n"
                             + ("top: imposed surface speed, constant hook load"
                                if p.stability.top_boundary == "speed" else
                                f"top: top drive under its PI speed loop (kp {p.stability.speed_kp:.3g}, "
                                f"ki {p.stability.speed_ki:.3g}), constant hook load"))
    ax.grid(alpha=0.3)
    return ax


def plot_charts(charts: Sequence, ax=None, labels: Sequence[str] | None = None, title=None,
                shade: bool = True, colors=None, widths: Sequence[float] | None = None):
    """Overlay several charts' boundaries (a parametric study) with a legend.

    Each chart's upper W0 boundary is drawn solid and its low-speed boundary dashed in the
    chart's colour; with ``shade`` the stable regions are lightly filled.
    """
    ax = _axes(ax)
    plt = _pyplot()
    charts = list(charts)
    labels = list(labels) if labels is not None else [c.name for c in charts]
    if colors is None:
        cmap = plt.get_cmap("tab10")
        colors = [cmap(i % 10) for i in range(len(charts))]
    from matplotlib.lines import Line2D
    widths = list(widths) if widths is not None else [1.8] * len(charts)
    handles = []
    for c, lab, col, lw in zip(charts, labels, colors, widths):
        if shade:
            _shade_stable(ax, c, color=col, alpha=0.08, dots=False)
        h = _boundary_lines(ax, c, col, lw=lw)
        if not h:
            lab = f"{lab} (no boundary in the grid)"
        handles.append(Line2D([], [], color=col, lw=lw, label=lab))
    handles += [Line2D([], [], color="k", ls="-", label="upper W0 boundary"),
                Line2D([], [], color="k", ls="--", label="low-speed boundary")]
    ax.legend(handles=handles, fontsize=8, loc="upper right")
    om_lo = min(c.omega[0] for c in charts)
    om_hi = max(c.omega[-1] for c in charts)
    w_hi = max(c.wob[-1] for c in charts)
    ax.set_xlim(om_lo, om_hi)
    ax.set_ylim(0.0, w_hi / 1e3)
    _label_axes(ax, title)
    ax.grid(alpha=0.3)
    return ax


def plot_growth_rate(chart, ax=None, title=None):
    """Growth rate (real part of the dominant root, 1/s) as a symmetric-log colour map."""
    ax = _axes(ax)
    from matplotlib.colors import SymLogNorm
    g = np.ma.masked_invalid(chart.growth_rate)
    if g.count() == 0:
        ax.text(0.5, 0.5, "no finite growth rate", transform=ax.transAxes, ha="center")
    else:
        vmax = float(np.nanmax(np.abs(chart.growth_rate)))
        norm = SymLogNorm(linthresh=max(1e-6, 1e-4 * vmax), vmin=-vmax, vmax=vmax)
        mesh = ax.pcolormesh(chart.omega, chart.wob / 1e3, g, cmap="RdBu_r", norm=norm,
                             shading="nearest")
        ax.figure.colorbar(mesh, ax=ax, label="growth rate (1/s); < 0 stable")
    _boundary_lines(ax, chart, "k")
    _singular_points(ax, chart, legend=False)
    _label_axes(ax, title or f"{chart.name}: growth rate of the dominant root")
    return ax


def save_figure(ax, path, dpi=120, close=True) -> Path:
    """Save the figure of ``ax`` to ``path`` (PNG) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = ax.figure
    fig.savefig(path, dpi=dpi)
    if close:
        _pyplot().close(fig)
    return path
