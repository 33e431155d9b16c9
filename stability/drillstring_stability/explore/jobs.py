"""Work longer than a moment, in the background: one job at a time, its progress, its
cancellation.  A job is a function ``fn(progress, *args)`` run on a thread; it reports
with :meth:`Progress.report` and stops at :meth:`Progress.check` once cancelled (work it
runs in other processes is killed by the job itself, see :mod:`.child`, :mod:`.rig_compare`).
No web framework here: the app polls :meth:`JobRunner.snapshot`."""
from __future__ import annotations

import itertools
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable

__all__ = ["Cancelled", "JobFailed", "Progress", "Job", "JobRunner"]


class Cancelled(Exception):
    """The job was cancelled."""


class JobFailed(Exception):
    """The job's work failed; the message says why, in one line."""


class Progress:
    """A job's progress (fraction in [0, 1] and a line of text) and its cancel flag."""

    def __init__(self):
        self.fraction = 0.0
        self.message = "starting"
        self._cancel = threading.Event()

    def report(self, fraction: float, message: str | None = None) -> None:
        self.fraction = min(1.0, max(0.0, float(fraction)))
        if message is not None:
            self.message = message
        self.check()

    def cancel(self) -> None:
        self._cancel.set()

    @property
    def cancelled(self) -> bool:
        return self._cancel.is_set()

    def check(self) -> None:
        """Raise :class:`Cancelled` once the job is cancelled."""
        if self._cancel.is_set():
            raise Cancelled()


@dataclass
class Job:
    id: int
    kind: str
    info: dict
    progress: Progress = field(default_factory=Progress)
    state: str = "running"          # running, done, failed, cancelled
    result: Any = None
    error: str = ""
    started: float = field(default_factory=time.perf_counter)
    elapsed: float = 0.0

    def snapshot(self) -> dict:
        """What the app shows: id, kind, info, state, fraction, message, error, elapsed (s)."""
        running = self.state == "running"
        return {"id": self.id, "kind": self.kind, "info": self.info, "state": self.state,
                "fraction": self.progress.fraction, "message": self.progress.message, "error": self.error,
                "elapsed": time.perf_counter() - self.started if running else self.elapsed}


class JobRunner:
    """Runs one job at a time; starting one cancels the one running."""

    def __init__(self):
        self._ids = itertools.count(1)
        self._lock = threading.Lock()
        self.job: Job | None = None

    def start(self, kind: str, fn: Callable[..., Any], *args, info: dict | None = None) -> Job:
        with self._lock:
            if self.job is not None and self.job.state == "running":
                self.job.progress.cancel()
            job = Job(next(self._ids), kind, dict(info or {}))
            self.job = job
        threading.Thread(target=self._run, args=(job, fn, args), daemon=True,
                         name=f"explore-{kind}-{job.id}").start()
        return job

    def cancel(self) -> None:
        job = self.job
        if job is not None and job.state == "running":
            job.progress.cancel()

    def snapshot(self) -> dict | None:
        job = self.job
        return None if job is None else job.snapshot()

    def result_of(self, job_id: int):
        """The result of job ``job_id`` (None once another job has started)."""
        job = self.job
        return job.result if job is not None and job.id == job_id else None

    @staticmethod
    def _run(job: Job, fn, args) -> None:
        try:
            job.result = fn(job.progress, *args)
            job.state = "cancelled" if job.progress.cancelled else "done"
        except Cancelled:
            job.state = "cancelled"
        except JobFailed as exc:
            job.state, job.error = "failed", str(exc)
        except Exception as exc:           # shown in the app: a job never takes the server down
            job.state, job.error = "failed", f"{type(exc).__name__}: {exc}".replace("\n", " ")
        job.elapsed = time.perf_counter() - job.started
