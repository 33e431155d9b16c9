"""Stability margin while drilling: the linear growth rate at the current operating point.

:class:`MarginMonitor` is what ``drillstring.fmu`` runs behind its outputs ``growth_rate``
and ``linearly_stable``.  It keeps the time-weighted means of the surface speed and the
weight on bit over the last ``stability.window`` seconds (trapezoidal running integrals of the samples it
is given at communication points) and, every ``stability.update_interval`` seconds,
evaluates the dominant root of the linearisation at that mean point exactly as the
chart does (:func:`drillstring_stability.analyze_point`, top boundary
``stability.top_boundary``).  A mean point without steady cutting (the bit off bottom,
the string not turning) has no root: the last margin is held and
:attr:`MarginMonitor.unavailable` says why.  Plain Python around one chart evaluation; no
dependency of ``drillstring`` on this package.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from drillstring import DrillStringParams
from drillstring.model import bit_rock_constants

from .analysis import DEFAULT_P, analyze_point

__all__ = ["Margin", "MarginMonitor", "margin_at"]


@dataclass(frozen=True)
class Margin:
    """The margin of one operating point: ``growth_rate`` (1/s, real part of the dominant
    root), ``stable`` (growth rate < 0), the point (``omega`` rad/s, ``wob`` N) and
    ``status`` ("ok", or why no root was computed: "no cutting", ...)."""

    omega: float
    wob: float
    growth_rate: float
    stable: bool
    status: str


def margin_at(params: DrillStringParams, omega: float, wob: float, p: int = DEFAULT_P) -> Margin:
    """The chart's growth rate at (omega, wob); points without steady cutting give NaN."""
    if not (omega > 0.0 and wob > bit_rock_constants(params).friction_force):   # sigma a l, Eq. 18
        return Margin(omega, wob, math.nan, False, "no cutting (mean speed <= 0 or mean WOB <= sigma a l)")
    point = analyze_point(params.replace(**{"operating.omega": float(omega), "operating.wob": float(wob)}), p)
    return Margin(omega, wob, point.growth_rate, point.status == "ok" and point.growth_rate < 0.0,
                  point.status)


class MarginMonitor:
    """Running means of surface speed and WOB, and the margin refreshed on a schedule.

    Parameters
    ----------
    params : DrillStringParams
        The string, bit and mud; ``stability.window`` and ``stability.update_interval``.
    t0 : float
        Start time (s); the first refresh is due at ``t0 + update_interval``.
    """

    def __init__(self, params: DrillStringParams, t0: float = 0.0, p: int = DEFAULT_P, state: dict | None = None):
        self.params = params
        self.window = params.stability.window
        self.interval = params.stability.update_interval
        self.p = p
        # (t, speed, wob, integral of speed, integral of wob): the integrals (trapezoid) from
        # the first sample on, so that a window mean costs the same whatever it holds
        self._samples: deque = deque()
        self._next = t0 + self.interval
        self.refreshes = 0
        self.unavailable = ""              # why the last refresh had no root ("": it had one)
        if state is not None:              # a saved monitor: its margin, not a new evaluation
            self.set_state(state)
        else:
            self.margin = margin_at(params, params.operating.omega, params.operating.wob, p)

    def add(self, t: float, surface_speed: float, wob: float) -> bool:
        """Record the sample at time ``t``; refresh the margin when due. Returns True if refreshed."""
        if self.interval <= 0.0:
            return False          # off: the initial margin stays, no window to keep
        t = float(t)
        self._append(t, float(surface_speed), float(wob))
        samples = self._samples
        while len(samples) > 2 and samples[1][0] <= t - self.window:
            samples.popleft()
        if self.interval <= 0.0 or t < self._next - 1e-12:
            return False
        while self._next <= t + 1e-12:
            self._next += self.interval
        omega, wob = self.means()
        margin = margin_at(self.params, omega, wob, self.p)
        # a mean point without steady cutting (off bottom, not turning) has no root: the last
        # margin is held (finite outputs for the FMU), and why is kept in ``unavailable``
        self.unavailable = "" if math.isfinite(margin.growth_rate) else margin.status
        if not self.unavailable:
            self.margin = margin
        self.refreshes += 1
        return True

    def _append(self, t: float, speed: float, force: float) -> None:
        samples = self._samples
        if samples:
            ta, wa, fa, area_w, area_f = samples[-1]
            samples.append((t, speed, force, area_w + 0.5 * (t - ta) * (wa + speed),
                            area_f + 0.5 * (t - ta) * (fa + force)))
        else:
            samples.append((t, speed, force, 0.0, 0.0))

    def means(self) -> tuple[float, float]:
        """Time-weighted means (trapezoid) of surface speed and WOB over the window: the
        integrals' difference from the window's start (interpolated in the first segment)
        to the last sample, over the time between."""
        samples = self._samples
        t_end, w_end, f_end, area_w_end, area_f_end = samples[-1]
        if len(samples) == 1:
            return w_end, f_end
        ta, wa, fa, area_wa, area_fa = samples[0]
        tb, wb, fb = samples[1][:3]
        start = max(ta, t_end - self.window)
        span = t_end - start
        if span <= 0.0:
            return w_end, f_end
        # the part of the first segment before the window's start (linear interpolation)
        x = (start - ta) / (tb - ta) if tb > ta else 0.0
        head_w = 0.5 * (start - ta) * (wa + (wa + x * (wb - wa)))
        head_f = 0.5 * (start - ta) * (fa + (fa + x * (fb - fa)))
        return (area_w_end - area_wa - head_w) / span, (area_f_end - area_fa - head_f) / span

    def get_state(self) -> dict:
        m = self.margin
        return {"samples": [list(s) for s in self._samples], "next": self._next, "refreshes": self.refreshes,
                "margin": [m.omega, m.wob, m.growth_rate, m.stable, m.status]}

    def set_state(self, state: dict) -> None:
        samples = [tuple(float(v) for v in s) for s in state["samples"]]
        if any(len(s) != 5 for s in samples):     # (t, speed, wob) only: integrate them again
            self._samples = deque()
            for t, speed, force, *_ in samples:
                self._append(t, speed, force)
        else:
            self._samples = deque(samples)
        self._next = float(state["next"])
        self.refreshes = int(state["refreshes"])
        o, w, g, st, status = state["margin"]
        self.margin = Margin(float(o), float(w), float(g), bool(st), str(status))
