"""Stability charts: grid evaluation, boundary refinement, files, validation, plotting."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import brentq

from drillstring import DrillStringParams
from drillstring_stability import chart as chart_mod
from drillstring_stability.chart import (CHART_COLUMNS, StabilityChart, _refine_roots, compute_chart,
                                         evaluate_points, find_low_speed_boundary,
                                         find_upper_boundary, validate_grid)

DEFAULTS = DrillStringParams()
FRICTION_LOAD = 60e6 * 0.108 * 1.2e-3       # sigma * a * l = 7776 N


@pytest.fixture(scope="module")
def small():
    """4 x 5 chart spanning no cutting, the low-speed boundary and the upper boundary."""
    return compute_chart(DEFAULTS, [10.0, 15.0, 20.0, 30.0], [5e3, 20e3, 40e3, 48e3, 60e3],
                         label="small")


def test_small_chart_shapes_and_status(small):
    assert small.spectral_radius.shape == (5, 4)
    for a in (small.growth_rate, small.frequency, small.status, small.stable):
        assert a.shape == (5, 4)
    assert small.upper_boundary.shape == (4,) and small.low_speed_boundary.shape == (5,)
    assert FRICTION_LOAD == pytest.approx(7776.0)
    # the W0 = 5 kN row is below sigma*a*l: no steady drilling, marked, numbers NaN
    assert np.all(small.status[0] == "no cutting")
    assert np.all(np.isnan(small.growth_rate[0]))
    # everywhere else numbers are finite and status ok (no unexplained NaN)
    assert np.all(small.status[1:] == "ok")
    assert np.all(np.isfinite(small.growth_rate[1:]))
    # stability = growth rate < 0 = spectral radius < 1
    ok = small.ok
    assert np.array_equal(small.stable[ok], small.growth_rate[ok] < 0)
    # 10 rad/s: below the low-speed boundary; (20 rad/s, 20 kN) stable; 60 kN unstable
    assert not small.stable[:, 0].any()
    assert small.stable[1, 2] and not small.stable[4, 2]
    assert "small" in small.summary() and "no cutting: 4" in small.summary()


def test_csv_columns_and_rows(small, tmp_path):
    chart_csv, boundary_csv = small.to_csv(tmp_path)
    assert chart_csv.name == "chart.csv" and boundary_csv.name == "boundary.csv"
    with open(chart_csv) as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0].keys()) == CHART_COLUMNS
    assert len(rows) == 4 * 5
    no_cut = [r for r in rows if float(r["wob"]) < FRICTION_LOAD]
    assert len(no_cut) == 4
    assert all(r["status"] == "no cutting" and r["spectral_radius"] == "" and r["stable"] == "0"
               for r in no_cut)
    okrows = [r for r in rows if r["status"] == "ok"]
    for r in okrows:
        g = float(r["growth_rate"])
        assert float(r["decay_time"]) == pytest.approx(-1.0 / g)
        assert r["stable"] == ("1" if g < 0 else "0")
    with open(boundary_csv) as fh:
        b = list(csv.DictReader(fh))
    assert set(b[0].keys()) == {"kind", "omega", "wob"}
    assert {r["kind"] for r in b} == {"upper", "low_speed"}
    # a file name instead of a directory
    c2, b2 = small.to_csv(tmp_path / "sub" / "mine.csv")
    assert c2.exists() and b2.name == "mine_boundary.csv"


def test_json_round_trip(small, tmp_path):
    path = small.to_json(tmp_path / "c.json")
    # valid strict JSON: NaN is written as null
    json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(f"bare {c} in JSON"))
    back = StabilityChart.from_json(path)
    assert back.params == small.params and back.label == "small" and back.p == small.p
    for name in ("omega", "wob", "spectral_radius", "growth_rate", "frequency", "upper_boundary",
                 "low_speed_boundary"):
        np.testing.assert_array_equal(getattr(back, name), getattr(small, name), err_msg=name)
    np.testing.assert_array_equal(back.status, small.status)
    with pytest.raises(ValueError, match="not a stability chart"):
        StabilityChart.from_dict({"format": "something else"})


def test_upper_boundary_between_points_b_and_a():
    """Figs. 3-5: (20 rad/s, 44.5 kN) stable (B), (20 rad/s, 44.7 kN) unstable (A)."""
    ch = compute_chart(DEFAULTS, [20.0], [40e3, 44e3, 48e3])
    w = ch.upper_boundary[0]
    assert 44.5e3 < w < 44.7e3, f"W0 boundary at 20 rad/s: {w:.1f} N"
    # the refined root agrees with scipy's brentq on the growth rate
    def g(x):
        return evaluate_points(DEFAULTS, [20.0], [x]).growth_rate[0]
    ref = brentq(g, 44e3, 48e3, xtol=1e-3)
    assert w == pytest.approx(ref, rel=2e-6)
    pts = evaluate_points(DEFAULTS, [20.0, 20.0], [44.5e3, 44.7e3])
    assert pts.stable.tolist() == [True, False]
    assert abs(pts.growth_rate).max() < 1e-4          # barely damped / barely growing


def test_low_speed_boundary_near_15_to_16():
    ch = compute_chart(DEFAULTS, [10.0, 14.0, 18.0, 22.0], [30e3])
    om = ch.low_speed_boundary[0]
    assert 15.0 < om < 16.0, f"low-speed boundary at 30 kN: {om:.3f} rad/s"
    assert find_low_speed_boundary(DEFAULTS, 30e3, omega_grid=[10, 14, 18, 22]) == pytest.approx(om)
    # a refined low-speed point really separates unstable from stable
    g = evaluate_points(DEFAULTS, [om - 0.01, om + 0.01], [30e3, 30e3])
    assert g.stable.tolist() == [False, True]


def test_no_boundary_gives_nan_not_error():
    ch = compute_chart(DEFAULTS, [5.0, 8.0], [20e3, 30e3])     # all unstable
    assert np.all(np.isnan(ch.upper_boundary)) and np.all(np.isnan(ch.low_speed_boundary))
    assert "none in the grid" in ch.summary()
    single = compute_chart(DEFAULTS, [20.0], [30e3])           # 1 x 1 grid
    assert single.status.shape == (1, 1) and np.isnan(single.upper_boundary[0])
    assert np.isnan(find_upper_boundary(DEFAULTS, 5.0, wob_grid=[20e3, 30e3, 40e3]))


def test_refine_roots_on_a_kinked_function():
    """The growth rate is a max over roots (kinks): the root finder must still converge."""
    calls = []

    def f(x, idx):
        calls.append(len(x))
        # a barely damped root (-0.0065 1/s) and a steep one crossing zero at 15.4665
        return np.maximum(-0.0065 + 0 * x, 10.0 * (15.4665 - x))

    r = _refine_roots(f, np.array([10.0]), np.array([20.0]), np.array([54.0]), np.array([-0.0065]))
    assert r[0] == pytest.approx(15.4665, rel=1e-6)
    assert len(calls) < 40


@pytest.mark.parametrize("omega, wob, p, names", [
    ([], [1e4, 2e4], 20, ["omega"]),
    ([20.0, 10.0], [1e4, 2e4], 20, ["omega", "reversed"]),
    ([10.0, np.nan], [1e4, 2e4], 20, ["omega", "non-finite"]),
    ([10.0, 20.0], [2e4, 2e4], 20, ["wob", "strictly increasing"]),
    ([-1.0, 20.0], [1e4, 2e4], 20, ["omega", "> 0"]),
    ([10.0, 20.0], [1e4, 2e4], 0, ["p"]),
    ([10.0, 20.0], [1e4, 2e4], 2.5, ["p"]),
    ([], [np.inf], 0, ["omega", "wob", "p"]),                # all problems in one message
])
def test_invalid_grids_raise_value_error_naming_each(omega, wob, p, names):
    with pytest.raises(ValueError) as exc:
        compute_chart(DEFAULTS, omega, wob, p=p)
    msg = str(exc.value)
    for n in names:
        assert n in msg, msg
    with pytest.raises(ValueError):
        validate_grid(omega, wob, p)


def test_compute_chart_uses_the_single_entry_point(monkeypatch):
    calls = []
    orig = chart_mod.evaluate_points

    def spy(params, omega, wob, p=20):
        calls.append(len(np.atleast_1d(omega)))
        return orig(params, omega, wob, p)

    monkeypatch.setattr(chart_mod, "evaluate_points", spy)
    ch = compute_chart(DEFAULTS, [18.0, 22.0], [40e3, 48e3], chunk_size=3)
    assert calls[:2] == [3, 1]               # grid in chunks of 3, then refinement calls
    assert 44e3 < ch.upper_boundary[0] < 48e3


def test_progress_bar_and_missing_tqdm(monkeypatch, capsys):
    compute_chart(DEFAULTS, [20.0, 30.0], [20e3, 30e3], progress=True)
    monkeypatch.setitem(sys.modules, "tqdm", None)        # import tqdm -> ImportError
    ch = compute_chart(DEFAULTS, [20.0, 30.0], [20e3, 30e3], progress=True)
    assert ch.stable.all()


def test_chart_module_does_not_import_matplotlib():
    code = ("import sys, drillstring_stability.chart, drillstring_stability.studies; "
            "assert 'matplotlib' not in sys.modules, 'matplotlib imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_plotting_writes_png(small, tmp_path):
    from drillstring_stability.plotting import plot_chart, plot_charts, plot_growth_rate, save_figure
    import matplotlib
    assert matplotlib.get_backend().lower() == "agg"
    files = [save_figure(plot_chart(small), tmp_path / "one.png"),
             save_figure(plot_growth_rate(small), tmp_path / "growth.png")]
    other = compute_chart(DEFAULTS.replace(**{"mud.k_f": 3.0}), small.omega, small.wob, label="k_f 3")
    files.append(save_figure(plot_charts([small, other], title="k_f"), tmp_path / "two.png"))
    for f in files:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 5000
