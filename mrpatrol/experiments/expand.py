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
from mrpatrol.sim.scenario import (
    SETTING_FIELDS,
    SWEEP_AXES,
    SWEEP_SCALARS,
    Scenario,
    ScenarioError,
    canonical_id,
)
from mrpatrol.strategies.registry import get_strategy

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

    def row_fields(self) -> dict[str, Any]:
        """The result-store row without metrics: every Scenario field has a column
        (:func:`~mrpatrol.experiments.store.scenario_columns`), plus the sweep's labels."""
        sc = self.scenario
        return {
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
    """All runs of ``spec`` in a fixed order (map, team, strategy, comm, speed, run)."""
    return plan(spec).runs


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
                    canon = sc.canonical()
                    if (rid := canonical_id(canon)) in planned:
                        continue   # the same run from another axis combination (e.g. comm × comm_params)
                    planned.add(rid)
                    runs.append(PlannedRun(sc, canonical_id(canon), setting_id(canon, spec.starts),
                                           m.given, m.graph.name, s.key, k, start_label))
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
    return out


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
