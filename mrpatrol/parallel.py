"""Run independent jobs in parallel: in-process, a local process pool, or Dask distributed.

The one runner behind ``mrpatrol sweep``, ``mrpatrol compare`` and ``mrpatrol train``:
:func:`run_parallel` takes a top-level (picklable) function and a list of plain-data
jobs and yields a :class:`Done` per job *as jobs finish* (any order), with the job's
result or the exception it raised; the caller decides whether an exception is fatal
or recorded. ``poll`` is called about twice a second while jobs run (progress bars).

* ``local``: one worker runs in this process; more use a ``forkserver`` process pool
  (workers fork from a clean server, never from this possibly threaded process), with
  ``preload`` modules imported once in the server.
* ``dask``: a fresh ``dask.distributed.LocalCluster`` of ``workers`` single-threaded
  processes, or the cluster at ``scheduler``. Dask is optional: without it the
  executor fails up front with the pip hint (:func:`check_executor`).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import queue
import socket
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from mrpatrol.errors import ConfigError, MrpatrolError
from mrpatrol.extras import need_module

EXECUTORS = ("local", "dask")
POLL_SECONDS = 0.5
DASK_HINT_EXTRA = "experiments"


class WorkerDied(MrpatrolError):
    """A worker process died (out of memory or killed)."""


@dataclass
class Done:
    """A finished job: its index in the input, and its result or exception."""

    index: int
    result: Any = None
    error: BaseException | None = None

    def value(self) -> Any:
        """The result, re-raising the job's exception."""
        if self.error is not None:
            raise self.error
        return self.result


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def check_executor(executor: str, workers: int | None = None, scheduler: str | None = None,
                   flag: str = "--executor") -> None:
    """Fail before anything runs or is written: bad names, no Dask, unreachable scheduler."""
    if executor not in EXECUTORS:
        raise ConfigError(f"{flag} {executor!r}: choose one of {', '.join(EXECUTORS)}")
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise ConfigError(f"--workers must be at least 1 (got {workers})")
    if executor == "local" and scheduler:
        raise ConfigError(f"--scheduler needs {flag} dask")
    if executor == "dask":
        need_module("distributed", f"{flag} dask", DASK_HINT_EXTRA)
        if scheduler:
            probe_scheduler(scheduler)


def run_parallel(fn: Callable[[Any], Any], jobs: Sequence[Any], *, executor: str = "local",
                 workers: int | None = None, scheduler: str | None = None,
                 poll: Callable[[], None] | None = None, preload: Sequence[str] = (),
                 names: Sequence[str] | None = None) -> Iterator[Done]:
    """Run ``fn(job)`` for every job; yield :class:`Done` as they finish.

    ``names`` (Dask only) are the task keys, e.g. scenario ids, for the dashboard.
    Raises :class:`WorkerDied` when a local worker process dies.
    """
    check_executor(executor, workers, scheduler)
    n = workers or default_workers()
    if not jobs:
        return
    if executor == "dask":
        yield from _dask(fn, jobs, n, scheduler, poll, names)
    elif n == 1 or len(jobs) == 1:
        for i, job in enumerate(jobs):
            yield _call(fn, i, job)
            if poll:
                poll()
    else:
        yield from _local(fn, jobs, min(n, len(jobs)), poll, preload)


def _call(fn: Callable[[Any], Any], i: int, job: Any) -> Done:
    try:
        return Done(i, fn(job))
    except Exception as exc:  # the caller decides
        return Done(i, error=exc)


def _local(fn, jobs, workers, poll, preload) -> Iterator[Done]:
    """The process pool. Finished futures arrive through a queue their done-callbacks
    fill, so each costs O(1) here (``concurrent.futures.wait`` re-arms a waiter on every
    pending future per call: O(jobs²) for thousands of short jobs, seconds of the
    parent's CPU), and a yielded job's result is released at once."""
    ctx = multiprocessing.get_context("forkserver")
    if preload:
        ctx.set_forkserver_preload(list(preload))
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
    try:
        finished: queue.SimpleQueue[Future] = queue.SimpleQueue()
        futs: dict[Future, int] = {}
        for i, job in enumerate(jobs):
            f = pool.submit(fn, job)
            futs[f] = i
            f.add_done_callback(finished.put)
        while futs:
            try:
                f = finished.get(timeout=POLL_SECONDS)
            except queue.Empty:
                f = None
            if poll:
                poll()
            if f is None:
                continue
            i = futs.pop(f)
            try:
                yield Done(i, f.result())
            except BrokenProcessPool:
                raise WorkerDied("a worker process died (out of memory or killed); the "
                                 "finished work is kept, rerun the command to resume") from None
            except Exception as exc:
                yield Done(i, error=exc)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _dask(fn, jobs, workers, scheduler, poll, names) -> Iterator[Done]:
    import time

    from distributed import Client, LocalCluster

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise MrpatrolError(f"cannot reach the Dask scheduler at {scheduler}: "
                                f"{' '.join(str(exc).split())}") from None
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
        client = Client(cluster)
    try:
        if names is not None:
            futs = client.map(fn, list(jobs), key=list(names), pure=False)
        else:
            futs = [client.submit(fn, job, pure=False) for job in jobs]
        pending = dict(enumerate(futs))
        while pending:
            done = [i for i, f in pending.items() if f.done()]
            if not done:
                time.sleep(POLL_SECONDS)
            if poll:
                poll()
            for i in done:
                f = pending.pop(i)
                try:
                    yield Done(i, f.result())
                except Exception as exc:  # e.g. KilledWorker
                    yield Done(i, error=exc)
                f.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def probe_scheduler(address: str) -> None:
    """Fail fast on a tcp address nobody listens on (Dask itself retries for its timeout)."""
    scheme, sep, rest = address.rpartition("://")
    if sep and scheme != "tcp":
        return
    host, _, port = rest.rpartition(":")
    if not host or not port.isdigit():
        return
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=10):
            pass
    except OSError as exc:
        raise MrpatrolError(f"cannot reach the Dask scheduler at {address}: "
                            f"{exc.strerror or exc}") from None
