"""What a run gives: :class:`RigResult` (the samples), :class:`CoSimulationError` (a run
stopped by a component), and :func:`build_result` (a result from a plan's recorded rows)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["RigResult", "CoSimulationError", "build_result"]


class CoSimulationError(RuntimeError):
    """A run stopped by a component.

    Attributes
    ----------
    component : str
        Instance that failed.
    time : float
        Communication point at which its step started.
    status : str
        FMI status name (``fmi2Discard`` ...) or ``"non-finite output"``.
    log : list of str
        The component's logged messages (newest last).
    result : RigResult or None
        The rows recorded before the failure.
    """

    def __init__(self, message, component=None, time=None, status=None, log=(), result=None):
        super().__init__(message)
        self.component = component
        self.time = time
        self.status = status
        self.log = list(log)
        self.result = result


@dataclass
class RigResult:
    """Samples of a co-simulation.

    Attributes
    ----------
    time : numpy.ndarray
        Sample times [s].
    values : dict
        ``"instance.variable"`` -> array over ``time`` (Booleans as 0/1 floats).
    units : dict
        ``"instance.variable"`` -> declared unit ("" if none).
    engine, coupling : str
        Which engine and coupling produced it.
    step : float
        Communication step [s].
    wall_time : float
        Seconds spent stepping (initialization excluded).
    """

    time: np.ndarray
    values: dict
    units: dict = field(default_factory=dict)
    engine: str = "fmpy"
    coupling: str = "jacobi"
    step: float = float("nan")
    wall_time: float = float("nan")
    ssp: str = ""

    @property
    def names(self) -> list[str]:
        """Variable names, ``instance.variable``."""
        return list(self.values)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.values[name]
        except KeyError:
            raise KeyError(f"no variable {name!r} in the result (have: "
                           f"{', '.join(self.values)})") from None

    def __contains__(self, name):
        return name in self.values

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second of stepping."""
        span = float(self.time[-1] - self.time[0]) if len(self.time) else 0.0
        return span / self.wall_time if self.wall_time > 0 else float("nan")

    def to_csv(self, path, names=None):
        """Write the result as CSV (see :func:`rigsim.observers.write_csv`)."""
        from .observers import write_csv
        return write_csv(self, path, names)


def build_result(plan, recorder, **meta) -> RigResult:
    """The :class:`RigResult` of the rows a :class:`~rigsim.observers.Recorder` took in a run
    of ``plan``: every output, then every connected input (its source's value through the
    connection's factor and offset); ``meta``: ``engine``, ``coupling``, ``step`` ...
    """
    t, R, I = recorder.rows()
    values = {o.name: R[:, o.index].copy() for o in plan.real_outputs}
    values.update({o.name: I[:, o.index].astype(float) for o in plan.int_outputs})
    units = {o.name: o.unit for o in plan.real_outputs}
    units.update({o.name: "" for o in plan.int_outputs})
    for k in plan.links:
        src = R[:, k.source_index] if k.real else I[:, k.source_index].astype(float)
        values[k.target_name] = src * k.factor + k.offset if (k.factor, k.offset) != (1.0, 0.0) else src.copy()
        units[k.target_name] = k.unit
    return RigResult(time=t.copy(), values=values, units=units, **meta)
