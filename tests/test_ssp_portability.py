"""The rig's SSPs are portable (issue 12, point 7): OMSimulator, Ecos and rigsim read the same file.

* every parameter an SSP binds is Real, Integer or Boolean: the mode switches of
  drillstring.fmu are Integer codes (``fmi_plumbing.variables.Var(choices=...)``; the
  models keep the names), the set-point tables of rig_setpoints.fmu Real breakpoints;
* the SSD carries OMSimulator's annotation (a fixed-step master with the rig's step);
* the SSD says how to ask Ecos for the rig's parameter set, and the Ecos command line run
  that way gives the FMPy master's rig.
"""
from __future__ import annotations

import csv
import importlib.util
import math
import subprocess
import sys
import zipfile
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

pytest.importorskip("pythonfmu")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmu_src"))

from fmi_plumbing import PlumbedSlave, Var  # noqa: E402
from fmi_plumbing.variables import codes_text  # noqa: E402
from pythonfmu.enums import Fmi2Status  # noqa: E402
from rig_control import LAWS  # noqa: E402
from rig_control.setpoints import MAX_POINTS, interpolate, parse_table  # noqa: E402
from drillrig import (CONTROLLERS, PARAMETER_SET, SCENARIOS, STEP, rig_parameters, scenario_controllers,  # noqa: E402
                      write_rig_ssp)
from rigsim.ssp_writer import OMS_NS, SspWriter  # noqa: E402
from rigsim.structure import Variable, choice_codes, parse_value  # noqa: E402
from rigsim_fmus import ecos_cli_env, run_in_subprocess  # noqa: E402

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues", "oms": OMS_NS}
MODES = ("speed", "torque")


# --- Var with choices: Integer codes at the FMI boundary ------------------------------------
def test_var_with_choices_is_an_integer_whose_description_lists_the_codes():
    v = Var("top_drive.mode", "parameter", str, "", "Top boundary", start="speed", choices=MODES)
    assert v.type_name == "integer" and v.kind is str
    assert v.description == "Top boundary (codes: 0 = speed, 1 = torque)"
    assert [v.to_fmi(c) for c in MODES] == [0, 1] and [v.from_fmi(k) for k in (0, 1)] == list(MODES)
    assert v.from_fmi(1.0) == "torque"
    plain = Var("label", "parameter", str, "", "A String", start="x")
    assert plain.type_name == "string" and plain.to_fmi("x") == "x" and plain.from_fmi("y") == "y"


@pytest.mark.parametrize("code", [2, -1, 0.5, True])
def test_var_refuses_a_code_out_of_range_naming_variable_code_and_codes(code):
    v = Var("top_drive.mode", "parameter", str, "", "", start="speed", choices=MODES)
    with pytest.raises(ValueError) as err:
        v.from_fmi(code)
    assert str(err.value) == (f"top_drive.mode: Integer code {code!r} is not one of the allowed codes "
                              "(codes: 0 = speed, 1 = torque)")
    with pytest.raises(ValueError, match=r"top_drive.mode = 'torq' is not one of its choices \(codes: 0 = speed"):
        v.to_fmi("torq")


def test_var_choices_are_checked_when_declared():
    with pytest.raises(ValueError, match="default 'fast' is not one of the choices 'speed', 'torque'"):
        Var("m", "parameter", str, start="fast", choices=MODES)
    with pytest.raises(TypeError, match="choices are for parameters of kind str"):
        Var("m", "parameter", float, start=0.0, choices=MODES)
    with pytest.raises(TypeError, match="choices are for parameters of kind str"):
        Var("m", "input", str, start="speed", choices=MODES)
    with pytest.raises(ValueError, match="distinct"):
        Var("m", "parameter", str, start="a", choices=("a", "a"))


def test_the_description_codes_are_what_rigsim_reads_back():
    # the contract between fmi_plumbing (writes) and rigsim (reads): one form
    for choices in (MODES, ("hook_load", "block_velocity"), ("bs3", "rk4", "x_1")):
        assert choice_codes(f"Some text (one, two) ({codes_text(choices)}) [s]") == \
            {c: k for k, c in enumerate(choices)}
    assert choice_codes("Number of modes; 0 = automatic") == {}
    var = Variable("top_drive.mode", 3, "Integer", "parameter", "fixed", None, "0", 0.0, 1.0,
                   f"Top boundary ({codes_text(MODES)})")
    assert parse_value(var, "torque") == (1, None) and parse_value(var, "1") == (1, None)
    value, why = parse_value(var, "torq")
    assert value is None and why == ("'torq' is none of the choices of top_drive.mode "
                                     "(Integer codes: 0 = speed, 1 = torque)")


class _Modal(PlumbedSlave):
    fmu_name = "modal.fmu"
    fmi_variables = (Var("mode", "parameter", str, "", "Mode", start="speed", choices=MODES),
                     Var("y", "output", float, "1", "Output"))

    def build_model(self):
        if self._values["mode"] not in MODES:
            raise ValueError(f"mode = {self._values['mode']!r}: must be one of 'speed', 'torque'")
        self.seen = self._values["mode"]
        return {"y": float(MODES.index(self.seen))}

    def step_model(self, t, h, inputs):
        return {"y": float(MODES.index(self.seen))}

    def model_state(self):
        return {}, {}

    def restore_model(self, meta, arrays):
        self.seen = self._values["mode"]


def test_slave_converts_codes_at_the_fmi_boundary_only():
    s = _Modal(instance_name="m", resources=".")
    vr = next(vr for vr, v in s._meta.items() if v.name == "mode")
    assert type(s.vars[vr]).__name__ == "Integer" and s.get_integer([vr]) == [0]
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.set_integer([vr], [1])
    assert s._values["mode"] == "torque"               # the model sees the name
    s.exit_initialization_mode()
    assert s.seen == "torque" and s.get_integer([vr]) == [1] and s.get_real([vr + 1]) == [1.0]
    state = s._get_fmu_state()
    assert state["meta"]["values"] == {"mode": "torque"}   # names in the state, not codes
    s._set_fmu_state(state)
    assert s._values["mode"] == "torque" and s.get_integer([vr]) == [1]
    s.get_string([vr])
    assert s.error_messages()[-1] == f"fmi2GetString: valueReference {vr} is integer"


def test_slave_refuses_a_bad_code_and_initialization_fails():
    s = _Modal(instance_name="bad", resources=".")
    vr = next(vr for vr, v in s._meta.items() if v.name == "mode")
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.set_integer([vr], [5])
    assert s.error_messages() == ["fmi2SetInteger: mode: Integer code 5 is not one of the allowed codes "
                                  "(codes: 0 = speed, 1 = torque)"]
    assert s.get_integer([vr]) == [5]                  # kept as set ...
    s.exit_initialization_mode()                       # ... so that initialization refuses it
    assert not s.ready and "mode = 5: must be one of 'speed', 'torque'" in s.error_messages()[-1]
    assert s.do_step(0.0, 0.1) is False


# --- the set-point tables as Real breakpoints -------------------------------------------------
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_setpoint_breakpoints_round_trip_the_scenario_tables(scenario):
    S = LAWS["setpoints"]
    tables = rig_parameters("pi", scenario)["setpoints"]
    values = S.fmi_values(tables)
    assert all(isinstance(v, float) or (isinstance(v, int) and k.endswith("_points"))
               for k, v in values.items())
    back = S.settings_from_fmi(values)
    for key, text in tables.items():
        assert parse_table(back[key]) == parse_table(text), key
    # the law of the breakpoints is the law of the tables, at and between the breakpoints
    a, b = S(**tables), S(**back)
    for t in [0.0, 0.5, 10.0, 12.0, 29.99, 30.0, 31.0, 32.0, 33.0, 40.0, 47.0, 48.0, 100.0]:
        assert a.value_at(t) == b.value_at(t), t


def test_setpoint_fmi_parameters_are_real_and_integer_only():
    kinds = {(s.kind, bool(s.choices)) for s in LAWS["setpoints"].fmi_parameters()}
    assert kinds == {(float, False), (int, False)}
    names = [s.name for s in LAWS["setpoints"].fmi_parameters()]
    assert names[:3] == ["speed_table_points", "speed_table_t1", "speed_table_v1"]
    assert f"hoist_table_v{MAX_POINTS}" in names and len(names) == 3 * (1 + 2 * MAX_POINTS)


def test_bad_breakpoints_are_named():
    S = LAWS["setpoints"]
    with pytest.raises(ValueError) as err:
        S.settings_from_fmi({"speed_table_points": 0, "wob_table_points": 3, "wob_table_t1": 5.0,
                             "wob_table_t2": 1.0, "hoist_table_points": 3, "hoist_table_t1": 1.0,
                             "hoist_table_t2": 1.0, "hoist_table_t3": 1.0, "hoist_table_v2": math.inf})
    text = str(err.value)
    assert "setpoints.speed_table_points = 0: allowed is an integer in [1, 16]" in text
    assert "setpoints.wob_table_t2 = 1.0 s is before wob_table_t1 = 5.0 s (breakpoint times must be " \
           "non-decreasing)" in text
    assert "setpoints.hoist_table_v2 = inf m/s: must be a finite number" in text
    with pytest.raises(ValueError, match=r"setpoints.speed_table has 17 breakpoints: its FMU takes at most 16"):
        S.fmi_values({"speed_table": "; ".join(f"{k} {k}" for k in range(17))})
    with pytest.raises(ValueError, match=r"setpoints.wob_table = 'x'"):
        S.fmi_values({"wob_table": "x"})


# --- the rig SSPs --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def rig_dir(tmp_path_factory):
    """(controller -> rig SSP of the drill scenario, component -> FMU)."""
    from rigsim_fmus import rig_fmus
    fmus = rig_fmus(tmp_path_factory)                    # builds the controller FMUs if needed
    dest = tmp_path_factory.mktemp("portable_rig")
    return {c: write_rig_ssp(dest / f"rig_{c}.ssp", c, fmus) for c in CONTROLLERS}, fmus


def _bindings(ssp: Path):
    """(component, parameter, SSV type element) of every value the SSP binds."""
    with zipfile.ZipFile(ssp) as zf:
        ssd = ET.fromstring(zf.read("SystemStructure.ssd"))
        for comp in ssd.iter(f"{{{NS['ssd']}}}Component"):
            for b in comp.iter(f"{{{NS['ssd']}}}ParameterBinding"):
                root = ET.fromstring(zf.read(b.get("source")))
                for p in root.iter(f"{{{NS['ssv']}}}Parameter"):
                    (typ,) = list(p)
                    yield comp.get("name"), p.get("name"), typ


@pytest.mark.fmu
def test_every_binding_of_every_rig_ssp_is_real_integer_or_boolean(rig_dir, tmp_path):
    _, fmus = rig_dir
    import rigsim
    for scenario in SCENARIOS:
        for controller in scenario_controllers(scenario):      # rescue: the stiff PI it rescues
            ssp = write_rig_ssp(tmp_path / f"rig_{controller}_{scenario}.ssp", controller, fmus, scenario=scenario)
            found = list(_bindings(ssp))
            types = {typ.tag.split("}")[1] for _, _, typ in found}
            assert types <= {"Real", "Integer", "Boolean"}, (ssp.name, types)
            values = {(c, n): typ for c, n, typ in found}
            # the modes as codes, the tables as breakpoints
            for name in ("top_drive.mode", "hoisting.mode"):
                typ = values[("drillstring", name)]
                assert (typ.tag.split("}")[1], typ.get("value")) == ("Integer", "1"), name
            assert ("setpoints", "speed_table_points") in values and ("setpoints", "speed_table") not in values
            with rigsim.load_system(ssp) as system:          # fmpy's read_ssd (schema) accepts it
                rigsim.validate(system, rigsim.resolve_parameters(system))


@pytest.mark.fmu
def test_rig_ssd_carries_omsimulators_annotation_and_the_ecos_hint(rig_dir):
    from fmpy.ssp.ssd import read_ssd
    ssps, _ = rig_dir
    for controller, ssp in ssps.items():
        read_ssd(str(ssp), validate=True)
        with zipfile.ZipFile(ssp) as zf:
            text = zf.read("SystemStructure.ssd").decode()
        root = ET.fromstring(text)
        system = root.find("ssd:System", NS)
        ann = system.find("ssd:Annotations/ssc:Annotation", NS)
        assert ann is not None and ann.get("type") == "org.openmodelica"
        master = ann.find("oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", NS)
        assert master is not None and master.get("description") == "oms-ma"
        assert float(master.get("stepSize")) == STEP
        assert list(system)[-1] is system.find("ssd:Annotations", NS)  # last child (SSD schema order)
        # OMSimulator and Ecos match literal prefixes: the text says oms:, ssd:, ssc:
        assert "<oms:SimulationInformation>" in text and "<ssc:Annotation type=" in text
        assert f"ecos simulate --path {ssp.name} --parameterSet {PARAMETER_SET}" in system.get("description")


def test_portable_writer_refuses_a_string_naming_it(tmp_path):
    from rigsim_fmus import build_lag
    lag = build_lag(tmp_path, "Port", "N", "N")
    w = SspWriter("p", step_size=0.01)
    w.add_component("a", lag, {"k": 2.0, "note": "text"})
    with pytest.raises(ValueError, match=r"String value\(s\) a.note = 'text': a portable SSP binds only "
                                         r"Real, Integer, Boolean values"):
        w.write(tmp_path / "p.ssp")
    assert not (tmp_path / "p.ssp").exists()
    with pytest.raises(ValueError, match="step_size = 0.0 s"):
        SspWriter("p", step_size=0.0)


# --- the Ecos command line on a rig SSP, as a user runs it ---------------------------------
def _ecos_cli(ssp: Path, cwd: Path, *args) -> dict:
    from rigsim.ecos import ecos_executable
    cmd = [str(ecos_executable()), "simulate", "--path", str(ssp), "--stopTime", "10.005",
           "--stepSize", "0.01", "--noParallel", *args]
    # TMPDIR: Ecos leaves its ecos_ssp_<uuid> extraction behind (docs/rigsim.md); here in the test folder
    proc = subprocess.run(cmd, cwd=cwd, env=ecos_cli_env(TMPDIR=str(cwd)), capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, f"ecos exit {proc.returncode}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    with open(cwd / (ssp.stem + ".csv"), newline="") as f:
        rows = list(csv.reader(f, skipinitialspace=True))
    return {h.strip(): rows[-1][j] for j, h in enumerate(rows[0])} | {"rows": len(rows) - 1}


@pytest.mark.fmu
@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("ecospy") is None, reason="needs: pip install ecospy tbb")
def test_ecos_cli_with_the_rig_parameter_set_is_the_fmpy_master(rig_dir, tmp_path):
    ssp = rig_dir[0]["pi"]
    master = run_in_subprocess(f"""
import rigsim
r = rigsim.run_ssp({str(ssp)!r}, 10.0, 0.01)
out["bit_speed"] = r["drillstring.bit_speed"]
""", tmp_path)
    (tmp_path / "with").mkdir()
    last = _ecos_cli(ssp, tmp_path / "with", "--parameterSet", PARAMETER_SET)
    assert last["rows"] == 1001 and last["iterations"] == "1000"
    assert last["drillstring::top_drive.mode[INT]"] == "1" and last["setpoints::speed_table_points[INT]"] == "1"
    # the CSV has 6 decimals (std::to_string)
    assert float(last["drillstring::bit_speed[REAL]"]) == pytest.approx(float(master["bit_speed"][-1]), abs=1e-6)
    assert float(master["bit_speed"][-1]) == pytest.approx(8.701552, abs=1e-6)   # (bs3_adaptive, 10 ms steps)
    # without --parameterSet Ecos applies no set: the FMUs' defaults, another rig
    (tmp_path / "without").mkdir()
    bare = _ecos_cli(ssp, tmp_path / "without")
    assert bare["drillstring::top_drive.mode[INT]"] == "0"
