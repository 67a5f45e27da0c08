"""Where sweep runs execute: a local process pool, or Dask distributed (local or remote).

Both are :func:`mrpatrol.parallel.run_parallel` underneath; an executor takes a list of
:class:`RunTask` and yields a :class:`RunOutcome` per task as runs finish (in any order).
Runs are independent and deterministic, so every executor gives the same rows for the
same spec; only ``wall_seconds`` differs. On a Dask cluster every worker needs mrpatrol
installed and the maps and weights files at the same paths (a shared filesystem);
results travel back to this process, which writes the store (docs/experiments.md).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

from mrpatrol.parallel import EXECUTORS, check_executor, default_workers, run_parallel

from .runner import RunOutcome, RunTask, describe_error, failed_row, run_task

#: imported once in the local pool's fork server; ``warm`` loads the compiled path there
PRELOAD = ["mrpatrol.experiments.runner", "mrpatrol.experiments.warm"]

__all__ = ["EXECUTORS", "DaskExecutor", "Executor", "LocalExecutor", "default_workers", "make_executor"]


class Executor:
    """Runs sweep tasks with ``kind`` (local or dask) on ``workers`` processes."""

    def __init__(self, kind: str = "local", workers: int | None = None,
                 scheduler: str | None = None) -> None:
        check_executor(kind, workers, scheduler)   # before the sweep writes anything
        self.kind, self.scheduler = kind, scheduler
        self.workers = workers or default_workers()
        if kind == "local":
            self.description = f"local, {self.workers} worker{'s' * (self.workers != 1)}"
        else:
            self.description = (f"dask, scheduler {scheduler}" if scheduler
                                else f"dask LocalCluster, {self.workers} workers")

    def run(self, tasks: Sequence[RunTask]) -> Iterator[RunOutcome]:
        for done in run_parallel(run_task, tasks, executor=self.kind, workers=self.workers,
                                 scheduler=self.scheduler, preload=PRELOAD,
                                 names=[f"mrpatrol-run-{t.scenario_id}" for t in tasks]):
            if done.error is None:
                yield done.result
            else:  # e.g. a result that cannot be pickled, a KilledWorker: recorded, sweep goes on
                yield RunOutcome(failed_row(tasks[done.index], describe_error(done.error)))


class LocalExecutor(Executor):
    """A process pool over all cores (``workers`` to limit); 1 worker runs in-process."""

    def __init__(self, workers: int | None = None) -> None:
        super().__init__("local", workers)


class DaskExecutor(Executor):
    """Dask distributed: a fresh ``LocalCluster``, or the cluster at ``scheduler``."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None) -> None:
        super().__init__("dask", workers, scheduler)


def make_executor(kind: str, workers: int | None = None, scheduler: str | None = None) -> Executor:
    return Executor(kind, workers, scheduler)
