"""Spec → the list of runs it denotes, each a :class:`Scenario` with its stable id.

Everything that can be checked before a single run starts is checked here (maps load,
strategies exist and accept their parameters and weights, initial_poses entries exist),
so a bad spec fails up front with one line instead of filling the store with errors.

Run k (0-based) of a scenario group uses seed ``spec.seed + k`` and, with
``starts: initial_poses``, the entry ``MAP_N_k`` of the map's initial_poses.txt; with
``starts: random`` the robots start on distinct vertices drawn from that seed, so all
strategies of a setting share their start vertices run by run (a paired design).
"""

from __future__ import annotations

import difflib
import itertools
import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mrpatrol.errors import ConfigError, MrpatrolError
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.graph.io import load_graph
from mrpatrol.graph.poses import POSES_FILE, entry_name, read_initial_poses, start_entry
from mrpatrol.graph.spec import GENERATORS, from_spec, resolve_map
from mrpatrol.sim.api import resolve_starts
from mrpatrol.sim.events import TeamTimeline, change_times, prepare_events
from mrpatrol.sim.scenario import (
    SETTING_FIELDS,
    SWEEP_AXES,
    SWEEP_SCALARS,
    Scenario,
    ScenarioError,
    canonical_id,
)
from mrpatrol.strategies.registry import get_strategy

from . import store
from .runner import describe_error
from .spec import StrategySpec, SweepSpec, sweep_key

#: the Scenario fields a spec sweeps over generically (in Scenario field order), after
#: the map, team size and strategy loops; n_agents has a loop of its own
GENERIC_AXES = tuple(f for f in SWEEP_AXES if f != "n_agents")


@dataclass(frozen=True)
class PlannedRun:
    """One run of a sweep, with the row fields that describe it."""

    scenario: Scenario
    scenario_id: str
    setting_id: str
    map: str          # as given in the spec
    map_name: str
    strategy: str     # the strategy's label in the spec
    run: int
    starts: str       # "random" or the initial_poses entry used
    #: the spec's team size this run belongs to (``agents``; the full team with a team plan)
    team_size: int = 0
    #: "run", or "baseline" for a fresh-team run made for another run's cost of change
    role: str = "run"
    #: the fresh-team run paired with this one (``baseline: fresh_team`` and events)
    baseline: PlannedRun | None = None
    #: the samples (a, e] its cost of change compares: the first change and its segment end
    window: tuple[float, float] | None = None

    def row_fields(self) -> dict[str, Any]:
        """The result-store row without metrics: every Scenario field has a column
        (:func:`~mrpatrol.experiments.store.scenario_columns`), plus the sweep's labels."""
        sc = self.scenario
        return {
            "role": self.role, "team_size": self.team_size or sc.n_agents,
            "baseline_id": self.baseline.scenario_id if self.baseline is not None else None,
            **scenario_values(sc),
            "scenario_id": self.scenario_id, "setting_id": self.setting_id,
            "map": self.map, "map_name": self.map_name, "map_path": sc.map,
            "strategy": self.strategy, "strategy_name": sc.strategy,
            "params": json.dumps(sc.params, sort_keys=True, default=str),
            "weights": sc.params.get("weights") if isinstance(sc.params.get("weights"), str) else None,
            "run": self.run, "starts": self.starts, "scenario": sc.model_dump_json(),
        }


@dataclass(frozen=True)
class _Map:
    given: str
    ref: str               # what Scenario.map holds: an absolute file path or a generator spec
    graph: PatrolGraph
    file: Path | None


def resolve_spec_map(spec: SweepSpec, given: str) -> _Map:
    """A spec's map entry → file path or generator spec, plus the loaded graph."""
    kind = given.partition(":")[0]
    if ":" in given and kind in GENERATORS:
        return _Map(given, given, from_spec(given), None)
    rel = spec.resolve_path(given)
    if rel.is_file():
        return _Map(given, str(rel), load_graph(rel), rel)
    try:   # the one rule of resolve_map, with maps_dir searched first
        graph = resolve_map(given, search=[spec.resolve_path(spec.maps_dir)] if spec.maps_dir else ())
    except MrpatrolError as exc:
        where = f" (looked in {spec.maps_dir})" if spec.maps_dir else ""
        raise ConfigError(f"maps: {given!r}: {exc}{where}") from None
    path = graph.meta.get("path")
    return _Map(given, str(Path(path).resolve()) if path else given, graph, Path(path) if path else None)


def _poses_file(spec: SweepSpec, m: _Map) -> Path:
    if spec.poses_file:
        p = spec.resolve_path(spec.poses_file)
        if not p.is_file():
            raise ConfigError(f"poses_file: no such file {p}")
        return p
    if m.file is None:
        raise ConfigError(f"maps: {m.given!r} is not a map file, so it has no {POSES_FILE}; "
                          "use starts: random or give poses_file")
    p = m.file.parent / POSES_FILE
    if not p.is_file():
        raise ConfigError(f"starts: initial_poses needs {p} (or give poses_file)")
    return p


def _weights_path(spec: SweepSpec, i: int, s: StrategySpec) -> str | None:
    if s.weights is None:
        return None
    p = spec.resolve_path(s.weights)
    if not p.is_file():
        raise ConfigError(f"strategies.{i}.weights: no such file {p}")
    return str(p)


def check_strategy(i: int, s: StrategySpec, params: dict[str, Any], graph: PatrolGraph,
                   n_agents: int) -> None:
    """Fail up front if the strategy is unknown or rejects its parameters or weights."""
    try:
        cls = get_strategy(s.name)
        cls.parse_params(params)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cls(0, graph, n_agents, np.random.default_rng(0), **params)
    except MrpatrolError as exc:
        raise ConfigError(f"strategies.{i} ({s.key}): {exc}") from None
    except Exception as exc:  # a strategy's own check (any exception type) fails the spec
        raise ConfigError(f"strategies.{i} ({s.key}): cannot create it: {describe_error(exc)}") from None


def setting_id(canonical: dict[str, Any], starts_mode: str) -> str:
    """Hash of the fields strategies are compared within (not strategy, seed or starts)."""
    # fields a canonical dict drops at their defaults (the open-world ones) are skipped
    return canonical_id({k: canonical[k] for k in SETTING_FIELDS if k in canonical} | {"starts": starts_mode})


@dataclass(frozen=True)
class Plan:
    """The runs of a spec, and the initial_poses entries it lacked (replaced or skipped)."""

    runs: list[PlannedRun]
    missing_entries: list[str]


def expand(spec: SweepSpec) -> list[PlannedRun]:
    """All runs of ``spec`` in a fixed order (map, team, strategy, comm, speed, run);
    a run's fresh-team baseline, if any, is :attr:`PlannedRun.baseline`, not in the list."""
    return plan(spec).runs


def baselines(runs: list[PlannedRun]) -> list[PlannedRun]:
    """The distinct baseline runs of ``runs`` (in run order), without ids that are runs too."""
    main = {r.scenario_id for r in runs}
    seen: set[str] = set()
    out = []
    for r in runs:
        b = r.baseline
        if b is not None and b.scenario_id not in seen and b.scenario_id not in main:
            seen.add(b.scenario_id)
            out.append(b)
    return out


def plan(spec: SweepSpec) -> Plan:
    """:func:`expand`, also reporting the missing initial_poses entries."""
    try:
        return _plan(spec)
    except ConfigError as exc:
        raise ConfigError(f"{spec.source}: {exc}") from None


def _plan(spec: SweepSpec) -> Plan:
    maps = [resolve_spec_map(spec, m) for m in spec.maps]
    weights = [_weights_path(spec, i, s) for i, s in enumerate(spec.strategies)]
    params = [s.scenario_params(w) for s, w in zip(spec.strategies, weights, strict=True)]
    for i, s in enumerate(spec.strategies):
        check_strategy(i, s, params[i], maps[0].graph, spec.agents[0])
    poses = {m.given: _poses_file(spec, m) for m in maps} if spec.starts == "initial_poses" else {}
    entries = {p: read_initial_poses(p) for p in set(poses.values())}

    runs: list[PlannedRun] = []
    planned: set[str] = set()
    missing: list[str] = []
    scalars = {f: getattr(spec, sweep_key(f)) for f in SWEEP_SCALARS}
    combos = [dict(zip(GENERIC_AXES, values, strict=True)) for values in
              itertools.product(*(getattr(spec, sweep_key(f)) for f in GENERIC_AXES))]
    for m in maps:
        for n in spec.agents:
            starts = [_starts_for(spec, m, n, k, poses, entries, missing) for k in range(spec.runs)]
            checked: set[tuple[Any, ...]] = set()
            worlds: dict[Any, Any] = {}   # per start set, seed and events: the open-world plan
            for (i, s), axes in itertools.product(enumerate(spec.strategies), combos):
                for k, (start_label, start_value, poses_file) in enumerate(starts):
                    if start_label is None:
                        continue
                    sc = _scenario(spec, dict(
                        map=m.ref, strategy=s.name, params=params[i], n_agents=n,
                        starts=start_value, poses_file=poses_file, seed=spec.seed + k,
                        **scalars, **axes))
                    key = (start_value, poses_file, sc.seed)
                    if key not in checked:   # the start vertices resolve (same for every strategy)
                        _check_starts(m, sc, k)
                        checked.add(key)
                    run = _open_world_run(spec, m, sc, k, start_label, s.key, n, worlds)
                    if run.scenario_id in planned:
                        continue   # the same run from another axis combination (e.g. comm × comm_params)
                    planned.add(run.scenario_id)
                    runs.append(run)
    if missing and spec.missing_starts == "error":
        shown = ", ".join(missing[:5]) + (f" and {len(missing) - 5} more" if len(missing) > 5 else "")
        # a misspelt map name (cumberlabd_4_10) keeps the _N_k tail
        tail = "_" + "_".join(missing[0].rsplit("_", 2)[1:])
        keys = [k for file_entries in entries.values() for k in file_entries if k.endswith(tail)]
        near = difflib.get_close_matches(missing[0].lower(), keys, n=1, cutoff=0.8)
        hint = f" (the file has {near[0]!r})" if near else ""
        raise ConfigError(f"starts: initial_poses has no entry {shown}{hint}; set missing_starts: "
                          "random (seeded random starts) or skip (leave those runs out)")
    return Plan(runs, missing)


def _planned(sc: Scenario, starts_mode: str, m: _Map, label: str, k: int, start_label: str,
             n: int, **extra: Any) -> PlannedRun:
    canon = sc.canonical()
    return PlannedRun(sc, canonical_id(canon), setting_id(canon, starts_mode), m.given, m.graph.name,
                      label, k, start_label, team_size=n, **extra)


def _open_world_run(spec: SweepSpec, m: _Map, sc: Scenario, k: int, start_label: str, label: str,
                    n: int, worlds: dict[Any, Any]) -> PlannedRun:
    """One run of the spec, with its team plan applied and its baseline attached (if asked).

    ``worlds`` caches what every strategy of one start set, seed and event list shares:
    the team-plan split, the validated concrete events and the baseline's team.
    """
    if spec.team_plan is None and not (sc.events and spec.baseline == "fresh_team"):
        if sc.events:
            _prepared(spec, m, sc, k, worlds)   # fail up front on a bad event
        return _planned(sc, spec.starts, m, label, k, start_label, n)
    key = ("plan", sc.starts if isinstance(sc.starts, str) else tuple(sc.starts or ()), sc.poses_file,
           sc.seed, tuple(sc.events))
    if key not in worlds:
        worlds[key] = _team_split(spec, m, sc, k)
    split = worlds[key]
    if split is not None:
        sc = _scenario(spec, {**sc.model_dump(), "n_agents": len(split[0]), "starts": split[0],
                              "poses_file": None, "events": [*split[1], *sc.events]})
    if spec.baseline != "fresh_team" or not sc.events:
        if sc.events:
            _prepared(spec, m, sc, k, worlds)
        return _planned(sc, spec.starts, m, label, k, start_label, n)
    fresh, window = _prepared(spec, m, sc, k, worlds)
    base = None
    if fresh:   # a team that all failed has no fresh team to compare with
        bsc = _scenario(spec, {**sc.model_dump(), "n_agents": len(fresh), "starts": fresh,
                               "poses_file": None, "events": []})
        base = _planned(bsc, spec.starts, m, label, k, start_label, n, role="baseline")
    return _planned(sc, spec.starts, m, label, k, start_label, n, baseline=base, window=window)


def _team_split(spec: SweepSpec, m: _Map, sc: Scenario, k: int) -> tuple[list[int], list[Any]] | None:
    """(initial starts, join events) of ``spec.team_plan`` for run ``k``, or None without a plan."""
    from .presets_open_world import reinforce_plan

    plan_ = spec.team_plan
    if plan_ is None:
        return None
    try:
        full = resolve_starts(m.graph, sc)
    except MrpatrolError as exc:
        raise ConfigError(f"starts of map {m.given!r}, {sc.n_agents} robots, run {k}: {exc}") from None
    return reinforce_plan(full, plan_.join_at, plan_.initial_fraction)


def _prepared(spec: SweepSpec, m: _Map, sc: Scenario, k: int,
              worlds: dict[Any, Any]) -> tuple[list[int], tuple[float, float]]:
    """Validate the run's events; (the fresh team's starts after the first change, its window)."""
    key = ("events", tuple(sc.starts) if isinstance(sc.starts, list) else sc.starts, sc.poses_file,
           sc.n_agents, sc.seed, sc.duration, tuple(sc.events))
    if key in worlds:
        return worlds[key]
    try:
        concrete = prepare_events(sc.events, m.graph, sc.n_agents, sc.duration, sc.seed)
    except MrpatrolError as exc:
        raise ConfigError(f"events of map {m.given!r}, {sc.n_agents} robots, run {k}: {exc}") from None
    times = change_times(concrete)
    times = times[times < sc.duration]
    fresh: list[int] = []
    window = (float(sc.duration), float(sc.duration))
    if len(times):
        a = float(times[0])
        window = (a, float(times[1]) if len(times) > 1 else float(sc.duration))
        starts = resolve_starts(m.graph, sc)
        fresh = TeamTimeline.from_events(concrete, sc.n_agents).fresh_team_starts(starts, a)
    worlds[key] = (fresh, window)
    return worlds[key]


def _scenario(spec: SweepSpec, fields: dict[str, Any]) -> Scenario:
    """Build one run's Scenario; an error names the spec key (``duration``, ``agents``)."""
    try:
        return Scenario(**fields)
    except ScenarioError as exc:
        key = sweep_key(exc.field) if exc.field in Scenario.model_fields else exc.field
        raise ConfigError(f"{key}: {exc.problem}") from None


def _check_starts(m: _Map, sc: Scenario, run: int) -> None:
    try:
        resolve_starts(m.graph, sc)
    except MrpatrolError as exc:
        raise ConfigError(f"starts of map {m.given!r}, {sc.n_agents} robots, run {run}: {exc}") from None


def scenario_values(sc: Scenario) -> dict[str, Any]:
    """Every Scenario field as a store value: plain values as they are, others as JSON."""
    out: dict[str, Any] = {}
    dumped = sc.model_dump(mode="json") if sc.events else None
    for name in Scenario.model_fields:
        v = getattr(sc, name) if dumped is None else dumped[name]
        out[name] = v if v is None or isinstance(v, str | int | float | bool) else json.dumps(
            v, sort_keys=True, default=str)
        if name in _TEXT_COLUMNS and not (v is None or isinstance(v, str)):
            out[name] = json.dumps(v, sort_keys=True, default=str)  # e.g. speed 1.0 or [1, 0.5]
    return out


#: Scenario fields of several types stored as text (JSON) columns
_TEXT_COLUMNS = frozenset(n for n, t in store.scenario_columns() if t == store.pa.string())


def _starts_for(spec: SweepSpec, m: _Map, n: int, k: int, poses: dict[str, Path],
                entries: dict[Path, dict[str, str]],
                missing: list[str]) -> tuple[str | None, str | None, str | None]:
    """(row label, Scenario.starts, poses_file) for run k; label None = skip the run."""
    if spec.starts == "random":
        if n > m.graph.n_vertices:
            raise ConfigError(f"agents: {n} robots cannot start on distinct vertices of "
                              f"{m.given!r} ({m.graph.n_vertices} vertices)")
        return "random", None, None
    path = poses[m.given]
    found = start_entry(entries[path], m.file.stem if m.file else m.given, n, k, path)
    if found is None:
        missing.append(entry_name(m.file.stem if m.file else m.given, n, k))
        return ("random", None, None) if spec.missing_starts == "random" else (None, None, None)
    entry, pts = found
    if len(pts) < n:
        raise ConfigError(f"starts: entry {entry!r} in {path} has fewer than {n} positions")
    return entry, entry, str(path)
