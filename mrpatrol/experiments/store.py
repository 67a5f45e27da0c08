"""The sweep result store: one Parquet file per run, written atomically.

Layout (other packages, e.g. the adversary analysis, read it)::

    DIR/spec.yaml                      the resolved spec that produced the sweep
    DIR/results/<scenario_id>.parquet  one row per finished (or failed) run
    DIR/traces/<scenario_id>/          Trace.save() output (only with --save-traces)

A row file appears only once complete (:mod:`mrpatrol.io.atomic`), so its existence
means "this run is done": a sweep killed at any moment, even with SIGKILL, resumes by
skipping those ids, and because the file name *is* the id a run can never be stored
twice. A lock file keeps two sweeps from writing one directory at the same time.
"""

from __future__ import annotations

import fcntl
import os
import shutil
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from mrpatrol.errors import ConfigError, MrpatrolError
from mrpatrol.io.atomic import atomic_open, write_text
from mrpatrol.io.outputs import OutputError, os_error_line

SPEC_FILE = "spec.yaml"
RESULTS = "results"
TRACES = "traces"

METRICS = ("mean_idleness", "mean_max_idleness", "worst_idleness", "interval_mean_idleness",
           "n_visits", "first_cover_time", "messages_sent", "messages_delivered",
           "interferences", "interferences_per_min")  # the last two: null unless interference=True
#: metrics only some runs have (null otherwise): priorities and deadlines (#13)
OPTIONAL_METRICS = ("weighted_mean_idleness", "weighted_mean_max_idleness", "worst_weighted_idleness",
                    "compliance_mean", "compliance_weighted", "compliance_worst",
                    "compliance_worst_vertex")

#: the sweep's own labels of a run, before the Scenario's fields
LABEL_COLUMNS = [
    ("scenario_id", pa.string()), ("setting_id", pa.string()),
    ("map", pa.string()), ("map_name", pa.string()), ("map_path", pa.string()),
    ("strategy", pa.string()), ("strategy_name", pa.string()), ("params", pa.string()),
    ("weights", pa.string()), ("run", pa.int64()), ("starts", pa.string()),
    ("resolved_starts", pa.string()),
    # open-world sweeps (docs/open-world.md): "run" or "baseline" (a fresh-team run made for
    # another run's cost of change), the spec's team size, and a run's baseline id
    ("role", pa.string()), ("team_size", pa.int64()), ("baseline_id", pa.string()),
]
#: per-run resilience columns (null for runs without events; baseline rows have the series)
RESILIENCE_COLUMNS = [
    ("n_events", pa.int64()),
    *((f"change_{k}", pa.float64()) for k in ("at", "segment_end", "mean_before", "mean_after",
                                              "peak_after", "time_to_peak", "steady_state",
                                              "recovery_time")),
    ("cost_of_change", pa.float64()), ("settled_cost_of_change", pa.float64()),
    ("fresh_mean_idleness", pa.float64()), ("changes", pa.string()),
    ("idleness_series", pa.list_(pa.float64())), ("series_step", pa.float64()),
]
METRIC_TYPES = {"n_visits": pa.int64(), "messages_sent": pa.int64(), "messages_delivered": pa.int64(),
                "interferences": pa.int64()}
TAIL_COLUMNS = [("wall_seconds", pa.float64()), ("version", pa.string()), ("error", pa.string()),
                ("scenario", pa.string())]


def _arrow_type(annotation: Any) -> pa.DataType:
    """int → int64, float (or float | None) → float64, bool → bool; anything else is
    stored as a string (Literal names, paths; lists and dicts as JSON)."""
    import types
    import typing

    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) in (typing.Union, types.UnionType) and len(args) == 1:
        annotation = args[0]
    return {bool: pa.bool_(), int: pa.int64(), float: pa.float64()}.get(annotation, pa.string())


def scenario_columns(model: Any = None) -> list[tuple[str, pa.DataType]]:
    """One column per field of the Scenario (or of the subclass ``model``); the fields
    the sweep labels already cover (map, strategy, params, starts) keep those columns."""
    from mrpatrol.sim.scenario import Scenario

    taken = {name for name, _ in LABEL_COLUMNS}
    return [(name, _arrow_type(info.annotation)) for name, info in (model or Scenario).model_fields.items()
            if name not in taken]


ROW_SCHEMA = pa.schema([*LABEL_COLUMNS, *scenario_columns(),
                        *((m, METRIC_TYPES.get(m, pa.float64())) for m in METRICS),
                        *((m, pa.float64()) for m in OPTIONAL_METRICS), *RESILIENCE_COLUMNS,
                        *TAIL_COLUMNS])


def results_dir(directory: str | Path) -> Path:
    return Path(directory) / RESULTS


def trace_path(directory: str | Path, scenario_id: str) -> Path:
    """Where the Trace of run ``scenario_id`` is (or would be) saved."""
    return Path(directory) / TRACES / scenario_id


def _row_files(directory: str | Path) -> list[Path]:
    rdir = results_dir(directory)
    if not rdir.is_dir():
        return []
    return sorted(p for p in rdir.glob("*.parquet") if not p.name.startswith("."))


def load_results(directory: str | Path) -> Any:
    """All rows of a sweep directory as a pandas DataFrame (failed runs included,
    with ``error`` set and NaN metrics), ordered by map, team, strategy, loss, run."""
    import pyarrow.dataset as ds

    d = Path(directory)
    if not d.is_dir():
        raise MrpatrolError(f"{d}: no such sweep directory")
    files = _row_files(d)
    if not files:
        return ROW_SCHEMA.empty_table().to_pandas()
    try:
        table = ds.dataset([str(f) for f in files], schema=ROW_SCHEMA, format="parquet").to_table()
    except (OSError, pa.ArrowException) as exc:
        raise MrpatrolError(f"{_unreadable_row(files) or results_dir(d)}: unreadable result row "
                            f"({' '.join(str(exc).split())[:200]}); delete that file and rerun the "
                            "sweep to compute the run again") from None
    df = table.to_pandas()
    _fill_new_settings(df)
    return df.sort_values(["map", "n_agents", "strategy", "loss", "run", "scenario_id"],
                          kind="stable", ignore_index=True)


def _fill_new_settings(df: Any) -> None:
    """Rows written before a setting column existed read it as null: give them the
    Scenario's default (what those runs used), so that report groupings keep them."""
    from mrpatrol.sim.scenario import REALISM_DEFAULTS

    for name, default in REALISM_DEFAULTS.items():
        if default is not None and name in df.columns and df[name].isna().any():
            df[name] = df[name].astype(object).where(df[name].notna(), default)
            if isinstance(default, bool):
                df[name] = df[name].astype(bool)
            elif isinstance(default, float):
                df[name] = df[name].astype(float)


def _unreadable_row(files: list[Path]) -> Path | None:
    for f in files:
        try:
            pq.read_table(f)
        except (OSError, pa.ArrowException):
            return f
    return None


def read_spec(directory: str | Path) -> dict[str, Any] | None:
    p = Path(directory) / SPEC_FILE
    if not p.is_file():
        return None
    return yaml.safe_load(p.read_text(encoding="utf-8"))


class ResultStore:
    """Writes one sweep directory. Use as a context manager: it holds the lock."""

    def __init__(self, directory: str | Path) -> None:
        self.dir = Path(directory)
        self.results = self.dir / RESULTS
        self.traces = self.dir / TRACES
        self._lock_fh: Any = None

    # ------------------------------------------------------------------ locking
    def __enter__(self) -> ResultStore:
        check_sweep_dir(self.dir)
        try:
            self.results.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(os_error_line(exc, self.dir)) from None
        fh = open(self.dir / ".lock", "a+")  # held for the sweep's lifetime
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "?"
            fh.close()
            raise ConfigError(f"{self.dir} is being written by another sweep (pid {holder})") from None
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        self._lock_fh = fh
        self._remove_stale_temporaries()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._lock_fh is not None:
            fcntl.flock(self._lock_fh, fcntl.LOCK_UN)
            self._lock_fh.close()
            self._lock_fh = None

    def _remove_stale_temporaries(self) -> None:
        """Half-written files of a killed sweep (we hold the lock, so nobody owns them)."""
        for folder in (self.results, self.traces):
            if not folder.is_dir():
                continue
            for p in folder.iterdir():
                if p.name.startswith("."):
                    shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)

    # --------------------------------------------------------------------- spec
    def write_spec(self, spec: Any, extend: bool = False) -> None:
        """Store the resolved spec; refuse a *different* sweep unless ``extend``.

        With ``extend`` the previous spec is kept as ``specs/spec-<n>.yaml`` and the
        directory then holds the union of both sweeps' runs.
        """
        path = self.dir / SPEC_FILE
        old = read_spec(self.dir)
        if old is not None:
            from .spec import parse_spec

            try:
                old_identity = parse_spec(old, source=str(path)).identity()
            except MrpatrolError:
                old_identity = None
            if old_identity == spec.identity():
                return
            diff = _first_difference(old_identity, spec.identity()) if old_identity else SPEC_FILE
            if not extend:
                raise ConfigError(f"{self.dir} holds a different sweep ({diff!r} differs); use "
                                  "another --out directory, or --extend to add these runs")
            history = self.dir / "specs"
            history.mkdir(exist_ok=True)
            n = len(list(history.glob("spec-*.yaml")))
            shutil.copyfile(path, history / f"spec-{n}.yaml")
        write_text(path, spec.to_yaml())

    # -------------------------------------------------------------------- state
    def finished_ids(self, with_trace: bool = False, retry_failed: bool = False) -> set[str]:
        """Ids whose row exists (and, if asked, whose successful run has a saved trace)."""
        done: set[str] = set()
        for f in _row_files(self.dir):
            sid = f.stem
            if retry_failed or with_trace:
                try:
                    err = pq.read_table(f, columns=["error"]).column("error")[0].as_py()
                except (OSError, pa.ArrowException):
                    continue  # unreadable (e.g. a disk-full write): run it again
                if err is not None and retry_failed:
                    continue
                no_trace = not (trace_path(self.dir, sid) / "visits.parquet").is_file()
                if err is None and with_trace and no_trace:
                    continue
            done.add(sid)
        return done

    # ------------------------------------------------------------------ writing
    def write_row(self, row: dict[str, Any], encoded: bytes | None = None) -> Path:
        """Write one run's row as ``results/<scenario_id>.parquet``, atomically; ``encoded``:
        the file's bytes if the worker already made them (:func:`encode_row` of ``row``)."""
        target = self.results / f"{row['scenario_id']}.parquet"
        data = encode_row(row) if encoded is None else encoded
        with atomic_open(target, "wb", fsync=True) as fh:
            fh.write(data)
        return target

    def save_trace(self, scenario_id: str, trace: Any) -> Path:
        return trace.save(trace_path(self.dir, scenario_id))


def encode_row(row: dict[str, Any]) -> bytes:
    """One run's row as the bytes of its Parquet file (schema :data:`ROW_SCHEMA`).

    Sweep workers call it so that the sweep's own process, which writes every row, only
    copies bytes (issue 16: on 2 cores the parent's encoding bounded ``paper-comm``)."""
    sink = pa.BufferOutputStream()
    pq.write_table(pa.Table.from_pylist([row], schema=ROW_SCHEMA), sink)
    return sink.getvalue().to_pybytes()


def is_sweep_dir(directory: str | Path) -> bool:
    """True if ``directory`` was written by ``mrpatrol sweep`` (it has spec.yaml or results/)."""
    d = Path(directory)
    return (d / SPEC_FILE).is_file() or (d / RESULTS).is_dir()


def check_sweep_dir(directory: str | Path) -> None:
    """Refuse a non-empty directory that is not a sweep directory (its files are not ours)."""
    d = Path(directory)
    if not d.exists():
        return
    if not d.is_dir():
        raise OutputError(f"--out {d} is a file, not a directory: choose a directory")
    entries = sorted(p.name for p in d.iterdir())
    if entries and not is_sweep_dir(d):
        shown = ", ".join(entries[:3]) + (" ..." if len(entries) > 3 else "")
        raise OutputError(f"--out {d} is not empty and is not a sweep directory (it holds {shown}); "
                          "choose an empty or new directory")


def _first_difference(a: dict[str, Any], b: dict[str, Any]) -> str:
    for key in list(a) + [k for k in b if k not in a]:
        if a.get(key) != b.get(key):
            return key
    return "spec"

