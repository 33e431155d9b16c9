"""The rig's controllers at one point: ``examples/rig/run_rig.py`` for each of them.

Each controller is one run of the rig runner (the same FMUs and SSP as
``run_rig.py --controller C --scenario drill --omega W --wob F``, the string's parameters
from the explorer's case written as TOML), in its own process group so that cancelling
kills it and its co-simulation.  The first run builds whatever FMU is missing; the others
then run side by side.  Progress is read from the co-simulation's bar on stderr; the
numbers are the runner's own ``summary.json`` (severity over the last 20 s, ...) and
``result.csv``.
"""
from __future__ import annotations

import csv
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from drillstring import DrillStringParams

from .jobs import Cancelled, JobFailed, Progress

__all__ = ["RUN_RIG", "rig_command", "compare_controllers", "TRACES"]

RUN_RIG = Path(__file__).resolve().parents[3] / "examples" / "rig" / "run_rig.py"
#: result.csv columns the app draws
TRACES = ("bit_speed", "surface_torque", "wob")
_BAR = re.compile(r"([0-9.]+)/([0-9.]+) s")
POLL = 0.1   # s


def rig_command(controller: str, omega: float, wob: float, t_end: float, case: Path, out: Path) -> list[str]:
    return [sys.executable, str(RUN_RIG), "--controller", controller, "--scenario", "drill",
            "--omega", repr(float(omega)), "--wob", repr(float(wob)), "--t-end", repr(float(t_end)),
            "--params", str(case), "--out", str(out)]


class _Run:
    """One controller's run_rig.py process and what its stderr says."""

    def __init__(self, controller: str, command: list[str], out: Path):
        self.controller, self.out = controller, out
        self.fraction, self.tail = 0.02, ""
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        self.proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     start_new_session=True, env=env)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while True:
            chunk = os.read(self.proc.stderr.fileno(), 4096)
            if not chunk:
                return
            self.tail = (self.tail + chunk.decode(errors="replace"))[-4000:]
            found = _BAR.findall(self.tail[-200:])
            if found:
                t, total = (float(x) for x in found[-1])
                self.fraction = 0.1 + 0.8 * t / total if total > 0 else self.fraction

    def kill(self) -> None:
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.proc.wait()

    def finish(self) -> dict:
        self._reader.join(5.0)
        if self.proc.returncode != 0:
            lines = [ln.strip() for ln in re.split(r"[\r\n]", self.tail) if ln.strip()]
            errors = [ln for ln in lines if "error:" in ln] or lines[-1:]
            raise JobFailed(f"{self.controller}: " + "; ".join(errors or [f"exit {self.proc.returncode}"]))
        self.fraction = 1.0
        return _read_result(self.out)


def _read_result(out: Path) -> dict:
    summary = json.loads((out / "summary.json").read_text())
    with open(out / "result.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    traces = {k: [float(r[k]) for r in rows] for k in TRACES}
    return {"summary": summary, "time": [float(r["time"]) for r in rows], "traces": traces}


def _wait(progress: Progress, runs: list[_Run], done: int, total: int) -> None:
    while any(r.proc.poll() is None for r in runs):
        if progress.cancelled:
            raise Cancelled()
        progress.fraction = (done + sum(r.fraction for r in runs)) / total
        progress.message = "rig: " + ", ".join(f"{r.controller} {100 * r.fraction:.0f} %" for r in runs)
        time.sleep(POLL)


def compare_controllers(progress: Progress, params: DrillStringParams, omega: float, wob: float,
                        t_end: float = 60.0, controllers=None) -> dict:
    """The job: each controller's rig run at (omega rad/s, wob N) for ``t_end`` s."""
    from drillrig import CONTROLLERS

    controllers = tuple(controllers or CONTROLLERS)
    if not RUN_RIG.is_file():
        raise JobFailed(f"the rig runner {RUN_RIG} is not there: the controller comparison needs the "
                        "project's source tree (examples/rig/run_rig.py)")
    work = Path(tempfile.mkdtemp(prefix="explore_rig_"))
    try:
        case = work / "case.toml"
        params.to_toml(case)
        batches = [controllers[:1], controllers[1:]]   # the first builds the FMUs it needs
        results, live = {}, []
        for batch in (b for b in batches if b):
            live = [_Run(c, rig_command(c, omega, wob, t_end, case, work / c), work / c) for c in batch]
            try:
                _wait(progress, live, len(results), len(controllers))
            finally:
                for r in live:
                    r.kill()
            for r in live:
                results[r.controller] = r.finish()
            progress.report(len(results) / len(controllers), f"rig: {', '.join(results)} done")
        return {"omega": float(omega), "wob": float(wob), "t_end": float(t_end), "controllers": results}
    finally:
        shutil.rmtree(work, ignore_errors=True)
