"""The stability explorer without a browser: the form against the schema, the charts
against compute_chart, the point run against the severity module, jobs and cancelling,
the rig comparison against run_rig.py's own summary, the exports, the command line."""
from __future__ import annotations

import csv
import io
import os
import subprocess
import sys
import threading
import time
import zipfile

import numpy as np
import pytest

from drillstring import DrillStringParams
from drillstring.params import FIELDS, SCHEMA
from drillstring_stability import compute_chart
from drillstring_stability.explore import exports, figures
from drillstring_stability.explore.form import SLIDERS, form_groups, parse_value, read_form
from drillstring_stability.explore.jobs import JobFailed, JobRunner, Progress
from drillstring_stability.explore.point_run import point_params, run_at
from drillstring_stability.explore.session import ChartRequest, Explorer
from drillstring_stability.severity import RunSettings, run_point

ENV = {**os.environ, "MPLBACKEND": "Agg"}
SMALL = ChartRequest(omega=(10.0, 40.0), wob=(20e3, 60e3), n=12)


def wait_for(runner: JobRunner, state="running", timeout=300.0) -> dict:
    """The runner's job once it is no longer in ``state`` (a guard against a hang, not a timing)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        snap = runner.snapshot()
        if snap["state"] != state:
            return snap
        time.sleep(0.02)
    raise AssertionError(f"job still {state} after {timeout} s: {runner.snapshot()}")


# --------------------------------------------------------------------------------------
# the form
# --------------------------------------------------------------------------------------
def test_the_form_has_every_schema_field_with_its_unit_range_and_provenance():
    rows = {r.path: r for _, _, _, group in form_groups() for r in group}
    assert list(rows) == list(FIELDS)
    assert [g for g, *_ in form_groups()] == [g.name for g in SCHEMA]
    for path, f in FIELDS.items():
        assert (rows[path].unit, rows[path].allowed, rows[path].provenance) == (f.unit, f.range_text(), f.provenance)
    assert {p for p, r in rows.items() if r.slider} == set(SLIDERS) == {
        "mud.k_f", "mud.n_f", "mud.tau_y", "geometry.pipe_length", "geometry.collar_length", "bit.wear_flat_length"}


@pytest.mark.parametrize("path, text, value", [("mud.k_f", "-1", -1.0), ("mud.n_f", "1.5", 1.5),
                                               ("bit.n_blades", "2.5", 2.5), ("mud.k_f", "abc", "abc"),
                                               ("mud.tau_y", "nan", float("nan"))])
def test_a_bad_entry_is_refused_with_the_schemas_own_message(path, text, value):
    parsed, problem = parse_value(path, text)
    assert parsed is None
    assert problem == FIELDS[path].check(value)
    assert path in problem and "\n" not in problem


def test_a_slider_follows_its_entry_within_its_span():
    from drillstring_stability.explore.form import slider_position

    assert slider_position("mud.k_f", "3.5") == 3.5
    assert slider_position("mud.k_f", "20") is None          # allowed (<= 50), beyond the slider's 10
    assert slider_position("mud.k_f", "-1") is None          # not allowed
    assert slider_position("bit.wear_flat_length", "0.002") == 0.002


def test_good_entries_become_parameters_and_relations_are_checked():
    ok = read_form({"mud.k_f": " 3 ", "bit.n_blades": "5", "mud.on_axial": [], "top_drive.mode": "torque"})
    assert ok.params == DrillStringParams(**{"mud.k_f": 3.0, "bit.n_blades": 5, "mud.on_axial": False,
                                             "top_drive.mode": "torque"})
    assert isinstance(ok.params["bit.n_blades"], int)
    bad = read_form({"operating.wob": "1000"})        # below the friction-only load sigma*a*l
    assert bad.params is None
    assert bad.field_errors["operating.wob"].startswith("operating.wob = 1000.0 N: must exceed")
    assert bad.problems == [bad.field_errors["operating.wob"]]


# --------------------------------------------------------------------------------------
# charts and figures
# --------------------------------------------------------------------------------------
def test_the_explorers_chart_is_the_chart_commands_and_keeps_the_one_before():
    ex = Explorer()
    first = ex.chart(DrillStringParams(), SMALL)
    thin = DrillStringParams(**{"mud.k_f": 1.2})
    second = ex.chart(thin, SMALL)
    ref = compute_chart(thin, *SMALL.grids())
    np.testing.assert_array_equal(second.upper_boundary, ref.upper_boundary)
    np.testing.assert_array_equal(second.low_speed_boundary, ref.low_speed_boundary)
    np.testing.assert_array_equal(second.growth_rate, ref.growth_rate)
    assert ex.previous is first and ex.current is second
    assert ex.chart(thin, ChartRequest(omega=(10.0, 40.0), wob=(20e3, 60e3), n=8)) is not second
    assert ex.previous is first                       # a new grid is not a new comparison


def test_the_chart_figure_draws_the_charts_boundaries():
    ex = Explorer()
    old = ex.chart(DrillStringParams(), SMALL)
    new = ex.chart(DrillStringParams(**{"mud.k_f": 3.0}), SMALL)
    fig = figures.chart_figure(new, old, point=(20.0, 40e3))
    traces = {t["name"]: t for t in fig["data"]}
    up = np.array([np.nan if y is None else y for y in traces["W0 boundary"]["y"]])
    np.testing.assert_allclose(up * 1e3, new.upper_boundary, rtol=1e-15)
    prev = np.array([np.nan if y is None else y for y in traces["previous W0 boundary"]["y"]])
    np.testing.assert_allclose(prev * 1e3, old.upper_boundary, rtol=1e-15)
    assert traces["selected point"]["x"] == [20.0] and traces["selected point"]["y"] == [40.0]
    assert np.isfinite(new.upper_boundary).sum() > 3 and np.nanmin(up * 1e3 - old.upper_boundary) > 1e3


def test_a_bad_chart_request_says_what_is_allowed():
    assert ChartRequest(omega=(30.0, 10.0)).problems() == [
        "Omega range = 30..10 rad/s: allowed is low < high, both finite"]
    assert ChartRequest(n=1).problems() == ["grid = 1 points per axis: allowed is an integer in [2, 200]"]


# --------------------------------------------------------------------------------------
# jobs
# --------------------------------------------------------------------------------------
def test_a_job_reports_progress_is_cancelled_and_failures_are_one_line():
    gate = threading.Event()

    def work(progress: Progress):
        progress.report(0.5, "half")
        gate.set()
        while True:
            progress.check()
            time.sleep(0.01)

    runner = JobRunner()
    runner.start("point", work)
    gate.wait(60)
    assert runner.snapshot()["fraction"] == 0.5 and runner.snapshot()["message"] == "half"
    runner.cancel()
    assert wait_for(runner)["state"] == "cancelled"

    def fails(progress):
        raise JobFailed("mud.k_f = 60 Pa.s^n: allowed is a finite number in [0, 50] Pa.s^n")

    runner.start("point", fails)
    snap = wait_for(runner)
    assert (snap["state"], snap["error"]) == ("failed", "mud.k_f = 60 Pa.s^n: allowed is a finite number in [0, 50] Pa.s^n")


def test_the_point_run_is_the_severity_modules_run():
    params = DrillStringParams(**{"mud.k_f": 3.0})
    run = run_at(Progress(), params, 30.0, 40e3)
    ref = run_point(params.replace(**{"operating.omega": 30.0, "operating.wob": 40e3}), RunSettings())
    assert run["summary"]["severity"] == pytest.approx(ref["severity"], rel=1e-12, abs=1e-15)
    for key in ("stick_fraction", "mean_rop", "peak_surface_torque", "mean_bit_speed"):
        assert run["summary"][key] == pytest.approx(ref[key], rel=1e-12, abs=1e-15), key
    assert len(run["time"]) == 6001 and run["time"][-1] == pytest.approx(60.0)
    assert set(run["traces"]) == {"bit_speed", "wob", "tob", "surface_torque"}
    keep = np.asarray(run["time"]) >= 30.0 - 1e-9
    b = np.asarray(run["traces"]["bit_speed"])[keep]
    assert (b.max() - b.min()) / (2 * b.mean()) == pytest.approx(ref["severity"], rel=1e-12)


def test_a_point_without_cutting_is_refused_with_the_schemas_message():
    with pytest.raises(JobFailed, match=r"operating.wob = 5000.0 N: must exceed the friction-only load"):
        point_params(DrillStringParams(), 20.0, 5e3)


def _new_processes(before: set[int]):
    import psutil

    return [c for c in psutil.Process().children(recursive=True) if c.pid not in before]


def _pids() -> set[int]:
    import psutil

    return {c.pid for c in psutil.Process().children(recursive=True)}


def test_cancelling_a_point_run_kills_its_process():
    import psutil

    from drillstring_stability.explore.child import start_fork_server

    start_fork_server()
    before = _pids()
    runner = JobRunner()
    # the fixed step: its bar moves by hundredths (bs3_adaptive runs in one call, so that the
    # result does not depend on the bar: simulate's _chunk)
    slow = DrillStringParams(**{"simulation.integrator": "bs3"})
    runner.start("point", run_at, slow, 20.0, 44e3, "rest", 3000.0)   # ~5 s of work
    end = time.monotonic() + 300
    while runner.snapshot()["fraction"] == 0.0 and time.monotonic() < end:
        time.sleep(0.02)
    assert 0 < runner.snapshot()["fraction"] < 1
    started = _new_processes(before)
    assert started                                   # the run's process, forked by the fork server
    runner.cancel()
    assert wait_for(runner)["state"] == "cancelled"
    assert not psutil.wait_procs(started, timeout=30)[1]


# --------------------------------------------------------------------------------------
# the rig's controllers
# --------------------------------------------------------------------------------------
def test_the_rig_comparison_is_run_rigs_run_at_the_point():
    from drillstring_stability.explore.rig_compare import compare_controllers, rig_command

    params = DrillStringParams(**{"mud.k_f": 3.0})
    progress = Progress()
    result = compare_controllers(progress, params, 30.0, 40e3, t_end=5.0, controllers=("soft_speed",))
    r = result["controllers"]["soft_speed"]
    # run_rig.py's summary.json of the run at the point: its severity is the traces' over its window
    assert r["summary"]["request"] == {"omega": 30.0, "wob": 40e3}
    assert (r["summary"]["controller"], r["summary"]["scenario"], r["summary"]["t_end"]) == ("soft_speed", "drill", 5.0)
    t, b = np.asarray(r["time"]), np.asarray(r["traces"]["bit_speed"])
    b = b[t >= t[-1] - 20.0 - 1e-9]
    assert (b.max() - b.min()) / (2 * b.mean()) == pytest.approx(r["summary"]["severity"], rel=1e-12)
    assert t[-1] == pytest.approx(5.0) and progress.fraction == 1.0
    cmd = rig_command("pi", 30.0, 40e3, 60.0, "case.toml", "out")
    assert cmd[1].endswith("examples/rig/run_rig.py") and cmd[2:] == [
        "--controller", "pi", "--scenario", "drill", "--omega", "30.0", "--wob", "40000.0", "--t-end", "60.0",
        "--params", "case.toml", "--out", "out"]


def test_cancelling_the_rig_comparison_kills_its_runs():
    import psutil

    from drillstring_stability.explore.rig_compare import compare_controllers

    before = _pids()
    runner = JobRunner()
    runner.start("rig", compare_controllers, DrillStringParams(), 20.0, 44e3, 60.0)
    end = time.monotonic() + 300
    while not any("run_rig.py" in " ".join(p.cmdline()) for p in _new_processes(before)) \
            and time.monotonic() < end:
        time.sleep(0.02)
    started = _new_processes(before)
    assert any("run_rig.py" in " ".join(p.cmdline()) for p in started)
    runner.cancel()
    assert wait_for(runner)["state"] == "cancelled"
    assert not psutil.wait_procs(started, timeout=30)[1]


# --------------------------------------------------------------------------------------
# exports
# --------------------------------------------------------------------------------------
def test_the_exports_are_the_commands_files(tmp_path):
    params = DrillStringParams(**{"mud.k_f": 3.0})
    chart = compute_chart(params, *SMALL.grids())
    grid_csv, boundary_csv = exports.chart_csv(chart)
    chart.to_csv(tmp_path)
    assert grid_csv == (tmp_path / "chart.csv").read_bytes()
    assert boundary_csv == (tmp_path / "boundary.csv").read_bytes()
    rows = list(csv.DictReader(io.StringIO(boundary_csv.decode())))
    up = [float(r["wob"]) for r in rows if r["kind"] == "upper"]
    assert up == [float(x) for x in chart.upper_boundary if np.isfinite(x)]
    assert exports.chart_png(chart).startswith(b"\x89PNG")
    (tmp_path / "case.toml").write_text(exports.case_toml(params))
    assert DrillStringParams.from_toml(tmp_path / "case.toml") == params


def test_the_report_export_is_report_study_default_for_the_parameters(tmp_path):
    params = DrillStringParams(**{"mud.k_f": 3.0})
    data = exports.report_zip(params.to_dict())
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        names = set(zf.namelist())
        md = zf.read("report/report.md").decode()
        case = zf.read("report/params/case.toml").decode()
        boundary = zf.read("report/boundary.csv")
    assert {"report/report.html", "report/default.png", "report/chart.csv"} <= names
    assert "Stability chart at the given parameters" in md and "mud.k_f" in md
    (tmp_path / "case.toml").write_text(case)
    assert DrillStringParams.from_toml(tmp_path / "case.toml") == params
    r = subprocess.run([sys.executable, "-m", "drillstring_stability", "report", "--study", "default",
                        "--params", str(tmp_path / "case.toml"), "--out", str(tmp_path / "cli")],
                       capture_output=True, text=True, env=ENV, timeout=600)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "cli" / "boundary.csv").read_bytes() == boundary


# --------------------------------------------------------------------------------------
# the command line
# --------------------------------------------------------------------------------------
def run_cli(capsys, *args) -> tuple[int, str]:
    from drillstring_stability.cli import main

    with pytest.raises(SystemExit) as done:
        main(list(args))
    return done.value.code, capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (("--port", "0"), "argument --port: '0': allowed is an integer in [1, 65535]"),
    (("--port", "http"), "argument --port: 'http' is not a port number (an integer in [1, 65535])"),
    (("--grid", "300"), "--grid: grid = 300 points per axis: allowed is an integer in [2, 200]"),
    (("--set", "mud.k_f=60"), "--set: 1 invalid drill-string parameter(s)"),
    (("--params", "nowhere.toml"), "--params nowhere.toml: no such file"),
])
def test_bad_explore_options_are_refused_in_one_line(capsys, args, message):
    code, err = run_cli(capsys, "explore", *args)
    assert code == 2
    assert message in err
    assert "Traceback" not in err


def test_a_busy_port_is_refused(capsys):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        code, err = run_cli(capsys, "explore", "--port", str(port))
    assert code == 2
    assert f"--port {port}: cannot listen on 127.0.0.1:{port}" in err and "allowed is a free port" in err
    assert len(err.strip().splitlines()) == 1


def test_a_case_file_is_loaded_or_refused_with_the_schemas_messages():
    from drillstring import ParameterError
    from drillstring_stability.explore.form import load_case

    params = DrillStringParams(**{"mud.k_f": 2.5, "geometry.pipe_length": 1500.0})
    assert load_case("my.toml", params.to_toml()) == params
    with pytest.raises(ParameterError) as bad:
        load_case("my.toml", "[mud]\nk_f = 60.0\n")
    assert bad.value.problems == [FIELDS["mud.k_f"].check(60.0)]
    with pytest.raises(ParameterError) as broken:
        load_case("my.toml", "[mud\n")
    assert broken.value.problems[0].startswith("my.toml: not valid TOML")
    from pathlib import Path
    well = (Path(__file__).resolve().parents[1] / "examples" / "cases" / "well_a.toml").read_text()
    case = load_case("well_a.toml", well)          # a real well rides along (the form edits the groups)
    assert case.well is not None and case == DrillStringParams.from_toml(
        Path(__file__).resolve().parents[1] / "examples" / "cases" / "well_a.toml")


def test_the_png_export_draws_the_previous_chart_too():
    ex = Explorer()
    ex.chart(DrillStringParams(), SMALL)
    ex.chart(DrillStringParams(**{"mud.k_f": 3.0}), SMALL)
    assert exports.chart_png(ex.current, ex.previous).startswith(b"\x89PNG")
