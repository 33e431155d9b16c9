"""The study scheduler (executors.ChunkScheduler): submit / done / pool-broken transitions,
worker loss by the backends' exception types, suspects never in this process, a point that
kills its worker recorded as lost and every other point bitwise as in a normal run."""
from __future__ import annotations

import functools
import logging
import os
from concurrent.futures import CancelledError, Executor, Future
from concurrent.futures.process import BrokenProcessPool

import numpy as np
import pytest

from drillstring import DrillStringParams
from drillstring_stability import executors
from drillstring_stability.executors import Backend, ChunkScheduler, as_backend, run_chunked
from drillstring_stability.severity import SUMMARY_FIELDS, RunSettings, run_points


class _FakePool(Executor):
    """A pool whose tasks complete at once, in this process, except for ``killers``: a
    chunk holding one breaks the pool (its future fails with BrokenProcessPool, and so does
    every submit until the pool is renewed). Records each submit with the number of chunks
    the scheduler had in flight then."""

    def __init__(self, killers=(), log=None):
        self.killers, self.broken = set(killers), False
        self.log = [] if log is None else log
        self.scheduler = None

    def submit(self, fn, chunk):
        if self.broken:
            raise BrokenProcessPool("a process in the pool was terminated abruptly")
        self.log.append((list(chunk), len(self.scheduler.in_flight)))
        fut = Future()
        if self.killers & set(chunk):
            self.broken = True
            fut.set_exception(BrokenProcessPool("a process in the pool was terminated abruptly"))
        else:
            fut.set_result(fn(chunk))
        return fut


def _fake_backend(killers, workers=2):
    log = []
    pools = []

    def factory():
        pools.append(_FakePool(killers, log))
        return pools[-1]

    backend = Backend(factory(), workers, "processes", "fake pool", factory=factory,
                      broken_pool_errors=(BrokenProcessPool,))
    return backend, log, pools


def _square(chunk):
    return [x * x for x in chunk]


def _lost(chunk, reason):
    return [("lost", x, reason) for x in chunk]


def _schedule(items, killers, size, max_attempts=3, workers=2):
    backend, log, pools = _fake_backend(killers, workers)
    sched = ChunkScheduler(_square, items, backend, size, on_lost=_lost, max_attempts=max_attempts)
    for p in pools:
        p.scheduler = sched
    backend.factory = _wrap(backend.factory, sched)
    return sched, log, pools


def _wrap(factory, sched):
    def renewed():
        pool = factory()
        pool.scheduler = sched
        return pool
    return renewed


def test_a_killing_item_is_isolated_run_alone_and_given_up(caplog):
    sched, log, pools = _schedule(list(range(10)), killers={5}, size=3)
    with caplog.at_level(logging.WARNING, logger="drillstring_stability.executors"):
        out = sched.run()
    assert [r for i, r in enumerate(out) if i != 5] == [i * i for i in range(10) if i != 5]
    assert out[5][:2] == ("lost", 5) and out[5][2].startswith("gave up after 3 attempts")
    # the window (2 workers: 4 chunks) was full when chunk [3, 4, 5] broke the pool
    assert log[:2] == [([0, 1, 2], 0), ([3, 4, 5], 1)]
    after = log[2:]
    # then every suspect alone: the chunk, its single items, item 5 three times in all
    assert after[:4] == [([3, 4, 5], 0), ([3], 0), ([4], 0), ([5], 0)]
    assert after[4:6] == [([5], 0), ([5], 0)]
    assert all(n == 0 for _, n in after[:6])
    assert [c for c, _ in after[6:]] == [[6, 7, 8], [9]]      # the rest as before
    assert len(pools) == 1 + 1 + 1 + 3                          # renewed after each break
    text = caplog.text
    assert "a worker process died (BrokenProcessPool)" in text and "1 item(s) given up" in text


def test_a_break_while_submitting_renews_the_pool_and_loses_nothing():
    sched, log, pools = _schedule(list(range(6)), killers=set(), size=1)
    pools[0].broken = True                       # broken before the first submit
    assert sched.run() == [i * i for i in range(6)]
    assert len(pools) == 2 and [c for c, _ in log] == [[i] for i in range(6)]


def test_a_pool_that_cannot_be_renewed_gives_up_what_is_left_never_runs_it_here():
    sched, log, pools = _schedule(list(range(6)), killers={1}, size=1)
    sched.backend.factory = None
    out = sched.run()
    assert out[0] == 0 and all(r[0] == "lost" for r in out[1:])
    assert "cannot be renewed" in out[3][2]
    assert [c for c, _ in log] == [[0], [1]]    # nothing after the break ran anywhere


class _Lost(Exception):
    """Stands in for a backend's 'this task's worker was lost' (Dask: KilledWorker)."""


class _LosingPool(Executor):
    def __init__(self, losers):
        self.losers, self.calls = set(losers), []

    def submit(self, fn, chunk):
        self.calls.append(list(chunk))
        fut = Future()
        if self.losers & set(chunk):
            fut.set_exception(_Lost("worker died"))
        else:
            fut.set_result(fn(chunk))
        return fut


def test_worker_loss_is_recognised_by_the_backends_types_only():
    pool = _LosingPool({4})
    backend = Backend(pool, 2, "dask", "fake", worker_lost_errors=(_Lost,))
    out = run_chunked(_square, list(range(6)), backend, chunk_size=3, on_lost=_lost, max_attempts=2)
    assert out[:4] == [0, 1, 4, 9] and out[5] == 25 and out[4][0] == "lost"
    assert pool.calls == [[0, 1, 2], [3, 4, 5], [3], [4], [4], [5]]     # 4 alone until given up
    # the same exception from a backend that does not name it: a bug, it propagates
    with pytest.raises(_Lost):
        run_chunked(_square, list(range(6)), Backend(_LosingPool({4}), 2, "executor", "x"), chunk_size=3)


class _CancellingPool(Executor):
    """Cancels every task, as distributed's executor hands on a cancelled Dask future."""

    def submit(self, fn, chunk):
        fut = Future()
        fut.cancel()
        fut.set_running_or_notify_cancel()
        return fut


def test_a_cancelled_future_is_no_worker_loss():
    backend = Backend(_CancellingPool(), 1, "dask", "fake", worker_lost_errors=(_Lost,),
                      broken_pool_errors=(BrokenProcessPool,))
    with pytest.raises(CancelledError):
        run_chunked(_square, [1, 2], backend, on_lost=_lost)


def test_the_backends_name_their_worker_loss_types():
    assert executors.serial_backend().broken_pool_errors == ()
    with executors.process_backend(1) as b:
        assert b.broken_pool_errors == (BrokenProcessPool,) and b.worker_lost_errors == ()
    from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
    with ThreadPoolExecutor(1) as ex:
        assert as_backend(ex, workers=3).workers == 3 and as_backend(ex).broken_pool_errors == ()
    with ProcessPoolExecutor(1) as ex:
        b = as_backend(ex)
        assert b.broken_pool_errors == (BrokenProcessPool,) and b.factory is not None
    distributed = pytest.importorskip("distributed")
    backend = executors._client_backend(_FakeClient(), "fake", [])
    assert backend.worker_lost_errors == (distributed.KilledWorker,)
    assert not issubclass(distributed.client.FutureCancelledError, backend.worker_lost_errors)


class _FakeClient:
    def nthreads(self):
        return {"w": 2}

    def get_executor(self, pure):
        return executors.SerialExecutor()


# --------------------------------------------------------------------------------------
def _kill_at(index_to_kill, index):
    """Test hook: the run of ``index_to_kill`` kills its process, every time (in this
    process it would end the test session)."""
    if index == index_to_kill:
        os._exit(9)


def _bits(records):
    return [np.array([r[k] for k in SUMMARY_FIELDS], float).tobytes() for r in records]


def test_a_point_that_kills_its_worker_is_recorded_lost_and_the_rest_is_bitwise_normal(tmp_path, caplog):
    p = DrillStringParams()
    points = [p.replace(**{"operating.omega": o}) for o in (12.0, 15.0, 18.0, 21.0, 24.0, 27.0, 30.0)]
    settings = RunSettings(t_end=1.0)
    normal = run_points(points, settings)
    with caplog.at_level(logging.WARNING, logger="drillstring_stability.executors"):
        with executors.process_backend(2) as pool:
            runs = run_points(points, settings, executor=pool, chunk_size=3,
                              hook=functools.partial(_kill_at, 4), store=tmp_path / "r.jsonl")
    status = [r["status"] for r in runs.records]
    assert status == ["ok"] * 4 + ["lost"] + ["ok"] * 2
    assert runs.records[4]["reason"].startswith("gave up after 4 attempts: the worker running this "
                                                "chunk was lost (BrokenProcessPool")
    keep = [i for i in range(7) if i != 4]
    assert [_bits(runs.records)[i] for i in keep] == [_bits(normal.records)[i] for i in keep]
    assert "a worker process died" in caplog.text and "given up" in caplog.text
