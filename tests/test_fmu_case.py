"""drillstring.fmu on a real well (issue 13 point 5): the ``case`` String parameter (a case
file's path or its TOML text) and ``build/build_fmu.py --params CASE.toml`` (an FMU whose
defaults are the case), against the Python simulator of the same case."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drillstring import DrillStringParams, simulate
from rigsim_fmus import clean_env, drillstring_fmu, run_in_subprocess, stepped_run

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[1]
WELL_A = ROOT / "examples" / "cases" / "well_a.toml"
BUILD = ROOT / "build" / "build_fmu.py"


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory) -> Path:
    return drillstring_fmu(tmp_path_factory)


@pytest.fixture(scope="session")
def case_fmu(tmp_path_factory) -> Path:
    dest = tmp_path_factory.mktemp("case_fmu") / "drillstring_well_a.fmu"
    proc = subprocess.run([sys.executable, str(BUILD), "--params", str(WELL_A), "--dest", str(dest), "-q"],
                          cwd=ROOT, env=clean_env(), capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return dest


_RUN = r'''
from fmpy import simulate_fmu
r = simulate_fmu({fmu!r}, stop_time=8.0, output_interval=0.05, start_values={start!r},
                 output=["bit_speed", "surface_torque", "measured_hook_load", "off_bottom", "growth_rate"])
for name in ("bit_speed", "surface_torque", "measured_hook_load", "off_bottom", "growth_rate"):
    out[name] = np.asarray(r[name], dtype=float)
'''


def _run(fmu, tmp_path, start=None) -> dict:
    Path(tmp_path).mkdir(parents=True, exist_ok=True)
    return run_in_subprocess(_RUN.format(fmu=str(fmu), start=start or {}), tmp_path)


def test_case_fmu_defaults_are_the_case(case_fmu):
    from fmpy import read_model_description
    var = {v.name: v for v in read_model_description(str(case_fmu)).modelVariables}
    case = DrillStringParams.from_toml(WELL_A)
    assert var["case"].type == "String" and (var["case"].start or "") == ""
    assert "2 components, bit at 2500 m MD" in var["case"].description
    for path in ("material.density", "material.shear_modulus", "top_drive.inertia", "modes.frequency_cutoff"):
        assert float(var[path].start) == case[path], path


def test_case_fmu_runs_the_well_as_the_simulator_does(case_fmu, tmp_path):
    fmu = _run(case_fmu, tmp_path)
    # the FMU's stepped Simulator ("auto": bs3_adaptive, a step ending at each 50 ms
    # communication point) stepped the same way in Python; simulate() steps freely across them
    case = DrillStringParams.from_toml(WELL_A)
    ref = stepped_run(case, 8.0, 0.05, ("bit_speed", "measured_hook_load"))
    assert np.all(fmu["off_bottom"] == 1.0)                         # 5 m off bottom: hole 2505 m, bit 2500 m
    np.testing.assert_allclose(fmu["bit_speed"], ref["bit_speed"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fmu["measured_hook_load"], ref["measured_hook_load"], rtol=1e-12)
    assert ref["measured_hook_load"][0] == pytest.approx(550912.3, abs=0.5)   # buoyed axial weight less the mud
    free = simulate(case, 8.0, output_interval=0.05)
    assert np.abs(free.bit_speed - fmu["bit_speed"]).max() < 0.01  # within the error control's tolerance
    # the margin output: the chart's dominant root of the case at its operating point (on bottom)
    from drillstring_stability.margin import MarginMonitor
    expected = MarginMonitor(DrillStringParams.from_toml(WELL_A)).margin.growth_rate
    assert np.isfinite(expected) and fmu["growth_rate"][-1] == pytest.approx(expected, rel=1e-9)


def test_the_case_parameter_takes_a_path_or_the_text(fmu_path, case_fmu, tmp_path):
    built = _run(case_fmu, tmp_path / "built")
    by_path = _run(fmu_path, tmp_path / "path", {"case": str(WELL_A)})
    by_text = _run(fmu_path, tmp_path / "text", {"case": WELL_A.read_text()})
    for result in (by_path, by_text):
        np.testing.assert_array_equal(result["bit_speed"], built["bit_speed"])
    # a parameter set on the FMU wins over the case: a slower surface speed
    slower = _run(case_fmu, tmp_path / "slower", {"operating.omega": 10.0})
    assert np.abs(slower["bit_speed"] - built["bit_speed"]).max() > 1.0


_BAD = r'''
from fmpy import simulate_fmu
try:
    simulate_fmu({fmu!r}, stop_time=1.0, start_values={{"case": {case!r}}}, logger=lambda *a: None,
                 debug_logging=False, fmi_call_logger=None)
    out["failed"] = np.array(0)
except Exception as exc:
    out["failed"] = np.array(1)
    out["message"] = np.array(str(exc))
'''


@pytest.mark.parametrize("case, expect", [
    ("/nonexistent/case.toml", "no such case file"),
    (WELL_A.read_text().replace("[2100.0, 60.0, 0.0]", "[1400.0, 60.0, 0.0]"), "well.survey[2].md"),
])
def test_a_bad_case_is_refused_with_its_problems(fmu_path, tmp_path, case, expect):
    code = _BAD.format(fmu=str(fmu_path), case=case)
    code = code.replace("logger=lambda *a: None,", "logger=lambda c, i, s, cat, msg: LOG.append(msg.decode()),")
    code = "LOG = []\n" + code + "\nout['log'] = np.array('\\n'.join(LOG))\n"
    out = run_in_subprocess(code, tmp_path)
    assert int(out["failed"]) == 1
    assert expect in str(out["log"]), str(out["log"])[-2000:]


def test_build_refuses_a_bad_case_file_before_building(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(WELL_A.read_text().replace('inner_diameter = 0.0714375', 'inner_diameter = 0.2'))
    proc = subprocess.run([sys.executable, str(BUILD), "--params", str(bad), "--dest", str(tmp_path / "x.fmu")],
                          cwd=ROOT, env=clean_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and not (tmp_path / "x.fmu").exists()
    assert "string.components[0].inner_diameter = 0.2 m: must be below" in proc.stderr
    assert "Traceback" not in proc.stderr


# --------------------------------------------------------------------------------------
# the rig on a real well: off bottom, tunings from the case's string
# --------------------------------------------------------------------------------------
def test_rig_values_of_a_case_follow_its_string():
    from drillrig import rig_parameters
    from rig_control.tuning import pipe_impedance, stick_slip_frequency
    case = DrillStringParams.from_toml(WELL_A)
    values = rig_parameters("soft_speed", "off_bottom", case, omega=6.2832)
    paper = rig_parameters("soft_speed", "off_bottom", None, omega=6.2832)
    top = case.components[-1]                               # the drill pipe at the surface
    z = top.polar_moment * (top.shear_modulus * top.density) ** 0.5
    assert pipe_impedance(case) == pytest.approx(z, rel=1e-12)
    assert values["controller"]["kp"] == pytest.approx(10 * z, rel=1e-12)
    assert values["controller"]["ki"] == pytest.approx(stick_slip_frequency(case) ** 2 * 2000.0, rel=1e-12)
    assert stick_slip_frequency(case) == pytest.approx(2 * np.pi * 0.2609, rel=1e-3)
    assert values["controller"]["ki"] != paper["controller"]["ki"]
    # off bottom: the case keeps its own clearance (5 m), the paper's string gets 1 m
    assert "hoisting.initial_clearance" not in {k for k, v in values["drillstring"].items() if v}
    assert paper["drillstring"]["hoisting.initial_clearance"] == 1.0
    from drillstring.model import hanging_weight, modal_basis
    at = case.replace(**{"operating.omega": 6.2832})
    assert values["autodriller"]["off_bottom_hook_load"] == hanging_weight(at)      # the case's buoyed weight
    assert hanging_weight(at) < modal_basis(case).mass * 9.81 * 0.85


@pytest.mark.slow
@pytest.mark.parametrize("controller, low, high", [("pi", 0.8, np.inf), ("z_torque", 0.0, 0.3)])
def test_well_a_off_bottom_start_up_in_the_rig(controller, low, high, tmp_path):
    """The peer's observation, through the rig (case FMU, controller FMUs, SSP, FMPy master):
    under the stiff PI the string sticks and slips off bottom at 60 rpm, under Z-torque not."""
    import json
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "rig" / "run_rig.py"), "--params", str(WELL_A),
                           "--scenario", "off_bottom", "--controller", controller, "--omega", "6.2832",
                           "--out", str(tmp_path)], cwd=ROOT, env=clean_env(), capture_output=True, text=True,
                          timeout=1800)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert low < summary["severity"] < high
    assert summary["mean_wob"] == 0.0 and summary["scenario"] == "off_bottom"
