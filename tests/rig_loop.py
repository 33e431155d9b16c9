"""A plain co-simulation loop of the drill-string Simulator and the rig-control laws (no FMI).

The loop is a fixed-step **Jacobi** master, as the FMPy master and Ecos run by default:
at every communication point t the string's outputs y(t) and the laws' outputs u(t) are
exchanged, then the string and the laws each advance over [t, t + h] with the inputs held
(the string with u(t), each law with y(t)).  The laws' outputs at t + h depend on their
state only (no direct feedthrough), so the order does not matter.

Used by ``tests/test_controllers_closed_loop.py``; import it from the tests directory.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from drillstring.params import DrillStringParams
from drillstring.simulator import Simulator

RECORDED = ("bit_speed", "surface_speed", "surface_torque", "wob", "measured_hook_load", "stuck",
            "off_bottom")


@dataclass
class RigRun:
    """Time series of one closed-loop run (lists of floats), sampled every communication step."""

    time: list = field(default_factory=list)
    series: dict = field(default_factory=dict)

    def __getattr__(self, name):
        try:
            return self.__dict__["series"][name]
        except KeyError:
            raise AttributeError(name) from None

    def window(self, name: str, t0: float, t1: float = math.inf) -> list:
        return [v for t, v in zip(self.time, self.series[name]) if t0 <= t <= t1]

    def severity(self, t0: float, t1: float = math.inf) -> float:
        """Stick-slip severity (max - min) / (2 mean) of the bit speed over [t0, t1]."""
        w = self.window("bit_speed", t0, t1)
        return (max(w) - min(w)) / (2.0 * (sum(w) / len(w)))

    def mean(self, name: str, t0: float, t1: float = math.inf) -> float:
        w = self.window(name, t0, t1)
        return sum(w) / len(w)


def run_rig(params: DrillStringParams, t_end: float, step: float = 0.01, speed_law=None,
            autodriller=None, speed_setpoint: float | None = None, wob_setpoint: float | None = None,
            hoist_velocity: float = 0.0, setpoints=None, record_every: int = 1, supervisor=None) -> RigRun:
    """Run the string (top_drive.mode 'torque' if ``speed_law``, hoisting.mode
    'block_velocity' if ``autodriller``) against the laws for ``t_end`` seconds.

    Set-points: from the ``setpoints`` law (a :class:`rig_control.SetpointSource`, exchanged
    like every other output) if given, else constants defaulting to the operating point.
    With a ``supervisor`` (:class:`rig_control.StickSlipSupervisor`) the set-points pass
    through it (the request -> its ``speed_setpoint``, ``wob_setpoint``) and its
    ``soft_mode`` drives the speed law's (a :class:`rig_control.SupervisedSpeedController`).
    Inputs a law does not drive keep the Simulator's nominal values.  Returns a
    :class:`RigRun` with the recorded outputs, ``top_drive_torque`` / ``block_velocity``
    (the laws' outputs in use over each step) and the set-points in use.
    """
    changes = {}
    if speed_law is not None:
        changes["top_drive.mode"] = "torque"
    if autodriller is not None:
        changes["hoisting.mode"] = "block_velocity"
    params = params.replace(**changes) if changes else params
    sim = Simulator(params)
    omega_sp = params.operating.omega if speed_setpoint is None else speed_setpoint
    wob_sp = params.operating.wob if wob_setpoint is None else wob_setpoint
    y = sim.outputs()
    inputs = dict(sim.nominal_inputs)
    sp = (setpoints.initial_outputs({}, t0=0.0) if setpoints is not None else
          {"speed_setpoint": omega_sp, "wob_setpoint": wob_sp, "hoist_velocity": hoist_velocity})

    sup = supervisor.initial_outputs(_supervisor_inputs(sp, y), t0=0.0) if supervisor is not None else {}

    def law_inputs(y):
        given = sup if supervisor is not None else sp
        speed = {"speed_setpoint": given["speed_setpoint"], "surface_speed": y["surface_speed"]}
        if speed_law is not None and "surface_torque" in speed_law._input_names:
            speed["surface_torque"] = y["surface_torque"]
        if supervisor is not None:
            speed["soft_mode"] = sup["soft_mode"]
        hook = {"wob_setpoint": given["wob_setpoint"], "hoist_velocity": sp["hoist_velocity"],
                "measured_hook_load": y["measured_hook_load"]}
        return speed, hook

    speed_in, hook_in = law_inputs(y)
    if speed_law is not None:
        inputs["top_drive_torque"] = speed_law.initial_outputs(speed_in, t0=0.0)["top_drive_torque"]
    if autodriller is not None:
        inputs["block_velocity"] = autodriller.initial_outputs(hook_in, t0=0.0)["block_velocity"]

    laws_out = ("top_drive_torque", "block_velocity")
    supervised = tuple(f"supervisor.{k}" for k in sup)
    run = RigRun(series={k: [] for k in RECORDED + laws_out + tuple(sp) + supervised})

    def record(t, y):
        run.time.append(t)
        for k in RECORDED:
            run.series[k].append(y[k])
        for k in laws_out:
            run.series[k].append(inputs[k])
        for k, v in sp.items():
            run.series[k].append(v)
        for k, v in sup.items():
            run.series[f"supervisor.{k}"].append(float(v))

    n = int(round(t_end / step))
    record(0.0, y)
    for k in range(n):
        t = k * step
        speed_in, hook_in = law_inputs(y)
        sup_in = _supervisor_inputs(sp, y) if supervisor is not None else None
        sim.step(step, **inputs)                           # the string with u(t)
        if speed_law is not None:                          # the laws with y(t)
            inputs["top_drive_torque"] = speed_law.step(t, step, speed_in)["top_drive_torque"]
        if autodriller is not None:
            inputs["block_velocity"] = autodriller.step(t, step, hook_in)["block_velocity"]
        if supervisor is not None:
            sup = supervisor.step(t, step, sup_in)
        if setpoints is not None:
            sp = setpoints.step(t, step, {})
        y = sim.outputs()
        if (k + 1) % record_every == 0:
            record((k + 1) * step, y)
    return run


def _supervisor_inputs(sp: dict, y: dict) -> dict:
    return {"requested_speed": sp["speed_setpoint"], "requested_wob": sp["wob_setpoint"],
            "surface_speed": y["surface_speed"], "surface_torque": y["surface_torque"]}


def main(argv=None) -> None:
    """Print the closed-loop numbers: ``python tests/rig_loop.py [--step 0.01] [--wob 44000 ...]``."""
    import argparse
    import time

    from rig_control import LAWS, tuning

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step", type=float, default=0.01, help="communication step (s)")
    ap.add_argument("--t-end", type=float, default=60.0)
    ap.add_argument("--omega", type=float, default=None)
    ap.add_argument("--wob", type=float, nargs="+", default=[None])
    ap.add_argument("--laws", nargs="+", default=["pi", "soft_speed", "z_torque"])
    args = ap.parse_args(argv)
    for wob in args.wob:
        changes = {}
        if wob is not None:
            changes["operating.wob"] = wob
        if args.omega is not None:
            changes["operating.omega"] = args.omega
        params = DrillStringParams(**changes)
        for name in args.laws:
            settings = getattr(tuning, f"{name}_settings")(params)
            t0 = time.perf_counter()
            run = run_rig(params, args.t_end, step=args.step, speed_law=LAWS[name](**settings))
            late = run.window("bit_speed", 10.0)
            print(f"omega {params.operating.omega:g} rad/s wob {params.operating.wob:g} N {name:10s} "
                  f"severity(40-60 s) {run.severity(40.0, 60.0):.3f}  bit speed 10-60 s "
                  f"{min(late):.3f}..{max(late):.2f} rad/s  stuck samples {sum(run.window('stuck', 10.0))}  "
                  f"peak motor torque {max(abs(t) for t in run.top_drive_torque):.0f} N.m  "
                  f"({time.perf_counter() - t0:.1f} s wall)", flush=True)


if __name__ == "__main__":
    main()
