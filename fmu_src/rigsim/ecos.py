"""Run an SSP (or one FMU) in the Ecos co-simulation engine (``pip install ecospy tbb``).

Two ways, both in a separate process (a Python FMU in this process would import the
installed ``drillstring`` instead of its bundled copy):

- ``mode="cli"``: Ecos' C++ command line ``ecos simulate --path X.ssp ...``, a
  non-Python host. Its result CSV is read back. This is the mode that detects a failed
  step: Ecos itself ignores the status of ``fmi2DoStep`` and steps on, so the runner
  turns on the FMUs' debug logging (``--debugLogging -l debug``), and any message they
  log with fmi2Error/fmi2Fatal/fmi2Discard stops the result with
  :class:`~rigsim.master.CoSimulationError`.
- ``mode="python"``: ``ecospy.EcosSimulation`` in a Python subprocess, reading every
  recorded variable with ``get_real`` after each step: full double precision (the CLI's
  CSV has 6 decimals, ``std::to_string``).

What Ecos needs on Linux, set up by :func:`ecos_environment`:

- ``libtbb.so.12`` from the ``tbb`` wheel, installed in ``<venv>/lib``, which is not on
  the loader path: ``LD_LIBRARY_PATH=<venv>/lib`` for the CLI, a ``ctypes`` preload
  (RTLD_GLOBAL) before ``import ecospy`` in Python;
- the execute bit on ``ecospy/binaries/ecos``, which the wheel does not set (set here,
  or the binary is copied to a cache folder when the package is read-only);
- nothing for the project's FMUs: their native FMI layer finds and starts Python
  itself; an FMU with pythonfmu 0.7's own library needs libpython preloaded and the
  venv's ``bin`` first on ``PATH`` (``ecos_environment(preload_python=True)``).

Ecos facts this relies on (ecospy 0.7.2, its ``ssp.cpp``, ``simulate.hpp``,
``simulation.cpp``, ``fixed_step_algorithm.cpp``, ``csv_writer.cpp``):

- parameter sets are named by ``ssv:ParameterSet name=...``; all components' sets of
  one name are merged and applied only when named (``--parameterSet NAME``), after
  ``enterInitializationMode``; Real, Integer, Boolean and String values are supported;
- initialization: as many rounds of (set inputs, get outputs, transfer) as there are
  instances in initialization mode, then exit, transfer, set, get: outputs are
  exchanged before the first step, the same protocol as :class:`rigsim.master.Master`;
- stepping is Jacobi-type: every instance steps from the same outputs (threads unless
  ``--noParallel``); the CSV holds a row after initialization (iteration 0) and after
  every step; columns ``instance::variable[REAL|INT|BOOL|STR]``;
- the run continues while ``time + step <= stopTime`` with an accumulated time (so the
  runner asks for ``t_end + step/2``); fewer than 10 steps crash the CLI (its progress
  report divides by ``steps / 10``): the runner refuses those;
- Ecos extracts an SSP into ``ecos_ssp_<uuid>`` and each FMU into ``ecos_<model>_<uuid>``
  under ``std::filesystem::temp_directory_path()`` (``ecos/util/temp_dir.hpp``; libstdc++
  takes ``$TMPDIR``, ``$TMP``, ``$TEMP``, ``$TEMPDIR``, then ``/tmp``) and never removes
  the SSP's folder (the CLI and ecospy alike: about 4 MB a rig run).

Temporary files: each run gets one folder of its own (``rigsim_ecos_*`` in the caller's
temp folder) holding the SSP copy with the caller's values, the CLI's CSV and log
(without ``out_dir``), and the engine's temp folder (``TMPDIR`` of the Ecos process, of
the ecospy subprocess and of the preflight check). The folder is removed when the run
ends, also when it fails or is interrupted (KeyboardInterrupt, a timeout): the engine's
process group is killed and waited for first.
"""
from __future__ import annotations

import csv
import json
import os
import re
import shutil
import signal
import stat
import subprocess
import sys
import sysconfig
import tempfile
import textwrap
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .result import CoSimulationError, RigResult
from .structure import SystemStructureError, load_system, parse_value, split_name, variables_of
from .timegrid import communication_steps
from .validation import resolve_parameters, validate

__all__ = ["EcosError", "ecos_environment", "needs_python_preload", "ecos_executable", "libtbb_path", "libpython_path",
           "run_ecos", "read_ecos_csv"]


class EcosError(RuntimeError):
    """Ecos could not run (missing package, crash, unreadable result)."""


def _ecospy_dir() -> Path:
    import importlib.util
    spec = importlib.util.find_spec("ecospy")
    if spec is None or not spec.submodule_search_locations:
        raise EcosError("the Ecos engine needs the packages ecospy and tbb: "
                        "pip install 'ecospy==0.7.*' tbb (they are in the 'test' extra)")
    return Path(list(spec.submodule_search_locations)[0])


def libtbb_path() -> Path:
    """``libtbb.so.12`` from the ``tbb`` wheel (``<prefix>/lib``)."""
    for prefix in (sys.prefix, sys.base_prefix, sys.exec_prefix):
        p = Path(prefix) / "lib" / "libtbb.so.12"
        if p.exists():
            return p
    raise EcosError(f"libtbb.so.12 not found in {sys.prefix}/lib: pip install tbb")


def libpython_path() -> Path:
    """The shared libpython of this interpreter (preloaded for Python FMUs in the CLI)."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    for name in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")):
        if name and ".so" in name and (Path(libdir) / name).is_file():   # not a static libpython.a
            return Path(libdir) / name
    raise EcosError("this Python has no shared libpython (built without --enable-shared): "
                    "Python FMUs cannot run in the ecos command line")


def ecos_executable() -> Path:
    """``ecospy/binaries/ecos`` with its execute bit (set, or a copy in a cache folder)."""
    src = _ecospy_dir() / "binaries" / "ecos"
    if not src.exists():
        raise EcosError(f"{src} is missing (ecospy without its Linux binaries?)")
    if os.access(src, os.X_OK):
        return src
    try:
        src.chmod(src.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
        return src
    except OSError:
        pass
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "rigsim"
    cache.mkdir(parents=True, exist_ok=True)
    dst = cache / f"ecos-{src.stat().st_size}-{int(src.stat().st_mtime)}"
    if not dst.exists():
        shutil.copy2(src, dst)
        dst.chmod(0o755)
    return dst


def ecos_environment(base: dict | None = None, preload_python: bool = False) -> dict:
    """Environment for the ``ecos`` CLI: libtbb on the loader path.  ``preload_python``:
    also libpython preloaded and this environment's ``bin`` first on PATH, which FMUs
    built with pythonfmu 0.7's own library need (the project's FMUs do not)."""
    env = dict(os.environ if base is None else base)
    libdir = str(libtbb_path().parent)
    env["LD_LIBRARY_PATH"] = os.pathsep.join(x for x in (libdir, env.get("LD_LIBRARY_PATH")) if x)
    if preload_python:
        pre = str(libpython_path())
        env["LD_PRELOAD"] = " ".join(x for x in (pre, env.get("LD_PRELOAD")) if x)
        bindir = str(Path(sys.executable).parent)
        env["PATH"] = os.pathsep.join(x for x in (bindir, env.get("PATH")) if x)
    return env


_COL = re.compile(r"^(?P<inst>.*?)::(?P<var>.*)\[(?P<type>REAL|INT|BOOL|STR)\]$")


def read_ecos_csv(path, t_start: float, step: float) -> tuple[np.ndarray, dict]:
    """Read an Ecos CSV: time from the iteration column (``t0 + i h``; its time column
    has 6 significant digits), columns renamed ``instance.variable`` (STR dropped)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f, skipinitialspace=True))
    if not rows:
        raise EcosError(f"{path}: empty result")
    header = [h.strip() for h in rows[0]]
    data = [r for r in rows[1:] if r]
    cols = {}
    for j, h in enumerate(header[2:], start=2):
        m = _COL.match(h)
        if m is None or m.group("type") == "STR":
            continue
        name = f"{m.group('inst')}.{m.group('var')}"
        cols[name] = np.array([float(r[j]) for r in data])
    iterations = np.array([int(r[0]) for r in data])
    return t_start + iterations * step, cols


def _failures(text: str, system) -> list[tuple[str, str]]:
    """(component, "[status] message") of every FMU message of status Error/Fatal/Discard
    in an Ecos debug log."""
    out = []
    for line in text.splitlines():
        m = re.search(r"\[ecos\] \[debug\] \[(?P<who>[^\]]*)\] (?P<st>fmi2Error|fmi2Fatal|fmi2Discard) (?P<msg>.*)", line)
        if m:
            who = m.group("who")
            names = [c.name for c in system.components if who.endswith(c.source)] if system else []
            out.append(('/'.join(names) or Path(who).name, f"[{m.group('st')}] {m.group('msg').strip()}"))
    return out


def _with_overrides(system, values, overrides, tmpdir) -> Path:
    """A copy of the SSP whose bound .ssv files carry the caller's values."""
    import xml.etree.ElementTree as ET

    if not overrides:
        return system.path
    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
          "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    for k, v in ns.items():
        ET.register_namespace(k, v)
    by_comp = {}
    for p in values:
        if p.origin == "caller":
            by_comp.setdefault(p.component, []).append(p)
    ssd = ET.parse(system.directory / "SystemStructure.ssd")
    sources = {}
    for comp in ssd.getroot().iter(f"{{{ns['ssd']}}}Component"):
        for b in comp.iter(f"{{{ns['ssd']}}}ParameterBinding"):
            if b.get("source"):
                sources[comp.get("name")] = b.get("source")
    problems = [f"parameter {c}.{p[0].variable}: the Ecos engine takes caller values only "
                f"for components with a bound .ssv file; {c} has none"
                for c, p in by_comp.items() if c not in sources]
    if problems:
        raise SystemStructureError(str(system.path), problems)
    changed = {}
    for comp, params in by_comp.items():
        src = sources[comp]
        tree = ET.parse(system.directory / src)
        plist = tree.getroot().find("ssv:Parameters", ns)
        existing = {e.get("name"): e for e in plist.findall("ssv:Parameter", ns)}
        for p in params:
            var = system.component(comp).variables[p.variable]
            value, _ = parse_value(var, p.value)
            typ = "Integer" if var.type == "Enumeration" else var.type
            text = (repr(value) if typ == "Real" else
                    ("true" if value else "false") if typ == "Boolean" else str(value))
            e = existing.get(p.variable)
            if e is None:
                e = ET.SubElement(plist, f"{{{ns['ssv']}}}Parameter", {"name": p.variable})
            for child in list(e):
                e.remove(child)
            ET.SubElement(e, f"{{{ns['ssv']}}}{typ}", {"value": text})
        changed[src] = ET.tostring(tree.getroot(), encoding="unicode")
    out = Path(tmpdir) / system.path.name
    with zipfile.ZipFile(system.path) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = changed.get(item.filename)
            if data is not None:
                # Ecos matches the literal prefixes: keep 'ssv:'
                zout.writestr(item, '<?xml version="1.0" encoding="UTF-8"?>\n' + data)
            else:
                zout.writestr(item, zin.read(item.filename), compress_type=item.compress_type)
    return out


_PY_RUNNER = textwrap.dedent("""
    import ctypes, json, sys
    import numpy as np
    cfg = json.loads(sys.argv[1])
    ctypes.CDLL(cfg["libtbb"], mode=ctypes.RTLD_GLOBAL)
    from ecospy import EcosSimulation, EcosSimulationStructure
    if cfg["ssp"].endswith(".fmu"):
        ss = EcosSimulationStructure()
        ss.add_model("instance", cfg["ssp"])  # raises if it cannot
        sim = EcosSimulation(step_size=cfg["step"], structure=ss)
    else:
        sim = EcosSimulation(step_size=cfg["step"], ssp_path=cfg["ssp"])
    names = cfg["names"]
    kinds = cfg["kinds"]
    sim.init(cfg["t_start"], cfg["parameter_set"])
    get = {"R": sim.get_real, "I": sim.get_integer, "B": sim.get_bool}
    getters = [get[k] for k in kinds]
    n = cfg["n_steps"]
    out = np.empty((n + 1, len(names)))
    out[0] = [g(x) for g, x in zip(getters, names)]
    for k in range(n):
        sim.step(1)
        out[k + 1] = [g(x) for g, x in zip(getters, names)]
    sim.terminate()
    np.save(cfg["out"], out)
""")


def _run_child(cmd, cwd, env, timeout=None) -> subprocess.CompletedProcess:
    """``subprocess.run(cmd, capture_output=True, text=True)`` in a process group of its
    own that is gone when this returns or raises: on any exception (KeyboardInterrupt,
    the timeout) the whole group is killed and the child waited for, so nothing writes
    into the run's temporary folder while it is removed. (``subprocess.run`` does not
    wait after a KeyboardInterrupt, and kills only the child.)"""
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except BaseException:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        proc.communicate()       # reap it, close the pipes
        raise
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def _engine_environment(base: dict, engine_tmp: Path) -> dict:
    """``base`` with ``engine_tmp`` as the temp folder of every tool that asks
    (``std::filesystem::temp_directory_path``, Python's ``tempfile``, ...)."""
    env = dict(base)
    env["TMPDIR"] = str(engine_tmp)
    return env


def needs_python_preload(fmus) -> bool:
    """Whether an FMU runs on pythonfmu's own library (``resources/slavemodule.txt``
    without the project's ``resources/python_runtime.txt``), which takes Python from the
    host process: libpython preloaded into the CLI (``ecos_environment(preload_python=True)``)."""
    for fmu in fmus:
        try:
            with zipfile.ZipFile(fmu) as zf:
                names = set(zf.namelist())
        except (OSError, zipfile.BadZipFile):
            continue
        if "resources/slavemodule.txt" in names and "resources/python_runtime.txt" not in names:
            return True
    return False


def _preflight(ssp, set_name, timeout, shown, cwd, engine_tmp) -> None:
    cmd = [sys.executable, "-m", "rigsim", "check", "--json", str(ssp)]
    if set_name:
        cmd += ["--parameter-set", set_name]
    env = _engine_environment({k: v for k, v in os.environ.items() if k != "PYTHONPATH"}, engine_tmp)
    proc = _run_child(cmd, cwd=cwd, env=env, timeout=timeout)
    if proc.returncode == 2:
        marked = [ln for ln in proc.stdout.splitlines() if ln.startswith("RIGSIM-PROBLEMS ")]
        problems = json.loads(marked[-1].split(" ", 1)[1]) if marked else [proc.stderr.strip()]
        raise SystemStructureError(str(shown), problems)
    if proc.returncode != 0:
        raise EcosError(f"preflight check of {ssp} failed:\n{proc.stderr[-2000:]}")


@dataclass
class _EcosInput:
    """What one Ecos run runs: the file, its parameter set, what is recorded."""

    path: Path                  # the caller's SSP or FMU
    run_path: Path              # the file given to Ecos (an SSP copy with the caller's values)
    set_name: str | None
    fmus: list
    units: dict                 # "instance.variable" -> unit
    recorded: list              # (instance, Variable) of every recorded variable
    system: object = None       # the SystemStructure of an SSP

    def instance_of(self, name: str) -> str:
        """The instance of recorded variable ``name`` ("instance.variable")."""
        for inst, v in self.recorded:
            if f"{inst}.{v.name}" == name:
                return inst
        return split_name(name, [inst for inst, _ in self.recorded])[0]


def _check_grid(t_start: float, t_end: float, step: float, mode: str) -> int:
    """The number of steps of the run (ValueError: off the grid, too few for the CLI)."""
    n_steps = communication_steps(t_start, t_end, step)
    if mode == "cli" and n_steps < 10:
        raise ValueError(f"{n_steps} steps: the ecos command line needs at least 10 "
                         f"(its progress report divides by steps/10)")
    if mode not in ("cli", "python"):
        raise ValueError(f"mode {mode!r}: choose 'cli' or 'python'")
    return n_steps


def _ssp_input(path: Path, parameters, parameter_set, tmp) -> _EcosInput:
    """Validate the SSP with the caller's values and write the copy Ecos runs."""
    system = load_system(path)
    try:
        set_name, _ = system.select_parameter_set(parameter_set)
        values = resolve_parameters(system, set_name, parameters)
        validate(system, values)
        run_path = _with_overrides(system, values, parameters, tmp)
    except BaseException:
        system.close()
        raise
    connected = {(k.end_component, k.end_variable) for k in system.connections}
    return _EcosInput(
        path=path, run_path=run_path, set_name=set_name, system=system,
        fmus=[c.fmu_path for c in system.components if c.fmu_path is not None],
        units={f"{c.name}.{v.name}": v.unit or "" for c in system.components for v in c.variables.values()},
        recorded=[(c.name, v) for c in system.components for v in c.variables.values()
                  if v.causality == "output" or (c.name, v.name) in connected])


def _fmu_input(path: Path, parameters) -> _EcosInput:
    """One FMU, run alone as instance ``instance``."""
    if parameters:
        raise ValueError("parameters for a single FMU in Ecos: wrap it in an SSP")
    from fmpy import read_model_description
    variables = variables_of(read_model_description(str(path), validate=False))
    return _EcosInput(path=path, run_path=path, set_name=None, fmus=[path],
                      units={f"instance.{n}": v.unit or "" for n, v in variables.items()},
                      recorded=[("instance", v) for v in variables.values() if v.causality == "output"])


def _prepare(path: Path, parameters, parameter_set, tmp) -> _EcosInput:
    if path.suffix == ".ssp":
        return _ssp_input(path, parameters, parameter_set, tmp)
    if path.suffix == ".fmu":
        return _fmu_input(path, parameters)
    raise ValueError(f"{path}: expected an .ssp or .fmu file")


def _cli_command(run: _EcosInput, t_start, t_end, step, parallel) -> list[str]:
    cmd = [str(ecos_executable()), "simulate", "--path", str(run.run_path),
           "--startTime", repr(float(t_start)), "--stopTime", repr(float(t_end) + 0.5 * step),
           "--stepSize", repr(float(step)), "--debugLogging", "-l", "debug"]
    if not parallel:
        cmd.append("--noParallel")
    if run.set_name:
        cmd += ["--parameterSet", run.set_name]
    return cmd


def _raise_on_failures(log: str, run: _EcosInput) -> None:
    """CoSimulationError if the FMUs logged a failed step (Ecos steps on)."""
    failures = _failures(log, run.system)
    if failures:
        comp = failures[0][0]
        texts = [f"{who}: {msg}" for who, msg in failures]
        raise CoSimulationError(
            f"Ecos: component {comp!r} reported a failed step (Ecos does not stop "
            f"on it; the result is discarded): " + " | ".join(texts[:3]),
            component=comp, status="fmi2Error", log=texts)


def _run_cli(run: _EcosInput, t_start, t_end, step, parallel, out_dir, tmp, engine_tmp, timeout):
    """``ecos simulate``: (time, values) from its CSV."""
    out = Path(out_dir) if out_dir is not None else Path(tmp)
    out.mkdir(parents=True, exist_ok=True)
    env = ecos_environment(preload_python=needs_python_preload(run.fmus))
    proc = _run_child(_cli_command(run, t_start, t_end, step, parallel), cwd=out,
                      env=_engine_environment(env, engine_tmp), timeout=timeout)
    log = proc.stdout + proc.stderr
    (out / "ecos.log").write_text(log)
    if proc.returncode != 0:
        raise EcosError(f"ecos simulate exited with {proc.returncode}:\n"
                        + "\n".join(log.splitlines()[-15:]))
    _raise_on_failures(log, run)
    time, cols = read_ecos_csv(out / (Path(run.run_path).stem + ".csv"), t_start, step)
    names = [f"{inst}.{v.name}" for inst, v in run.recorded]
    return time, {k: cols[k] for k in names if k in cols}


_KINDS = {"Real": "R", "Integer": "I", "Enumeration": "I", "Boolean": "B"}


def _run_python(run: _EcosInput, t_start, step, n_steps, tmp, engine_tmp, timeout):
    """``ecospy.EcosSimulation`` in a subprocess: (time, values) at full precision."""
    rec = [(c, v) for c, v in run.recorded if v.type in _KINDS]
    cfg = dict(libtbb=str(libtbb_path()), step=float(step), ssp=str(run.run_path),
               names=[f"{c}::{v.name}" for c, v in rec], kinds=[_KINDS[v.type] for _, v in rec],
               t_start=float(t_start), parameter_set=run.set_name, n_steps=n_steps,
               out=str(Path(tmp) / "out.npy"))
    proc = _run_child([sys.executable, "-c", _PY_RUNNER, json.dumps(cfg)], cwd=tmp,
                      env=_engine_environment(os.environ, engine_tmp), timeout=timeout)
    if proc.returncode != 0:
        raise EcosError("ecospy run failed:\n" + "\n".join(
            (proc.stdout + proc.stderr).splitlines()[-15:]))
    data = np.load(Path(tmp) / "out.npy")
    time = t_start + np.arange(n_steps + 1) * step
    return time, {f"{c}.{v.name}": data[:, j] for j, (c, v) in enumerate(rec)}


def _build_result(run: _EcosInput, time, values, engine, step, wall) -> RigResult:
    """The result, or CoSimulationError if a value is not finite."""
    bad = [k for k, a in values.items() if not np.all(np.isfinite(a))]
    if bad:
        first = min(int(np.argmax(~np.isfinite(values[k]))) for k in bad)
        when = ("from initialization (t = t0: NaN outputs in initialization mode passed "
                "on to the inputs?)" if first == 0 else f"from t = {time[first]:.6g} s")
        raise CoSimulationError(f"Ecos: non-finite values {when} in {', '.join(bad)}",
                                component=run.instance_of(bad[0]), status="non-finite output")
    return RigResult(time=time, values=values, units={k: run.units.get(k, "") for k in values},
                     engine=engine, coupling="jacobi", step=float(step), wall_time=wall,
                     ssp=str(run.path))


def _remove_run_folder(tmp: str) -> None:
    shutil.rmtree(tmp, ignore_errors=True)
    if os.path.exists(tmp):
        import warnings
        warnings.warn(f"rigsim could not remove the Ecos run's temporary folder {tmp}",
                      RuntimeWarning, stacklevel=3)


def run_ecos(path, t_end: float, step: float, parameters=None, t_start: float = 0.0,
             parameter_set: str | None = None, mode: str = "cli", out_dir=None,
             parallel: bool = False, timeout: float | None = None,
             preflight: bool = True) -> RigResult:
    """Run an ``.ssp`` (or a single ``.fmu``) in Ecos and return a :class:`RigResult`.

    Parameters
    ----------
    path : str or pathlib.Path
        An SSP (validated by :func:`rigsim.validation.validate` first) or an FMU (run
        alone as instance ``instance``, its inputs at their start values).
    parameters : dict, optional
        ``{"instance.variable": value}``; for an SSP, written into a copy of the
        component's ``.ssv``.
    mode : {"cli", "python"}
        See the module documentation.
    out_dir : path, optional
        Where the CLI writes its CSV and log (default: a temporary folder).
    preflight : bool
        For an SSP: first initialize every FMU with the FMPy master in a subprocess
        (``python -m rigsim check``), so that parameters the FMUs refuse give the same
        :class:`~rigsim.structure.SystemStructureError` as the FMPy engine, before Ecos
        runs (Ecos would run on).
    parallel : bool
        Let Ecos step the instances in threads (default off: deterministic order;
        Python FMUs share one interpreter lock anyway).

    Returns
    -------
    RigResult
        ``engine="ecos-cli"`` or ``"ecos-python"``; ``wall_time`` is the whole process.

    Steps: check the grid, validate and rewrite the SSP (:func:`_prepare`), preflight,
    run (:func:`_run_cli` or :func:`_run_python`), build the result.
    """
    import time as _time

    path = Path(path).resolve()
    n_steps = _check_grid(t_start, t_end, step, mode)
    tmp = tempfile.mkdtemp(prefix="rigsim_ecos_")
    engine_tmp = Path(tmp) / "tmp"       # TMPDIR of the engine: its ecos_ssp_<uuid> folders
    engine_tmp.mkdir()
    run = None
    try:
        run = _prepare(path, parameters, parameter_set, tmp)
        if preflight and run.system is not None:
            _preflight(run.run_path, run.set_name, timeout, path, tmp, engine_tmp)
        start = _time.perf_counter()
        if mode == "cli":
            time, values = _run_cli(run, t_start, t_end, step, parallel, out_dir, tmp, engine_tmp, timeout)
        else:
            time, values = _run_python(run, t_start, step, n_steps, tmp, engine_tmp, timeout)
        wall = _time.perf_counter() - start
        return _build_result(run, time, values, f"ecos-{mode}", step, wall)
    finally:
        if run is not None and run.system is not None:
            run.system.close()
        _remove_run_folder(tmp)
