"""examples/rig/run_rig.py end to end: the rig SSP under the FMPy master (and Ecos), with the
numbers the rig-control issues ask for (severity, WOB, advisor)."""
import csv
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN_RIG = ROOT / "examples" / "rig" / "run_rig.py"


def run_rig(out: Path, *args, cwd: Path = ROOT) -> dict:
    """Run the runner from ``cwd`` with ``--out out`` (relative to ``cwd`` if relative)."""
    proc = subprocess.run([sys.executable, str(RUN_RIG), *args, "--out", str(out)], cwd=cwd,
                          capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    out = Path(cwd) / out
    summary = json.loads((out / "summary.json").read_text())
    with open(out / "result.csv") as fh:
        rows = list(csv.DictReader(fh))
    summary["_columns"] = list(rows[0])
    summary["_bit_speed"] = np.array([float(r["bit_speed"]) for r in rows])
    summary["_time"] = np.array([float(r["time"]) for r in rows])
    assert (out / "rig.png").stat().st_size > 10_000
    return summary


@pytest.mark.fmu
def test_a_relative_out_directory_is_taken_from_where_the_runner_starts(tmp_path):
    """As the README runs it (``--out out/pi``), from any directory: the co-simulation runs
    in a subprocess started in the output directory."""
    s = run_rig(Path("runs") / "pi", "--controller", "pi", "--scenario", "drill", "--t-end", "3", cwd=tmp_path)
    assert s["_time"][-1] == pytest.approx(3.0) and (tmp_path / "runs" / "pi" / "rig.ssp").is_file()


@pytest.mark.slow
@pytest.mark.fmu
@pytest.mark.parametrize("controller", ["pi", "soft_speed", "z_torque"])
def test_each_controller_at_the_default_point_from_rest(controller, tmp_path):
    s = run_rig(tmp_path, "--controller", controller, "--scenario", "drill", "--t-end", "60")
    assert s["_columns"][:11] == ["time", "bit_speed", "surface_speed", "surface_torque", "top_drive_torque",
                                  "wob", "measured_hook_load", "block_velocity", "stuck", "off_bottom",
                                  "speed_setpoint"]
    omega = 20.0
    if controller == "pi":          # the stiff PI: full stick-slip
        assert s["_bit_speed"].min() < 0.05 and s["_bit_speed"].max() > 1.7 * omega
        assert s["severity"] > 0.8 and s["stick_fraction"] > 0.0
    else:                           # the string's torsional waves absorbed at the top
        assert s["severity"] < 0.2 and s["stick_fraction"] == 0.0
    assert abs(s["mean_wob"] / 44e3 - 1.0) < 0.05          # the autodriller holds the WOB
    assert s["mean_rop"] > 0 and math.isfinite(s["peak_surface_torque"])


@pytest.mark.slow
@pytest.mark.fmu
def test_the_advisor_keeps_the_rig_smooth_where_the_request_is_unstable(tmp_path):
    from drillstring import DrillStringParams
    from drillstring_stability import analyze_point

    assert analyze_point(DrillStringParams(**{"operating.omega": 40.0, "operating.wob": 60e3})).growth_rate > 0
    # a request while drilling: the string drills steadily at the schema's point when it comes
    common = ("--controller", "pi", "--scenario", "drill", "--omega", "40", "--wob", "60e3", "--t-end", "300")
    off = run_rig(tmp_path / "off", *common, "--advisor", "off")
    on = run_rig(tmp_path / "on", *common, "--advisor", "on")
    assert off["severity"] > 0.4                     # the torsional vibration grows
    # the default margin (5e-3 1/s): the move's oscillation fades (issue 15: < 0.005; 0.018
    # with the former 1e-3), at (38 rad/s, 24 kN), 91 m/h (124 m/h with 1e-3)
    assert on["severity"] < 0.005 and on["stick_fraction"] == 0.0
    assert (on["advised"]["omega"], on["advised"]["wob"]) == pytest.approx((38.0, 24e3), abs=1e-6)
    assert on["mean_rop_m_per_h"] == pytest.approx(90.9, abs=2.0)
    assert on["advised"]["growth_rate"] <= -5e-3
    assert on["advised"]["decay_time"] == pytest.approx(math.log(10) / -on["advised"]["growth_rate"])
    assert on["advised"]["decay_time"] < 461.0
    advised = on["advised"]
    assert advised["omega"] <= 40.0 and advised["wob"] <= 60e3
    point = analyze_point(DrillStringParams(**{"operating.omega": advised["omega"],
                                               "operating.wob": advised["wob"]}))
    assert point.growth_rate < 0
    assert 0.0 < on["rop_loss"] < 1.0 and on["mean_rop"] > 0
    assert (tmp_path / "on" / "setpoint_path.png").stat().st_size > 10_000
    assert on["start"] == "steady"


@pytest.mark.slow
@pytest.mark.fmu
def test_ecos_runs_the_same_rig(tmp_path):
    fmpy = run_rig(tmp_path / "fmpy", "--controller", "soft_speed", "--t-end", "10")
    ecos = run_rig(tmp_path / "ecos", "--controller", "soft_speed", "--t-end", "10", "--engine", "ecos")
    np.testing.assert_allclose(ecos["_time"], fmpy["_time"], atol=1e-9)
    # Ecos' CSV holds 6 decimals
    np.testing.assert_allclose(ecos["_bit_speed"], fmpy["_bit_speed"], rtol=0, atol=2e-6)


@pytest.mark.slow
@pytest.mark.fmu
@pytest.mark.parametrize("scenario, t_end", [("startup", 60), ("connection", 90)])
def test_startup_and_connection_scenarios_run_through_the_rig(scenario, t_end, tmp_path):
    """Off bottom and not turning for part of the run: every output stays finite (the
    margin is held while there is no steady cutting) and the WOB returns to its set-point."""
    s = run_rig(tmp_path, "--controller", "soft_speed", "--scenario", scenario, "--t-end", str(t_end))
    with open(tmp_path / "result.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert all(math.isfinite(float(r[c])) for r in rows for c in r)
    off = [float(r["off_bottom"]) for r in rows]
    assert max(off) == 1.0 and off[-1] == 0.0        # it was off bottom, and it drills at the end
    assert abs(s["mean_wob"] / 44e3 - 1.0) < 0.05 and s["severity"] < 0.2


# --- the rescue: the stick-slip supervisor on the stiff PI (issue 15 point 2) ---------------
def _rescue_numbers(s) -> tuple[float, float | None]:
    """The severity over the last 20 s and the detection time of a rescue run."""
    assert s["scenario"] == "rescue" and s["controller"] == "pi" and s["t_end"] == 120.0
    assert s["window"] == [pytest.approx(100.0), pytest.approx(120.0)]
    return s["severity"], s["supervisor"]["detected_at"]


@pytest.mark.slow
@pytest.mark.fmu
@pytest.mark.parametrize("engine", ["fmpy", "ecos"])
def test_the_supervisor_ends_stick_slip_within_a_minute_of_detection(engine, tmp_path):
    s = run_rig(tmp_path, "--scenario", "rescue", "--engine", engine)     # default point, stiff PI, from rest
    severity, detected = _rescue_numbers(s)
    assert severity < 0.05
    sup = s["supervisor"]
    assert sup["mode"] == "on" and sup["soft_mode"] and 10.0 < detected < 20.0
    assert sup["last_stuck"] - detected < 60.0 and sup["smooth_after_detection"] < 60.0
    assert {"soft_mode", "stick_slip_estimate", "detection_time"} <= set(s["_columns"])


@pytest.mark.slow
@pytest.mark.fmu
def test_without_the_supervisor_acting_the_stiff_pi_keeps_sticking(tmp_path):
    s = run_rig(tmp_path, "--scenario", "rescue", "--supervisor", "off")
    severity, detected = _rescue_numbers(s)
    assert severity > 0.8
    sup = s["supervisor"]
    assert sup["mode"] == "off" and not sup["soft_mode"] and detected is not None   # detected, not acted on
    assert sup["smooth_from"] is None and sup["last_stuck"] > 110.0


def test_the_rescue_options_are_checked_before_anything_runs(tmp_path):
    assert _refused(tmp_path, "--scenario", "rescue", "--controller", "soft_speed",
                    "--severity-map", str(tmp_path / "none.csv")) == [
        "--controller = 'soft_speed': --scenario rescue starts under the stiff PI it rescues (allowed: pi)",
        f"--severity-map = {str(tmp_path / 'none.csv')!r}: No such file or directory; allowed is a severity.csv "
        "of `python -m drillstring_stability severity`"]
    assert _refused(tmp_path, "--supervisor", "on") == ["--supervisor = 'on': allowed with --scenario rescue only"]
    assert _refused(tmp_path, "--scenario", "rescue", "--supervisor", "maybe") == [
        "--supervisor = 'maybe': allowed is one of on, off"]


# --- bad input: every option and the case file checked before anything runs ----------------

def _refused(tmp_path, *args):
    """Run the runner with bad input: exit status 2, one line per problem on stderr, no
    traceback, nothing written (``--out`` is not even made)."""
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(RUN_RIG), *args, "--out", str(out)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout and proc.stdout == "", proc.stdout + proc.stderr
    assert not out.exists()
    lines = proc.stderr.splitlines()
    assert lines and all(ln.startswith("run_rig.py: error: ") for ln in lines), proc.stderr
    return [ln[len("run_rig.py: error: "):] for ln in lines]


def test_a_negative_speed_is_refused_in_one_line(tmp_path):
    assert _refused(tmp_path, "--omega", "-5") == [
        "--omega = -5.0 rad/s: allowed is a finite number in (0, 1000] rad/s"]


def test_a_missing_case_file_is_refused_in_one_line(tmp_path):
    assert _refused(tmp_path, "--params", "/nonexistent.toml") == ["--params /nonexistent.toml: no such file"]


def test_a_wob_beyond_the_strings_weight_is_refused_in_wob_terms(tmp_path):
    [msg] = _refused(tmp_path, "--wob", "1e9")
    # the string's weight less the mud drag; the limit itself: test_the_wob_limit_is_a_zero_hook_load
    assert re.fullmatch(r"--wob = 1e\+09 N: more than the string can put on the bit: its weight M g = 576241 N "
                        r"less the mud drag allows at most 5\d{5} N at 20 rad/s \(the hook load would be "
                        r"-999586438 N; the drill line only pulls\)", msg), msg


def test_a_wob_from_the_case_file_beyond_the_weight_names_the_file(tmp_path):
    case = tmp_path / "big.toml"
    case.write_text("[operating]\nwob = 1e9\n")
    [msg] = _refused(tmp_path, "--params", str(case))
    assert msg.startswith(f"operating.wob of --params {case} = 1e+09 N: more than the string can put on the bit")


def test_a_malformed_case_file_is_refused_in_one_line(tmp_path):
    case = tmp_path / "bad.toml"
    case.write_text("[operating\nwob = 1\n")
    [msg] = _refused(tmp_path, "--params", str(case))
    assert msg.startswith(f"--params {case}: not valid TOML (") and "line 1" in msg, msg


def test_bad_values_in_the_case_file_one_line_each(tmp_path):
    case = tmp_path / "vals.toml"
    case.write_text("[operating]\nomega = -1.0\n[mud]\nk_ff = 3.0\n")
    assert sorted(_refused(tmp_path, "--params", str(case))) == sorted([
        f"--params {case}: mud.k_ff: unknown parameter (did you mean 'mud.k_f'?)",
        f"--params {case}: operating.omega = -1.0 rad/s: allowed is a finite number in (0, 1000] rad/s"])


def test_an_unknown_controller_and_scenario_are_both_reported(tmp_path):
    assert _refused(tmp_path, "--controller", "stiff", "--scenario", "trip") == [
        "--controller = 'stiff': allowed is one of pi, soft_speed, z_torque",
        f"--scenario = 'trip': allowed is one of {', '.join(__import__('drillrig').SCENARIOS)}"]


def test_negative_or_non_multiple_times_are_refused(tmp_path):
    assert _refused(tmp_path, "--t-end", "-60", "--step", "0") == [
        "--t-end = -60.0 s: allowed is a finite number > 0 s", "--step = 0.0 s: allowed is a finite number > 0 s"]
    assert _refused(tmp_path, "--t-end", "1.005", "--step", "0.01") == [
        "--t-end = 1.005 s: allowed is a whole number of communication steps (--step = 0.01 s), e.g. 1 s or 1.01 s"]
    assert _refused(tmp_path, "--t-end", "ten") == ["--t-end = 'ten': not a number (a value in s)"]


def test_independent_problems_are_reported_together(tmp_path):
    """Options, engine and case file at once; a WOB under the friction-only load (the
    schema's relation, named by its option)."""
    assert _refused(tmp_path, "--omega", "fast", "--wob", "1e3", "--engine", "ecos", "--coupling", "gauss_seidel",
                    "--t-end", "0.05", "--advisor", "on", "--scenario", "startup") == [
        "--omega = 'fast': not a number (a value in rad/s)",
        "--t-end = 0.05 s: 5 steps of 0.01 s; the Ecos engine needs at least 10 (--t-end >= 0.1 s)",
        "--coupling = 'gauss_seidel': the Ecos engine steps Jacobi only (allowed: jacobi)",
        "--advisor = 'on': allowed with --scenario drill only (got 'startup': the other scenarios also stop "
        "and pick up)",
        "--wob = 1000.0 N: must exceed the friction-only load sigma*a*l = 7776 N (no cutting below it, Eq. 18)"]


def test_a_point_faster_than_the_block_can_follow_is_refused_in_wob_terms(tmp_path):
    [msg] = _refused(tmp_path, "--omega", "1000", "--wob", "5e5")
    assert re.fullmatch(r"--wob = 500000 N at 1000 rad/s: the steady rate of penetration 20\.1 m/s exceeds the "
                        r"drill string's block speed limit 10 m/s; at this speed allowed is at most \d+ N", msg), msg


def _runner_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("run_rig_under_test", RUN_RIG)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("omega", [20.0, 60.0])
def test_the_wob_limit_is_a_zero_hook_load(omega, tmp_path):
    """The bound the message gives: the steady hook load H0 = M g - W0 - drag is 0 there;
    just below it is accepted, just above refused."""
    from drillstring import DrillStringParams
    from drillstring.model import modal_basis, steady_state

    run_rig = _runner_module()
    p = DrillStringParams(**{"operating.omega": omega})
    limit = run_rig.max_wob(p, omega)
    basis = modal_basis(p)
    weight = basis.mass * p.material.gravity
    at = steady_state(p.replace(**{"operating.wob": limit}), basis)
    assert abs(at.hook_load) < 1e-2 and 0.9 * weight < limit < weight     # N
    assert at.mud_force > 0 and limit == pytest.approx(weight - at.mud_force, abs=1e-2)
    ok = run_rig.build_parser().parse_args(["--omega", str(omega), "--wob", repr(0.999 * limit),
                                            "--out", str(tmp_path)])
    run_rig.check_inputs(ok)
    bad = run_rig.build_parser().parse_args(["--omega", str(omega), "--wob", repr(1.001 * limit),
                                             "--out", str(tmp_path)])
    with pytest.raises(run_rig.InputError, match=rf"at most {limit:.6g} N at {omega:g} rad/s"):
        run_rig.check_inputs(bad)
