"""The one execution seam of the nonlinear studies: serial, local processes or Dask.

A study hands a list of work items and a function of a *chunk* of items to
:func:`run_chunked`, with a :class:`Backend` (or any :class:`concurrent.futures.Executor`):

* :func:`serial_backend` (the default): the calling process, one item per chunk;
* :func:`process_backend` (``--workers N``): a :class:`~concurrent.futures.ProcessPoolExecutor`
  of N spawned processes;
* :func:`dask_backend` (``--scheduler ADDRESS``): an existing ``dask.distributed``
  scheduler, through ``Client.get_executor()`` (``dask`` and ``distributed`` are an
  optional extra: ``pip install 'drillstring[dask]'``);
* :func:`local_dask_backend`: a ``LocalCluster`` started (and stopped) here.

Chunks: :func:`chunk_size_for` puts a few chunks on every worker (load balance, little
work lost when a worker dies) and at most :data:`MAX_CHUNK` items in one, so the cost of
a task (pickling, a round trip through the scheduler: of order 1-10 ms) stays far below
5 % of the work of a chunk (one run is 0.05-0.5 s).  Only about two chunks per worker are
in flight at a time; the next is submitted as one completes.

Failures (:class:`ChunkScheduler`): a worker lost is recognised by the exception types of
the backend in use (:attr:`Backend.broken_pool_errors`: ``BrokenProcessPool`` of a process
pool; :attr:`Backend.worker_lost_errors`: Dask's ``KilledWorker``; a cancelled future is no
worker loss).  A worker process that dies (killed, out of memory, ``os._exit``) breaks a
process pool: the pool is renewed and the chunks that were in flight re-run in it one at a
time (any of them may be the culprit).  On Dask the scheduler itself re-runs the tasks of a
lost worker; a task that killed several workers fails with ``KilledWorker``.  A chunk that
loses its worker alone (or by ``KilledWorker``) is split into single items, each run alone;
an item that loses its worker alone :data:`MAX_ATTEMPTS` times is handed to ``on_lost``
(the study records it as lost, and a rerun retries it) instead of failing the study.
Nothing is ever run in the calling process but by the serial backend.  Exceptions raised
by the chunk function itself (bugs) propagate.  What happens is logged (``logging``,
logger ``drillstring_stability.executors``, level WARNING).

Each worker process imports the model once; :func:`drillstring.model.modal_basis` is cached
per process, so a worker builds a string's modal basis once for all its runs.

This module knows nothing about drill strings.
"""
from __future__ import annotations

import logging
import math
import multiprocessing
import os
import sys
from collections import deque
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

log = logging.getLogger(__name__)

__all__ = ["Backend", "BackendError", "SerialExecutor", "serial_backend", "process_backend",
           "dask_backend", "local_dask_backend", "open_backend", "as_backend", "chunk_size_for",
           "make_chunks", "run_chunked", "ChunkScheduler", "MAX_CHUNK", "MAX_ATTEMPTS", "DEFAULT_CONNECT_TIMEOUT", "DASK_MISSING"]

#: most items in one chunk (a chunk of 30 s runs is then about 10 s of work)
MAX_CHUNK = 32
#: chunks per worker aimed at (load balance; bounds the work lost with a worker)
CHUNKS_PER_WORKER = 4
#: attempts of one chunk before its items are given up (reported, never dropped)
MAX_ATTEMPTS = 4
#: seconds to wait for a Dask scheduler before giving up
DEFAULT_CONNECT_TIMEOUT = 10.0

DASK_MISSING = ("running on a Dask scheduler needs the optional packages dask and distributed: "
                "pip install 'drillstring[dask]' (or pip install 'dask[distributed]')")


class BackendError(RuntimeError):
    """An execution backend cannot be used (scheduler unreachable, dask missing, bad option)."""


class SerialExecutor(Executor):
    """Runs each submitted call at once in the calling process (the default backend)."""

    def submit(self, fn, /, *args, **kwargs) -> Future:
        fut: Future = Future()
        fut.set_running_or_notify_cancel()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed over through the future
            if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                raise
            fut.set_exception(exc)
        return fut


@dataclass
class Backend:
    """An executor plus what a study needs to know about it.

    ``workers`` is the number of tasks it runs at once (for chunking); ``kind`` one of
    ``"serial"``, ``"processes"``, ``"dask"``, ``"executor"`` (a user's executor);
    ``factory`` (when set) makes a fresh executor when this one breaks (:meth:`renew`).
    How it loses workers, by exception type: ``broken_pool_errors``, the whole executor
    broke (a process of a process pool died: ``BrokenProcessPool``); ``worker_lost_errors``,
    one task's worker was lost (Dask's ``KilledWorker``). Use it as a context manager, or
    call :meth:`close`.
    """

    executor: Executor
    workers: int
    kind: str
    description: str
    factory: Callable[[], Executor] | None = None
    closers: list = field(default_factory=list)
    broken_pool_errors: tuple = ()
    worker_lost_errors: tuple = ()

    def renew(self) -> bool:
        """Replace a broken executor (a process pool whose worker died); False if impossible."""
        if self.factory is None:
            return False
        try:
            self.executor.shutdown(wait=False, cancel_futures=True)
        except Exception:  # noqa: BLE001 - it is broken already
            pass
        self.executor = self.factory()
        return True

    def close(self, wait: bool = True) -> None:
        """Shut the executor down (``wait=False``: cancel what has not started) and
        stop what this backend started (a LocalCluster, the client)."""
        try:
            if wait:
                self.executor.shutdown(wait=True)
            else:
                self.executor.shutdown(wait=False, cancel_futures=True)
        except Exception:  # noqa: BLE001
            pass
        for close in reversed(self.closers):
            try:
                close()
            except Exception:  # noqa: BLE001 - closing is best effort
                pass
        self.closers.clear()

    def __enter__(self) -> "Backend":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(wait=exc_type is None)


def serial_backend() -> Backend:
    return Backend(SerialExecutor(), 1, "serial", "serial (this process)")


def _worker_init() -> None:
    # one BLAS thread per worker: the workers already fill the cores
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def process_backend(workers: int) -> Backend:
    """A pool of ``workers`` spawned processes (spawn: no fork of a threaded parent)."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise BackendError(f"--workers = {workers!r}: must be an integer >= 1")
    factory = _spawn_pool_factory(workers)
    return Backend(factory(), workers, "processes", f"{workers} local processes", factory=factory,
                   broken_pool_errors=(BrokenProcessPool,))


def _spawn_pool_factory(workers: int) -> Callable[[], Executor]:
    ctx = multiprocessing.get_context("spawn")

    def factory() -> Executor:
        return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)

    return factory


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise BackendError(DASK_MISSING) from None
    return distributed


def _client_backend(client, description: str, closers: list) -> Backend:
    try:
        nthreads = sum(client.nthreads().values())
    except Exception:  # noqa: BLE001 - a scheduler without workers yet
        nthreads = 0
    from distributed import KilledWorker
    return Backend(client.get_executor(pure=False), max(1, nthreads), "dask", description,
                   closers=closers, worker_lost_errors=(KilledWorker,))


def dask_backend(address: str, timeout: float = DEFAULT_CONNECT_TIMEOUT) -> Backend:
    """Connect to the Dask scheduler at ``address`` (e.g. ``tcp://10.0.0.5:8786``).

    Raises
    ------
    BackendError
        naming the address when dask is missing or the scheduler does not answer within
        ``timeout`` seconds.
    """
    if not isinstance(address, str) or not address.strip():
        raise BackendError(f"--scheduler = {address!r}: expected an address such as tcp://host:8786")
    distributed = _import_distributed()
    try:
        client = distributed.Client(address.strip(), timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise BackendError(f"--scheduler {address}: no Dask scheduler reachable at {address} "
                           f"within {timeout:g} s ({type(exc).__name__}: {exc})") from None
    except ValueError as exc:
        raise BackendError(f"--scheduler {address}: not a valid scheduler address ({exc})") from None
    return _client_backend(client, f"Dask scheduler {address}", [client.close])


def local_dask_backend(n_workers: int = 2, threads_per_worker: int = 1) -> Backend:
    """Start a ``LocalCluster`` of ``n_workers`` worker processes; closed with the backend."""
    distributed = _import_distributed()
    cluster = distributed.LocalCluster(n_workers=n_workers, threads_per_worker=threads_per_worker,
                                       processes=True, dashboard_address=None)
    client = distributed.Client(cluster)
    return _client_backend(client, f"Dask LocalCluster of {n_workers} processes",
                           [cluster.close, client.close])


def open_backend(workers: int | None = None, scheduler: str | None = None,
                 timeout: float = DEFAULT_CONNECT_TIMEOUT) -> Backend:
    """The backend for ``--workers N`` / ``--scheduler ADDRESS`` (neither: serial)."""
    if workers is not None and scheduler is not None:
        raise BackendError("--workers and --scheduler exclude each other (the scheduler's "
                           "workers run the study)")
    if scheduler is not None:
        return dask_backend(scheduler, timeout)
    if workers is not None and workers > 1:
        return process_backend(workers)
    return serial_backend()


def as_backend(executor=None, workers: int | None = None) -> Backend:
    """The :class:`Backend` of ``executor``: None is the serial backend, a Backend is
    itself, any :class:`concurrent.futures.Executor` is wrapped (``workers``, the tasks it
    runs at once, for chunking: default the number of CPUs). A plain
    :class:`~concurrent.futures.ProcessPoolExecutor` that breaks is replaced by a fresh
    pool of ``workers`` spawned processes."""
    if executor is None:
        return serial_backend()
    if isinstance(executor, Backend):
        return executor
    if not isinstance(executor, Executor):
        raise TypeError(f"executor must be a concurrent.futures.Executor or a Backend, got "
                        f"{type(executor).__name__}")
    workers = int(workers or os.cpu_count() or 1)
    if isinstance(executor, ProcessPoolExecutor):
        return Backend(executor, workers, "executor", type(executor).__name__,
                       factory=_spawn_pool_factory(workers), broken_pool_errors=(BrokenProcessPool,))
    return Backend(executor, workers, "executor", type(executor).__name__)


# --------------------------------------------------------------------------------------
# chunks
# --------------------------------------------------------------------------------------
def chunk_size_for(n_items: int, workers: int, kind: str = "processes") -> int:
    """Items per chunk: one in serial; else about CHUNKS_PER_WORKER chunks per worker, at
    most :data:`MAX_CHUNK` items."""
    if kind == "serial" or workers <= 1 and kind != "dask":
        return 1
    return max(1, min(MAX_CHUNK, math.ceil(n_items / (CHUNKS_PER_WORKER * max(1, workers)))))


def make_chunks(items: Sequence, size: int) -> list[list]:
    return [list(items[i:i + size]) for i in range(0, len(items), size)]


@dataclass
class _Chunk:
    """Positions of items run as one task; ``attempts``: times it lost its worker while
    running alone; ``suspect``: it may have killed a worker, so it runs alone."""

    indices: list[int]
    attempts: int = 0
    suspect: bool = False


class ChunkScheduler:
    """Chunks of items on a :class:`Backend`, through three transitions.

    * **submit**: fill the window (about two chunks per worker) from the queue; a
      *suspect* chunk runs alone (nothing else in flight).
    * **done**: a completed chunk's results are kept; a chunk whose worker was lost
      (the backend's ``worker_lost_errors``, e.g. Dask's ``KilledWorker``) is *lost*; any
      other exception (a bug in the chunk function, a cancelled future) propagates.
    * **pool broken** (the backend's ``broken_pool_errors``: a process of a process pool
      died, every future in flight fails): the results that came are kept, the chunks in
      flight become suspects (any of them may be the culprit), the executor is renewed.
      A chunk that breaks the pool while running alone is *lost*.

    A lost chunk of several items is split into single items, each a suspect; a lost
    single item is re-run alone, and after ``max_attempts`` such losses it is given up
    (``on_lost`` gives its results; without ``on_lost``, RuntimeError). Nothing runs in
    this process unless the backend is this process (the serial backend).
    """

    def __init__(self, func: Callable[[list], list], items: list, backend: Backend, size: int, *,
                 on_chunk=None, on_lost=None, max_attempts: int = MAX_ATTEMPTS, bar=None):
        self.func, self.items, self.backend = func, items, backend
        self.on_chunk, self.on_lost, self.max_attempts, self.bar = on_chunk, on_lost, max_attempts, bar
        self.results: list[Any] = [None] * len(items)
        self.queue: deque[_Chunk] = deque(_Chunk(c) for c in make_chunks(list(range(len(items))), size))
        self.in_flight: dict[Future, _Chunk] = {}
        self.window = max(1, 2 * backend.workers)
        self.breaks_in_a_row = 0          # pool breaks with no result in between

    # -- the loop -----------------------------------------------------------------------
    def run(self) -> list:
        """Run every chunk; the results in item order."""
        try:
            while self.queue or self.in_flight:
                self.submit()
                if self.in_flight:
                    self.wait_for_one()
        finally:
            for fut in self.in_flight:
                fut.cancel()
            if self.bar is not None:
                self.bar.close()
        return self.results

    def _may_submit(self) -> bool:
        if not self.queue or len(self.in_flight) >= self.window:
            return False
        if not self.in_flight:
            return True
        return not self.queue[0].suspect and not any(c.suspect for c in self.in_flight.values())

    def submit(self) -> None:
        """Fill the window from the queue (a suspect alone)."""
        while self._may_submit():
            chunk = self.queue.popleft()
            try:
                fut = self.backend.executor.submit(self.func, [self.items[i] for i in chunk.indices])
            except self.backend.broken_pool_errors as exc:      # broken before this chunk ran
                self.queue.appendleft(chunk)
                self.pool_broken(exc)
                return
            self.in_flight[fut] = chunk

    def wait_for_one(self) -> None:
        done, _ = wait(list(self.in_flight), return_when=FIRST_COMPLETED)
        for fut in done:
            if not fut.cancelled() and isinstance(fut.exception(), self.backend.broken_pool_errors):
                self.pool_broken(fut.exception())
                return
        for fut in sorted(done, key=lambda f: self.in_flight[f].indices[0]):
            self.done(fut)

    # -- transitions --------------------------------------------------------------------
    def done(self, fut: Future) -> None:
        """A chunk completed: its results, or its worker was lost."""
        chunk = self.in_flight.pop(fut)
        try:
            res = fut.result()
        except self.backend.worker_lost_errors as exc:
            self.lost(chunk, exc)
            return
        self.finish(chunk, res)

    def pool_broken(self, exc: BaseException) -> None:
        """The executor broke: keep what came, the chunks in flight become suspects."""
        flights = sorted(self.in_flight.items(), key=lambda fc: fc[1].indices[0])
        wait([f for f, _ in flights])             # a broken pool fails all it holds
        self.in_flight.clear()
        self.breaks_in_a_row += 1
        failed = [chunk for fut, chunk in flights if not self._collect(fut, chunk)]
        if len(flights) == 1 and failed:
            self.lost(failed[0], exc)             # it broke the pool running alone
        else:
            for chunk in reversed(failed):
                chunk.suspect = True
                self.queue.appendleft(chunk)
        if failed:
            log.warning("a worker process died (%s); re-running %d chunk(s) one at a time in a "
                        "new pool", type(exc).__name__, len(failed))
        self._renew(exc)

    def _collect(self, fut: Future, chunk: _Chunk) -> bool:
        """Keep the results of a chunk that completed before its pool broke (True)."""
        if fut.cancelled():
            return False
        error = fut.exception()
        if error is None:
            self.finish(chunk, fut.result())
            return True
        if not isinstance(error, self.backend.broken_pool_errors + self.backend.worker_lost_errors):
            raise error
        return False

    def _renew(self, exc: BaseException) -> None:
        """A fresh executor, or (none to be had) every queued chunk given up."""
        limit = self.max_attempts * max(1, len(self.items))    # a pool that never runs anything
        if self.breaks_in_a_row <= limit and self.backend.renew():
            return
        reason = (f"the executor broke ({type(exc).__name__}: {exc}) and "
                  + ("cannot be renewed" if self.backend.factory is None
                     else f"broke {self.breaks_in_a_row} times without a result"))
        while self.queue:
            self.give_up(self.queue.popleft(), reason)

    def lost(self, chunk: _Chunk, exc: BaseException) -> None:
        """``chunk`` lost its worker: split it, re-run it alone, or give it up."""
        if len(chunk.indices) > 1:
            self.queue.extendleft(_Chunk([i], suspect=True) for i in reversed(chunk.indices))
            return
        chunk.attempts += 1
        if chunk.attempts < self.max_attempts:
            chunk.suspect = True
            self.queue.appendleft(chunk)
            return
        self.give_up(chunk, f"gave up after {chunk.attempts} attempts: the worker running this "
                            f"chunk was lost ({type(exc).__name__}: {exc})")

    def give_up(self, chunk: _Chunk, reason: str) -> None:
        """Record ``chunk`` through ``on_lost`` (RuntimeError without it)."""
        if self.on_lost is None:
            raise RuntimeError(reason)
        log.warning("%d item(s) given up: %s", len(chunk.indices), reason)
        self.finish(chunk, self.on_lost([self.items[i] for i in chunk.indices], reason), lost=True)

    def finish(self, chunk: _Chunk, res: list, lost: bool = False) -> None:
        if len(res) != len(chunk.indices):
            raise RuntimeError(f"chunk function returned {len(res)} results for {len(chunk.indices)} items")
        for i, r in zip(chunk.indices, res):
            self.results[i] = r
        if not lost:
            self.breaks_in_a_row = 0
        if self.on_chunk is not None:
            self.on_chunk([self.items[i] for i in chunk.indices], list(res))
        if self.bar is not None:
            self.bar.update(len(chunk.indices))


def run_chunked(func: Callable[[list], list], items: Sequence, executor=None, *,
                chunk_size: int | None = None,
                on_chunk: Callable[[list, list], None] | None = None,
                on_lost: Callable[[list, str], list] | None = None,
                progress: bool = False, desc: str = "runs",
                max_attempts: int = MAX_ATTEMPTS) -> list:
    """Run ``func`` over ``items`` in chunks on ``executor``; results in item order.

    Parameters
    ----------
    func : callable(list of items) -> list of results
        Module-level (picklable); returns one result per item of its chunk.
    items : sequence
    executor : Backend, concurrent.futures.Executor or None (serial)
        See :func:`as_backend`.
    chunk_size : int, optional
        Default :func:`chunk_size_for`.
    on_chunk : callable(chunk, results), optional
        Called in this process as each chunk completes (e.g. to append to a results file).
    on_lost : callable(chunk, reason) -> list of results, optional
        Results for items given up after ``max_attempts`` lost workers (default: raise).
    progress : bool
        tqdm bar over items (if tqdm is installed).

    Lost workers are handled by :class:`ChunkScheduler`: a broken pool is renewed, the
    chunks that were in flight re-run alone, a chunk that kills its worker alone is split
    into single items, an item that keeps killing its worker is given up; nothing runs in
    this process (unless the backend is serial).
    """
    backend = as_backend(executor)
    items = list(items)
    if not items:
        return []
    size = chunk_size or chunk_size_for(len(items), backend.workers, backend.kind)
    scheduler = ChunkScheduler(func, items, backend, size, on_chunk=on_chunk, on_lost=on_lost,
                               max_attempts=max_attempts,
                               bar=_bar(len(items), progress, desc, backend.description))
    return scheduler.run()


def _bar(total: int, enabled: bool, desc: str, where: str):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc=f"{desc} ({where})", unit="run", file=sys.stderr)
