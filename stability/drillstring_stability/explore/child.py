"""Run a function in a child process that can be killed, with its progress bar read.

The child is forked from a fork server whose process has loaded drillstring and run one
short simulation (:mod:`.warm`), so a child starts with the compiled kernels in memory.
In the child the ``tqdm`` module is a stand-in whose bars send their counts to the
parent: :func:`drillstring.simulator.simulate` (``progress=True``) and the report
(:func:`drillstring_stability.report.build_report`) report through their own bars.
Cancelling the job kills the child.
"""
from __future__ import annotations

import multiprocessing
import sys
import threading
import types
from typing import Any, Callable

from .jobs import Cancelled, JobFailed, Progress

__all__ = ["run_in_child", "start_fork_server"]

_LOCK = threading.Lock()
_CONTEXT = None
POLL = 0.05   # s between looks at the child and the cancel flag


def _context():
    global _CONTEXT
    with _LOCK:
        if _CONTEXT is None:
            ctx = multiprocessing.get_context("forkserver")
            ctx.set_forkserver_preload(["drillstring_stability.explore.warm"])
            _CONTEXT = ctx
        return _CONTEXT


def _nothing() -> None:
    return None


def start_fork_server() -> None:
    """Start the fork server now (it loads the kernels, a few seconds), not at the first run."""
    proc = _context().Process(target=_nothing, daemon=True)
    proc.start()
    proc.join()


class _Bar:
    """Stands in for ``tqdm.tqdm`` in the child: sends ``(done, total, text)`` to the parent."""

    def __init__(self, conn, total=None, desc="", **_):
        self.conn, self.total, self.n, self.desc, self.postfix = conn, total or 1, 0, desc or "", ""

    def update(self, n=1):
        self.n += n
        self.conn.send(("progress", (self.n, self.total, f"{self.desc} {self.postfix}".strip())))

    def set_postfix_str(self, text="", refresh=True):
        self.postfix = text

    def set_description(self, desc="", refresh=True):
        self.desc = desc

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _child(conn, fn, args) -> None:
    sys.modules["tqdm"] = types.SimpleNamespace(tqdm=lambda *a, **k: _Bar(conn, *a, **k))
    try:
        conn.send(("done", fn(*args)))
    except BaseException as exc:      # any failure goes to the parent as one line
        conn.send(("failed", f"{type(exc).__name__}: {exc}".replace("\n", " ")))
    finally:
        conn.close()


def run_in_child(progress: Progress, fn: Callable[..., Any], *args, label: str = "") -> Any:
    """``fn(*args)`` in a child process (``fn`` and the arguments picklable); its bars
    move ``progress``; raises :class:`Cancelled` (the child killed) or :class:`JobFailed`."""
    ctx = _context()
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, fn, args), daemon=True)
    proc.start()
    child.close()
    try:
        return _wait(progress, parent, proc, label)
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join()
        parent.close()


def _wait(progress: Progress, conn, proc, label: str) -> Any:
    while True:
        if progress.cancelled:
            raise Cancelled()
        if conn.poll(POLL):
            try:
                kind, payload = conn.recv()
            except EOFError:
                raise JobFailed(f"{label}: the worker process ended without a result "
                                f"(exit code {proc.exitcode})") from None
            if kind == "done":
                return payload
            if kind == "failed":
                raise JobFailed(f"{label}: {payload}" if label else payload)
            done, total, text = payload
            progress.fraction = min(1.0, done / total)
            progress.message = f"{label}: {text} {done}/{total}".strip(": ")
        elif not proc.is_alive() and not conn.poll(0):
            raise JobFailed(f"{label}: the worker process ended without a result (exit code {proc.exitcode})")
