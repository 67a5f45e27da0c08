"""Run a sweep: plan it, skip what the store already has, execute the rest, store rows.

The parent process is the only writer: for every finished run it saves the Trace (if
asked) and then the row, so a row on disk always means a complete run. A run paired with
a fresh-team baseline is one task; its baseline's row is written first, so a stored run
row means both are done (a stored baseline alone is simulated again with its run). The
writes happen on a few threads of the parent (:mod:`.writer`), one job per finished task
in that order, while the parent collects the next results.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from .executors import Executor, LocalExecutor
from .expand import PlannedRun, baselines, plan
from .runner import RunOutcome, RunTask
from .spec import SweepSpec
from .store import ResultStore, load_results
from .writer import RowWriter


class SweepProgress(Protocol):
    def start(self, total: int) -> None: ...

    def advance(self, outcome: RunOutcome) -> None: ...


@dataclass
class SweepReport:
    """What a sweep invocation did."""

    planned: int                # distinct runs in the spec (fresh-team baselines included)
    skipped: int                # already in the store
    ran: int = 0
    failed: int = 0
    left: int = 0               # still pending (``limit`` stopped early)
    wall_seconds: float = 0.0
    missing_entries: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    #: every failure of this invocation was bad input (MrpatrolError), none a crash
    input_errors_only: bool = True
    #: runs of this spec that failed in an earlier invocation and were not retried
    failed_before: list[str] = field(default_factory=list)

    @property
    def exit_status(self) -> int:
        """0 when no run of the spec is failed, 2 when only on bad input now, else 1."""
        if self.failed_before:
            return 1
        if not self.failed:
            return 0
        return 2 if self.input_errors_only else 1

    def line(self, out: Path) -> str:
        parts = [f"{self.planned} runs: {self.ran} run now", f"{self.skipped} already done"]
        if self.failed:
            parts.append(f"{self.failed} failed (listed above and in the 'error' column; "
                         "--retry-failed runs them again)")
        if self.left:
            parts.append(f"{self.left} left for the next invocation")
        return f"{', '.join(parts)} → {out} ({self.wall_seconds:.1f} s)"


def _describe(row: dict) -> str:
    return f"{row.get('map_name')}, {row.get('strategy')}, {row.get('n_agents')} robots, run {row.get('run')}"


def distinct_runs(runs: list[PlannedRun]) -> list[PlannedRun]:
    """Drop repeated ids (one map listed twice under different paths is one scenario)."""
    seen: set[str] = set()
    out = []
    for r in runs:
        if r.scenario_id not in seen:
            seen.add(r.scenario_id)
            out.append(r)
    return out


def pending_runs(spec: SweepSpec, out: str | Path, *, save_traces: bool | None = None,
                 retry_failed: bool = False) -> tuple[list[PlannedRun], list[PlannedRun]]:
    """(all distinct runs and baselines, those not yet in the store), without writing anything."""
    runs = distinct_runs(plan(spec).runs)
    every = runs + baselines(runs)
    keep = spec.save_traces if save_traces is None else save_traces
    done = ResultStore(out).finished_ids(with_trace=keep, retry_failed=retry_failed)
    return every, [r for r in every if r.scenario_id not in done]


def _task(r: PlannedRun, keep: bool) -> RunTask:
    base = RunTask(r.baseline.scenario_id, r.baseline.row_fields(), keep) if r.baseline else None
    return RunTask(r.scenario_id, r.row_fields(), keep, base, r.window)


def run_sweep(spec: SweepSpec, out: str | Path, executor: Executor | None = None, *,
              save_traces: bool | None = None, retry_failed: bool = False,
              limit: int | None = None, extend: bool = False,
              progress: SweepProgress | None = None) -> SweepReport:
    """Execute every run of ``spec`` that ``out`` does not hold yet (at most ``limit``)."""
    t0 = time.perf_counter()
    the_plan = plan(spec)
    runs = distinct_runs(the_plan.runs)
    main_ids = {r.scenario_id for r in runs}
    fresh = baselines(runs)
    keep = spec.save_traces if save_traces is None else save_traces
    executor = executor or LocalExecutor()
    with ResultStore(out) as store:
        store.write_spec(spec.model_copy(update={"save_traces": keep}), extend=extend)
        done = store.finished_ids(with_trace=keep, retry_failed=retry_failed)
        pending = [r for r in runs if r.scenario_id not in done]
        todo = pending if limit is None else pending[:limit]
        # a baseline whose run is done but which is missing (or failed) is not simulated again
        # here: the run's cost of change was computed with it; --retry-failed reruns the pair
        every = len(runs) + len(fresh)
        redo = {r.baseline.scenario_id for r in pending if r.baseline is not None} - main_ids
        report = SweepReport(planned=every, skipped=every - len(pending) - len(redo),
                             left=len(pending) - len(todo), missing_entries=the_plan.missing_entries)
        tasks = [_task(r, keep) for r in todo]
        if progress is not None:
            progress.start(len(tasks))
        with RowWriter() as writer:
            for outcome in executor.run(tasks):
                todo = [outcome]
                if outcome.baseline is not None and outcome.baseline.row["scenario_id"] not in main_ids:
                    todo.insert(0, outcome.baseline)
                for o in todo:
                    _count(o, report)
                writer.submit(_writes(store, todo))
                if progress is not None:
                    progress.advance(outcome)
    ids = {r.scenario_id for r in runs} | {b.scenario_id for b in fresh}
    report.failed_before = _failed_before(out, ids & done)
    report.wall_seconds = time.perf_counter() - t0
    return report


def _writes(store: ResultStore, outcomes: list[RunOutcome]) -> Callable[[], None]:
    """The job that writes ``outcomes``' traces (if any) and rows, in that order."""
    def job() -> None:
        for outcome in outcomes:
            if outcome.trace is not None:
                store.save_trace(outcome.row["scenario_id"], outcome.trace)
            store.write_row(outcome.row, outcome.row_bytes)
    return job


def _count(outcome: RunOutcome, report: SweepReport) -> None:
    """Count one outcome in ``report``."""
    report.ran += 1
    if outcome.failed:
        report.failed += 1
        report.input_errors_only &= outcome.input_error
        report.errors.append(f"{outcome.row['scenario_id']} ({_describe(outcome.row)}): "
                             f"{outcome.row['error']}")


def _failed_before(out: str | Path, ids: set[str]) -> list[str]:
    """``id (what): error`` of the stored failed rows among ``ids``."""
    if not ids:
        return []
    df = load_results(out)
    bad = df[df["error"].notna() & df["scenario_id"].isin(ids)]
    return [f"{r['scenario_id']} ({_describe(r)}): {r['error']}" for r in bad.to_dict("records")]
