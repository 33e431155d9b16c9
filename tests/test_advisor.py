"""The set-point advisor (rig_control.advisor) on a chart of the default string."""
import math

import pytest

from drillstring import DrillStringParams
from drillstring_stability import analyze_point
from drillstring_stability.advisor_map import stability_map
from rig_control.advisor import Advisor
from rig_control.base import ControlSettingError

LIMITS = dict(omega_min=5.0, omega_max=60.0, wob_min=10e3, wob_max=80e3)


@pytest.fixture(scope="module")
def chart():
    return stability_map(DrillStringParams(), 5.0, 60.0, 10e3, 80e3, n_omega=23, n_wob=29)


def test_a_stable_request_passes_unchanged(chart):
    adv = Advisor(chart, **LIMITS, margin=1e-3)
    omega, wob, g = adv.advise(30.0, 20e3)
    assert (omega, wob) == (30.0, 20e3) and g <= -1e-3
    assert g == pytest.approx(analyze_point(DrillStringParams(**{"operating.omega": 30.0,
                                                                 "operating.wob": 20e3})).growth_rate, abs=1e-3)


def test_an_unstable_request_moves_to_the_fastest_stable_point_below_it(chart):
    adv = Advisor(chart, **LIMITS, margin=1e-3)
    request = (40.0, 60e3)
    assert analyze_point(DrillStringParams(**{"operating.omega": 40.0, "operating.wob": 60e3})).growth_rate > 0
    omega, wob, g = adv.advise(*request)
    assert omega <= 40.0 and wob <= 60e3 and g <= -1e-3
    # it is linearly stable there by the chart's own method, and no stable node below the
    # request drills faster
    exact = analyze_point(DrillStringParams(**{"operating.omega": omega, "operating.wob": wob}))
    assert exact.growth_rate < 0
    rop = adv.rate_of_penetration(omega, wob)
    for i, w in enumerate(chart["wob"]):
        for j, om in enumerate(chart["omega"]):
            gij = chart["growth_rate"][i][j]
            if om <= 40.0 and w <= 60e3 and gij <= -1e-3 and w >= 10e3 and om >= 5.0:
                assert adv.rate_of_penetration(om, w) <= rop * (1 + 1e-12)
    # ROP: d0 Omega / 2 pi with d0 = (W - sigma a l) / (a eps zeta) (Eqs. 18, 58)
    p = DrillStringParams()
    d0 = (wob - 60e6 * p.bit.radius * p.bit.wear_flat_length) / (p.bit.radius * 60e6 * 0.6)
    assert rop == pytest.approx(d0 * omega / (2 * math.pi))


def test_set_points_move_at_bounded_rates_and_reach_the_target(chart):
    adv = Advisor(chart, **LIMITS, omega_rate=0.5, wob_rate=1e3, initial_speed=20.0, initial_wob=44e3)
    target = adv.advise(40.0, 60e3)
    y = adv.initial_outputs({"requested_speed": 40.0, "requested_wob": 60e3})
    prev = (y["speed_setpoint"], y["wob_setpoint"])
    for k in range(600):
        y = adv.step(0.1 * k, 0.1, {"requested_speed": 40.0, "requested_wob": 60e3})
        assert abs(y["speed_setpoint"] - prev[0]) <= 0.05 + 1e-12
        assert abs(y["wob_setpoint"] - prev[1]) <= 100.0 + 1e-9
        prev = (y["speed_setpoint"], y["wob_setpoint"])
    assert prev == (target[0], target[1])


def test_no_stable_point_within_the_limits_is_reported_and_passes_the_request(chart):
    adv = Advisor(chart, omega_min=5.0, omega_max=12.0, wob_min=50e3, wob_max=80e3)
    assert "no point with growth rate" in adv.warning and "omega [5, 12] rad/s" in adv.warning
    assert "chart: omega [5, 60] rad/s" in adv.warning
    assert adv.advise(10.0, 60e3)[:2] == (10.0, 60e3)


def test_bad_settings_and_charts_are_reported_at_once(chart):
    with pytest.raises(ControlSettingError) as err:
        Advisor(chart, omega_min=50.0, omega_max=40.0, wob_rate=-1.0)
    text = str(err.value)
    assert "advisor.omega_min = 50.0 rad/s: must be below advisor.omega_max = 40.0 rad/s" in text
    assert "advisor.wob_rate = -1.0 N/s" in text
    with pytest.raises(ControlSettingError, match="chart has no 'growth_rate'"):
        Advisor({"omega": [1, 2], "wob": [1, 2], "cut_force": 1.0, "friction_load": 0.0})


# --- the default margin (issue 15 point 1) ------------------------------------------------

@pytest.fixture(scope="module")
def rig_chart():
    """The chart the rig's advisor steers by: the stiff PI speed loop on the top drive."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmu_src"))
    from drillrig import rig_parameters

    values = rig_parameters("pi", "drill", None, 40.0, 60e3, advisor=True, start=(20.0, 44e3))
    return stability_map(DrillStringParams(values["drillstring"]), 5.0, 60.0, 10e3, 80e3, n_omega=31, n_wob=31)


def test_the_default_margin_and_the_drillers_minute():
    from rig_control.advisor import DEFAULT_MARGIN, DRILLER_MARGIN, decay_time

    assert DRILLER_MARGIN == pytest.approx(math.log(10) / 60.0) and DRILLER_MARGIN == pytest.approx(0.0384, abs=1e-4)
    assert {s.name: s.default for s in Advisor.settings}["margin"] == DEFAULT_MARGIN == 5e-3
    assert decay_time(-DRILLER_MARGIN) == pytest.approx(60.0)
    assert decay_time(-DEFAULT_MARGIN) == pytest.approx(460.5, abs=0.1)
    assert decay_time(1e-3) == pytest.approx(-2302.6, abs=0.1)     # grows tenfold in 2303 s
    assert decay_time(0.0) == 0.0 and decay_time(math.nan) == 0.0


def test_the_stiff_pi_rig_chart_never_decays_within_a_minute(rig_chart):
    """The analysis behind the default: with the stiff PI no point within the rig limits
    meets the driller's minute; the best is about -0.0136 1/s at the lowest WOB."""
    from rig_control.advisor import DRILLER_MARGIN

    best = min(g for row in rig_chart["growth_rate"] for g in row if g == g)
    assert best == pytest.approx(-0.0136, abs=5e-4) and best > -DRILLER_MARGIN
    assert "speed_loop" in rig_chart["top_boundary"]
    adv = Advisor(rig_chart, margin=DRILLER_MARGIN)
    assert "no point with growth rate <= -0.0383" in adv.warning


def test_the_default_advisor_target_on_the_rig_chart(rig_chart):
    """The README's request (40 rad/s, 60 kN): the default margin's target, its growth rate
    (<= -margin, by the chart and by the point analysis) and its time to a tenth."""
    from rig_control.advisor import DEFAULT_MARGIN

    adv = Advisor(rig_chart)
    omega, wob, g = adv.advise(40.0, 60e3)
    assert (omega, wob) == pytest.approx((38.0, 24e3), abs=1e-6)
    assert g <= -DEFAULT_MARGIN and g == pytest.approx(-0.00522, abs=5e-5)
    assert adv.rate_of_penetration(omega, wob) * 3600 == pytest.approx(90.9, abs=0.1)
    y = adv.initial_outputs({"requested_speed": 40.0, "requested_wob": 60e3})
    for k in range(300):
        y = adv.step(0.1 * k, 0.1, {"requested_speed": 40.0, "requested_wob": 60e3})
    assert y["advised_growth_rate"] == g
    assert y["advised_decay_time"] == pytest.approx(math.log(10) / -g) and 400.0 < y["advised_decay_time"] < 461.0
    # every margin's target is as damped as asked
    for margin in (1e-3, 3e-3, 5e-3, 1e-2):
        assert Advisor(rig_chart, margin=margin).advise(40.0, 60e3)[2] <= -margin
