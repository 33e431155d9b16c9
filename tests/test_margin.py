"""The stability-margin monitor behind drillstring.fmu's growth_rate / linearly_stable outputs."""
import math

import numpy as np
import pytest

from drillstring import DrillStringParams
from drillstring_stability import analyze_point
from drillstring_stability.margin import MarginMonitor, margin_at


def _params(**changes):
    return DrillStringParams(**{"stability.update_interval": 1.0, "stability.window": 2.0, **changes})


def test_window_means_are_time_weighted_over_the_last_window():
    mon = MarginMonitor(_params(**{"stability.update_interval": 3600.0}))   # no refresh in the test
    for k in range(1, 1001):
        t = k * 0.003
        # a sine over whole periods averages to its offset; a ramp to its midpoint
        mon.add(t, 20.0 + 7.0 * math.sin(2.0 * math.pi * t), 40e3 + 1e3 * t)
    omega, wob = mon.means()
    assert omega == pytest.approx(20.0, abs=1e-4)
    assert wob == pytest.approx(40e3 + 1e3 * (3.0 - 1.0), rel=1e-12)


def test_uneven_sampling_gives_the_same_means():
    a = MarginMonitor(_params(**{"stability.update_interval": 3600.0}))
    b = MarginMonitor(_params(**{"stability.update_interval": 3600.0}))
    for t in np.linspace(0.0, 5.0, 501):
        a.add(t, 10.0 + t, 30e3 + 2e3 * t)
    for t in np.concatenate([np.linspace(0.0, 3.0, 7), np.linspace(3.01, 5.0, 300)]):
        b.add(t, 10.0 + t, 30e3 + 2e3 * t)
    np.testing.assert_allclose(a.means(), b.means(), rtol=1e-12)
    np.testing.assert_allclose(a.means(), (10.0 + 4.0, 30e3 + 8e3), rtol=1e-12)


def test_refreshes_on_schedule_with_the_chart_growth_rate():
    mon = MarginMonitor(_params())
    assert mon.margin.growth_rate == pytest.approx(analyze_point(DrillStringParams()).growth_rate, rel=1e-12)
    assert mon.margin.stable
    refreshed = [mon.add(k * 0.05, 20.0, 50e3) for k in range(1, 61)]
    assert sum(refreshed) == 3 and mon.refreshes == 3          # at t = 1, 2, 3 s
    expected = analyze_point(DrillStringParams(**{"operating.wob": 50e3}))
    assert mon.margin.growth_rate == pytest.approx(expected.growth_rate, rel=1e-9)
    assert expected.growth_rate > 0 and not mon.margin.stable


def test_update_interval_zero_keeps_the_initial_margin():
    mon = MarginMonitor(_params(**{"stability.update_interval": 0.0}))
    before = mon.margin
    assert not any(mon.add(k * 0.5, 40.0, 70e3) for k in range(1, 40))
    assert mon.margin == before


def test_no_cutting_is_reported_not_nan_silently():
    m = margin_at(DrillStringParams(), 0.0, 30e3)
    assert math.isnan(m.growth_rate) and not m.stable and "no cutting" in m.status


def test_state_round_trip():
    mon = MarginMonitor(_params())
    for k in range(1, 30):
        mon.add(k * 0.05, 20.0 + k, 44e3)
    other = MarginMonitor(_params())
    other.set_state(mon.get_state())
    assert other.means() == mon.means() and other.margin == mon.margin


def test_a_mean_point_without_cutting_holds_the_last_margin():
    mon = MarginMonitor(_params())
    for k in range(1, 21):
        mon.add(k * 0.05, 20.0, 50e3)              # refreshed at t = 1 s: (20 rad/s, 50 kN)
    drilling = mon.margin
    assert math.isfinite(drilling.growth_rate) and mon.unavailable == ""
    for k in range(21, 41):
        mon.add(k * 0.05, 0.0, 0.0)                # off bottom, not turning (a connection)
    held = mon.margin                              # t = 2 s: the 2 s window still holds drilling
    assert held != drilling and math.isfinite(held.growth_rate)
    for k in range(41, 101):
        mon.add(k * 0.05, 0.0, 0.0)                # t = 3..5 s: the window holds no cutting
    assert mon.refreshes == 5 and mon.margin == held
    assert "no cutting" in mon.unavailable
    for k in range(101, 161):
        mon.add(k * 0.05, 20.0, 44e3)              # drilling again: a new margin
    assert mon.unavailable == "" and mon.margin != drilling and math.isfinite(mon.margin.growth_rate)


def _direct_window_mean(t, y, t_end, window):
    """Trapezoid mean of the samples over [t_end - window, t_end], interpolated at the start."""
    start = max(t[0], t_end - window)
    inside = t > start
    tt = np.concatenate([[start], t[inside]])
    yy = np.concatenate([[np.interp(start, t, y)], y[inside]])
    return float(np.sum(0.5 * np.diff(tt) * (yy[1:] + yy[:-1]))) / (tt[-1] - tt[0])


def test_running_integrals_give_the_window_means_of_the_samples():
    """The window means come from running integrals (the cost of a refresh does not grow
    with the samples in the window): they equal the trapezoid over the window's samples."""
    rng = np.random.default_rng(7)
    mon = MarginMonitor(_params(**{"stability.update_interval": 3600.0, "stability.window": 1.3}))
    t = np.cumsum(rng.uniform(0.001, 0.02, 3000))
    speed = 20.0 + 5.0 * np.sin(3.0 * t) + rng.normal(0.0, 0.5, t.size)
    wob = 44e3 + 4e3 * np.cos(2.0 * t) + rng.normal(0.0, 300.0, t.size)
    for k in range(t.size):
        mon.add(t[k], speed[k], wob[k])
        if k in (0, 1, 10, 500, 2999):
            seen = slice(0, k + 1)
            expect = ((speed[0], wob[0]) if k == 0 else
                      (_direct_window_mean(t[seen], speed[seen], t[k], 1.3),
                       _direct_window_mean(t[seen], wob[seen], t[k], 1.3)))
            np.testing.assert_allclose(mon.means(), expect, rtol=1e-11)
    # a state of (t, speed, wob) samples only (no integrals) gives the same means
    state = mon.get_state()
    state["samples"] = [s[:3] for s in state["samples"]]
    other = MarginMonitor(_params(**{"stability.update_interval": 3600.0, "stability.window": 1.3}))
    other.set_state(state)
    np.testing.assert_allclose(other.means(), mon.means(), rtol=1e-12)
