"""Write-behind for the sweep's result store: finished runs are written on a few threads.

Every row file is written atomically and flushed to disk (``fsync``), which on a busy
disk costs milliseconds per file; one writer at a time made the disk the bottleneck of
sweeps of short runs (``paper-comm``: 2,520 rows). Syncs issued together by several
threads are committed together by the filesystem (on ext4 about ten times fewer waits),
so the parent hands each finished run to a small thread pool and goes back to collecting
results. What a row on disk means is unchanged: each job writes one run's files in their
order (its Trace, its fresh-team baseline's row, then its own row), each atomically, so a
row still means a complete run. The first failed write (e.g. a full disk) is raised by
the next :meth:`RowWriter.submit` or by :meth:`RowWriter.close`, which waits for every
write in flight, also when the sweep stops on an exception.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor

#: writer threads (concurrent syncs share one filesystem commit; more gain little)
THREADS = 4
#: jobs in flight at most (bounds the memory of traces waiting to be saved)
MAX_PENDING = 64


class RowWriter:
    """Runs write jobs (callables) on ``threads`` threads, at most ``max_pending`` at once.

    Use as a context manager; leaving it waits for every job and raises the first
    job's exception (unless another exception is already propagating).
    """

    def __init__(self, threads: int = THREADS, max_pending: int = MAX_PENDING) -> None:
        self._pool = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="mrpatrol-store")
        self._slots = threading.BoundedSemaphore(max_pending)
        self._lock = threading.Lock()
        self._error: BaseException | None = None

    def __enter__(self) -> RowWriter:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        self._pool.shutdown(wait=True)
        if exc_type is None:
            self._raise()

    def submit(self, job: Callable[[], object]) -> None:
        """Queue ``job`` (blocks while ``max_pending`` jobs are in flight); raises the
        exception of an earlier job that failed."""
        self._raise()
        self._slots.acquire()
        try:
            fut = self._pool.submit(job)
        except BaseException:
            self._slots.release()
            raise
        fut.add_done_callback(self._done)

    def close(self) -> None:
        """Wait for every queued job; raise the first failure."""
        self._pool.shutdown(wait=True)
        self._raise()

    def _done(self, fut: Future) -> None:
        self._slots.release()
        exc = fut.exception()
        if exc is not None:
            with self._lock:
                if self._error is None:
                    self._error = exc

    def _raise(self) -> None:
        with self._lock:
            err = self._error
        if err is not None:
            raise err
