"""Run an adversary over a saved run or a whole sweep: the tidy p(s) table.

Inputs (adversary.md §2.5–2.6):

* a **run dir** — what ``mrpatrol run --out DIR`` writes (``DIR/trace/`` + ``summary.json``);
* a **sweep dir** — ``DIR/results/<scenario_id>.parquet`` (one row per run) and
  ``DIR/traces/<scenario_id>/`` (saved with ``--save-traces``).

Runs of the same scenario (same map, strategy, params, team size, comm, duration,
speed — everything but run index, seed and start entry) form a group. Splits
[PROPOSAL, §2.5]: with R ≥ 2 runs, leave one run out and rotate (``split="runs"``); with
one run, or ``split="half"``, train on the first half of each run and test on its second
half after a gap of W + D seconds. ``split="auto"`` picks ``runs`` when it can.

Each (held-out run, D) gives one row: strategy, map, n_agents, run, D, W, adversary, p_s,
plus a 95 % moving-block bootstrap interval for that run's p(s) (``p_s_lo``, ``p_s_hi``;
blocks of W seconds of windows, §5.4), q, attack_rate, cond_success, window counts and
the scenario fields.

Open-world runs (docs/open-world.md) are attacked like any other: the features read the
world as it is at each second (:mod:`mrpatrol.adversary.features`); runs with different
``events`` or ``graph_knowledge`` are different scenarios (never pooled for training);
``n_agents`` is the scenario's initial team and ``n_events`` says how many concrete events
the run had.
"""

from __future__ import annotations

import inspect
import json
import math
import warnings
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mrpatrol.adversary.baselines import BASELINES
from mrpatrol.adversary.features import Features, detect_stalls, vertex_features
from mrpatrol.adversary.ia import IntelligentAdversary
from mrpatrol.adversary.stats import block_bootstrap_interval
from mrpatrol.adversary.weighted import priority_loss, trace_weights
from mrpatrol.adversary.windows import Segment
from mrpatrol.errors import ConfigError, MrpatrolError
from mrpatrol.io.atomic import atomic_path
from mrpatrol.io.outputs import first_line, refuse_foreign
from mrpatrol.sim.scenario import SETTING_COLUMNS
from mrpatrol.sim.trace import Trace

if TYPE_CHECKING:
    import pandas as pd

DEFAULT_DURATIONS = (25, 50, 75, 100, 125, 150)
DEFAULT_WINDOW = 600
ADVERSARIES = ("ia", "random", "opportunist", "farthest", "oracle", "waiting", "static", "tcml")
#: result columns that define a scenario group (all present ones are used)
GROUP_COLUMNS = ("map_name", "strategy", "params", *(c for c in SETTING_COLUMNS if c != "map"),
                 "starts_mode", "events", "graph_knowledge")
FEATURE_OPTIONS = ("d_min", "distance_unit", "velocity", "location")
TABLE_COLUMNS = ("strategy", "map", "n_agents", "run", "D", "W", "adversary", "p_s")


@dataclass
class RunRecord:
    """One saved run and what the table needs to know about it."""

    trace_dir: Path
    strategy: str
    map: str
    n_agents: int
    run: int
    group: str
    info: dict[str, Any] = field(default_factory=dict)


# ---------------------------------------------------------------------- discovery
def is_sweep_dir(path: Path) -> bool:
    return (path / "results").is_dir()


def discover(path: str | Path) -> tuple[list[RunRecord], str]:
    """The runs under ``path`` and its kind (``"run"`` or ``"sweep"``)."""
    p = Path(path)
    if not p.exists():
        raise MrpatrolError(f"{p}: no such file or directory")
    if is_sweep_dir(p):
        return sweep_runs(p), "sweep"
    if (p / "trace" / "visits.parquet").is_file() or (p / "visits.parquet").is_file():
        return [run_record(p)], "run"
    raise MrpatrolError(f"{p}: neither a run dir (trace/visits.parquet) nor a sweep dir (results/)")


def run_record(path: Path) -> RunRecord:
    """A run dir written by ``mrpatrol run --out``; falls back to the trace's own scenario."""
    summary: dict[str, Any] = {}
    if (path / "summary.json").is_file():
        try:
            summary = json.loads((path / "summary.json").read_text())
        except ValueError as exc:
            raise MrpatrolError(f"{path / 'summary.json'}: not valid JSON ({exc})") from None
    trace_dir = path / "trace" if (path / "trace").is_dir() else path
    sc = summary.get("scenario")
    if sc is None:
        sc = Trace.load(trace_dir).scenario
    map_name = summary.get("map_name") or Path(str(sc.get("map", "?"))).stem
    info = {k: sc.get(k) for k in ("loss", "duration", "speed", "seed")}
    if isinstance(info["speed"], list):  # a mixed team: text, as in a sweep's result rows
        info["speed"] = json.dumps(info["speed"])
    info["params"] = json.dumps(sc.get("params", {}), sort_keys=True)
    info["n_events"] = int(summary.get("n_events") or 0)
    info["scenario_id"] = summary.get("scenario_id")
    return RunRecord(trace_dir, str(sc.get("strategy", "?")), str(map_name),
                     int(sc.get("n_agents", 0)), int(summary.get("run", 0)),
                     group=str(path.resolve()), info=info)


def sweep_runs(path: Path) -> list[RunRecord]:
    """Every successful run of a sweep that has a saved trace, grouped by scenario."""
    import pandas as pd
    import pyarrow.parquet as pq

    files = sorted(f for f in (path / "results").glob("*.parquet") if not f.name.startswith("."))
    if not files:
        raise MrpatrolError(f"{path / 'results'}: no result files")
    parts = []
    for f in files:  # dot-files are temporaries of a sweep in progress
        try:
            parts.append(pq.read_table(f).to_pandas())
        except (OSError, ValueError) as exc:  # ArrowInvalid is a ValueError
            raise MrpatrolError(f"{f}: unreadable result row ({' '.join(str(exc).split())[:200]}); "
                                "delete that file and rerun the sweep to compute the run again") from None
    table = pd.concat(parts, ignore_index=True)
    if "error" in table:
        table = table[table["error"].isna()]
    for col in ("scenario_id", "strategy", "n_agents"):
        if col not in table:
            raise MrpatrolError(f"{path / 'results'}: result rows lack column {col!r}")
    group_cols = [c for c in GROUP_COLUMNS if c in table]
    if "map_name" not in table:
        group_cols.insert(0, "map")
    out = []
    missing = 0
    for _, row in table.iterrows():
        tdir = path / "traces" / str(row["scenario_id"])
        if not (tdir / "visits.parquet").is_file() and not (tdir / "trace" / "visits.parquet").is_file():
            missing += 1
            continue
        key = json.dumps({c: _plain(row[c]) for c in group_cols}, sort_keys=True, default=str)
        info = {c: _plain(row[c]) for c in ("scenario_id", "seed", "loss", "duration", "speed", "params",
                                            "n_events") if c in row}
        out.append(RunRecord(tdir, str(row["strategy"]), str(row.get("map_name", row.get("map"))),
                             int(row["n_agents"]), int(row.get("run", 0)), group=key, info=info))
    if not out:
        raise MrpatrolError(f"{path}: no saved traces under traces/ (run the sweep with --save-traces)")
    if missing:
        warnings.warn(f"{missing} runs of {path} have no saved trace and are skipped", stacklevel=2)
    return out


def _plain(v: Any) -> Any:
    if hasattr(v, "item"):
        try:
            return v.item()
        except (ValueError, AttributeError):
            pass
    if isinstance(v, float) and v != v:
        return None
    return v


# ---------------------------------------------------------------------- adversaries
def make_adversary(name: str, D: float, W: float, params: dict[str, Any] | None = None) -> Any:
    """Build adversary ``name`` for duration D and window W; unknown parameters are errors."""
    params = dict(params or {})
    if name == "ia":
        cls: Any = IntelligentAdversary
    elif name in BASELINES:
        cls = BASELINES[name]
    elif name == "tcml":
        from mrpatrol.adversary.tcml import TCMLAdversary

        cls = TCMLAdversary
    else:
        raise ConfigError(f"unknown adversary {name!r} (known: {', '.join(ADVERSARIES)})")
    accepted = _accepted(cls)
    use = {k: v for k, v in params.items() if k in accepted}
    try:
        return cls(D, W, **use)
    except TypeError as exc:
        raise ConfigError(f"adversary {name}: {exc}") from None


def _accepted(cls: type) -> set[str]:
    names: set[str] = set()
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        sig = inspect.signature(init)
        names |= {p.name for p in sig.parameters.values()
                  if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)}
    return names - {"self", "D", "W"}


def check_params(adversary: str, params: dict[str, Any], flags: dict[str, str] | None = None) -> None:
    """Reject parameters that neither the adversary nor the features accept, or of the wrong
    type; ``flags`` names the CLI options of parameters that have one (``split``)."""
    if adversary == "ia":
        ok = _accepted(IntelligentAdversary)
    elif adversary == "tcml":
        from mrpatrol.adversary.tcml import TCMLAdversary

        ok = _accepted(TCMLAdversary)
    elif adversary in BASELINES:
        ok = _accepted(BASELINES[adversary])
    else:
        raise ConfigError(f"unknown adversary {adversary!r} (known: {', '.join(ADVERSARIES)})")
    ok |= set(FEATURE_OPTIONS) | {"warmup", "split", "stall_s"}
    bad = sorted(set(params) - ok)
    if bad:
        raise ConfigError(f"adversary {adversary}: unknown parameter {bad[0]!r} "
                          f"(accepted: {', '.join(sorted(ok))})")
    from mrpatrol.adversary.params import EVALUATION_OPTIONS, parameter_types, validate_params

    cls = {"ia": IntelligentAdversary, **BASELINES}.get(adversary)
    types = {**parameter_types(vertex_features, *([cls] if cls is not None else [])), **EVALUATION_OPTIONS}
    validate_params(types, params, flags)


# ---------------------------------------------------------------------- splits
def folds(features: list[Features], D: float, W: float, split: str
          ) -> list[tuple[int, list[Segment], list[Segment], str]]:
    """(held-out run index, train segments, test segments, split name) per fold."""
    if split not in ("auto", "runs", "half"):
        raise ConfigError(f"split must be auto, runs or half, got {split!r}")
    if split == "runs" and len(features) < 2:
        raise ConfigError("split='runs' needs at least two runs of the scenario")
    if split == "runs" or (split == "auto" and len(features) >= 2):
        return [(i, [Segment.whole(f) for j, f in enumerate(features) if j != i],
                 [Segment.whole(f)], "runs") for i, f in enumerate(features)]
    out = []
    gap = int(W + D)
    for i, f in enumerate(features):
        mid = f.n_samples // 2
        if mid <= f.start or mid + gap >= f.n_samples:
            raise MrpatrolError(f"run too short to split in halves (T = {f.duration:g} s, warm-up "
                                f"{f.start} s, gap W + D = {gap} s)")
        out.append((i, [Segment(f, f.start, mid)], [Segment(f, mid + gap, f.n_samples)], "half"))
    return out


# ---------------------------------------------------------------------- evaluation
def evaluate_group(runs: list[RunRecord], adversary: str = "ia",
                   durations: Iterable[float] = DEFAULT_DURATIONS, window: float = DEFAULT_WINDOW,
                   params: dict[str, Any] | None = None,
                   features: list[Features] | None = None) -> list[dict[str, Any]]:
    """Rows for one scenario group (all D, every fold)."""
    params = dict(params or {})
    split = params.pop("split", "auto")
    warmup = params.pop("warmup", "first_cover")
    fopts = {k: params.pop(k) for k in FEATURE_OPTIONS if k in params}
    stall_s = float(params.pop("stall_s", 300.0))
    runs = sorted(runs, key=lambda r: r.run)
    stalls = [0] * len(runs)
    weights: list[Any] = [None] * len(runs)  # vertex priorities (#13), for the expected loss
    if features is None:
        features = []
        for i, r in enumerate(runs):
            trace = Trace.load(r.trace_dir)
            weights[i] = trace_weights(trace)
            st = detect_stalls(trace, stall_s)
            if st:
                warnings.warn(f"{r.trace_dir}: no visit anywhere for > {stall_s:g} s in {len(st)} "
                              f"stretch(es), first {st[0][0]:.0f}–{st[0][1]:.0f} s", stacklevel=2)
            stalls[i] = len(st)
            features.append(vertex_features(trace, warmup=warmup, **fopts))
    rows = []
    for D in durations:
        for i, train, test, split_used in folds(features, D, window, split):
            adv = make_adversary(adversary, D, window, params)
            if adversary != "tcml":
                adv.fit(train)
            outcomes = adv.evaluate(test)
            summary = outcomes.summary()
            stride = getattr(adv, "test_stride", None) or getattr(adv, "stride", None)
            block = math.ceil(window / stride) if stride else 1  # TCML episodes: independent
            lo, hi = block_bootstrap_interval(outcomes.window_series(), block, n_boot=1000)
            r = runs[i]
            if summary["n_windows"] == 0:
                warnings.warn(f"{r.trace_dir}: no test window for D = {D:g} s (the test part is "
                              f"shorter than W = {window:g} s after the warm-up)", stacklevel=2)
            rows.append({
                "strategy": r.strategy, "map": r.map, "n_agents": r.n_agents, "run": r.run,
                "D": float(D), "W": float(window), "adversary": adversary, "p_s": summary["p_s"],
                "p_s_lo": lo, "p_s_hi": hi,
                "q": summary["q"], "attack_rate": summary["attack_rate"],
                "cond_success": summary["cond_success"], "n_windows": summary["n_windows"],
                "n_dropped": summary["n_dropped"], "mode": getattr(adv, "mode", None),
                "split": split_used, "n_train_runs": len(train) if split_used == "runs" else 0,
                "stalls": stalls[i], "group": r.group, **priority_loss(outcomes, weights[i]),
                **r.info,
            })
    return rows


def _group_job(args: tuple) -> list[dict[str, Any]]:
    runs, adversary, durations, window, params = args
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return evaluate_group(runs, adversary, durations, window, params)


def attack(source: str | Path | list[RunRecord], adversary: str = "ia",
           durations: Iterable[float] = DEFAULT_DURATIONS, window: float = DEFAULT_WINDOW,
           params: dict[str, Any] | None = None, jobs: int = 1,
           progress: Callable[[int, int], None] | None = None) -> pd.DataFrame:
    """The tidy p(s) table for a run dir, a sweep dir or a list of runs."""
    import pandas as pd

    params = dict(params or {})
    check_params(adversary, params)
    durations = [float(d) for d in durations]
    if not durations:
        raise ConfigError("give at least one attack duration")
    for d in durations:
        make_adversary(adversary, d, window, {k: v for k, v in params.items()
                                               if k not in FEATURE_OPTIONS})  # validate early
    runs = source if isinstance(source, list) else discover(source)[0]
    groups: dict[str, list[RunRecord]] = {}
    for r in runs:
        groups.setdefault(r.group, []).append(r)
    jobs_args = [(g, adversary, durations, window, params) for g in groups.values()]
    rows: list[dict[str, Any]] = []
    if jobs > 1 and len(jobs_args) > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            for k, part in enumerate(pool.map(_group_job, jobs_args), 1):
                rows.extend(part)
                if progress:
                    progress(k, len(jobs_args))
    else:
        for k, a in enumerate(jobs_args, 1):
            rows.extend(evaluate_group(*a))
            if progress:
                progress(k, len(jobs_args))
    return pd.DataFrame(rows)


def _is_attack_table(path: Path) -> bool:
    if path.suffix == ".csv":
        head = first_line(path).strip().split(",")
        return "p_s" in head and "adversary" in head
    try:
        import pyarrow.parquet as pq

        names = pq.read_schema(path).names
    except (OSError, ValueError):
        return False
    return "p_s" in names and "adversary" in names


def check_table_out(out_dir: str | Path, stem: str = "attack") -> None:
    """Refuse an output dir whose ``stem.parquet`` / ``stem.csv`` mrpatrol did not write."""
    for ext in ("parquet", "csv"):
        refuse_foreign(Path(out_dir) / f"{stem}.{ext}", _is_attack_table, "--out")


def write_table(table: pd.DataFrame, out_dir: str | Path, stem: str = "attack") -> dict[str, Path]:
    """Write ``stem.parquet`` and ``stem.csv`` into ``out_dir``, each atomically."""
    out = Path(out_dir)
    check_table_out(out, stem)
    paths = {"parquet": out / f"{stem}.parquet", "csv": out / f"{stem}.csv"}
    for kind, path in paths.items():
        with atomic_path(path) as tmp:
            if kind == "parquet":
                table.to_parquet(tmp, index=False)
            else:
                table.to_csv(tmp, index=False)
    return paths
