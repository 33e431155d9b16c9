"""The explorer's state: the parameters, the chart request, the current chart and the one
before it (whose boundaries the app draws faded for comparison).  No web framework here."""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from drillstring import DrillStringParams

from ..analysis import DEFAULT_P
from ..chart import StabilityChart, compute_chart

__all__ = ["ChartRequest", "Explorer", "MAX_GRID"]

MAX_GRID = 200   # points per axis the app allows (a 200 x 200 chart takes a few seconds)


@dataclass(frozen=True)
class ChartRequest:
    """The chart's grid: Omega from ``omega[0]`` to ``omega[1]`` (rad/s) and W0 from
    ``wob[0]`` to ``wob[1]`` (N), ``n`` points per axis, ``p`` steps per delay."""

    omega: tuple[float, float] = (5.0, 60.0)
    wob: tuple[float, float] = (5e3, 80e3)
    n: int = 60
    p: int = DEFAULT_P

    def problems(self) -> list[str]:
        out = []
        for name, (lo, hi), unit in (("Omega range", self.omega, "rad/s"), ("W0 range", self.wob, "N")):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                out.append(f"{name} = {lo:g}..{hi:g} {unit}: allowed is low < high, both finite")
        if not self.omega[0] > 0:
            out.append(f"Omega range = {self.omega[0]:g}..{self.omega[1]:g} rad/s: allowed is Omega > 0 rad/s")
        if not (isinstance(self.n, int) and 2 <= self.n <= MAX_GRID):
            out.append(f"grid = {self.n!r} points per axis: allowed is an integer in [2, {MAX_GRID}]")
        return out

    def grids(self) -> tuple[np.ndarray, np.ndarray]:
        return np.linspace(*self.omega, self.n), np.linspace(*self.wob, self.n)


class Explorer:
    """Parameters and charts of one explorer (one local user); safe to use from threads."""

    def __init__(self, params: DrillStringParams | None = None, request: ChartRequest | None = None):
        self.params = params if params is not None else DrillStringParams()
        self.request = request or ChartRequest()
        self.current: StabilityChart | None = None
        self.previous: StabilityChart | None = None
        self._lock = threading.Lock()

    def chart(self, params: DrillStringParams, request: ChartRequest) -> StabilityChart:
        """The chart of ``params`` on ``request``'s grid (computed when either changed).
        A change of parameters keeps the chart before it as :attr:`previous`."""
        with self._lock:
            if self.current is not None and params == self.params and request == self.request:
                return self.current
            chart = compute(params, request)
            if self.current is not None and params != self.params:
                self.previous = self.current
            self.params, self.request, self.current = params, request, chart
            return chart


def compute(params: DrillStringParams, request: ChartRequest) -> StabilityChart:
    """The chart the app shows: :func:`compute_chart` as the ``chart`` command calls it (the
    same numbers to the last bit)."""
    omega, wob = request.grids()
    return compute_chart(params, omega, wob, p=request.p)
