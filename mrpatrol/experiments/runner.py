"""One sweep run inside a worker process: Scenario → result row (+ Trace if asked).

This is the function executors ship to their workers, so it takes and returns plain,
picklable data. An exception inside a run becomes a row with ``error`` set (the sweep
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
from mrpatrol.sim.api import run_scenario
from mrpatrol.sim.scenario import Scenario
from mrpatrol.sim.trace import Trace

from .store import METRICS


@dataclass(frozen=True)
class RunTask:
    """A run to do: its id and row fields (``fields["scenario"]`` is the Scenario JSON)."""

    scenario_id: str
    fields: dict[str, Any]
    keep_trace: bool = False


@dataclass
class RunOutcome:
    row: dict[str, Any]
    trace: Trace | None = None
    #: the run failed on bad input (a MrpatrolError), not on a bug or a crash
    input_error: bool = False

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

    return {**task.fields, **dict.fromkeys(METRICS), "resolved_starts": None,
            "wall_seconds": wall, "version": __version__, "error": error}


def run_task(task: RunTask) -> RunOutcome:
    """Simulate one run and measure it; never raises for a failing run."""
    import json

    from mrpatrol import __version__

    t0 = time.perf_counter()
    try:
        scenario = Scenario.model_validate_json(task.fields["scenario"])
        result = run_scenario(scenario, graph=_graph(scenario.map))
        stats = summary(result.trace)  # the matrix when small, streamed when long
    except Exception as exc:  # recorded in the row; the sweep goes on
        return RunOutcome(failed_row(task, describe_error(exc), time.perf_counter() - t0),
                          input_error=isinstance(exc, MrpatrolError))
    row = {**task.fields, **{k: stats.get(k) for k in METRICS},  # realism counts only when on
           "resolved_starts": json.dumps(result.trace.scenario.get("resolved_starts")),
           "wall_seconds": time.perf_counter() - t0, "version": __version__, "error": None}
    return RunOutcome(row, result.trace if task.keep_trace else None)
