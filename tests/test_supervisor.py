"""The stick-slip supervisor (rig_control.supervisor, .stick_slip), the two-gain top drive
(rig_control.supervised_speed) and drillrig's rescue point, on the plain-Python rig loop."""
from __future__ import annotations

import math

import pytest
from drillstring import DrillStringParams
from rig_control import LAWS, ControlSettingError, tuning
from rig_loop import run_rig

from drillrig.rescue import read_map, rescue_point

PARAMS = DrillStringParams()
TORQUE = PARAMS.replace(**{"top_drive.mode": "torque"})


def _rescue_run(t_end=120.0, params=PARAMS, **supervisor):
    torque = params.replace(**{"top_drive.mode": "torque"})
    return run_rig(params, t_end, speed_law=LAWS["supervised_speed"](**tuning.supervised_speed_settings(torque)),
                   supervisor=LAWS["supervisor"](**tuning.supervisor_settings(torque, **supervisor)))


@pytest.fixture(scope="module")
def rescued():
    return _rescue_run()


@pytest.fixture(scope="module")
def monitored():
    return _rescue_run(enabled=False)


def test_the_supervisor_ends_the_stiff_pis_stick_slip(rescued, monitored):
    # the numbers (the plain loop; tests/test_run_rig.py has the SSP in both engines)
    assert rescued.severity(100.0, 120.0) < 0.05
    assert monitored.severity(100.0, 120.0) > 0.8
    detected = rescued.series["supervisor.detection_time"][-1]
    assert 10.0 < detected < 20.0                      # a full window and the hold time of stick-slip
    last_stuck = max(t for t, s in zip(rescued.time, rescued.stuck) if s)
    assert last_stuck < detected + 60.0
    assert rescued.severity(detected + 30.0, detected + 60.0) < 0.05
    assert monitored.series["supervisor.detection_time"][-1] == detected    # it sees the same, acts not
    assert not any(monitored.series["supervisor.soft_mode"])


def test_the_surface_estimate_reads_the_bits_stick_slip(monitored):
    # what the rig measures (surface torque and speed), not the bit: 1.04-1.13 where the
    # bit's own severity is 0.98-1.03
    est = [v for t, v in zip(monitored.time, monitored.series["supervisor.stick_slip_estimate"]) if t >= 20.0]
    assert 0.9 < min(est) and max(est) < 1.25
    assert monitored.severity(20.0, 120.0) == pytest.approx(1.0, abs=0.05)


def test_a_smooth_rig_is_left_alone():
    # steady drilling at the default point under the stiff PI: nothing to detect
    run = _rescue_run(60.0, params=PARAMS.replace(**{"simulation.bit_speed_perturbation": 0.0}))
    assert max(run.series["supervisor.stick_slip_estimate"]) < 0.05
    assert run.series["supervisor.detection_time"][-1] == -1.0 and not any(run.series["supervisor.soft_mode"])
    assert run.severity(40.0, 60.0) < 0.01


def test_a_rescue_point_moves_the_setpoints_at_the_bounded_rate():
    run = _rescue_run(40.0, rescue_speed=15.0, rescue_wob=40e3)
    detected = run.series["supervisor.detection_time"][-1]
    speed, wob = run.series["supervisor.speed_setpoint"], run.series["supervisor.wob_setpoint"]
    k = min(range(len(run.time)), key=lambda i: abs(run.time[i] - (detected + 2.0)))
    assert speed[k] == pytest.approx(20.0 - 2.0, abs=0.011)          # 1 rad/s2 toward 15 rad/s
    assert speed[-1] == 15.0 and wob[-1] == 40e3                     # 2 kN/s: there after 2 s
    assert run.speed_setpoint[-1] == 20.0                            # the request is unchanged


def test_in_stiff_mode_the_supervised_top_drive_is_the_pi_bitwise():
    stiff = tuning.pi_settings(TORQUE)
    a = LAWS["supervised_speed"](**tuning.supervised_speed_settings(TORQUE))
    b = LAWS["pi"](**stiff)
    for k in range(500):
        e = 20.0 + 0.4 * math.sin(0.07 * k)
        ya = a.step(k * 0.01, 0.01, {"speed_setpoint": 20.0, "surface_speed": e, "soft_mode": False})
        yb = b.step(k * 0.01, 0.01, {"speed_setpoint": 20.0, "surface_speed": e})
        assert ya == yb


def test_the_switch_to_soft_gains_is_bumpless():
    s = tuning.supervised_speed_settings(TORQUE)
    law = LAWS["supervised_speed"](**s)
    inputs = {"speed_setpoint": 20.0, "surface_speed": 19.9, "soft_mode": False}
    before = law.step(0.0, 0.01, inputs)["top_drive_torque"]
    after = law.step(0.01, 0.01, {**inputs, "soft_mode": True})["top_drive_torque"]
    # the integral rebased on the torque in use: only the soft integral's step is added
    assert after == pytest.approx(before + s["soft_ki"] * 0.1 * 0.01, rel=1e-12)


def test_bad_supervisor_settings_are_named_with_unit_and_range():
    with pytest.raises(ControlSettingError) as err:
        LAWS["supervisor"](window=0.0, torsional_stiffness=-1.0)
    text = "\n".join(err.value.problems)
    assert "supervisor.window = 0.0 s" in text and "supervisor.torsional_stiffness = -1.0 N.m/rad" in text


def test_supervisor_state_round_trip_continues_bitwise():
    law = LAWS["supervisor"](window=0.5, hold_time=0.2)
    u = [{"requested_speed": 20.0, "requested_wob": 44e3, "surface_speed": 20.0,
          "surface_torque": 5e3 + 4e3 * math.sin(0.08 * k)} for k in range(300)]
    for k in range(150):
        law.step(k * 0.01, 0.01, u[k])
    other = LAWS["supervisor"](window=0.5, hold_time=0.2)
    other.set_state(law.get_state())
    assert [law.step(k * 0.01, 0.01, u[k]) for k in range(150, 300)] == \
           [other.step(k * 0.01, 0.01, u[k]) for k in range(150, 300)]


def test_the_supervisors_tuning_comes_from_the_schema():
    s = tuning.supervisor_settings(PARAMS)
    assert s["torsional_stiffness"] == pytest.approx(752.318, rel=1e-5)       # pipe and collars in series
    assert s["window"] == pytest.approx(4 * 2 * math.pi / 2.4966, rel=1e-3)   # four stick-slip periods
    assert s["filter_time"] == pytest.approx(0.5 / 2.4966, rel=1e-3)


# --- where the severity map says so -------------------------------------------------------
def _map(tmp_path, cells):
    path = tmp_path / "severity.csv"
    lines = ["omega,wob,status,severity,mean_rop"] + [f"{o},{w},ok,{s},{r}" for o, w, s, r in cells]
    path.write_text("\n".join(lines) + "\n")
    return read_map(path)


def test_the_request_is_kept_where_the_map_is_smooth(tmp_path):
    rows = _map(tmp_path, [(20, 44e3, 0.001, 0.03), (30, 44e3, 0.9, 0.04)])
    assert rescue_point(rows, 20.0, 44e3) is None


def test_a_stick_slip_request_moves_to_the_fastest_smooth_point_below_it(tmp_path):
    rows = _map(tmp_path, [(20, 44e3, 0.001, 0.03), (20, 60e3, 0.01, 0.035), (40, 60e3, 0.9, 0.06),
                           (40, 44e3, 0.02, 0.05), (50, 30e3, 0.0, 0.07)])
    assert rescue_point(rows, 40.0, 60e3) == (40.0, 44e3)        # 50 rad/s asks more speed than requested


def test_a_map_without_its_columns_is_refused_by_name(tmp_path):
    path = tmp_path / "chart.csv"
    path.write_text("omega,wob,growth_rate\n20,44000,-0.01\n")
    with pytest.raises(ValueError, match="chart.csv: not a severity map \\(no column severity, mean_rop\\)"):
        read_map(path)
