"""rigsim's master in its pieces: the exchange plan from a system alone (no FMU), the
observers through their interface (the recorder, the progress bar, a user's), instance
names with dots, FMPy's public names only."""
from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

import rigsim
from rigsim import Observer, run_ssp
from rigsim.plan import Link, build_plan
from rigsim.ssp_writer import SspWriter
from rigsim.structure import Component, Connection, SystemStructure, Variable, split_name
from rigsim_fmus import lag_reference
from test_rigsim import A, B, H, _loop, lags  # noqa: F401  (session fixture: the lag FMUs)

RIGSIM = Path(rigsim.__file__).parent


def _var(name, vr, causality, typ="Real", unit=None):
    return Variable(name, vr, typ, causality, "continuous" if causality != "parameter" else "fixed",
                    unit, None, None, None)


def _component(name, *variables):
    return Component(name=name, source=f"resources/{name}.fmu", fmu_path=None,
                     variables={v.name: v for v in variables})


def _system():
    """Three components, no FMU: a dotted instance name, a Boolean link, a scaled link."""
    plant = _component("rig.plant", _var("u", 0, "input", unit="N.m"), _var("y", 1, "output", unit="rad/s"),
                       _var("on", 2, "output", "Boolean"), _var("k", 3, "parameter"))
    ctrl = _component("ctrl", _var("w", 10, "input", unit="rad/s"), _var("enable", 11, "input", "Boolean"),
                      _var("tau", 12, "output", unit="N.m"), _var("mode", 13, "output", "Integer"))
    log = _component("log", _var("m", 20, "input", "Integer"), _var("x", 21, "output"))
    conns = [Connection("rig.plant", "y", "ctrl", "w"), Connection("rig.plant", "on", "ctrl", "enable"),
             Connection("ctrl", "tau", "rig.plant", "u", factor=2.0, offset=0.5),
             Connection("ctrl", "mode", "log", "m")]
    return SystemStructure(name="s", path=Path("s.ssp"), directory=Path("."), components=[plant, ctrl, log],
                           connections=conns, parameter_sets={})


def test_the_exchange_plan_is_built_from_the_structure_alone():
    plan = build_plan(_system())
    assert plan.components == ("rig.plant", "ctrl", "log")
    assert [(o.name, o.slot, o.value_reference, o.index) for o in plan.real_outputs] == [
        ("rig.plant.y", 0, 1, 0), ("ctrl.tau", 1, 12, 1), ("log.x", 2, 21, 2)]
    assert [(o.name, o.fmi_type, o.index) for o in plan.int_outputs] == [
        ("rig.plant.on", "Boolean", 0), ("ctrl.mode", "Integer", 1)]
    # links in the order of their target slot, each with named ends
    assert plan.links[0] == Link(source_slot=1, source_vr=12, target_slot=0, target_vr=0, fmi_type="Real",
                                 source_index=1, source=("ctrl", "tau"), target=("rig.plant", "u"),
                                 factor=2.0, offset=0.5, unit="N.m")
    assert [(k.target, k.source_slot, k.source_vr, k.target_slot, k.target_vr, k.source_index)
            for k in plan.links[1:]] == [(("ctrl", "w"), 0, 1, 1, 10, 0), (("ctrl", "enable"), 0, 2, 1, 11, 0),
                                         (("log", "m"), 1, 13, 2, 20, 1)]
    ctrl = plan.slot(1)
    assert ctrl.real_outputs == ((12,), 1) and ctrl.int_outputs == {"Integer": ((13,), 1)}
    assert [k.target_vr for k in ctrl.real_inputs] == [10]
    assert [k.target_vr for k in ctrl.int_inputs["Boolean"]] == [11]


def test_the_plan_follows_the_stepping_order():
    plan = build_plan(_system(), order=[2, 0, 1])
    assert plan.components == ("log", "rig.plant", "ctrl")
    assert [o.name for o in plan.real_outputs] == ["log.x", "rig.plant.y", "ctrl.tau"]
    # a slot's outputs stay contiguous: one call gets them all
    assert plan.slot(2).real_outputs == ((12,), 2) and plan.output("ctrl", "tau").slot == 2
    assert [(k.target, k.source_slot, k.target_slot) for k in plan.links] == [
        (("log", "m"), 2, 0), (("rig.plant", "u"), 2, 1), (("ctrl", "w"), 1, 2), (("ctrl", "enable"), 1, 2)]


@pytest.mark.parametrize("name, expect", [
    ("rig.plant.y", ("rig.plant", "y")), ("rig.plant.top_drive.mode", ("rig.plant", "top_drive.mode")),
    ("rig.y", ("rig", "y")), ("ctrl.a.b", ("ctrl", "a.b")), ("nobody.x.y", ("nobody", "x.y"))])
def test_instance_and_variable_by_the_longest_known_instance(name, expect):
    assert split_name(name, ["rig", "rig.plant", "ctrl"]) == expect


def test_caller_values_for_a_dotted_instance_name():
    values = rigsim.resolve_parameters(_system(), parameters={"rig.plant.k": 3.0})
    assert [(v.component, v.variable, v.value) for v in values] == [("rig.plant", "k", 3.0)]


# --- with the lag FMUs ---------------------------------------------------------------------
def _dotted_loop(lags, path):  # noqa: F811
    w = SspWriter("dotted")
    w.add_component("rig.a", lags["speed"], {k: A[k] for k in ("k", "tau", "y0")})
    w.add_component("rig.a.b", lags["torque"], {k: B[k] for k in ("k", "tau", "y0")})
    w.connect("rig.a.y", "rig.a.b.u")
    w.connect("rig.a.b.y", "rig.a.u")
    return w.write(path)


@pytest.fixture(scope="module")
def dotted_ssp(lags, tmp_path_factory):  # noqa: F811
    return _dotted_loop(lags, tmp_path_factory.mktemp("dotted") / "dotted.ssp")


def test_instance_names_with_dots_run_in_the_master(dotted_ssp):
    r = run_ssp(dotted_ssp, 1.0, H, parameters={"rig.a.b.k": B["k"]})
    ref = lag_reference(100, H, {"a": A, "b": B}, ["a", "b"], jacobi=True)
    np.testing.assert_allclose(r["rig.a.y"], ref["a"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["rig.a.b.y"], ref["b"], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(r["rig.a.b.u"], r["rig.a.y"])
    assert r.units["rig.a.b.u"] == "rad/s"


def test_a_dotted_instance_that_stops_the_run_is_named(lags, tmp_path):  # noqa: F811
    w = SspWriter("dotted")
    w.add_component("rig.a", lags["speed"], {"k": 30.0, "tau": 0.05, "y0": 1.0, "y_limit": 1e3})
    w.add_component("rig.a.b", lags["torque"], {"k": -30.0, "tau": 0.02, "y0": 0.0, "y_limit": 1e3})
    w.connect("rig.a.y", "rig.a.b.u")
    w.connect("rig.a.b.y", "rig.a.u")
    with pytest.raises(rigsim.CoSimulationError) as exc:
        run_ssp(w.write(tmp_path / "div.ssp"), 10.0, 0.5)
    assert exc.value.component == "rig.a.b" and "component 'rig.a.b'" in str(exc.value)


@pytest.mark.skipif(importlib.util.find_spec("ecospy") is None, reason="needs ecospy and tbb")
@pytest.mark.parametrize("mode", ["python", "cli"])
def test_instance_names_with_dots_run_in_ecos(dotted_ssp, mode):
    ecos = run_ssp(dotted_ssp, 1.0, H, engine="ecos", mode=mode, parameters={"rig.a.b.k": B["k"]})
    master = run_ssp(dotted_ssp, 1.0, H)
    tol = 1e-12 if mode == "python" else 1e-6       # the CLI's CSV has 6 decimals
    for name in ("rig.a.y", "rig.a.b.y", "rig.a.b.u"):
        np.testing.assert_allclose(ecos[name], master[name], rtol=0, atol=tol)


class _Watch(Observer):
    """A user's observer: every value of b.y it was shown, and the calls it got."""

    def __init__(self):
        self.calls, self.seen, self.view = [], [], None

    def initialized(self, view):
        self.view = view
        self.calls.append(("initialized", view.n_steps, view.t_start))
        self.seen.append(view.value("b.y"))

    def step_complete(self, step, time):
        self.seen.append(self.view.value("b.y"))
        if step == 1:
            self.calls.append(("step", step, time, self.view.value("b.u"), self.view.value("a.y")))

    def finished(self, error):
        self.calls.append(("finished", error))


def test_a_user_observer_sees_every_step(lags, tmp_path):  # noqa: F811
    path = _loop(lags, tmp_path / "loop.ssp")
    watch = _Watch()
    r = run_ssp(path, 1.0, H, observers=[watch], record_every=10)
    full = run_ssp(path, 1.0, H)
    np.testing.assert_array_equal(watch.seen, full["b.y"])       # every step, not only the recorded
    np.testing.assert_array_equal(r["b.y"], full["b.y"][::10])
    assert watch.calls[0] == ("initialized", 100, 0.0)
    assert watch.calls[1] == ("step", 1, H, full["a.y"][1], full["a.y"][1])   # b.u is a.y
    assert watch.calls[-1] == ("finished", None) and len(watch.calls) == 3
    with pytest.raises(ValueError, match="read-only"):
        watch.view.real[0] = 1.0
    with pytest.raises(KeyError, match="no output or connected input 'a.k'"):
        watch.view.value("a.k")


def test_an_observer_is_told_when_a_run_stops(lags, tmp_path):  # noqa: F811
    path = _loop(lags, tmp_path / "div.ssp", a={"k": 30.0, "y_limit": 1e3}, b={"k": -30.0, "y_limit": 1e3})
    watch = _Watch()
    with pytest.raises(rigsim.CoSimulationError) as exc:
        run_ssp(path, 10.0, 0.5, observers=[watch])
    assert watch.calls[-1] == ("finished", exc.value) and len(watch.seen) == 3     # t = 0, 0.5, 1


def test_progress_bar_enabled_shows_on_a_short_run(lags, tmp_path, capsys):  # noqa: F811
    pytest.importorskip("tqdm")
    from rigsim.observers import ProgressBar
    path = _loop(lags, tmp_path / "loop.ssp")
    run_ssp(path, 0.1, H, progress=True)                       # 10 steps, stderr not a terminal
    assert "co-simulation" in capsys.readouterr().err
    run_ssp(path, 0.1, H, progress=None)                       # short run: none
    run_ssp(path, 0.1, H, progress=False)
    assert capsys.readouterr().err == ""
    assert ProgressBar(True).wanted(1) and not ProgressBar(False).wanted(10 ** 6)
    assert not ProgressBar(None).wanted(1999) and ProgressBar(None).wanted(2000)


def test_no_private_attributes_of_fmpy_objects():
    """rigsim reaches FMPy through its public names only (no ``_functions``, ``_call``, ...)."""
    for path in sorted(RIGSIM.glob("*.py")):
        text = path.read_text()
        for pattern in (r"_functions", r"\bfmu\._", r"\bdll\._", r"getattr\([^)]*\"_", r"from fmpy[.\w]* import _"):
            assert not re.search(pattern, text), f"{path.name}: {pattern}"


def test_slots_get_every_attribute_in_init():
    """Each class of the master's pieces sets its attributes in __init__ (no attribute is
    first written in another method)."""
    import ast
    for name in ("slots.py", "fmi_host.py", "master.py", "observers.py"):
        tree = ast.parse((RIGSIM / name).read_text())
        for cls in (n for n in tree.body if isinstance(n, ast.ClassDef)):
            methods = {f.name: f for f in cls.body if isinstance(f, ast.FunctionDef)}
            if "__init__" not in methods:
                continue
            in_init = _self_attributes(methods["__init__"])
            for fname, f in methods.items():
                late = _self_attributes(f) - in_init
                assert not late, f"{name}: {cls.name}.{fname} sets {sorted(late)} outside __init__"


def _self_attributes(func) -> set[str]:
    import ast
    out = set()
    for node in ast.walk(func):
        targets = node.targets if isinstance(node, ast.Assign) else (
            [node.target] if isinstance(node, (ast.AugAssign, ast.AnnAssign)) else [])
        for t in targets:
            for e in (t.elts if isinstance(t, ast.Tuple) else [t]):
                if isinstance(e, ast.Attribute) and isinstance(e.value, ast.Name) and e.value.id == "self":
                    out.add(e.attr)
    return out
