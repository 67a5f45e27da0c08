"""One sweep run inside a worker process: Scenario → result row (+ Trace if asked).

This is the function executors ship to their workers, so it takes and returns plain,
picklable data. A run with a fresh-team baseline (``baseline: fresh_team``) is one task:
the baseline is simulated first, then the run, and the run's ``cost_of_change`` compares
their mean-idleness series exactly (:func:`mrpatrol.metrics.resilience.run_resilience`).
An exception inside a run becomes a row with ``error`` set (the sweep
goes on); only the parent writes to the store, so workers need no shared filesystem
for results (maps and weights must still be readable at the same paths).
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from mrpatrol.errors import MrpatrolError
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.graph.spec import resolve_map
from mrpatrol.metrics import summary
from mrpatrol.metrics.resilience import mean_idleness_series, run_resilience
from mrpatrol.sim.api import run_scenario
from mrpatrol.sim.scenario import Scenario
from mrpatrol.sim.trace import Trace

from .store import METRICS, OPTIONAL_METRICS, RESILIENCE_COLUMNS, encode_row


@dataclass(frozen=True)
class RunTask:
    """A run to do: its id and row fields (``fields["scenario"]`` is the Scenario JSON)."""

    scenario_id: str
    fields: dict[str, Any]
    keep_trace: bool = False
    #: the paired fresh-team run, simulated in the same task
    baseline: RunTask | None = None
    #: the samples (a, e] the cost of the change compares
    window: tuple[float, float] | None = None


@dataclass
class RunOutcome:
    row: dict[str, Any]
    trace: Trace | None = None
    #: the run failed on bad input (a MrpatrolError), not on a bug or a crash
    input_error: bool = False
    #: the paired fresh-team run's outcome (stored as a row of its own)
    baseline: RunOutcome | None = None
    #: ``row`` encoded as its Parquet file (:func:`~.store.encode_row`), made in the worker so
    #: that the sweep's own process only writes bytes; None: the writer encodes ``row``
    row_bytes: bytes | None = None

    @property
    def failed(self) -> bool:
        return self.row.get("error") is not None


@lru_cache(maxsize=32)
def _graph(ref: str) -> PatrolGraph:
    """Maps are loaded once per worker; the graph also caches shortest paths and views."""
    return resolve_map(ref)


def describe_error(exc: BaseException) -> str:
    """One line: the message, and for unexpected errors where it was raised."""
    msg = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, MrpatrolError):
        return msg
    frames = traceback.extract_tb(exc.__traceback__)
    where = ""
    if frames:
        last = frames[-1]
        where = f" (at {Path(last.filename).name}:{last.lineno})"
    return f"{type(exc).__name__}: {msg}{where}"


def failed_row(task: RunTask, error: str, wall: float = math.nan) -> dict[str, Any]:
    from mrpatrol import __version__

    return {**task.fields, **dict.fromkeys(METRICS), **dict.fromkeys(OPTIONAL_METRICS),
            **dict.fromkeys(c for c, _ in RESILIENCE_COLUMNS),
            "resolved_starts": None,
            "wall_seconds": wall, "version": __version__, "error": error}


def run_task(task: RunTask) -> RunOutcome:
    """Simulate one run (after its baseline, if any) and measure it; never raises for a failing run."""
    fresh: RunOutcome | None = None
    fresh_m = None
    if task.baseline is not None:
        fresh, fresh_m = _simulate(task.baseline)
    out, _ = _simulate(task, fresh_m, fresh is not None)
    out.baseline = fresh
    for o in (fresh, out):
        if o is not None:
            try:
                o.row_bytes = encode_row(o.row)
            except Exception:  # the sweep's writer encodes it again and reports the error
                o.row_bytes = None
    return out


def _open_world(fields: dict[str, Any]) -> bool:
    return fields.get("role") == "baseline" or fields.get("baseline_id") is not None or \
        fields.get("events") not in (None, "[]", "")


def _simulate(task: RunTask, fresh_m: Any = None,
              paired: bool = False) -> tuple[RunOutcome, Any]:
    """One run → (outcome, its mean-idleness series when open-world, else None)."""
    import json

    from mrpatrol import __version__

    t0 = time.perf_counter()
    m = None
    try:
        scenario = Scenario.model_validate_json(task.fields["scenario"])
        result = run_scenario(scenario, graph=_graph(scenario.map))
        trace = result.trace
        # the 1 s matrix from the compiled pass when numba is there (#16; the same numbers)
        mat = result.idleness if (scenario.events or _open_world(task.fields)) else None
        # static runs: the matrix when small (compiled), streamed when long
        stats = summary(trace, mat) if mat is not None else result.summary()
        extra: dict[str, Any] = {}
        if mat is not None:
            m = mean_idleness_series(mat)
            rows = _change_rows(stats)
            extra = run_resilience(m, rows, fresh_m if paired else None, task.window)
            extra["n_events"] = stats.get("n_events", 0)
    except Exception as exc:  # recorded in the row; the sweep goes on
        return RunOutcome(failed_row(task, describe_error(exc), time.perf_counter() - t0),
                          input_error=isinstance(exc, MrpatrolError)), None
    row = {**task.fields, **{k: stats.get(k) for k in METRICS},  # realism counts only when on
           **{k: stats.get(k) for k in OPTIONAL_METRICS}, **extra,
           "resolved_starts": json.dumps(trace.scenario.get("resolved_starts")),
           "wall_seconds": time.perf_counter() - t0, "version": __version__, "error": None}
    return RunOutcome(row, trace if task.keep_trace else None), m


def _change_rows(stats: dict[str, Any]) -> list[dict[str, float]]:
    """summary()'s flattened ``change{k}_{key}`` back into one dict per change."""
    from mrpatrol.metrics.resilience import METRIC_KEYS

    rows = []
    while f"change{len(rows)}_at" in stats:
        k = len(rows)
        rows.append({key: stats[f"change{k}_{key}"] for key in METRIC_KEYS})
    return rows

