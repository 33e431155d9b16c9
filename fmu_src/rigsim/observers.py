"""Observers of a run: the master tells each what the run does (libcosim's ``observer``,
Ecos' ``simulation_listener``).

An :class:`Observer` is told

- ``initialized(view)`` once, after initialization (``view.step == 0``, time ``t0``);
- ``step_complete(step, time)`` after each communication step (``step`` = 1, 2, ...;
  the values in ``view`` are those at ``time``);
- ``finished(error)`` once, when the run ends (``error`` None) or stops (the exception).

The :class:`RunView` it gets is read-only: the values now (``value("instance.variable")``,
outputs and connected inputs), the names, the grid. :class:`Recorder` (the rows of a
result) and :class:`ProgressBar` (``tqdm``, imported only when shown) are two observers;
``Master.run(observers=[...])`` and ``run_ssp(observers=[...])`` take a caller's.
:func:`write_csv` writes a result as a CSV table.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

__all__ = ["Observer", "RunView", "Recorder", "ProgressBar", "write_csv"]


class RunView:
    """What an observer may read of a run: the grid, the names and the values now.

    Attributes
    ----------
    t_start, t_end, step_size : float
    n_steps : int
        Communication steps of the run.
    plan : rigsim.plan.ExchangePlan
        Which value is where.
    real, int : numpy.ndarray
        The Real and the Integer/Boolean output vectors (read-only views, plan order).
    """

    def __init__(self, plan, real: np.ndarray, ints: np.ndarray, t_start: float, t_end: float,
                 step_size: float, n_steps: int):
        self.plan = plan
        self.real = real.view()
        self.real.flags.writeable = False
        self.int = ints.view()
        self.int.flags.writeable = False
        self.t_start, self.t_end, self.step_size, self.n_steps = t_start, t_end, step_size, n_steps
        self._where = {o.name: (o.real, o.index, 1.0, 0.0) for o in plan.real_outputs + plan.int_outputs}
        for k in plan.links:
            self._where[k.target_name] = (k.real, k.source_index, k.factor, k.offset)

    @property
    def names(self) -> list[str]:
        """``instance.variable`` of every output and connected input (a result's names)."""
        return list(self._where)

    def value(self, name: str) -> float:
        """The value of output or connected input ``name`` now (Booleans as 0/1)."""
        try:
            real, i, factor, offset = self._where[name]
        except KeyError:
            raise KeyError(f"no output or connected input {name!r} in the run") from None
        x = float(self.real[i]) if real else float(self.int[i])
        return x * factor + offset if (factor, offset) != (1.0, 0.0) else x


class Observer:
    """Base class of an observer of a run: override what you need (each does nothing)."""

    def initialized(self, view: RunView) -> None:
        """The run is initialized; ``view`` stays valid (and current) for the whole run."""

    def step_complete(self, step: int, time: float) -> None:
        """Communication step ``step`` (1, 2, ...) ended at ``time``."""

    def finished(self, error: BaseException | None) -> None:
        """The run ended (``error`` None) or stopped with ``error``."""


class Recorder(Observer):
    """Rows of the Real and the Integer/Boolean output vectors: after initialization and
    every ``every``-th step (preallocated).

    Parameters
    ----------
    every : int
        Keep every n-th communication point (>= 1).
    """

    def __init__(self, every: int = 1):
        every = int(every)
        if every < 1:
            raise ValueError(f"record_every = {every}: must be >= 1")
        self.every = every
        self.time = np.empty(0)
        self.real = np.empty((0, 0))
        self.int = np.empty((0, 0), dtype=np.int32)
        self.n = 0
        self._view = None

    def initialized(self, view: RunView) -> None:
        rows = view.n_steps // self.every + 1
        self.time = np.empty(rows)
        self.real = np.empty((rows, len(view.real)))
        self.int = np.empty((rows, len(view.int)), dtype=np.int32)
        self.n = 0
        self._view = view
        self.record(view.t_start)

    def step_complete(self, step: int, time: float) -> None:
        if step % self.every == 0:
            self.record(time)

    def record(self, t: float) -> None:
        """Append the values now as the row at ``t``."""
        k = self.n
        self.time[k] = t
        self.real[k] = self._view.real
        self.int[k] = self._view.int
        self.n = k + 1

    def rows(self):
        """(time, real, int) of the samples taken so far (views)."""
        n = self.n
        return self.time[:n], self.real[:n], self.int[:n]


class ProgressBar(Observer):
    """A tqdm bar over the simulated time (lazy import), updated about 200 times a run.

    Parameters
    ----------
    enabled : bool or None
        True: show (whatever the length of the run and wherever stderr goes); False:
        never; None: show when the run has at least ``min_steps`` steps and stderr is a
        terminal.
    """

    def __init__(self, enabled=None, min_steps: int = 2000, description: str = "co-simulation"):
        self.enabled = enabled
        self.min_steps = min_steps
        self.description = description
        self._bar = None
        self._every = 1
        self._last = 0.0

    @property
    def shown(self) -> bool:
        """Whether a bar is on screen."""
        return self._bar is not None

    def wanted(self, n_steps: int) -> bool:
        """Whether a run of ``n_steps`` steps gets a bar (before the terminal check)."""
        return bool(self.enabled) if self.enabled is not None else n_steps >= self.min_steps

    def initialized(self, view: RunView) -> None:
        self._every = max(1, view.n_steps // 200)
        self._last = view.t_start
        if not self.wanted(view.n_steps):
            return
        try:
            from tqdm.auto import tqdm
        except ImportError:  # progress is optional
            return
        self._bar = tqdm(total=round(view.t_end - view.t_start, 9), unit="s sim",
                         desc=self.description, mininterval=0.5, leave=False,
                         disable=None if self.enabled is None else False,
                         bar_format=("{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s "
                                     "[{elapsed}<{remaining}]"))

    def step_complete(self, step: int, time: float) -> None:
        if self._bar is not None and step % self._every == 0:
            self.update(time)

    def update(self, t: float) -> None:
        """Report that the run reached simulated time ``t``."""
        if self._bar is not None:
            self._bar.update(t - self._last)
            self._last = t

    def finished(self, error: BaseException | None) -> None:
        self.close()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def write_csv(result, path, names=None) -> Path:
    """Write ``result`` (a :class:`rigsim.RigResult`) as CSV: ``time`` then one column
    per variable (``instance.variable``), full double precision.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(result.names if names is None else names)
    cols = [result.time] + [result[n] for n in names]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time"] + names)
        for row in zip(*cols):
            w.writerow([repr(float(x)) for x in row])
    return path
