"""Tests of the controller FMUs (one per rig_control law, built by build/build_controllers.py).

The FMUs are built once per session into a temporary directory.  Everything that loads
them runs in one subprocess per test (an empty directory, no ``PYTHONPATH``), which
instantiates all the controller FMUs side by side (unique slave module names) and checks that the
``rig_control`` and ``fmi_plumbing`` it ran are copies from the FMUs' resources.  The
reference is the plain law, run here on the same inputs: the FMUs must reproduce its
outputs bitwise.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[1]
BUILD_SCRIPT = ROOT / "build" / "build_controllers.py"
RUN_TIMEOUT = 600

try:
    from rig_control import LAWS
except ImportError:  # not installed: the source tree
    sys.path.insert(0, str(ROOT / "fmu_src"))
    from rig_control import LAWS

sys.path.insert(0, str(ROOT / "build"))
from build_controllers import CONTROLLERS  # noqa: E402  (the laws that have an FMU)

H = 0.01
N_STEPS = 200
T0 = 0.0


def _clean_env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env.update(extra)
    return env


@pytest.fixture(scope="session")
def fmus(tmp_path_factory) -> dict[str, str]:
    dest = tmp_path_factory.mktemp("rig_fmus")
    proc = subprocess.run([sys.executable, str(BUILD_SCRIPT), "--dest", str(dest)], cwd=ROOT, env=_clean_env(),
                          capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert proc.returncode == 0, f"controller FMU build failed:\n{proc.stdout}\n{proc.stderr}"
    return {law: str(dest / f"rig_{law}.fmu") for law in CONTROLLERS}


# --- the cases: non-default settings and input histories of each law --------------------
def _inputs(law: str, k: int) -> dict:
    t = T0 + k * H
    if law in ("pi", "soft_speed", "z_torque", "supervised_speed"):
        # small errors, so that the stiff PI is mostly not at its torque limit
        u = {"speed_setpoint": 20.0 if t < 1.0 else 19.5,
             "surface_speed": 20.0 + 0.3 * math.sin(7.0 * t) - 0.5 * math.exp(-2.0 * t)}
        if law == "z_torque":
            u["surface_torque"] = 1.0e4 + 100.0 * math.sin(3.0 * t)
        if law == "supervised_speed":      # stiff, soft from 0.8 s (a switch), stiff again from 1.6 s
            u["soft_mode"] = 0.8 <= t < 1.6
        return u
    if law == "supervisor":                # a torque swing the short window finds as stick-slip
        return {"requested_speed": 20.0 if t < 1.2 else 18.0, "requested_wob": 44e3,
                "surface_speed": 20.0 + 0.01 * math.sin(9.0 * t), "surface_torque": 5e3 + 4e3 * math.sin(8.0 * t)}
    if law == "autodriller":
        return {"wob_setpoint": 40.0e3 if t < 1.5 else 0.0, "hoist_velocity": -0.02,
                "measured_hook_load": 572406.3 - 4.0e4 + 2.0e3 * math.sin(5.0 * t)}  # WOB estimate near 40 kN
    return {}


SETTINGS = {
    "pi": {"kp": 2.5e4, "ki": 1.2e4, "torque_limit": 3.5e4, "initial_torque": 1000.0},
    "soft_speed": {"kp": 1500.0},
    "z_torque": {"impedance": 350.0, "lowpass_time": 0.05, "initial_torque_mean": 1.0e4},
    "autodriller": {"kp": 3e-6, "rop_limit": 0.05},
    "supervised_speed": {"kp": 2.5e4, "ki": 1.2e4, "soft_kp": 3000.0, "soft_ki": 1.8e4, "initial_torque": 1000.0},
    "supervisor": {"window": 0.5, "hold_time": 0.2, "filter_time": 0.05, "rescue_speed": 15.0, "omega_rate": 2.0},
    "setpoints": {"speed_table": "0 0; 0.5 20; 1.5 20; 1.6 10", "wob_table": "0 0; 1 44000",
                  "hoist_table": "0 0.01; 1 -0.01"},
}


def plain_trace(law: str) -> tuple[dict, list[dict]]:
    """Initial outputs and the outputs after each step of the plain law (floats as hex)."""
    ctl = LAWS[law](**SETTINGS[law])
    hexed = lambda y: {k: (v if isinstance(v, bool) else float(v).hex()) for k, v in y.items()}  # noqa: E731
    y0 = hexed(ctl.initial_outputs(_inputs(law, 0), t0=T0))
    return y0, [hexed(ctl.step(T0 + k * H, H, _inputs(law, k))) for k in range(N_STEPS)]


# --- the subprocess harness -------------------------------------------------------------
_PRELUDE = r'''
import json, math, os, re, sys
from pathlib import Path

SPEC, RESULT = json.loads(Path(sys.argv[1]).read_text()), sys.argv[2]
assert "rig_control" not in sys.modules
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from rigsim.fmi_host import fmi2_callbacks   # the master's callback set-up (fmpy only)

LOG = []


def _logger(env, instance, status, category, message):
    LOG.append((instance.decode(), int(status), (category or b"").decode(), message.decode()))


CALLBACKS = fmi2_callbacks(_logger)


EXTRACTED = []


class Unit:
    """One extracted FMU."""

    def __init__(self, law, path):
        self.law = law
        self.md = read_model_description(path)
        self.var = {v.name: v for v in self.md.modelVariables}
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.outputs = [v for v in self.md.modelVariables if v.causality == "output"]
        # mode-like Integer parameters: "(codes: 0 = speed, 1 = torque)" in the description
        self.codes = {v.name: {n: int(c) for c, n in re.findall(r"(\d+) = (\w+)",
                                                                re.findall(r"\(codes: ([^()]*)\)", v.description)[-1])}
                      for v in self.md.modelVariables if v.type == "Integer" and "(codes: " in (v.description or "")}
        self.unzip = os.path.abspath(extract(path, unzipdir=os.path.abspath(f"unzipped_{law}")))
        EXTRACTED.append(self.unzip)

    def new(self, name):
        s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip,
                      modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        s.instantiate(callbacks=CALLBACKS, loggingOn=True)
        return s

    def set(self, s, values):
        for name, value in values.items():
            kind, vr = self.var[name].type, [self.vr[name]]
            if kind == "Real":
                s.setReal(vr, [float(value)])
            elif kind == "Integer":
                s.setInteger(vr, [self.codes[name][value] if isinstance(value, str) else int(value)])
            elif kind == "Boolean":
                s.setBoolean(vr, [bool(value)])
            else:
                s.setString(vr, [str(value)])

    def get(self, s, name):
        kind, vr = self.var[name].type, [self.vr[name]]
        if kind == "Real":
            return s.getReal(vr)[0]
        if kind == "Integer":
            return s.getInteger(vr)[0]
        if kind == "Boolean":
            return bool(s.getBoolean(vr)[0])
        value = s.getString(vr)[0]
        return value.decode() if isinstance(value, bytes) else value

    def read(self, s):
        out = {}
        for v in self.outputs:
            value = self.get(s, v.name)
            out[v.name] = value if isinstance(value, bool) else float(value).hex()
        return out

    def init(self, s, settings, inputs, t0):
        s.setupExperiment(startTime=t0)
        s.enterInitializationMode()
        self.set(s, settings)
        self.set(s, inputs)
        return status(s.exitInitializationMode)

    def run(self, s, case, k0, k1):
        trace = []
        for k in range(k0, k1):
            self.set(s, case["inputs"][k])
            s.doStep(case["t0"] + k * case["h"], case["h"])
            trace.append(self.read(s))
        return trace


def status(call, *args):
    try:
        call(*args)
        return 0
    except FMICallException as exc:
        return exc.status


def messages(instance=None, min_status=0):
    return [m for (i, st, c, m) in LOG if st >= min_status and (instance is None or i == instance)]


UNITS = {law: Unit(law, case["fmu"]) for law, case in SPEC["cases"].items()}


def done(result):
    mods = {}
    for name in ("rig_control", "fmi_plumbing", "value_ranges"):
        mod = sys.modules.get(name)
        mods[name] = os.path.abspath(mod.__file__) if mod is not None else None
    result["modules"] = mods
    result["unzipped"] = EXTRACTED
    Path(RESULT).write_text(json.dumps(result))
'''


def run_fmus(tmp_path: Path, spec: dict, body: str, **env) -> dict:
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    script = tmp_path / "fmu_script.py"
    script.write_text(_PRELUDE + textwrap.dedent(body))
    result = tmp_path / "result.json"
    proc = subprocess.run([sys.executable, str(script), str(tmp_path / "spec.json"), str(result)], cwd=tmp_path,
                          env=_clean_env(**env), capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert proc.returncode == 0, (f"FMU subprocess failed (exit {proc.returncode}):\n"
                                  f"{proc.stdout[-6000:]}\n{proc.stderr[-6000:]}")
    data = json.loads(result.read_text())
    data["_stderr"] = proc.stderr
    for name, path in data["modules"].items():
        assert path is not None, f"{name} was never imported"
        assert any(path.startswith(os.path.join(u, "resources", "")) for u in data["unzipped"]), (
            f"{name} came from {path}, not from an FMU's resources")
    return data


def _spec(fmus, laws=None, settings=None) -> dict:
    """``settings`` as the FMUs take them (default: SETTINGS through each law's
    ``fmi_values``, e.g. the set-point tables as breakpoints)."""
    given = settings or {law: LAWS[law].fmi_values(SETTINGS[law]) for law in SETTINGS}
    return {"cases": {law: {"fmu": fmus[law], "h": H, "t0": T0, "n": N_STEPS,
                            "settings": given[law],
                            "inputs": [_inputs(law, k) for k in range(N_STEPS)]}
                      for law in (laws or CONTROLLERS)}}


# --- model descriptions -----------------------------------------------------------------
@pytest.mark.parametrize("law", list(CONTROLLERS))
def test_fmpy_validate_is_clean(fmus, law):
    from fmpy.validation import validate_fmu

    assert validate_fmu(fmus[law]) == []


@pytest.mark.parametrize("law", list(CONTROLLERS))
def test_model_description_maps_the_law(fmus, law):
    from fmpy import read_model_description

    cls = LAWS[law]
    md = read_model_description(fmus[law])
    assert md.coSimulation.modelIdentifier == "Rig" + "".join(w.capitalize() for w in law.split("_"))
    var = {v.name: v for v in md.modelVariables}
    units = {u.name: u for u in md.unitDefinitions}
    kinds = {float: "Real", int: "Integer", bool: "Boolean", str: "String"}
    for s in cls.fmi_parameters():   # the settings, or their FMI face (setpoints: breakpoints)
        v = var[s.name]
        kind = "Integer" if s.choices else kinds[s.kind]
        assert (v.causality, v.variability, v.initial, v.type) == ("parameter", "fixed", "exact", kind)
        if v.type == "Real":
            assert float(v.start) == s.default and v.unit == (s.unit or "1") and v.unit in units
        elif v.type == "String":
            assert v.start == s.default
    for p in cls.inputs:
        v = var[p.name]
        if p.kind is bool:           # the supervised top drive's soft_mode
            assert (v.causality, v.variability, v.type) == ("input", "discrete", "Boolean")
            assert v.start in (False, "false") and not p.start
            continue
        assert (v.causality, v.variability, v.type, v.unit) == ("input", "continuous", "Real", p.unit)
        assert float(v.start) == p.start
    for p in cls.outputs:
        v = var[p.name]
        if p.kind is bool:           # the supervisor's soft_mode
            assert (v.causality, v.variability, v.initial, v.type) == ("output", "discrete", "calculated", "Boolean")
            continue
        assert (v.causality, v.variability, v.initial, v.type, v.unit) == (
            "output", "continuous", "calculated", "Real", p.unit)
    assert [u.variable.name for u in md.outputs] == [p.name for p in cls.outputs]
    assert all(u.dependencies == [] for u in md.outputs), "a law has no direct feedthrough"
    assert len(var) == len(cls.fmi_parameters()) + len(cls.inputs) + len(cls.outputs)
    if "N.m" in units:
        assert (units["N.m"].baseUnit.kg, units["N.m"].baseUnit.m, units["N.m"].baseUnit.s) == (1, 2, -2)
    if "m/(s.N)" in units:  # autodriller gain: m / (s N) = kg-1 s
        b = units["m/(s.N)"].baseUnit
        assert (b.kg, b.m, b.s) == (-1, 0, 1)


# --- life cycle: all the controller FMUs in one process ---------------------------------------------
_LIFECYCLE = r'''
r = {}
for law, case in SPEC["cases"].items():
    u, n, half = UNITS[law], case["n"], case["n"] // 2
    s = u.new(f"{law}-a")
    x = {"init": u.init(s, case["settings"], case["inputs"][0], case["t0"])}
    x["settings_read_back"] = all(u.get(s, k) == v for k, v in case["settings"].items())
    x["initial"] = u.read(s)
    first = u.run(s, case, 0, half)
    state = s.getFMUstate()
    second = u.run(s, case, half, n)
    x["wrong_time"] = status(s.doStep, case["t0"], case["h"])
    s.setFMUstate(state)
    x["redo_state"] = u.run(s, case, half, n) == second
    blob = s.serializeFMUstate(state)
    s.freeFMUstate(state)
    x["blob_head"] = blob[:8].decode("latin-1")
    other = u.new(f"{law}-b")  # never initialized: the state carries everything
    st = other.deSerializeFMUstate(blob)
    other.setFMUstate(st)
    other.freeFMUstate(st)
    x["redo_other_instance"] = u.run(other, case, half, n) == second
    other.terminate()
    other.freeInstance()
    x["trace"] = first + second
    s.terminate()
    s.reset()
    x["after_reset_defaults"] = all(u.get(s, k) == u.var[k].start or u.get(s, k) == {"Real": float, "Integer": int}.get(
                                    u.var[k].type, str)(u.var[k].start) for k in case["settings"])
    x["step_before_init"] = status(s.doStep, case["t0"], case["h"])
    x["reinit"] = u.init(s, case["settings"], case["inputs"][0], case["t0"])
    x["after_reset_trace"] = u.run(s, case, 0, 5)
    s.terminate()
    s.freeInstance()
    r[law] = x
r["errors"] = messages(min_status=2)
done(r)
'''


@pytest.fixture(scope="module")
def lifecycle(fmus, tmp_path_factory):
    return run_fmus(tmp_path_factory.mktemp("rig_lifecycle"), _spec(fmus), _LIFECYCLE)


@pytest.mark.parametrize("law", list(CONTROLLERS))
def test_fmu_reproduces_the_plain_law_bitwise(lifecycle, law):
    x = lifecycle[law]
    y0, trace = plain_trace(law)
    assert x["init"] == 0 and x["settings_read_back"]
    assert x["initial"] == y0
    assert len(x["trace"]) == N_STEPS
    assert x["trace"] == trace
    # the case moves the law: a constant trace would prove nothing
    assert len({tuple(sorted(y.items())) for y in trace}) > N_STEPS // 4


@pytest.mark.parametrize("law", list(CONTROLLERS))
def test_fmu_state_and_reset(lifecycle, law):
    x = lifecycle[law]
    assert x["redo_state"] and x["redo_other_instance"]
    assert x["blob_head"] == "DSFMUST1"  # data only (JSON header), never a pickle
    assert x["wrong_time"] == 2          # a step not at the FMU's time: fmi2Discard
    assert x["after_reset_defaults"]
    assert x["step_before_init"] == 3    # fmi2Error: a step before initialization is forbidden
    assert x["reinit"] == 0
    assert x["after_reset_trace"] == plain_trace(law)[1][:5]


def test_lifecycle_logs_only_the_refused_steps(lifecycle):
    # the one discard per law is the deliberate wrong-time step (and the step before init)
    assert all("currentCommunicationPoint" in m or "fmi2ExitInitializationMode first" in m
               for m in lifecycle["errors"]), lifecycle["errors"]


# --- bad settings and inputs --------------------------------------------------------------
_BAD = r'''
r = {}
for law, case in SPEC["cases"].items():
    u = UNITS[law]
    name = f"bad_{law}"
    s = u.new(name)
    x = {"exit_init": u.init(s, case["settings"], case["inputs"][0], case["t0"])}
    x["init_log"] = messages(name, 3)
    n0 = len(messages(name))
    x["step"] = status(s.doStep, case["t0"], case["h"])
    x["step_log"] = messages(name)[n0:]
    x["outputs_nan"] = all(math.isnan(float.fromhex(v)) for v in u.read(s).values() if not isinstance(v, bool))
    s.reset()
    x["reinit_defaults"] = u.init(s, {}, case["inputs"][0], case["t0"])
    x["step_after_reset"] = status(s.doStep, case["t0"], case["h"])
    s.terminate()
    s.freeInstance()
    r[law] = x
done(r)
'''

BAD_SETTINGS = {
    "pi": {"kp": -1.0, "torque_limit": 0.0},
    "soft_speed": {"ki": -5.0, "torque_limit": 0.0},
    "z_torque": {"impedance": -302.4, "torque_limit": 0.0},
    "autodriller": {"kp": -2e-6, "rop_limit": 0.0},
    "supervised_speed": {"soft_ki": 0.0, "torque_limit": 0.0},
    "supervisor": {"window": -1.0, "threshold": 0.0},
    # the FMU's face of the tables: breakpoint counts out of range (tables that do not
    # parse cannot be given to it at all; tests/test_rig_control.py checks those)
    "setpoints": {"speed_table_points": 0, "wob_table_points": 17},
}


def test_bad_settings_are_named_and_every_step_is_discarded(fmus, tmp_path):
    r = run_fmus(tmp_path, _spec(fmus, settings=BAD_SETTINGS), _BAD)
    for law, bad in BAD_SETTINGS.items():
        x = r[law]
        # fmi2Error at fmi2ExitInitializationMode, every problem logged at once; a step of
        # the refused instance is a call the state machine forbids (fmi2Error)
        assert x["exit_init"] == 3, law
        text = "\n".join(x["init_log"])
        assert f"instance 'bad_{law}'" in text and "initialization failed" in text, text
        for setting, value in bad.items():
            assert f"{law}.{setting} = {value!r}" in text, (setting, text)  # every problem at once
        assert x["step"] == 3, law
        assert any("initialization failed" in m and f"{law}." in m for m in x["step_log"]), x["step_log"]
        assert x["outputs_nan"], law
        assert x["reinit_defaults"] == 0 and x["step_after_reset"] == 0, law
    # the native layer sends errors to the host's logger whatever loggingOn says, so the
    # stderr echo (pythonfmu's library drops them without loggingOn) is not written
    assert "rig_pi.fmu [bad_pi] error:" not in r["_stderr"]


_NAN_INPUT = r'''
r = {}
law = "pi"
u, case = UNITS[law], SPEC["cases"][law]
s = u.new("nan")
u.init(s, case["settings"], case["inputs"][0], case["t0"])
good = u.run(s, case, 0, 3)
n0 = len(messages("nan"))
s.setReal([u.vr["surface_speed"]], [float("nan")])
r["nan_step"] = status(s.doStep, case["t0"] + 3 * case["h"], case["h"])
r["nan_log"] = messages("nan")[n0:]
r["rest"] = u.run(s, case, 3, 10)
r["good"] = good
s.terminate()
s.freeInstance()
done(r)
'''


def test_non_finite_input_is_a_discarded_step_that_leaves_the_state(fmus, tmp_path):
    r = run_fmus(tmp_path, _spec(fmus, laws=["pi"]), _NAN_INPUT)
    assert r["nan_step"] == 2
    assert any("surface_speed" in m and "finite" in m for m in r["nan_log"]), r["nan_log"]
    assert r["good"] + r["rest"] == plain_trace("pi")[1][:10]


# --- a rig in one process: drillstring.fmu (torque mode) + set-points + PI ------------------
@pytest.fixture(scope="module")
def drillstring_fmu(tmp_path_factory) -> str:
    given = os.environ.get("DRILLSTRING_FMU")
    if given:
        return str(Path(given).resolve())
    dest = tmp_path_factory.mktemp("drillstring_fmu") / "drillstring.fmu"
    proc = subprocess.run([sys.executable, str(ROOT / "build" / "build_fmu.py"), "--dest", str(dest), "-q"],
                          cwd=ROOT, env=_clean_env(), capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, f"drillstring.fmu build failed:\n{proc.stdout}\n{proc.stderr}"
    return str(dest)


RIG_PARAMS = {"top_drive.mode": "torque"}  # the bit at rest at t = 0 (schema default)
RIG_TABLE = {"speed_table": "0 0; 1 20", "wob_table": "0 44000", "hoist_table": "0 0"}
RIG_STEPS, RIG_H = 300, 0.01

_RIG = r'''
r = {}
ds = Unit("drillstring", SPEC["drillstring"])
pi, sp = UNITS["pi"], UNITS["setpoints"]
string, ctl, src = ds.new("string"), pi.new("pi"), sp.new("setpoints")
r["init"] = [ds.init(string, SPEC["params"], {}, 0.0), pi.init(ctl, SPEC["pi"], {}, 0.0),
             sp.init(src, SPEC["table_fmi"], {}, 0.0)]
h, n = SPEC["h"], SPEC["n"]
fmu_trace = []
for k in range(n):  # Jacobi: every unit reads the others' outputs at t, then all step
    t = k * h
    y_src, y_ds, y_ctl = sp.read(src), ds.read(string), pi.read(ctl)
    pi.set(ctl, {"speed_setpoint": float.fromhex(y_src["speed_setpoint"]),
                 "surface_speed": float.fromhex(y_ds["surface_speed"])})
    ds.set(string, {"top_drive_torque": float.fromhex(y_ctl["top_drive_torque"])})
    for unit, s in ((ds, string), (pi, ctl), (sp, src)):
        s.doStep(t, h)
    fmu_trace.append([y_ds["bit_speed"], y_ds["surface_speed"], y_ctl["top_drive_torque"]])
r["pinned"] = {m: sorted(os.path.basename(p) for p in sys.modules[m].__dict__.get("_PYSTATE_PINNED", ()))
               for m in ("drillstring_fmu", "rig_pi_fmu", "rig_setpoints_fmu")}
for s in (string, ctl, src):
    s.terminate()
    s.freeInstance()
# the same rig in plain Python: the bundled packages the FMUs loaded
from drillstring import DrillStringParams
from drillstring.simulator import Simulator
from rig_control import LAWS
sim = Simulator(DrillStringParams(SPEC["params"]))
law, table = LAWS["pi"](**SPEC["pi"]), LAWS["setpoints"](**SPEC["table"])
y_ctl = law.initial_outputs({p.name: p.start for p in law.inputs}, t0=0.0)
y_src = table.initial_outputs({}, t0=0.0)
y_ds = sim.outputs()
ref = []
for k in range(n):
    t = k * h
    ref.append([float(y_ds["bit_speed"]).hex(), float(y_ds["surface_speed"]).hex(),
                float(y_ctl["top_drive_torque"]).hex()])
    u_ctl = {"speed_setpoint": y_src["speed_setpoint"], "surface_speed": y_ds["surface_speed"]}
    torque = y_ctl["top_drive_torque"]
    sim.step((t + h) - sim.time, top_drive_torque=torque)
    y_ds = sim.outputs()
    y_ctl = law.step(t, h, u_ctl)
    y_src = table.step(t, h, {})
r["same_as_python"] = fmu_trace == ref
r["trace"] = fmu_trace
r["errors"] = messages(min_status=2)
done(r)
'''


@pytest.mark.slow
def test_rig_of_fmus_in_one_process_is_the_python_rig(fmus, drillstring_fmu, tmp_path):
    spec = _spec(fmus, laws=["pi", "setpoints"])
    spec.update(drillstring=drillstring_fmu, params=RIG_PARAMS, pi=SETTINGS["pi"], table=RIG_TABLE,
                table_fmi=LAWS["setpoints"].fmi_values(RIG_TABLE), h=RIG_H, n=RIG_STEPS)
    r = run_fmus(tmp_path, spec, _RIG)
    assert r["init"] == [0, 0, 0] and r["errors"] == [], r["errors"]
    # three FMUs side by side through the native layer: no pythonfmu mitigation to apply
    assert r["pinned"] == {"drillstring_fmu": [], "rig_pi_fmu": [], "rig_setpoints_fmu": []}
    assert r["same_as_python"], "the co-simulated rig must be bitwise the plain-Python rig"
    speed = [float.fromhex(row[1]) for row in r["trace"]]
    torque = [float.fromhex(row[2]) for row in r["trace"]]
    # the PI spins the top drive up along the set-point ramp (20 rad/s from t = 1 s) ...
    assert max(abs(x) for x in torque) == pytest.approx(SETTINGS["pi"]["torque_limit"])
    assert speed[-1] == pytest.approx(20.0, abs=2.0), speed[-50:]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux host only")
def test_non_python_host_runs_each_controller_and_exits_cleanly(fmus, tmp_path):
    """The project's C host (tests/c_host/, in :func:`chost.host_env` for the library:
    libpython preloaded for pythonfmu's): 200 steps, free, dlclose, exit 0."""
    import chost

    try:
        host = chost.build_host(tmp_path)
    except chost.HostUnavailable as exc:
        pytest.skip(str(exc))
    for law, path in fmus.items():
        fmu = chost.extract_fmu(path, tmp_path / law)
        try:
            fmu.env()
        except chost.HostUnavailable as exc:
            pytest.skip(str(exc))
        out = next(v for v in fmu.variables.values() if v.causality == "output")
        r = chost.run_host(host, fmu, "--steps", "200", "--step", "0.01", outputs=[out.name],
                           csv_path=tmp_path / f"{law}.csv", timeout=RUN_TIMEOUT)
        assert r.returncode == 0 and r.statuses == [] and r.exited_cleanly, f"{law}: {r}"
        got = r.table()[f"vr{out.valueReference}"]
        # default settings, inputs never set (their port starts), 200 steps of 0.01 s: the plain law
        ctl = LAWS[law]()
        starts = {p.name: p.start for p in ctl.inputs}
        ctl.initial_outputs(starts, t0=0.0)
        for k in range(200):
            expect = ctl.step(k * 0.01, 0.01, starts)[out.name]
        assert len(got) == 201 and got[-1] == expect, (law, got[-1], expect)  # %.17g: exact
