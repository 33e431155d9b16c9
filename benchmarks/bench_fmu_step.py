"""Per-step cost of drillstring.fmu under FMPy at a 1 ms communication step, beside a trivial FMU.

    python benchmarks/bench_fmu_step.py [drillstring.fmu] [--seconds 10] [--repeats 3] [--cpu N]

One FMPy ``FMU2Slave`` loop of setReal(top_drive_torque or omega_top) + doStep + getReal
(all Real outputs) per communication step, in one process:

* ``drillstring.fmu`` with the project's native FMI layer, and beside it the same FMU
  with pythonfmu 0.7's library (the old layer, ``native.with_pythonfmu_layer``);
* ``drillstring.fmu`` (speed mode, the default experiment's point) at h = 1 ms, the
  input held (as FMPy's ``simulate_fmu`` and a master with a constant set-point do), and
  changed at every round (as in a rig, where a controller moves it: the step cannot reuse
  the last right-hand side, and the surface-speed jump is applied);
* trivial pythonfmu FMUs (the input copied to the outputs by callbacks that do next to
  nothing in Python; built here in a temporary folder) reading one output and as many
  Real outputs as drillstring.fmu has: the framework's own cost per round (pythonfmu's
  C++ <-> Python, FMPy's ctypes), the floor under ours;
* where a round goes: setReal, doStep and getReal timed one by one, for the FMU and for
  the trivial FMU of as many outputs, beside the slave's own Python of each call
  (``do_step``/``get_real`` of the instance, called in the same process);
* ``Simulator.step_to`` alone (no FMI) at the same step: the model's share;
* the FMU with its stability margin refreshed every second (``stability.update_interval``
  = 1 s) and the cost of one refresh (``MarginMonitor``/``analyze_point``).

Prints microseconds per round and real-time factors; ratios against the trivial FMUs.
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "build"))
import native  # noqa: E402  (build/native.py)

TRIVIAL = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

N_OUTPUTS = {n}


class Trivial{n}(Fmi2Slave):
    """The input copied to every output; the callbacks do next to nothing in Python (the
    FMI variables are registered for the modelDescription only)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        for k in range(N_OUTPUTS):
            setattr(self, f"y{{k}}", 0.0)
            self.register_variable(Real(f"y{{k}}", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous))

    def set_real(self, vrs, values):
        self.u = values[0]

    def get_real(self, vrs):
        return [self.u] * len(vrs)

    def do_step(self, current_time, step_size):
        return True
'''


def build_trivial(tmp: Path, n_outputs: int = 1) -> Path:
    """A pythonfmu FMU copying its input to ``n_outputs`` Real outputs."""
    from pythonfmu import FmuBuilder

    script = tmp / f"trivial{n_outputs}_bench_fmu.py"
    script.write_text(TRIVIAL.format(n=n_outputs))
    return Path(FmuBuilder.build_FMU(script, dest=tmp))


def real_outputs(fmu: Path) -> int:
    from fmpy import read_model_description

    return sum(v.causality == "output" and v.type == "Real" for v in read_model_description(str(fmu)).modelVariables)


def loop(fmu: Path, seconds: float, h: float, start_values=None, input_name=None, change: float = 0.0,
         split: bool = False):
    """(wall seconds per round of setReal + doStep + getReal over ``seconds`` of simulated
    time, the number of rounds, the split or None): the input moves by ``change`` every
    round; ``split`` also times each of the three calls and the slave class's own
    callbacks (:func:`split_round`)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    vr = {v.name: v for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    unzip = extract(str(fmu))
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="bench")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    for name, value in (start_values or {}).items():
        if vr[name].type == "Real":
            s.setReal([vr[name].valueReference], [float(value)])
    s.exitInitializationMode()
    ref_in = [vr[input_name].valueReference]
    value = s.getReal(ref_in)[0]
    n = int(round(seconds / h))
    t0 = time.perf_counter()
    for k in range(n):
        s.setReal(ref_in, [value + change * k])
        s.doStep(k * h, h)
        s.getReal(outs)
    wall = time.perf_counter() - t0
    parts = None
    if split:
        parts = split_round(s, n, n, h, ref_in, value, outs, md.coSimulation.modelIdentifier)
    s.terminate()
    s.freeInstance()
    shutil.rmtree(unzip, ignore_errors=True)
    return wall / n, n, parts


def repeated(repeats: int, *args, **kwargs):
    """:func:`loop` ``repeats`` times: ((best, median) seconds per round, the split of the
    best run or None)."""
    runs = sorted((loop(*args, **kwargs) for _ in range(max(1, repeats))), key=lambda r: r[0])
    best = runs[0]
    return (best[0], runs[len(runs) // 2][0]), best[2]


def split_round(s, k0: int, n: int, h: float, ref_in, value, outs, model_identifier: str) -> dict:
    """Seconds per call of setReal, doStep and getReal (timed one by one), and of the
    same three callbacks of the slave class alone: a fresh instance of the class the FMU
    loaded (pythonfmu imported its module into this interpreter), driven in Python."""
    import sys

    parts = dict(zip(("setReal", "doStep", "getReal"),
                     timed_calls(s.setReal, s.doStep, s.getReal, ref_in, value, outs, k0, n, h)))
    classes = [getattr(m, model_identifier) for m in list(sys.modules.values())
               if m is not None and str(getattr(m, "__file__", "")).endswith("_fmu.py")
               and isinstance(getattr(m, model_identifier, None), type)]
    if classes:
        parts.update(slave_python(classes[0], n, h, ref_in, value, outs))
    return parts


def slave_python(cls, n: int, h: float, ref_in, value, outs) -> dict:
    """Seconds per set_real, do_step and get_real of a fresh instance of a slave class."""
    slave = cls(instance_name="python", resources=".")
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    times = timed_calls(slave.set_real, slave.do_step, slave.get_real, list(ref_in), value, list(outs), 0, n, h)
    return dict(zip(("python set_real", "python do_step", "python get_real"), times))


def timed_calls(set_real, do_step, get_real, ref_in, value, outs, k0: int, n: int, h: float) -> tuple:
    """Seconds per call of set_real, do_step and get_real over n rounds from step k0."""
    clock = time.perf_counter
    set_s = step_s = get_s = 0.0
    for k in range(k0, k0 + n):
        t0 = clock()
        set_real(ref_in, [value])
        t1 = clock()
        do_step(k * h, h)
        t2 = clock()
        get_real(outs)
        t3 = clock()
        set_s, step_s, get_s = set_s + t1 - t0, step_s + t2 - t1, get_s + t3 - t2
    return set_s / n, step_s / n, get_s / n


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("fmu", nargs="?", default=str(ROOT / "drillstring.fmu"))
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--repeats", type=int, default=3,
                    help="runs of each round loop: the best is the code's cost, the spread the machine's noise")
    ap.add_argument("--cpu", type=int, default=None,
                    help="pin the process to this CPU (os.sched_setaffinity): steadier figures on a shared "
                         "machine, where moves between cores cost a round up to a third more")
    a = ap.parse_args(argv)
    if a.cpu is not None:
        os.sched_setaffinity(0, {a.cpu})
    h = a.step
    fmu = Path(a.fmu)
    n_out = real_outputs(fmu)
    with tempfile.TemporaryDirectory() as tmp:
        trivial1 = build_trivial(Path(tmp), 1)
        trivial_n = build_trivial(Path(tmp), n_out)
        loop(trivial1, 0.1, h, input_name="u")                          # warm-up
        t_trivial, _ = repeated(a.repeats, trivial1, a.seconds, h, input_name="u")
        t_trivial_n, parts_trivial = repeated(a.repeats, trivial_n, a.seconds, h, input_name="u", split=True)
    old_fmu = None
    if native.native_in(fmu):   # the same FMU with pythonfmu's library: the old layer, measured beside
        old_dir = Path(tempfile.mkdtemp(prefix="bench_old_layer_"))
        old_fmu = native.with_pythonfmu_layer(fmu, old_dir / "drillstring_pythonfmu_layer.fmu")
    loop(fmu, 0.2, h, input_name="omega_top")                           # numba cache load
    t_fmu, parts_fmu = repeated(a.repeats, fmu, a.seconds, h, input_name="omega_top", split=True)
    t_moving, _ = repeated(a.repeats, fmu, a.seconds, h, input_name="omega_top", change=1e-5)
    if old_fmu is not None:
        t_old, parts_old = repeated(a.repeats, old_fmu, a.seconds, h, input_name="omega_top", split=True)
        t_old_moving, _ = repeated(a.repeats, old_fmu, a.seconds, h, input_name="omega_top", change=1e-5)
    t_margin, _ = repeated(1, fmu, a.seconds, h, {"stability.update_interval": 1.0}, input_name="omega_top")
    n = int(round(a.seconds / h))

    from drillstring import DrillStringParams
    from drillstring.simulator import Simulator
    from drillstring_stability.margin import MarginMonitor

    sim = Simulator(DrillStringParams())
    sim.step(0.2)
    inputs = [sim.nominal_inputs[k] for k in ("omega_top", "hook_load", "top_drive_torque", "block_velocity")]
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        sim.step_to(0.2 + k * h, h, *inputs)
    t_sim = (time.perf_counter() - t0) / n
    mon = MarginMonitor(DrillStringParams(**{"stability.update_interval": 1.0}))
    t0 = time.perf_counter()
    refreshes = 0
    for k in range(1, 2001):
        refreshes += mon.add(k * 0.01, 20.0 + 0.001 * k, 44e3)
    t_refresh = (time.perf_counter() - t0) / max(refreshes, 1)

    us = lambda x: f"{x * 1e6:8.1f} us"  # noqa: E731

    def line(label: str, t: tuple, note: str = "") -> None:
        print(f"{label:34s}: {us(t[0])} per round -> {h / t[0]:7.1f}x real time (median of {a.repeats}: "
              f"{h / t[1]:6.1f}x){note}")

    print(f"communication step {h * 1e3:g} ms, {n} rounds (setReal + doStep + getReal of all {n_out} Real "
          f"outputs); best of {a.repeats} runs")
    line("trivial pythonfmu FMU, 1 output", t_trivial)
    line(f"trivial pythonfmu FMU, {n_out} outputs", t_trivial_n, " <- the framework's floor")
    layer = "native layer" if old_fmu is not None else "its layer"
    line(f"drillstring.fmu ({layer}), held", t_fmu, f"; {t_fmu[0] / t_trivial_n[0]:.2f} x the floor")
    line(f"drillstring.fmu ({layer}), moving", t_moving, " <- every step a new input (a rig)")
    if old_fmu is not None:
        line("drillstring.fmu (pythonfmu layer), held", t_old, f"; native {t_old[0] / t_fmu[0]:.2f}x faster")
        line("drillstring.fmu (pythonfmu layer), moving", t_old_moving,
             f"; native {t_old_moving[0] / t_moving[0]:.2f}x faster")
    print(f"{'Simulator.step_to (no FMI)':34s}: {us(t_sim)} per step  -> {h / t_sim:7.1f}x real time")
    print("where a round goes (us per call)  :  setReal   doStep  getReal | the slave's Python alone: "
          "set_real do_step get_real")
    rows = [(f"  trivial FMU, {n_out} outputs", parts_trivial), (f"  drillstring.fmu ({layer})", parts_fmu)]
    if old_fmu is not None:
        rows.append(("  drillstring.fmu (pythonfmu layer)", parts_old))
    for name, parts in rows:
        py = (" ".join(f"{parts['python ' + k] * 1e6:8.2f}" for k in ("set_real", "do_step", "get_real"))
              if "python do_step" in parts else "   (slave class not found)")
        print(f"{name:34s}: {parts['setReal'] * 1e6:8.2f} {parts['doStep'] * 1e6:8.2f} "
              f"{parts['getReal'] * 1e6:8.2f} |                           {py}")
    print(f"margin refresh (1 s)              : {t_refresh * 1e3:.2f} ms per refresh ({refreshes} refreshes); "
          f"FMU with stability.update_interval = 1 s: {h / t_margin[0]:.1f}x real time "
          f"({100 * (t_margin[0] / t_fmu[0] - 1):+.1f} %, one run)")


if __name__ == "__main__":
    main()
    # the trivial FMUs and the old-layer copy run pythonfmu 0.7's library, whose exit-time
    # destructors corrupt the heap (docs/fmu.md): the figures are printed, leave now
    sys.stdout.flush()
    os._exit(0)
