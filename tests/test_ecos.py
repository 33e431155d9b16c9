"""The Ecos co-simulation engine (ecospy + tbb from PyPI) on the same SSPs as rigsim's master.

Ecos runs in its own process: its C++ command line ``ecos simulate`` (a non-Python host:
libpython preloaded) or ecospy in a Python subprocess. The CLI's CSV has 6 decimals
(``std::to_string``); ecospy's ``get_real`` gives full precision for the 1e-9 comparisons.
"""
from __future__ import annotations

import importlib.util
import os
import sys

import numpy as np
import pytest

if importlib.util.find_spec("ecospy") is None:  # importing it needs libtbb preloaded
    pytest.skip("the Ecos engine needs: pip install ecospy tbb", allow_module_level=True)

import rigsim
from rigsim import CoSimulationError, SystemStructureError, run_ssp
from rigsim.ecos import ecos_environment, ecos_executable, libtbb_path, read_ecos_csv, run_ecos
from rigsim_fmus import drillstring_fmu, run_in_subprocess
from test_rigsim import _loop, lags  # noqa: F401  (session fixture: the lag FMUs)

CSV_RESOLUTION = 1e-6  # the CLI writes fixed-point with 6 decimals


@pytest.fixture(scope="module")
def loop_ssp(lags, tmp_path_factory):  # noqa: F811
    return _loop(lags, tmp_path_factory.mktemp("ecos_loop") / "loop.ssp")


def test_ecos_cli_is_set_up(tmp_path):
    exe = ecos_executable()
    assert os.access(exe, os.X_OK)
    assert libtbb_path().name == "libtbb.so.12"
    env = ecos_environment(base={"PATH": "/usr/bin"})
    assert str(libtbb_path().parent) in env["LD_LIBRARY_PATH"].split(os.pathsep)
    assert "LD_PRELOAD" not in env and env["PATH"] == "/usr/bin"   # the project's FMUs: nothing more
    env = ecos_environment(base={"PATH": "/usr/bin"}, preload_python=True)   # pythonfmu's own library
    assert "libpython" in env["LD_PRELOAD"] and env["PATH"].split(os.pathsep)[0] == os.path.dirname(sys.executable)


def test_ecos_cli_preloads_python_only_for_pythonfmu_own_library(lags, tmp_path):  # noqa: F811
    from rigsim.ecos import needs_python_preload

    assert needs_python_preload([lags["speed"]])       # the test lags: pythonfmu 0.7's library
    own = tmp_path / "own.fmu"                          # an FMU with the project's native layer
    import zipfile
    with zipfile.ZipFile(own, "w") as zf:
        zf.writestr("resources/slavemodule.txt", "m")
        zf.writestr("resources/python_runtime.txt", "x")
    assert not needs_python_preload([own])


def test_ecos_cli_loop_equals_master_jacobi(loop_ssp, tmp_path):
    ecos = run_ssp(loop_ssp, 1.0, 0.01, engine="ecos", out_dir=tmp_path)
    master = run_ssp(loop_ssp, 1.0, 0.01, coupling="jacobi")
    assert ecos.engine == "ecos-cli" and (tmp_path / "loop.csv").exists()
    np.testing.assert_allclose(ecos.time, master.time, rtol=0, atol=1e-12)
    for name in ("a.y", "b.y", "a.u", "b.u"):
        np.testing.assert_allclose(ecos[name], master[name], rtol=0, atol=CSV_RESOLUTION, err_msg=name)


def test_ecospy_loop_equals_master_jacobi_to_machine_precision(loop_ssp):
    ecos = run_ssp(loop_ssp, 1.0, 0.01, engine="ecos", mode="python")
    master = run_ssp(loop_ssp, 1.0, 0.01, coupling="jacobi")
    gs = run_ssp(loop_ssp, 1.0, 0.01, coupling="gauss_seidel")
    for name in ("a.y", "b.y"):
        # same initialization protocol, same Jacobi exchange; Ecos accumulates its time
        np.testing.assert_allclose(ecos[name], master[name], rtol=0, atol=1e-13, err_msg=name)
    assert np.max(np.abs(ecos["b.y"] - gs["b.y"])) > 1e-3  # and Ecos is not Gauss-Seidel


def test_ecos_parameter_values_from_the_caller(loop_ssp):
    ecos = run_ssp(loop_ssp, 1.0, 0.01, engine="ecos", mode="python", parameters={"a.k": 0.3})
    master = run_ssp(loop_ssp, 1.0, 0.01, parameters={"a.k": 0.3})
    np.testing.assert_allclose(ecos["a.y"], master["a.y"], rtol=0, atol=1e-13)
    assert np.max(np.abs(ecos["a.y"] - run_ssp(loop_ssp, 1.0, 0.01)["a.y"])) > 1e-3


def test_ecos_bad_input_is_refused_before_the_run(loop_ssp):
    with pytest.raises(SystemStructureError, match=r"a.tau = -1.0 \(caller\): tau = -1 s is outside its declared range"):
        run_ssp(loop_ssp, 1.0, 0.01, engine="ecos", parameters={"a.tau": -1.0})
    with pytest.raises(ValueError, match="Jacobi only"):
        run_ssp(loop_ssp, 1.0, 0.01, engine="ecos", coupling="gauss_seidel")
    with pytest.raises(ValueError, match="at least 10"):
        run_ssp(loop_ssp, 0.05, 0.01, engine="ecos")


def test_ecos_failed_step_is_reported_not_stepped_over(lags, tmp_path):  # noqa: F811
    # Ecos ignores fmi2Discard and steps on; the runner reads the FMU's logged reason
    path = _loop(lags, tmp_path / "div.ssp", a={"k": 30.0, "y_limit": 1e3},
                 b={"k": -30.0, "y_limit": 1e3})
    with pytest.raises(CoSimulationError, match=r"Ecos: component 'b' reported a failed step .*"
                       r"\[fmi2Error\] output y = 26998.8 left its limit y_limit = 1000 at t = 1.5 s"):
        run_ssp(path, 5.0, 0.5, engine="ecos")


def test_read_ecos_csv(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("iterations, time, m::y[REAL], m::on[BOOL], m::s[STR]\n"
                 "0, 0, 1.500000, 1, a\n1, 0.1, 2.000000, 0, b\n")
    t, cols = read_ecos_csv(p, 0.0, 0.1)
    assert list(t) == [0.0, 0.1] and list(cols) == ["m.y", "m.on"]
    assert list(cols["m.y"]) == [1.5, 2.0]


# --- drillstring.fmu alone -----------------------------------------------------------

@pytest.mark.fmu
@pytest.mark.slow
def test_ecos_cli_runs_drillstring_fmu_alone_like_fmpy(tmp_path, tmp_path_factory):
    fmu = drillstring_fmu(tmp_path_factory)
    cli = run_ecos(fmu, 5.0, 0.01, mode="cli", out_dir=tmp_path)   # the C++ host, one FMU
    py = run_ecos(fmu, 5.0, 0.01, mode="python")
    ref = run_in_subprocess(f"""
import fmpy
r = fmpy.simulate_fmu({str(fmu)!r}, stop_time=5.0, output_interval=0.01, output=["bit_speed", "wob"])
out["time"], out["bit_speed"], out["wob"] = r["time"], r["bit_speed"], r["wob"]
""", tmp_path)
    np.testing.assert_allclose(cli.time, ref["time"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(cli["instance.bit_speed"], ref["bit_speed"], rtol=0, atol=CSV_RESOLUTION)
    np.testing.assert_allclose(py["instance.bit_speed"], ref["bit_speed"], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(py["instance.wob"], ref["wob"], rtol=1e-9, atol=1e-9 * np.max(ref["wob"]))
    assert np.ptp(ref["bit_speed"]) > 1.0


# --- the rig ----------------------------------------------------------------------------

@pytest.fixture(scope="session")
def rigs(tmp_path_factory):
    from rigsim_fmus import rig_ssps
    return rig_ssps(tmp_path_factory)


@pytest.mark.fmu
@pytest.mark.slow
def test_ecos_rig_jacobi_equals_master(rigs, tmp_path):
    ssp = rigs["pi"]
    master = run_in_subprocess(f"""
import rigsim
r = rigsim.run_ssp({str(ssp)!r}, 10.0, 0.01, coupling="jacobi")
out["time"], out["bit_speed"] = r.time, r["drillstring.bit_speed"]
out["torque"] = r["controller.top_drive_torque"]
""", tmp_path)
    ecos = run_ssp(ssp, 10.0, 0.01, engine="ecos", mode="python")
    scale = np.max(np.abs(master["bit_speed"]))
    np.testing.assert_allclose(ecos["drillstring.bit_speed"], master["bit_speed"], rtol=0,
                               atol=1e-9 * scale)
    np.testing.assert_allclose(ecos["controller.top_drive_torque"], master["torque"], rtol=0,
                               atol=1e-9 * 40e3)


@pytest.mark.fmu
@pytest.mark.slow
def test_ecos_cli_runs_the_rig(rigs, tmp_path):
    ssp = rigs["z_torque"]
    cli = run_ssp(ssp, 10.0, 0.01, engine="ecos", out_dir=tmp_path)
    master = run_in_subprocess(f"""
import rigsim
r = rigsim.run_ssp({str(ssp)!r}, 10.0, 0.01)
out["bit_speed"] = r["drillstring.bit_speed"]
""", tmp_path)
    np.testing.assert_allclose(cli["drillstring.bit_speed"], master["bit_speed"], rtol=0,
                               atol=CSV_RESOLUTION)


def test_only_fmus_on_pythonfmus_own_library_get_libpython_preloaded(lags, tmp_path_factory):  # noqa: F811
    from rigsim.ecos import needs_python_preload

    assert needs_python_preload([lags["speed"]])                          # pythonfmu 0.7's library
    assert not needs_python_preload([drillstring_fmu(tmp_path_factory)])   # the native FMI layer


# --- temporary files: an Ecos run leaves nothing behind -------------------------------------
# Ecos extracts an SSP into <temp>/ecos_ssp_<uuid> and never removes it; the runner gives the
# engine a temp folder of its own (TMPDIR) inside the run's folder and removes that.

def _run_with_tmpdir(code: str, tmpdir, timeout=600):
    """Run ``code`` in a fresh interpreter whose temp folder (TMPDIR) is ``tmpdir``."""
    import subprocess
    import sys

    from rigsim_fmus import clean_env

    return subprocess.run([sys.executable, "-c", code], cwd=tmpdir, env=clean_env(TMPDIR=str(tmpdir)),
                          capture_output=True, text=True, timeout=timeout)


def test_the_ecos_engine_itself_leaves_its_ssp_folder_behind(loop_ssp, tmp_path):
    """What the runner guards against (and what the tests below count): ``ecos simulate``
    on its own leaves ``ecos_ssp_<uuid>`` in TMPDIR after a successful run."""
    import subprocess

    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    env = ecos_environment(preload_python=True)
    env["TMPDIR"] = str(tmpdir)
    proc = subprocess.run([str(ecos_executable()), "simulate", "--path", str(loop_ssp), "--stopTime", "0.2",
                           "--stepSize", "0.01", "--noCsv", "--noParallel"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert [p.name.startswith("ecos_ssp_") for p in tmpdir.iterdir()] == [True]


@pytest.mark.parametrize("mode", ["cli", "python"])
def test_an_ecos_run_leaves_nothing_in_the_temp_folder(mode, loop_ssp, tmp_path):
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    proc = _run_with_tmpdir(f"""
import tempfile, rigsim
assert tempfile.gettempdir() == {str(tmpdir)!r}
r = rigsim.run_ssp({str(loop_ssp)!r}, 1.0, 0.01, engine="ecos", mode={mode!r}, parameters={{"a.k": 0.3}})
assert r.engine == "ecos-{mode}" and len(r.time) == 101
print("ran")
""", tmpdir)
    assert proc.returncode == 0 and "ran" in proc.stdout, proc.stdout + proc.stderr
    assert sorted(p.name for p in tmpdir.iterdir()) == []


def test_a_failed_ecos_run_leaves_nothing_in_the_temp_folder(lags, tmp_path):  # noqa: F811
    """A step the FMU refuses (CLI: CoSimulationError from its log), a parameter refused
    by the preflight check, and a run that overruns its timeout (ecospy, killed)."""
    path = _loop(lags, tmp_path / "div.ssp", a={"k": 30.0, "y_limit": 1e3}, b={"k": -30.0, "y_limit": 1e3})
    loop = _loop(lags, tmp_path / "loop.ssp")
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    proc = _run_with_tmpdir(f"""
import os, subprocess, rigsim
from rigsim.ecos import run_ecos
try:
    rigsim.run_ssp({str(path)!r}, 5.0, 0.5, engine="ecos")
except rigsim.CoSimulationError as exc:
    print("refused step:", exc.component)
try:
    rigsim.run_ssp({str(loop)!r}, 1.0, 0.01, engine="ecos", parameters={{"a.tau": -1.0}})
except rigsim.SystemStructureError:
    print("refused parameter")
try:   # 1e6 steps: about 15 s of ecospy; it has extracted the SSP long before 3 s
    run_ecos({str(loop)!r}, 10000.0, 0.01, mode="python", preflight=False, timeout=3.0)
except subprocess.TimeoutExpired:
    print("timed out")
""", tmpdir)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.split("\n")[:3] == ["refused step: b", "refused parameter", "timed out"], proc.stdout
    assert sorted(p.name for p in tmpdir.iterdir()) == []


def test_an_interrupted_ecos_run_leaves_nothing_in_the_temp_folder(loop_ssp, tmp_path):
    """Ctrl-C (SIGINT to the Python process) while ``ecos simulate`` runs: the engine is
    killed, waited for, and the run's folder removed before KeyboardInterrupt goes on."""
    import signal
    import subprocess
    import sys
    import time

    from rigsim_fmus import clean_env

    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    # Ctrl-C as in a terminal: an earlier test of the session may leave SIGINT ignored, which
    # a child inherits (and Python then keeps)
    code = f"""
import signal
signal.signal(signal.SIGINT, signal.default_int_handler)
import rigsim
rigsim.run_ssp({str(loop_ssp)!r}, 1000.0, 0.01, engine="ecos")   # 1e5 steps: about 25 s
"""
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=tmp_path, env=clean_env(TMPDIR=str(tmpdir)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not list(tmpdir.glob("rigsim_ecos_*/tmp/ecos_ssp_*")):   # the engine is running
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.05)
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode != 0 and "KeyboardInterrupt" in err, out + err
    assert sorted(p.name for p in tmpdir.iterdir()) == []
