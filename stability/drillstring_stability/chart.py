"""Stability charts of steady drilling in the (Omega, W0) plane.

:func:`compute_chart` evaluates the semi-discretization stability test on a rectangular
grid of nominal rotary speeds Omega (rad/s) and nominal weights on bit W0 (N) and returns
a :class:`StabilityChart`: the grids, 2-D arrays of shape ``(len(wob), len(omega))``
(spectral radius without the trivial multiplier, growth rate = real part of the dominant
root in 1/s, its frequency in rad/s, a status string per point) and the two stability
boundaries, each refined below the grid spacing by root finding on the growth rate:

* ``upper_boundary`` (one value per Omega column): the W0 at which steady drilling turns
  unstable going up in W0 (the lowest stable -> unstable sign change of the growth rate in
  the column), NaN where the column has none;
* ``low_speed_boundary`` (one value per W0 row): the Omega at which steady drilling turns
  stable going up in Omega (the lowest unstable -> stable sign change in the row), NaN
  where the row has none.

Near the boundary |rho - 1| is of order 1e-7 (the dominant torsional root is barely
damped), so boundaries are located from sign changes of the growth rate, never from
thresholds on rho - 1.

Points where no steady drilling exists (W0 <= sigma*a*l: status ``"no cutting"``) or where
the linearisation is singular (``"not finite"``) keep NaN numbers with that status; they
are never a crash.

All stability numbers come from :func:`evaluate_points`, the single place where the chart
calls the analysis (so a faster drop-in with the signature of
:func:`drillstring_stability.fast.analyze_points_fast`).

This module does not import matplotlib (see :mod:`.plotting`).
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from drillstring import DrillStringParams, modal_basis

from . import analysis
from .analysis import DEFAULT_P, GridStability, top_boundary_text

__all__ = ["StabilityChart", "compute_chart", "evaluate_points", "validate_grid",
           "find_upper_boundary", "find_low_speed_boundary", "CHART_COLUMNS", "BOUNDARY_COLUMNS"]

CHART_COLUMNS = ("omega", "wob", "spectral_radius", "growth_rate", "decay_time", "frequency",
                 "stable", "status")
BOUNDARY_COLUMNS = ("kind", "omega", "wob")
JSON_FORMAT = "drillstring_stability.chart/1"

#: relative tolerance of the refined boundaries (of the boundary value itself)
BOUNDARY_RTOL = 1e-6


# --------------------------------------------------------------------------------------
# the one entry point into the stability analysis
# --------------------------------------------------------------------------------------
def evaluate_points(params: DrillStringParams, omega, wob, p: int = DEFAULT_P) -> GridStability:
    """Stability at the points (omega[i], wob[i]): the only call into the analysis.

    Uses :func:`drillstring_stability.fast.analyze_points_fast` (rank-one characteristic
    function, all roots tracked along the grid; points failing its checks fall back to
    the reference :func:`drillstring_stability.analysis.analyze_points`, the dense
    compressed eigenvalue path, with which it agrees to ~1e-14: tests/test_fast_chart.py).
    """
    from .fast import analyze_points_fast

    return analyze_points_fast(params, omega, wob, p)


# --------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------
def _check_grid(name: str, values, unit: str, problems: list[str], positive: bool) -> np.ndarray | None:
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        problems.append(f"{name}: must be a 1-D array of numbers ({unit}), got {values!r}")
        return None
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        problems.append(f"{name}: must be 1-D, got shape {arr.shape}")
        return None
    if arr.size == 0:
        problems.append(f"{name}: is empty (need at least one value in {unit})")
        return None
    bad = ~np.isfinite(arr)
    if bad.any():
        problems.append(f"{name}: {int(bad.sum())} non-finite value(s) (NaN/inf) at index "
                        f"{np.nonzero(bad)[0][:5].tolist()}")
        return None
    if arr.size > 1 and np.any(np.diff(arr) <= 0):
        k = int(np.nonzero(np.diff(arr) <= 0)[0][0])
        what = "reversed" if np.all(np.diff(arr) < 0) else "not strictly increasing"
        problems.append(f"{name}: must be strictly increasing, but it is {what} "
                        f"({name}[{k}] = {arr[k]:g} {unit}, {name}[{k + 1}] = {arr[k + 1]:g} {unit})")
    if positive and np.any(arr <= 0):
        problems.append(f"{name}: must be > 0 {unit} (got min {arr.min():g})")
    return arr


def _check_p(p, problems: list[str]) -> int | None:
    if isinstance(p, bool) or not isinstance(p, (int, np.integer, float)) or \
            (isinstance(p, float) and not (math.isfinite(p) and p.is_integer())):
        problems.append(f"p: must be an integer >= 1 (semi-discretization steps per delay), got {p!r}")
        return None
    if int(p) < 1:
        problems.append(f"p: must be an integer >= 1 (semi-discretization steps per delay), got {p!r}")
        return None
    return int(p)


def validate_grid(omega, wob, p=DEFAULT_P) -> tuple[np.ndarray, np.ndarray, int]:
    """Check the grids and p; raise one ValueError naming every problem.

    ``omega`` (rad/s) must be 1-D, non-empty, finite, strictly increasing and positive;
    ``wob`` (N) 1-D, non-empty, finite and strictly increasing (values at or below the
    friction-only load sigma*a*l are allowed and give status "no cutting"); ``p`` an
    integer >= 1.
    """
    problems: list[str] = []
    om = _check_grid("omega", omega, "rad/s", problems, positive=True)
    wb = _check_grid("wob", wob, "N", problems, positive=False)
    pp = _check_p(p, problems)
    if problems:
        raise ValueError("invalid stability-chart input:\n  - " + "\n  - ".join(problems))
    return om, wb, pp


# --------------------------------------------------------------------------------------
# root finding on the growth rate
# --------------------------------------------------------------------------------------
def _refine_roots(func: Callable[[np.ndarray, np.ndarray], np.ndarray], lo, hi, flo, fhi,
                  rtol: float = BOUNDARY_RTOL, maxiter: int = 50) -> np.ndarray:
    """Vectorised Illinois (modified regula falsi) root finding on k brackets at once.

    ``func(x, idx)`` evaluates the active brackets ``idx`` at abscissae ``x`` (one batch
    call per iteration).  ``flo``/``fhi`` have opposite signs.  A bracket is done when its
    width or the last step is below ``rtol`` times the root.  A NaN inside a bracket stops
    its refinement at the current estimate.
    """
    lo, hi = np.array(lo, float), np.array(hi, float)
    flo, fhi = np.array(flo, float), np.array(fhi, float)
    root = (lo * fhi - hi * flo) / (fhi - flo)
    prev = np.full(lo.shape, np.nan)
    active = np.ones(lo.shape, bool)
    side = np.zeros(lo.shape, int)        # which end was replaced last (-1 lo, +1 hi)
    stall = np.zeros(lo.shape, int)       # steps in a row that did not halve the bracket
    for _ in range(maxiter):
        tol = rtol * np.maximum(np.abs(root), 1e-300)
        active &= (np.abs(hi - lo) > tol) & ~(np.abs(root - prev) <= tol)
        if not active.any():
            break
        idx = np.nonzero(active)[0]
        x = root[idx]
        # bisect when the interpolation leaves the bracket or has stalled (the growth
        # rate is the max over roots: a kink where the dominant root changes branch)
        bad = ~np.isfinite(x) | (x <= lo[idx]) | (x >= hi[idx]) | (stall[idx] >= 2)
        x = np.where(bad, 0.5 * (lo[idx] + hi[idx]), x)
        stall[idx[bad]] = 0
        width = hi[idx] - lo[idx]
        fx = np.asarray(func(x, idx), float)
        prev[idx] = x
        root[idx] = x
        nan = ~np.isfinite(fx)
        active[idx[nan]] = False
        zero = fx == 0.0
        active[idx[zero]] = False
        upd = ~nan & ~zero
        gi, xg, fg = idx[upd], x[upd], fx[upd]
        same_lo = np.sign(fg) == np.sign(flo[gi])
        il, ih = gi[same_lo], gi[~same_lo]
        # replace the end with the same sign; halve the kept end's value when the same end
        # is replaced twice in a row (Illinois: avoids the one-sided stall of regula falsi)
        fhi[il] = np.where(side[il] == -1, 0.5 * fhi[il], fhi[il])
        lo[il], flo[il], side[il] = xg[same_lo], fg[same_lo], -1
        flo[ih] = np.where(side[ih] == 1, 0.5 * flo[ih], flo[ih])
        hi[ih], fhi[ih], side[ih] = xg[~same_lo], fg[~same_lo], 1
        root[gi] = (lo[gi] * fhi[gi] - hi[gi] * flo[gi]) / (fhi[gi] - flo[gi])
        shrunk = (hi[idx] - lo[idx]) <= 0.5 * width
        stall[idx] = np.where(shrunk, 0, stall[idx] + 1)
    return root


def _brackets(growth: np.ndarray, ok: np.ndarray, direction: str) -> tuple[np.ndarray, np.ndarray]:
    """For each row of (k, m) ``growth``: index j of the lowest sign change along the row.

    direction "up": stable (g < 0) at j, unstable (g > 0) at j + 1; "down": unstable at j,
    stable at j + 1.  Both ends must be "ok" with finite growth.  Returns (rows, j).
    """
    g = np.where(ok, growth, np.nan)
    a, b = g[:, :-1], g[:, 1:]
    if direction == "up":
        hit = (a < 0) & (b > 0)
    else:
        hit = (a > 0) & (b < 0)
    has = hit.any(axis=1)
    rows = np.nonzero(has)[0]
    j = np.argmax(hit[rows], axis=1) if rows.size else np.zeros(0, int)
    return rows, j


def _refine_upper(params, omega, wob, growth, ok, p) -> np.ndarray:
    """Refined W0 boundary per omega column (NaN where the column has no stable->unstable change)."""
    out = np.full(len(omega), np.nan)
    if len(wob) < 2:
        return out
    cols, i = _brackets(growth.T, ok.T, "up")
    if cols.size == 0:
        return out
    om = omega[cols]

    def f(x, idx):
        return evaluate_points(params, om[idx], x, p).growth_rate

    out[cols] = _refine_roots(f, wob[i], wob[i + 1], growth[i, cols], growth[i + 1, cols])
    return out


def _refine_low_speed(params, omega, wob, growth, ok, p) -> np.ndarray:
    """Refined Omega where each W0 row turns stable going up in Omega (NaN where none)."""
    out = np.full(len(wob), np.nan)
    if len(omega) < 2:
        return out
    rows, j = _brackets(growth, ok, "down")
    if rows.size == 0:
        return out
    wb = wob[rows]

    def f(x, idx):
        return evaluate_points(params, x, wb[idx], p).growth_rate

    out[rows] = _refine_roots(f, omega[j], omega[j + 1], growth[rows, j], growth[rows, j + 1])
    return out


def find_upper_boundary(params: DrillStringParams, omega: float, wob_range=(8e3, 150e3),
                        n_scan: int = 30, p: int = DEFAULT_P, wob_grid=None) -> float:
    """The refined W0 boundary (N) at one Omega (rad/s): cheap, no full chart.

    Scans ``wob_grid`` (or ``n_scan`` values over ``wob_range``) at this Omega and refines
    the lowest stable -> unstable change of the growth rate, as a chart column does.
    NaN when the scan finds none.
    """
    wob = (np.asarray(wob_grid, float) if wob_grid is not None
           else np.linspace(wob_range[0], wob_range[1], n_scan))
    g = evaluate_points(params, np.full(len(wob), float(omega)), wob, p)
    return float(_refine_upper(params, np.array([float(omega)]), wob, g.growth_rate[:, None],
                               (g.status == "ok")[:, None], p)[0])


def find_low_speed_boundary(params: DrillStringParams, wob: float, omega_range=(5.0, 40.0),
                            n_scan: int = 15, p: int = DEFAULT_P, omega_grid=None) -> float:
    """The refined Omega (rad/s) at which the W0 = ``wob`` row turns stable going up in Omega.

    Scans ``omega_grid`` (or ``n_scan`` values over ``omega_range``); NaN when none.
    """
    omega = (np.asarray(omega_grid, float) if omega_grid is not None
             else np.linspace(omega_range[0], omega_range[1], n_scan))
    g = evaluate_points(params, omega, np.full(len(omega), float(wob)), p)
    return float(_refine_low_speed(params, omega, np.array([float(wob)]), g.growth_rate[None, :],
                                   (g.status == "ok")[None, :], p)[0])


# --------------------------------------------------------------------------------------
# the chart
# --------------------------------------------------------------------------------------
def _nan_list(a) -> list:
    return [None if (isinstance(x, float) and not math.isfinite(x)) else x
            for x in np.asarray(a, float).ravel().tolist()]


def _from_list(a, shape=None) -> np.ndarray:
    arr = np.array([np.nan if x is None else x for x in a], float)
    return arr.reshape(shape) if shape is not None else arr


@dataclass
class StabilityChart:
    """A stability chart on the grid ``omega`` (rad/s) x ``wob`` (N).

    2-D arrays have shape ``(len(wob), len(omega))``: row i is W0 = wob[i], column j is
    Omega = omega[j].  ``growth_rate`` (1/s) < 0 means stable; ``decay_time`` = -1/growth
    (s).  ``status`` is "ok", "no cutting" (W0 <= sigma*a*l) or "not finite"; numbers are
    NaN exactly where status != "ok".
    """

    params: DrillStringParams
    omega: np.ndarray
    wob: np.ndarray
    spectral_radius: np.ndarray
    growth_rate: np.ndarray
    frequency: np.ndarray
    status: np.ndarray
    upper_boundary: np.ndarray
    low_speed_boundary: np.ndarray
    p: int = DEFAULT_P
    label: str | None = None
    elapsed: float = float("nan")
    meta: dict = field(default_factory=dict)

    # --- derived --------------------------------------------------------------------
    @property
    def ok(self) -> np.ndarray:
        return self.status == "ok"

    @property
    def stable(self) -> np.ndarray:
        """Boolean (len(wob), len(omega)): status ok and spectral radius < 1."""
        with np.errstate(invalid="ignore"):
            return self.ok & (self.spectral_radius < 1.0)

    @property
    def decay_time(self) -> np.ndarray:
        """-1/growth_rate (s): positive (decay time) where stable, negative (minus the
        e-folding growth time) where unstable; NaN where status != "ok"."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return -1.0 / self.growth_rate

    @property
    def name(self) -> str:
        return self.label or "chart"

    def upper_boundary_at(self, omega: float) -> float:
        """The W0 boundary (N) interpolated linearly between refined columns at ``omega``."""
        m = np.isfinite(self.upper_boundary)
        if not m.any() or omega < self.omega[m][0] or omega > self.omega[m][-1]:
            return float("nan")
        return float(np.interp(omega, self.omega[m], self.upper_boundary[m]))

    def low_speed_boundary_at(self, wob: float) -> float:
        """The low-speed Omega boundary (rad/s) interpolated linearly at ``wob`` (N)."""
        m = np.isfinite(self.low_speed_boundary)
        if not m.any() or wob < self.wob[m][0] or wob > self.wob[m][-1]:
            return float("nan")
        return float(np.interp(wob, self.wob[m], self.low_speed_boundary[m]))

    def counts(self) -> dict[str, int]:
        st = self.stable
        out = {"points": int(self.status.size), "stable": int(st.sum()),
               "unstable": int((self.ok & ~st).sum())}
        for s in np.unique(self.status):
            if s != "ok":
                out[str(s)] = int((self.status == s).sum())
        return out

    def summary(self) -> str:
        c = self.counts()
        lines = [f"stability chart {self.name!r}: {len(self.omega)} x {len(self.wob)} points "
                 f"(Omega {self.omega[0]:g}..{self.omega[-1]:g} rad/s, "
                 f"W0 {self.wob[0] / 1e3:g}..{self.wob[-1] / 1e3:g} kN, p = {self.p}, "
                 f"{mode_counts(self.params)})",
                 "  " + ", ".join(f"{k}: {v}" for k, v in c.items())]
        ub = self.upper_boundary
        if np.isfinite(ub).any():
            m = np.isfinite(ub)
            k_max = int(np.nanargmax(ub))
            lines.append(f"  upper W0 boundary found in {int(m.sum())} of {len(ub)} columns: "
                         f"{np.nanmin(ub) / 1e3:.3f}..{np.nanmax(ub) / 1e3:.3f} kN "
                         f"(max at Omega = {self.omega[k_max]:g} rad/s)")
        else:
            lines.append("  upper W0 boundary: none in the grid")
        lb = self.low_speed_boundary
        if np.isfinite(lb).any():
            lines.append(f"  low-speed boundary found in {int(np.isfinite(lb).sum())} of {len(lb)} rows: "
                         f"Omega {np.nanmin(lb):.3f}..{np.nanmax(lb):.3f} rad/s")
        else:
            lines.append("  low-speed boundary: none in the grid")
        if self.stable.any():
            g = np.where(self.stable, self.growth_rate, np.nan)
            lines.append(f"  least damped stable point: growth rate {np.nanmax(g):.3g} 1/s "
                         f"(decay time {-1 / np.nanmax(g):.3g} s)")
        return "\n".join(lines)

    def boundary_rows(self) -> list[tuple[str, float, float]]:
        """(kind, omega, wob) of every refined boundary point (finite ones only)."""
        rows = [("upper", float(o), float(w)) for o, w in zip(self.omega, self.upper_boundary)
                if math.isfinite(w)]
        rows += [("low_speed", float(o), float(w)) for o, w in zip(self.low_speed_boundary, self.wob)
                 if math.isfinite(o)]
        return rows

    # --- files ----------------------------------------------------------------------
    def to_csv(self, path: str | Path) -> tuple[Path, Path]:
        """Write ``chart.csv`` and ``boundary.csv``.

        ``path`` is a directory (created if needed) or a ``.csv`` file name for the chart
        (the boundary file is then ``<stem>_boundary.csv`` beside it).  chart.csv has one
        row per grid point (W0 outer, Omega inner) with columns
        omega [rad/s], wob [N], spectral_radius, growth_rate [1/s], decay_time [s],
        frequency [rad/s], stable (1/0), status; numbers are empty where status != ok.
        boundary.csv has columns kind ("upper": W0 boundary of an Omega column;
        "low_speed": Omega boundary of a W0 row), omega [rad/s], wob [N].
        """
        path = Path(path)
        if path.suffix.lower() == ".csv":
            path.parent.mkdir(parents=True, exist_ok=True)
            chart_path, boundary_path = path, path.with_name(path.stem + "_boundary.csv")
        else:
            path.mkdir(parents=True, exist_ok=True)
            chart_path, boundary_path = path / "chart.csv", path / "boundary.csv"

        def num(x: float) -> str:
            return repr(float(x)) if math.isfinite(x) else ""

        st, dt = self.stable, self.decay_time
        with open(chart_path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(CHART_COLUMNS)
            for i, wob in enumerate(self.wob):
                for j, om in enumerate(self.omega):
                    ok = self.status[i, j] == "ok"
                    w.writerow([repr(float(om)), repr(float(wob)),
                                num(self.spectral_radius[i, j]) if ok else "",
                                num(self.growth_rate[i, j]) if ok else "",
                                num(dt[i, j]) if ok else "",
                                num(self.frequency[i, j]) if ok else "",
                                int(st[i, j]), self.status[i, j]])
        with open(boundary_path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(BOUNDARY_COLUMNS)
            for kind, om, wob in self.boundary_rows():
                w.writerow([kind, repr(om), repr(wob)])
        return chart_path, boundary_path

    def to_dict(self) -> dict:
        return {
            "format": JSON_FORMAT,
            "label": self.label,
            "p": self.p,
            "units": {"omega": "rad/s", "wob": "N", "growth_rate": "1/s", "frequency": "rad/s",
                      "decay_time": "s"},
            "shape": [len(self.wob), len(self.omega)],
            "layout": "2-D arrays are row-major lists, rows = wob, columns = omega; null = NaN",
            "params": self.params.to_dict(),
            "top_boundary": top_boundary_text(self.params),
            "omega": _nan_list(self.omega),
            "wob": _nan_list(self.wob),
            "spectral_radius": _nan_list(self.spectral_radius),
            "growth_rate": _nan_list(self.growth_rate),
            "frequency": _nan_list(self.frequency),
            "status": [str(s) for s in self.status.ravel()],
            "upper_boundary": _nan_list(self.upper_boundary),
            "low_speed_boundary": _nan_list(self.low_speed_boundary),
            "elapsed": self.elapsed if math.isfinite(self.elapsed) else None,
            "meta": self.meta,
        }

    def to_json(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=1))
        return path

    @classmethod
    def from_dict(cls, d: dict) -> "StabilityChart":
        if d.get("format") != JSON_FORMAT:
            raise ValueError(f"not a stability chart (format {d.get('format')!r}, expected {JSON_FORMAT!r})")
        shape = tuple(d["shape"])
        return cls(params=DrillStringParams(d["params"]), omega=_from_list(d["omega"]),
                   wob=_from_list(d["wob"]),
                   spectral_radius=_from_list(d["spectral_radius"], shape),
                   growth_rate=_from_list(d["growth_rate"], shape),
                   frequency=_from_list(d["frequency"], shape),
                   status=np.array(d["status"], dtype=str).reshape(shape),
                   upper_boundary=_from_list(d["upper_boundary"]),
                   low_speed_boundary=_from_list(d["low_speed_boundary"]),
                   p=int(d["p"]), label=d.get("label"),
                   elapsed=float("nan") if d.get("elapsed") is None else float(d["elapsed"]),
                   meta=dict(d.get("meta") or {}))

    @classmethod
    def from_json(cls, path: str | Path) -> "StabilityChart":
        return cls.from_dict(json.loads(Path(path).read_text()))


def _progress_bar(total: int, enabled: bool, desc: str):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:          # tqdm is optional: no bar
        return None
    return tqdm(total=total, desc=desc, unit="pt", leave=False)


def compute_chart(params: DrillStringParams | None, omega: Sequence[float], wob: Sequence[float],
                  p: int = DEFAULT_P, progress: bool = False, label: str | None = None,
                  chunk_size: int = 200) -> StabilityChart:
    """Stability chart of ``params`` on the grid ``omega`` (rad/s) x ``wob`` (N).

    Raises ValueError (naming every problem) for empty, non-increasing or non-finite grids,
    Omega <= 0 or p < 1.  With ``progress`` a tqdm bar shows the evaluation (if tqdm is
    installed).  The boundaries are refined by root finding on the growth rate.
    """
    import time

    params = params if params is not None else DrillStringParams()
    om, wb, p = validate_grid(omega, wob, p)
    t0 = time.perf_counter()
    W, O = np.meshgrid(wb, om, indexing="ij")
    flat_o, flat_w = O.ravel(), W.ravel()
    k = flat_o.size
    rho = np.full(k, np.nan)
    growth = np.full(k, np.nan)
    freq = np.full(k, np.nan)
    status = np.empty(k, dtype=object)
    bar = _progress_bar(k, progress, label or "stability chart")
    try:
        for s in range(0, k, max(1, int(chunk_size))):
            e = min(k, s + chunk_size)
            g = evaluate_points(params, flat_o[s:e], flat_w[s:e], p)
            rho[s:e], growth[s:e], freq[s:e], status[s:e] = (g.spectral_radius, g.growth_rate,
                                                             g.frequency, g.status)
            if bar is not None:
                bar.update(e - s)
    finally:
        if bar is not None:
            bar.close()
    status = status.astype(str)
    # numbers are NaN exactly where status != "ok"; a non-finite number with status ok
    # would be unexplained, so it is marked "not finite"
    bad = (status == "ok") & ~(np.isfinite(rho) & np.isfinite(growth))
    status[bad] = "not finite"
    notok = status != "ok"
    rho[notok] = growth[notok] = freq[notok] = np.nan
    shape = (len(wb), len(om))
    rho, growth, freq, status = (a.reshape(shape) for a in (rho, growth, freq, status))
    ok = status == "ok"
    upper = _refine_upper(params, om, wb, growth, ok, p)
    low = _refine_low_speed(params, om, wb, growth, ok, p)
    return StabilityChart(params=params, omega=om, wob=wb, spectral_radius=rho, growth_rate=growth,
                          frequency=freq, status=status, upper_boundary=upper,
                          low_speed_boundary=low, p=p, label=label,
                          elapsed=time.perf_counter() - t0)


def mode_counts(params) -> str:
    """"4 axial + 1 torsional modes" of the model in use (a cut-off picks its own counts;
    a well case's string: named)."""
    basis = modal_basis(params)
    text = f"{basis.n_axial} axial + {basis.n_torsional} torsional modes"
    return text + (f", well case, bit at {params.well.bit_depth:g} m MD" if params.well is not None else "")
