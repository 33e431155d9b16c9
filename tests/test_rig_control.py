"""Unit tests of the rig-control laws (plain Python, no FMI, no drill string).

Each law is held to a closed-form response: the sampled PI's integral and torque, the
clamping anti-windup at the motor limit, the soft-speed top drive's impedance
k_p + i (w J - k_i / w) at a tuned frequency, Z-Torque's exponential recovery of the
speed reference, the autodriller's sign, ROP clip and manual mode, and the set-point
tables' interpolation.  Bad settings and inputs must be reported all at once.
"""
import cmath
import json
import math

import pytest

from rig_control import LAWS, ControlInputError, ControlSettingError
from rig_control.autodriller import Autodriller
from rig_control.pi import PISpeedController, pi_update
from rig_control.setpoints import SetpointSource, interpolate, parse_table
from rig_control.soft_speed import SoftSpeedController
from rig_control.z_torque import ZTorqueController


def speed_inputs(setpoint, speed):
    return {"speed_setpoint": setpoint, "surface_speed": speed}


# --- the contract ---------------------------------------------------------------------
def test_registry_names_ports_and_defaults():
    assert set(LAWS) == {"pi", "soft_speed", "z_torque", "autodriller", "setpoints", "supervised_speed", "supervisor"}
    for name, cls in LAWS.items():
        assert cls.name == name and cls.description
        for port in cls.inputs + cls.outputs:
            assert port.unit and port.description
        assert cls.check_settings({}) == [], name          # the defaults are valid
        law = cls()
        y0 = law.initial_outputs({p.name: p.start for p in cls.inputs}, t0=0.0)
        assert set(y0) == {p.name for p in cls.outputs}
        assert all(math.isfinite(v) for v in y0.values())


def test_settings_errors_are_collected_naming_law_setting_value_unit_range():
    with pytest.raises(ControlSettingError) as e:
        PISpeedController(kp=-1.0, ki=float("nan"), torque_limit=0.0, gain=3.0)
    err = e.value
    assert err.law == "pi" and len(err.problems) == 4
    text = str(err)
    assert "pi.kp = -1.0 N.m.s/rad: allowed is a finite number in [0, inf) N.m.s/rad" in text
    assert "pi.ki = nan N.m/rad" in text and "non-finite" in text
    assert "pi.torque_limit = 0.0 N.m: allowed is a finite number in (0, inf) N.m" in text
    assert "pi.gain: unknown setting" in text
    # cross-setting checks join the same list
    problems = Autodriller.check_settings({"kp": 0.0, "ki": 0.0, "rop_limit": -1.0})
    assert len(problems) == 2 and any("at least one gain" in p for p in problems)
    problems = PISpeedController.check_settings({"initial_torque": 5e4})
    assert problems == ["pi.initial_torque = 50000.0 N.m: allowed is a finite number in "
                        "[-40000, 40000] N.m (within +-torque_limit)"]
    problems = ZTorqueController.check_settings({"lowpass_time": 20.0, "impedance": 0.0, "kp": True})
    assert len(problems) == 3
    problems = SetpointSource.check_settings({"speed_table": "0 1; 2", "wob_table": "", "hoist_table": 4})
    assert len(problems) == 3
    assert any(p.startswith("setpoints.speed_table = '0 1; 2'") and "entry 2 '2'" in p for p in problems)
    assert any(p.startswith("setpoints.hoist_table = 4 m/s: must be a string") for p in problems)


def test_inputs_and_step_errors_are_collected():
    law = PISpeedController(initial_torque=0.0)
    with pytest.raises(ControlInputError) as e:
        law.step(0.0, 0.0, {"speed_setpoint": float("nan"), "omega": 1.0})
    text = str(e.value)
    assert len(e.value.problems) == 4
    assert "step size dt = 0.0 s" in text and "input speed_setpoint = nan rad/s" in text
    assert "input surface_speed [rad/s] is missing" in text and "unknown input 'omega'" in text
    with pytest.raises(ControlInputError, match="input surface_speed = inf rad/s: must be a finite number"):
        law.step(0.0, 0.01, speed_inputs(1.0, float("inf")))
    with pytest.raises(ControlInputError, match="must be a finite number"):
        law.step(0.0, 0.01, speed_inputs("1", 0.0))
    assert law.get_state()["state"] == {"integral": 0.0, "torque": 0.0}   # nothing happened


def test_state_round_trip_is_json_and_reproduces_the_run():
    law = ZTorqueController(lowpass_time=0.05, initial_torque=0.0)
    rows = [(t * 0.01, 20.0, 19.0 + math.sin(t * 0.05), 4000.0 + 100 * math.cos(t * 0.03)) for t in range(400)]
    for t, s, w, tq in rows[:200]:
        law.step(t, 0.01, {"speed_setpoint": s, "surface_speed": w, "surface_torque": tq})
    saved = json.loads(json.dumps(law.get_state()))
    first = [law.step(t, 0.01, {"speed_setpoint": s, "surface_speed": w, "surface_torque": tq})
             for t, s, w, tq in rows[200:]]
    law.set_state(saved)
    again = [law.step(t, 0.01, {"speed_setpoint": s, "surface_speed": w, "surface_torque": tq})
             for t, s, w, tq in rows[200:]]
    assert first == again
    with pytest.raises(ValueError, match="not 'z_torque'"):
        law.set_state(PISpeedController().get_state())
    bad = dict(saved, state=dict(saved["state"], integral=float("nan")))
    with pytest.raises(ValueError, match="integral = nan"):
        law.set_state(bad)
    law.reset()
    assert law.get_state()["state"]["integral"] == 0.0


# --- PI -----------------------------------------------------------------------------
def test_pi_step_response_integral_and_torque_closed_form():
    kp, ki, dt, e = 2000.0, 500.0, 0.01, 0.5
    law = PISpeedController(kp=kp, ki=ki, torque_limit=1e9, initial_torque=0.0)
    for n in range(1, 301):
        y = law.step((n - 1) * dt, dt, speed_inputs(10.0, 10.0 - e))
        # I(t_n) = n e dt exactly under the zero-order hold; T = kp e + ki I
        assert law.get_state()["state"]["integral"] == pytest.approx(n * e * dt, rel=1e-12)
        assert y["top_drive_torque"] == pytest.approx(kp * e + ki * n * e * dt, rel=1e-12)


def test_pi_torque_is_clipped_to_the_motor_limit_both_ways():
    law = PISpeedController(kp=1e5, ki=0.0, torque_limit=4e4, initial_torque=0.0)
    assert law.step(0, 0.01, speed_inputs(20.0, 0.0))["top_drive_torque"] == 4e4
    assert law.step(0.01, 0.01, speed_inputs(0.0, 20.0))["top_drive_torque"] == -4e4
    assert law.step(0.02, 0.01, speed_inputs(20.0, 19.9))["top_drive_torque"] == pytest.approx(1e4)


def test_pi_anti_windup_holds_the_integral_at_the_limit():
    # kp = 0, ki = 1000, limit 5000, error 1 rad/s: unclipped torque 1000 t; saturation at t = 5 s
    law = PISpeedController(kp=0.0, ki=1000.0, torque_limit=5000.0, initial_torque=0.0)
    dt = 0.01
    for n in range(10000):                        # 100 s in saturation (no windup: integral 5, not 100)
        y = law.step(n * dt, dt, speed_inputs(1.0, 0.0))
    assert y["top_drive_torque"] == pytest.approx(5000.0, rel=1e-12)
    assert law.get_state()["state"]["integral"] == pytest.approx(5.0, rel=1e-12)
    # the error reverses: the torque leaves the limit at the very next step
    y = law.step(100.0, dt, speed_inputs(0.0, 1.0))
    assert y["top_drive_torque"] == pytest.approx(5000.0 - 1000.0 * dt, abs=1000.0 * dt + 1e-9)
    assert y["top_drive_torque"] < 5000.0 - 500.0 * dt
    # the plain helper, both limits
    integral, u = pi_update(0.0, -1.0, 1.0, 0.0, 10.0, -5.0, 5.0)
    assert (integral, u) == (-0.5, -5.0)          # integrates only up to the limit: -10 would be beyond
    assert pi_update(0.0, 1.0, 1.0, 10.0, 10.0, -5.0, 5.0) == (0.0, 5.0)   # kp e alone beyond: frozen
    assert pi_update(0.2, 0.1, 1.0, 10.0, 10.0, -5.0, 5.0) == pytest.approx((0.3, 4.0))  # within


def test_pi_initial_torque_is_bumpless():
    law = PISpeedController(kp=3e4, ki=1.45e4, initial_torque=4400.0)
    assert law.initial_outputs(speed_inputs(20.0, 20.0))["top_drive_torque"] == 4400.0
    assert law.step(0.0, 0.01, speed_inputs(20.0, 20.0))["top_drive_torque"] == pytest.approx(4400.0)


def _top_drive_response(law, inertia, w, amplitude, t_end, dt):
    """Top drive of inertia J under the law, driven by an external torque a sin(w t) and
    held at speed set-point 0; returns the complex speed response (phasor / torque phasor)
    fitted over the last two periods."""
    speed, t = 0.0, 0.0
    torque = law.initial_outputs(speed_inputs(0.0, 0.0))["top_drive_torque"]
    n, fit_from = int(round(t_end / dt)), t_end - 2 * (2 * math.pi / w)
    acc_c = acc_s = 0.0
    count = 0
    for k in range(n):
        ext = amplitude * math.sin(w * t)
        new_torque = law.step(t, dt, speed_inputs(0.0, speed))["top_drive_torque"]
        speed += dt * (torque + ext) / inertia      # J dw/dt = T_m + T_ext (Jacobi coupling)
        torque = new_torque
        t += dt
        if t >= fit_from:
            acc_s += speed * math.sin(w * t)
            acc_c += speed * math.cos(w * t)
            count += 1
    # speed = A sin + B cos; phasor A + i B against the torque phasor (sin -> 1)
    return complex(2 * acc_s / count, 2 * acc_c / count) / amplitude


def test_soft_speed_top_drive_is_a_matched_damper_at_the_tuned_frequency():
    """At w_s with k_i = w_s^2 J the top drive's impedance k_p + i (w J - k_i/w) is k_p:
    the speed answers the torque in phase with amplitude 1/k_p; off-tuned it is reactive."""
    inertia, ws, kp = 2900.0, 2.5, 1200.0
    law = SoftSpeedController(kp=kp, ki=ws ** 2 * inertia, torque_limit=1e9, initial_torque=0.0)
    dt = 2e-4
    for w in (ws, 2 * ws):
        law.reset()
        mobility = _top_drive_response(law, inertia, w, 1000.0, 60.0, dt)
        expected = 1.0 / complex(kp, w * inertia - ws ** 2 * inertia / w)
        assert abs(mobility - expected) < 0.02 * abs(expected), (w, mobility, expected)
    # at w_s: purely resistive, |Z| = kp
    law.reset()
    mobility = _top_drive_response(law, inertia, ws, 1000.0, 60.0, dt)
    assert abs(cmath.phase(mobility)) < 0.02
    # reflection coefficient for a pipe of impedance Z = kp: (Z_td - Z)/(Z_td + Z) ~ 0
    z_td = 1.0 / mobility
    assert abs((z_td - kp) / (z_td + kp)) < 0.01


# --- Z-Torque -----------------------------------------------------------------------
def test_z_torque_reference_gives_way_to_a_torque_step_and_recovers_with_tau_hp():
    """Torque step dT at t = 0, surface speed held at the set-point, kp only: the torque
    command is kp (w_ref - w) = -kp dT/Z (1 - a)^n, a = 1 - exp(-dt/tau_hp)."""
    kp, z, tau, dt, d_torque = 1e4, 300.0, 2.0, 0.01, 600.0
    law = ZTorqueController(kp=kp, ki=0.0, impedance=z, highpass_time=tau, lowpass_time=0.0,
                            initial_torque_mean=4000.0, initial_torque=0.0)
    inputs = {"speed_setpoint": 20.0, "surface_speed": 20.0, "surface_torque": 4000.0 + d_torque}
    for n in range(800):
        y = law.step(n * dt, dt, inputs)
        expected = -kp * d_torque / z * math.exp(-n * dt / tau)
        assert y["top_drive_torque"] == pytest.approx(expected, rel=1e-9, abs=1e-9)
    # after 4 tau the reference is back within 5 % of the set-point
    assert abs(y["top_drive_torque"]) < 0.05 * kp * d_torque / z


def test_z_torque_matched_speed_follows_minus_torque_over_z():
    """With a very stiff inner loop the top drive speed follows w_set - dT/Z: drive the law
    against a top-drive inertia loaded by an oscillating string torque and check the speed
    deviation is -dT/Z at a frequency well above 1/tau_hp."""
    inertia, z, dt = 2900.0, 300.0, 1e-4
    law = ZTorqueController(kp=3e5, ki=1e5, impedance=z, highpass_time=10.0, lowpass_time=0.0,
                            torque_limit=1e9, initial_torque=0.0, initial_torque_mean=0.0)
    speed, torque, t, w = 20.0, 0.0, 0.0, 2.5
    worst = 0.0
    for k in range(int(round(30.0 / dt))):
        string = 2000.0 * math.sin(w * t)
        new = law.step(t, dt, {"speed_setpoint": 20.0, "surface_speed": speed, "surface_torque": string})
        speed += dt * (torque - string) / inertia
        torque = new["top_drive_torque"]
        t += dt
        if t > 20.0:
            worst = max(worst, abs((speed - 20.0) - (-(2000.0 * math.sin(w * t)) / z)))
    assert worst < 0.05 * 2000.0 / z


# --- autodriller ------------------------------------------------------------------------
def hook(setpoint, measured, hoist=0.0):
    return {"wob_setpoint": setpoint, "hoist_velocity": hoist, "measured_hook_load": measured}


def test_autodriller_sign_rop_clip_and_proportional_value():
    h_off = 5e5
    law = Autodriller(off_bottom_hook_load=h_off, kp=1e-6, ki=0.0, rop_limit=0.05, pickup_limit=0.01,
                      initial_velocity=0.0, filter_time=0.0, tag_fraction=0.0)   # the bare PI
    assert law.wob_estimate(h_off - 3e4) == 3e4
    # WOB estimate 30 kN below a 40 kN set-point: down at kp e = 0.01 m/s
    assert law.step(0, 0.01, hook(4e4, h_off - 3e4))["block_velocity"] == pytest.approx(1e-2)
    # off bottom (estimate 0): down, clipped at the ROP limit
    assert law.step(0.01, 0.01, hook(4e5, h_off))["block_velocity"] == 0.05
    # WOB above the set-point: up, clipped at the pick-up limit
    assert law.step(0.02, 0.01, hook(4e4, h_off - 5e4))["block_velocity"] == pytest.approx(-0.01)
    assert law.step(0.03, 0.01, hook(4e4, h_off - 4e5))["block_velocity"] == -0.01
    no_lift = Autodriller(off_bottom_hook_load=h_off, pickup_limit=0.0)
    assert no_lift.step(0, 0.01, hook(4e4, h_off - 4e5))["block_velocity"] == 0.0


def test_autodriller_integral_closes_the_error_and_does_not_wind_up_off_bottom():
    h_off, ki, dt = 5e5, 1e-6, 0.01
    law = Autodriller(off_bottom_hook_load=h_off, kp=0.0, ki=ki, rop_limit=0.05, initial_velocity=0.0)
    # off bottom for 100 s: clamped at the ROP limit, integral frozen at rop_limit / ki... never beyond
    for n in range(10000):
        y = law.step(n * dt, dt, hook(4e4, h_off))
    assert y["block_velocity"] == pytest.approx(0.05, rel=1e-12)
    assert law.get_state()["state"]["integral"] <= 0.05 / ki + 4e4 * dt
    # tagging bottom with WOB at the set-point: the velocity stays what the integral holds
    y = law.step(100.0, dt, hook(4e4, h_off - 4e4))
    assert y["block_velocity"] <= 0.05 + 1e-12
    # integral response: constant error e -> velocity changes by ki e dt per step
    law2 = Autodriller(off_bottom_hook_load=h_off, kp=0.0, ki=ki, rop_limit=1.0, pickup_limit=1.0,
                       initial_velocity=0.0)
    for n in range(1, 101):
        y = law2.step(n * dt, dt, hook(4e4, h_off - 3e4))
        assert y["block_velocity"] == pytest.approx(ki * 1e4 * n * dt, rel=1e-9)


def test_autodriller_manual_mode_and_bumpless_switch():
    law = Autodriller(off_bottom_hook_load=5e5, kp=1e-6, ki=1e-6, rop_limit=0.05, initial_velocity=0.03)
    on_bottom = 5e5 - 4e4                           # WOB estimate 40 kN, the set-point below
    assert law.initial_outputs(hook(0.0, on_bottom))["block_velocity"] == 0.03
    # manual: follows the hoist command, unclipped (pick-up fast)
    assert law.step(0, 0.01, hook(0.0, on_bottom, hoist=-0.3))["block_velocity"] == -0.3
    assert law.step(0.01, 0.01, hook(-1.0, on_bottom, hoist=0.02))["block_velocity"] == 0.02
    # switch to automatic on bottom, the (filtered) WOB estimate at the set-point: keeps 0.02 m/s
    y = law.step(0.02, 0.01, hook(4e4, on_bottom))
    assert y["block_velocity"] == pytest.approx(0.02, rel=1e-12)
    assert law.get_state()["state"]["approach"] == 0.0


def test_autodriller_filter_is_exact_first_order():
    """The PI acts on the low-passed estimate W_f(n) = W + (W_f(0) - W) exp(-n dt / tau)
    (exact over held steps): kp only, set-point 1 N, so the velocity is kp (1 - W_f)."""
    h_off, tau, dt, kp = 5e5, 2.0, 0.01, 1e-7
    law = Autodriller(off_bottom_hook_load=h_off, kp=kp, ki=0.0, filter_time=tau, tag_fraction=0.0,
                      rop_limit=1.0, pickup_limit=1.0, initial_velocity=0.0)
    law.step(0.0, dt, hook(1.0, h_off - 1e4))        # the first sample starts the filter: 10 kN
    for n in range(1, 301):                          # the estimate steps to 30 kN
        y = law.step(n * dt, dt, hook(1.0, h_off - 3e4))
        w_f = 3e4 + (1e4 - 3e4) * math.exp(-n * dt / tau)
        assert law.get_state()["state"]["wob_filtered"] == pytest.approx(w_f, rel=1e-12)
        assert y["block_velocity"] == pytest.approx(kp * (1.0 - w_f), rel=1e-12)


def test_autodriller_auto_tag_at_the_rop_limit_then_the_pi_from_rest():
    """Off bottom in automatic mode the block runs down at the ROP limit; a one-step spike of
    the raw estimate above the tag level (an axial wave) does not end it; once the filtered
    estimate reaches tag_fraction * set-point the PI starts with its integral at 0."""
    h_off, tau, dt, kp, ki, sp = 5e5, 2.0, 0.01, 5e-7, 1e-7, 4e4
    law = Autodriller(off_bottom_hook_load=h_off, kp=kp, ki=ki, filter_time=tau, tag_fraction=0.1,
                      rop_limit=0.05, pickup_limit=0.05, initial_velocity=0.0)
    for n in range(100):                             # off bottom: estimate 0
        assert law.step(n * dt, dt, hook(sp, h_off))["block_velocity"] == 0.05
    assert law.get_state()["state"]["approach"] == 1.0
    assert law.step(1.0, dt, hook(sp, h_off - 6e3))["block_velocity"] == 0.05   # raw 6 kN > 4 kN
    law.step(1.01, dt, hook(sp, h_off))
    # contact: the raw estimate 30 kN; the filter crosses 4 kN after t* = -tau ln(1 - 4/30)
    w_f0 = law.get_state()["state"]["wob_filtered"]
    t_star = -tau * math.log((3e4 - 4e3) / (3e4 - w_f0))
    n_star = math.ceil(t_star / dt - 1e-9)
    integral = 0.0
    for n in range(1, n_star + 200):
        y = law.step(1.01 + n * dt, dt, hook(sp, h_off - 3e4))
        w_f = 3e4 + (w_f0 - 3e4) * math.exp(-n * dt / tau)
        if n < n_star:
            assert y["block_velocity"] == 0.05, n
        else:
            integral += (sp - w_f) * dt
            assert y["block_velocity"] == pytest.approx(kp * (sp - w_f) + ki * integral, rel=1e-9), n
    assert law.get_state()["state"]["approach"] == 0.0
    # back to manual and to automatic on bottom: no auto-tag, bumpless
    law.step(10.0, dt, hook(0.0, h_off - 3e4, hoist=0.01))
    law.step(10.01, dt, hook(sp, h_off - 3e4))
    assert law.get_state()["state"]["approach"] == 0.0


# --- set-points -----------------------------------------------------------------------
def test_table_parsing_and_interpolation():
    times, values = parse_table("0 0; 10 20; 10 30, ; 20, 10;")
    assert times == (0.0, 10.0, 10.0, 20.0) and values == (0.0, 20.0, 30.0, 10.0)
    f = lambda t: interpolate(times, values, t)      # noqa: E731
    assert f(-5.0) == 0.0 and f(2.5) == 5.0 and f(9.999) == pytest.approx(19.998)
    assert f(10.0) == 30.0 and f(15.0) == 20.0 and f(25.0) == 10.0
    assert interpolate((3.0,), (7.0,), -1.0) == 7.0 == interpolate((3.0,), (7.0,), 9.0)
    for text, msg in [("", "empty"), ("0 1 2", "pair"), ("0 a", "numbers"), ("1 0; 0 1", "non-decreasing"),
                      ("0 1; 0 2; 0 3", "more than two"), ("0 inf", "finite")]:
        with pytest.raises(ValueError, match=msg):
            parse_table(text)


def test_setpoint_source_outputs_follow_the_tables_on_the_clock():
    law = SetpointSource(speed_table="0 0; 10 20", wob_table="0 0; 15 0; 15 44000", hoist_table="0 -0.1; 5 0")
    y0 = law.initial_outputs({}, t0=0.0)
    assert y0 == {"speed_setpoint": 0.0, "wob_setpoint": 0.0, "hoist_velocity": -0.1}
    dt, y = 0.01, None
    for n in range(2000):
        y = law.step(n * dt, dt, {})
        t = (n + 1) * dt
        assert y["speed_setpoint"] == pytest.approx(min(2.0 * t, 20.0), abs=1e-9)
        assert y["wob_setpoint"] == (0.0 if t < 15.0 - 1e-9 else 44000.0) or abs(t - 15.0) < 1e-6
        assert y["hoist_velocity"] == pytest.approx(min(-0.1 + 0.02 * t, 0.0), abs=1e-9)
    assert law.get_state()["state"]["time"] == pytest.approx(20.0)
    late = SetpointSource(speed_table="0 0; 10 20")
    assert late.initial_outputs({}, t0=5.0)["speed_setpoint"] == 10.0
