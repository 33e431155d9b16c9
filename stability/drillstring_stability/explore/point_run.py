"""One point, deep: the nonlinear model at a chart point, as ``severity`` runs it.

:func:`run_at` is :func:`drillstring.simulator.simulate` from the disturbance of
:class:`drillstring_stability.severity.RunSettings` (60 s, bit at rest or 1 % faster),
summarised by :func:`drillstring_stability.severity.summarize` (the severity
(max - min)/(2 mean) of the bit speed over the second half, the stick fraction, ...), with
the traces kept for the app and the linear growth rate of steady drilling there.  It runs
in a child process (:mod:`.child`), so the app shows its progress and can cancel it.
"""
from __future__ import annotations

from drillstring import DrillStringParams, ParameterError

from ..severity import RunSettings, is_stick_slip, summarize
from .child import run_in_child
from .jobs import JobFailed, Progress

__all__ = ["TRACES", "point_params", "simulate_point", "run_at"]

#: the traces the app draws (simulate's output names)
TRACES = ("bit_speed", "wob", "tob", "surface_torque")


def point_params(params: DrillStringParams, omega: float, wob: float) -> DrillStringParams:
    """``params`` at the operating point (``omega`` rad/s, ``wob`` N); :class:`JobFailed`
    with the schema's message where it is not allowed (e.g. no cutting below sigma*a*l)."""
    try:
        return params.replace(**{"operating.omega": float(omega), "operating.wob": float(wob)})
    except ParameterError as exc:
        raise JobFailed("; ".join(exc.problems)) from None


def simulate_point(values: dict, settings: RunSettings) -> dict:
    """The run (in the child): the summary, stick-slip, the linear growth rate and traces."""
    from drillstring.simulator import simulate

    from ..analysis import analyze_point

    params = DrillStringParams(values)
    res = simulate(settings.apply(params), settings.t_end, output_interval=settings.output_interval,
                   progress=True)
    summary = summarize(res, settings.t_start)
    linear = analyze_point(params)
    return {"omega": params.operating.omega, "wob": params.operating.wob, "settings": settings.__dict__,
            "summary": summary, "stick_slip": bool(is_stick_slip(summary)),
            "growth_rate": float(linear.growth_rate), "linear_status": linear.status,
            "time": res.time.tolist(), "traces": {k: res.outputs[k].tolist() for k in TRACES}}


def run_at(progress: Progress, params: DrillStringParams, omega: float, wob: float,
           disturbance: str = "rest", t_end: float = 60.0) -> dict:
    """The job: :func:`simulate_point` at (omega, wob) in a child process."""
    settings = RunSettings(t_end=t_end, disturbance=disturbance)
    try:
        settings.check()
    except ValueError as exc:
        raise JobFailed(str(exc).replace("\n", " ")) from None
    point = point_params(params, omega, wob)
    progress.report(0.0, f"simulating {t_end:g} s at {omega:.4g} rad/s, {wob / 1e3:.4g} kN")
    return run_in_child(progress, simulate_point, point.to_dict(), settings, label="simulate")
