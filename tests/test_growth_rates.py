"""Figs. 4-5 made quantitative: small disturbances of the nonlinear model grow or decay at
the rate of the dominant root of the linear stability analysis (within 10 %)."""
import numpy as np
import pytest

from drillstring import DrillStringParams
from drillstring.simulator import simulate
from drillstring_stability import analyze_point
from drillstring import steady_state


def linear_model_v0(params):
    return steady_state(params).penetration_rate


def envelope_rate(t, signal, t_start, t_stop):
    """Slope of log |signal| through its local maxima in [t_start, t_stop] (1/s)."""
    mag = np.abs(signal)
    peak = (mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:])
    idx = np.nonzero(peak)[0] + 1
    idx = idx[(t[idx] >= t_start) & (t[idx] <= t_stop)]
    assert len(idx) >= 6, "too few peaks to fit a rate"
    slope, _ = np.polyfit(t[idx], np.log(mag[idx]), 1)
    return slope


@pytest.mark.slow
@pytest.mark.parametrize("omega, wob, t_window", [
    (20.0, 10e3, (15.0, 120.0)),    # stable, torsional (decay time ~80 s)
    (30.0, 20e3, (15.0, 120.0)),    # stable, torsional
    (60.0, 40e3, (15.0, 120.0)),    # unstable above the upper W0 boundary (torsional)
    (40.0, 100e3, (10.0, 60.0)),    # unstable, torsional, faster
])
def test_torsional_growth_rate_matches_dominant_root(omega, wob, t_window):
    params = DrillStringParams(**{"operating.omega": omega, "operating.wob": wob,
                                  "simulation.bit_speed_perturbation": 1e-4})
    linear = analyze_point(params)
    result = simulate(params, t_window[1], output_interval=0.02)
    rate = envelope_rate(result.time, result.bit_speed - omega, *t_window)
    assert abs(rate - linear.growth_rate) <= 0.10 * abs(linear.growth_rate), (
        f"(Omega, W0) = ({omega}, {wob}): nonlinear rate {rate:.5f} 1/s vs linear {linear.growth_rate:.5f} 1/s")
    # the nonlinear run stayed in the small-disturbance regime
    assert not result.stuck.any() and not result.off_bottom.any()


@pytest.mark.slow
def test_axial_growth_rate_below_the_low_speed_boundary():
    params = DrillStringParams(**{"operating.omega": 10.0, "operating.wob": 30e3,
                                  "simulation.bit_speed_perturbation": 0.0,
                                  "simulation.bit_velocity_perturbation": 1e-7})
    linear = analyze_point(params)
    assert linear.growth_rate > 1.0   # a fast axial instability (bit bounce when grown)
    result = simulate(params, 4.0, output_interval=0.002)
    dev = result.bit_velocity - linear_model_v0(params)
    small = np.abs(dev) < 3e-3   # linear regime: well below V0 = 6.2 mm/s
    t_stop = result.time[np.argmin(small)] if not small.all() else result.time[-1]
    rate = envelope_rate(result.time, dev, 0.8, t_stop)
    assert abs(rate - linear.growth_rate) <= 0.10 * abs(linear.growth_rate), (
        f"nonlinear rate {rate:.4f} 1/s vs linear {linear.growth_rate:.4f} 1/s")
