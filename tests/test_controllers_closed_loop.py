"""Closed-loop physics: the drill-string Simulator against the rig-control laws (no FMI).

The loop (``tests/rig_loop.py``) is a fixed-step Jacobi master, 10 ms communication step
unless a test says otherwise; the string runs with ``top_drive.mode = 'torque'`` under a
speed law and ``hoisting.mode = 'block_velocity'`` under the autodriller; every law takes
its settings from :mod:`rig_control.tuning` (the string's own schema parameters).  The
bit starts at rest (``simulation.bit_speed_perturbation = -1``, the schema default).
Severity is (max - min) / (2 mean) of the bit speed over 40-60 s.
"""
import math

import pytest

from drillstring.params import DrillStringParams
from drillstring.simulator import Simulator
from rig_control import LAWS, tuning
from rig_loop import run_rig

DEFAULT = DrillStringParams()
OMEGA = DEFAULT.operating.omega
#: linearly unstable (speed-mode chart): growth rate about +0.018 1/s at 20 rad/s, 80 kN
UNSTABLE = DEFAULT.replace(**{"operating.wob": 80e3})


def speed_run(params, name, t_end=60.0, step=0.01):
    settings = getattr(tuning, f"{name}_settings")(params)
    return run_rig(params, t_end, step=step, speed_law=LAWS[name](**settings))


# --- tunings: which schema fields, checked against closed forms ---------------------------
def test_tunings_follow_the_schema_fields():
    p = DEFAULT
    z = math.pi / 32 * (0.127 ** 4 - 0.108 ** 4) * math.sqrt(77e9 * 8000.0)
    assert tuning.pipe_impedance(p) == pytest.approx(z, rel=1e-12) == pytest.approx(302.376, rel=1e-5)
    # first torsional frequency, top held: J1 = J2 tan(k L1) tan(k L2), w = k sqrt(G / rho)
    from scipy.optimize import brentq
    j1, j2 = (math.pi / 32 * (o ** 4 - i ** 4) for o, i in ((0.127, 0.108), (0.1524, 0.0572)))
    k = brentq(lambda k: j1 * math.cos(k * 1200) * math.cos(k * 200) - j2 * math.sin(k * 1200) * math.sin(k * 200),
               1e-9, math.pi / 2400)
    ws = k * math.sqrt(77e9 / 8000.0)
    assert tuning.stick_slip_frequency(p) == pytest.approx(ws, rel=1e-9)
    soft = tuning.soft_speed_settings(p)
    assert soft["ki"] == pytest.approx(ws ** 2 * 2900.0, rel=1e-9)
    assert soft["kp"] == pytest.approx(tuning.SOFT_SPEED_KP_FACTOR * z, rel=1e-12)
    heavy = p.replace(**{"top_drive.inertia": 5800.0, "top_drive.torque_limit": 60e3})
    assert tuning.soft_speed_settings(heavy)["ki"] == pytest.approx(2 * soft["ki"], rel=1e-12)
    assert tuning.pi_settings(heavy)["kp"] == pytest.approx(2 * tuning.pi_settings(p)["kp"], rel=1e-12)
    assert tuning.pi_settings(heavy)["torque_limit"] == 60e3
    # Z-Torque's impedance follows the pipe diameters
    thin = p.replace(**{"geometry.pipe_inner_diameter": 0.1})
    assert tuning.z_torque_settings(thin)["impedance"] > tuning.z_torque_settings(p)["impedance"]
    assert tuning.z_torque_settings(p)["initial_torque_mean"] == pytest.approx(
        Simulator(p).steady.surface_torque, rel=1e-12)


def test_law_defaults_are_the_tunings_at_the_schema_defaults():
    for name, settings in tuning.all_settings(DEFAULT).items():
        cls = LAWS[name]
        assert cls.check_settings(settings) == [], name
        for key, value in settings.items():
            default = cls.setting(key).default
            if isinstance(value, str):
                assert cls(**{key: value}).settings[key] == value
            else:
                assert default == pytest.approx(value, rel=1e-3), (name, key)


def test_autodriller_tuning_places_the_filtered_wob_loop_at_a_triple_pole():
    """tau = 10 / w_s; the characteristic polynomial of the linearised loop,
    tau s^3 + (1 + a tau) s^2 + (a + k_eff k_p) s + k_eff k_i, has the triple root -p."""
    import numpy as np
    from drillstring.model import bit_rock_constants
    for omega, wob in [(20.0, 44e3), (30.0, 25e3), (34.0, 31e3), (5.0, 80e3)]:
        p = DEFAULT.replace(**{"operating.omega": omega, "operating.wob": wob})
        d = tuning.autodriller_poles(p)
        st = Simulator(p).steady
        assert d["beta"] == pytest.approx(st.penetration_rate / (wob - bit_rock_constants(p).friction_force),
                                          rel=1e-12)
        assert d["k_eff"] == pytest.approx(tuning.axial_stiffness(p), rel=1e-12)
        assert d["filter_time"] == pytest.approx(10.0 / tuning.stick_slip_frequency(p), rel=1e-12)
        tau, a, k = d["filter_time"], d["a"], d["k_eff"]
        roots = np.roots([tau, 1 + a * tau, a + k * d["kp"], k * d["ki"]])
        assert np.all(np.abs(roots + d["pole"]) < 1e-3 * d["pole"]), (omega, wob, roots)
        assert d["kp"] > 0.0 and d["ki"] > 0.0
        s = tuning.autodriller_settings(p)
        assert (s["kp"], s["ki"], s["filter_time"], s["tag_fraction"]) == (d["kp"], d["ki"], tau, 0.1)
    d = tuning.autodriller_poles(DEFAULT)                # the numbers tuning's docstring quotes
    assert (d["filter_time"], d["pole"], d["kp"], d["ki"]) == pytest.approx((4.006, 0.2328, 3.694e-7, 9.218e-8),
                                                                            rel=1e-3)


def test_off_bottom_hook_load_is_what_the_deadline_reads_hanging():
    """The autodriller's zero: off_bottom_hook_load = M g - steady mud drag, the string's
    weight as the model defines it; hanging off bottom with the block held, the measured
    hook load reads it (so the WOB estimate is 0), and in steady drilling the estimate is W0."""
    p = DEFAULT.replace(**{"hoisting.mode": "block_velocity", "hoisting.initial_clearance": 0.5})
    settings = tuning.autodriller_settings(p, on_bottom=False)
    sim = Simulator(p)
    assert settings["off_bottom_hook_load"] == pytest.approx(sim.hanging_weight, rel=1e-12)
    for _ in range(100):
        sim.step(0.01, block_velocity=0.0)
    assert sim.outputs()["off_bottom"]
    assert sim.outputs()["measured_hook_load"] == pytest.approx(settings["off_bottom_hook_load"], rel=1e-3)
    st = Simulator(DEFAULT).steady
    assert settings["off_bottom_hook_load"] - st.hook_load == pytest.approx(DEFAULT.operating.wob, rel=1e-9)
    assert settings["initial_velocity"] == 0.0
    assert tuning.autodriller_settings(DEFAULT)["initial_velocity"] == pytest.approx(st.penetration_rate)


# --- stick-slip and its cures -----------------------------------------------------------
@pytest.mark.slow
def test_stiff_pi_sticks_and_slips_at_the_default_point():
    run = speed_run(DEFAULT, "pi")
    late = run.window("bit_speed", 10.0, 60.0)
    assert min(late) < 0.01 * OMEGA                     # the bit comes to rest, cycle after cycle
    assert sum(run.window("stuck", 10.0, 60.0)) > 0
    assert max(late) > 1.7 * OMEGA                      # measured 40.1 rad/s = 2.0 Omega
    assert run.severity(40.0, 60.0) > 0.9               # measured 0.979
    assert max(abs(t) for t in run.top_drive_torque) <= 40e3


@pytest.mark.slow
@pytest.mark.parametrize("name", ["soft_speed", "z_torque"])
@pytest.mark.parametrize("step", [0.01, 0.001])
def test_soft_speed_and_z_torque_cure_the_default_point(name, step):
    run = speed_run(DEFAULT, name, step=step)
    assert min(run.window("bit_speed", 0.0, 1.0)) == pytest.approx(0.0, abs=1e-9)   # from rest
    severity = run.severity(40.0, 60.0)
    assert severity < 0.2, severity                      # measured <= 0.001 (both, both steps)
    assert run.mean("bit_speed", 40.0, 60.0) == pytest.approx(OMEGA, rel=0.01)
    assert run.mean("surface_speed", 40.0, 60.0) == pytest.approx(OMEGA, rel=0.01)
    assert max(abs(t) for t in run.top_drive_torque) <= 40e3


@pytest.mark.slow
def test_soft_speed_cures_a_linearly_unstable_point():
    from drillstring_stability.analysis import analyze_point
    assert analyze_point(UNSTABLE).growth_rate > 0.0    # +0.0176 1/s, torsional (2.69 rad/s)
    stiff = speed_run(UNSTABLE, "pi").severity(40.0, 60.0)
    soft = speed_run(UNSTABLE, "soft_speed").severity(40.0, 60.0)
    assert stiff > 0.9                                   # measured 0.982: stick-slip
    assert soft < 0.5 * stiff and soft < 0.05            # measured 0.003: cured


# --- autodriller ------------------------------------------------------------------------
@pytest.mark.slow
def test_autodriller_tags_bottom_and_holds_the_wob_set_point():
    """Off bottom by 0.3 m at rest, soft-speed spinning up the string, the autodriller
    lowering the block: it tags bottom and holds the WOB set-point (the model's true WOB)."""
    p = DEFAULT.replace(**{"hoisting.initial_clearance": 0.3})
    ad = LAWS["autodriller"](**tuning.autodriller_settings(p, on_bottom=False))
    speed = LAWS["soft_speed"](**tuning.soft_speed_settings(p))
    run = run_rig(p, 60.0, step=0.01, speed_law=speed, autodriller=ad)
    assert run.off_bottom[0] and not any(run.window("off_bottom", 20.0))
    assert max(run.block_velocity) <= ad.settings["rop_limit"] + 1e-12
    assert run.mean("block_velocity", 0.0, 2.0) == pytest.approx(ad.settings["rop_limit"], rel=0.05)
    wob = run.mean("wob", 40.0, 60.0)
    assert wob == pytest.approx(DEFAULT.operating.wob, rel=0.05)          # measured +0.0002 %
    # in steady drilling the block runs at the rate of penetration
    assert run.mean("block_velocity", 40.0, 60.0) == pytest.approx(
        Simulator(DEFAULT).steady.penetration_rate, rel=0.02)


@pytest.mark.slow
def test_autodriller_holds_the_wob_through_stick_slip():
    """Top drive in speed mode (the top held at Omega), on bottom with the bit at rest:
    stick-slip; the WOB swings by several kN, its mean over the last 20 s stays within 5 %."""
    p = DEFAULT.replace(**{"hoisting.mode": "block_velocity"})
    ad = LAWS["autodriller"](**tuning.autodriller_settings(p))
    run = run_rig(DEFAULT, 60.0, step=0.01, autodriller=ad)
    assert run.severity(40.0, 60.0) > 0.9                # measured 0.999: stick-slip
    swing = max(run.window("wob", 40.0)) - min(run.window("wob", 40.0))
    assert swing > 5e3                                  # measured 12.4 kN
    assert run.mean("wob", 40.0, 60.0) == pytest.approx(DEFAULT.operating.wob, rel=0.05)   # -0.34 %


def _steady_pi_run(omega, wob, autodriller_settings=None, t_end=150.0):
    """The stiff pi (bumpless at the steady surface torque) from steady drilling at
    (omega, wob), bit speed perturbed by 1 %; with the autodriller (its tuning at that point,
    or ``autodriller_settings``) or with the hook load held (``False``)."""
    params = DEFAULT.replace(**{"operating.omega": omega, "operating.wob": wob,
                                "simulation.bit_speed_perturbation": 0.01})
    pt = params.replace(**{"top_drive.mode": "torque", "hoisting.mode": "block_velocity"})
    pi = LAWS["pi"](**{**tuning.pi_settings(pt), "initial_torque": Simulator(pt).steady.surface_torque})
    if autodriller_settings is False:
        return run_rig(params, t_end, step=0.01, speed_law=pi)
    settings = tuning.autodriller_settings(pt) if autodriller_settings is None else autodriller_settings
    return run_rig(params, t_end, step=0.01, speed_law=pi, autodriller=LAWS["autodriller"](**settings))


@pytest.mark.slow
@pytest.mark.parametrize("omega, wob, measured", [(20.0, 44e3, 0.0135), (30.0, 25e3, 0.0051),
                                                  (34.0, 31e3, 0.0096)])
def test_autodriller_keeps_steady_drilling_smooth_under_the_stiff_pi(omega, wob, measured):
    """At linearly stable points the slow, filtered WOB loop leaves steady drilling under the
    stiff pi smooth: a 1 % bit-speed disturbance does not grow over 150 s (measured
    severities 130-150 s in the parameter list; hook load held instead: 0.009 at 20 rad/s,
    44 kN), and the WOB stays at its set-point."""
    run = _steady_pi_run(omega, wob)
    severity = run.severity(130.0, 150.0)
    assert severity < 0.1, severity
    assert severity < 2.0 * run.severity(60.0, 80.0) + 0.005      # not growing
    assert not any(run.window("stuck", 0.0))
    assert run.mean("wob", 130.0, 150.0) == pytest.approx(wob, rel=0.01)      # measured < 0.01 %
    assert run.mean("bit_speed", 130.0, 150.0) == pytest.approx(omega, rel=0.01)


@pytest.mark.slow
def test_a_fast_unfiltered_wob_loop_destabilises_steady_drilling():
    """The contrast: the former tuning, an unfiltered PI placing the WOB loop at a critically
    damped pair of 1 rad/s (k_p = 2 w / k_eff - beta, k_i = w^2 / k_eff), turns the same 1 %
    disturbance at the default point into stick-slip (measured severity 1.03)."""
    pt = DEFAULT.replace(**{"top_drive.mode": "torque", "hoisting.mode": "block_velocity"})
    design = tuning.autodriller_poles(pt)
    fast = {**tuning.autodriller_settings(pt), "kp": 2.0 / design["k_eff"] - design["beta"],
            "ki": 1.0 / design["k_eff"], "filter_time": 0.0, "tag_fraction": 0.0}
    run = _steady_pi_run(OMEGA, DEFAULT.operating.wob, fast)
    assert run.severity(130.0, 150.0) > 0.9
    assert sum(run.window("stuck", 130.0)) > 0


# --- scenarios as data: the set-point source in the loop --------------------------------
def _scenario_run(scenario, t_end):
    """The rig's scenario (``drillrig.scenario_tables`` and its tunings) under soft-speed."""
    from drillrig import rig_parameters
    values = rig_parameters("soft_speed", scenario)
    p = DrillStringParams(values["drillstring"])
    speed = LAWS["soft_speed"](**values["controller"])
    ad = LAWS["autodriller"](**values["autodriller"])
    run = run_rig(p, t_end, step=0.01, speed_law=speed, autodriller=ad,
                  setpoints=LAWS["setpoints"](**values["setpoints"]))
    return p, speed, ad, run


@pytest.mark.slow
def test_startup_scenario_from_the_setpoint_tables():
    """The rig's startup: off bottom by 5 cm at rest; spin up to 20 rad/s over 10 s, block
    held (manual, hoist 0) until 12 s, then the autodriller at 44 kN: auto-tag at the ROP
    limit, then the slow WOB loop brings the WOB up to its set-point from below, smoothly."""
    p, speed, ad, run = _scenario_run("startup", 60.0)
    assert p["hoisting.initial_clearance"] == 0.05
    assert speed.settings["initial_torque"] == 0.0               # hanging at rest
    assert run.speed_setpoint[250] == pytest.approx(5.0)         # ramp, interpolated at t = 2.5 s
    assert max(abs(v) for v in run.window("block_velocity", 0.0, 11.99)) == 0.0  # manual, held
    assert all(run.window("off_bottom", 0.0, 12.0))
    # auto-tag: down at the ROP limit until the (filtered) WOB estimate reaches 10 % of 44 kN
    assert min(run.window("block_velocity", 12.02, 13.0)) == ad.settings["rop_limit"]
    tag = next(t for t, off in zip(run.time, run.off_bottom) if not off)
    assert 12.0 < tag < 14.0                                   # measured 12.93 s
    assert not any(run.window("off_bottom", tag + 1.0))
    assert max(run.window("block_velocity", tag + 2.0)) < ad.settings["rop_limit"]
    assert max(run.window("wob", tag + 1.0)) < 1.02 * 44e3      # from below: measured peak -0.00 %
    late = run.window("wob", 35.0)
    assert min(late) > 0.95 * 44e3                              # within 5 % from 31 s on (measured)
    assert run.mean("wob", 40.0, 60.0) == pytest.approx(44e3, rel=0.05)       # measured -0.35 %
    assert run.severity(40.0, 60.0) < 0.05                                     # measured 0.0014


@pytest.mark.slow
def test_connection_scenario_pick_up_stop_restart_drill():
    """The rig's connection: drill, pick up off bottom (manual hoist 30-32 s), stop rotation
    (33-38 s), rest, restart (42-47 s), the autodriller from 48 s: it tags bottom again and
    the WOB returns to its set-point; soft-speed restarts the rotation."""
    p, speed, ad, run = _scenario_run("connection", 90.0)
    assert run.mean("block_velocity", 30.05, 31.95) == pytest.approx(-0.05, rel=1e-9)   # manual pick-up
    assert all(run.window("off_bottom", 33.0, 48.0))
    stopped = run.window("surface_speed", 39.0, 42.0)                    # torsional ringing decays
    assert max(abs(v) for v in stopped) < 0.05 * 20.0                  # measured 0.84 rad/s
    assert abs(sum(stopped) / len(stopped)) < 0.2                      # stopped
    assert run.mean("surface_speed", 47.0, 48.0) == pytest.approx(20.0, rel=0.1)  # restarted
    assert min(run.window("block_velocity", 48.02, 48.5)) == ad.settings["rop_limit"]   # auto-tag
    assert not any(run.window("off_bottom", 55.0))                    # tagged at 48.7 s (measured)
    assert min(run.window("wob", 70.0)) > 0.95 * 44e3                 # within 5 % from 66 s (measured)
    assert run.mean("wob", 70.0, 90.0) == pytest.approx(44e3, rel=0.05)        # measured -0.78 %
    assert run.severity(70.0, 90.0) < 0.05                                      # measured 0.0041
