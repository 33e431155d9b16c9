"""examples/rig/run_rig.py end to end: the rig SSP under the FMPy master (and Ecos), with the
numbers the rig-control issues ask for (severity, WOB, advisor)."""
import csv
import json
import math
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
    assert on["severity"] < 0.2 and on["stick_fraction"] == 0.0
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
