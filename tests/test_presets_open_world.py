"""The open-world presets are well-formed data: spec keys validate, their events validate."""

from __future__ import annotations

import pytest

from mrpatrol.errors import ConfigError
from mrpatrol.experiments.presets import PRESETS
from mrpatrol.experiments.presets_open_world import (
    OPEN_WORLD_PRESETS,
    OPEN_WORLD_STRATEGIES,
    baseline_agents,
    reinforce_plan,
)
from mrpatrol.experiments.spec import SweepSpec, parse_spec
from mrpatrol.graph.generators import grid
from mrpatrol.sim.events import TeamTimeline, prepare_events
from mrpatrol.strategies import get_strategy

G = grid(6, 6)


@pytest.mark.parametrize("name", sorted(OPEN_WORLD_PRESETS))
def test_preset_keys_known_to_the_sweep_spec_validate(name: str) -> None:
    base = OPEN_WORLD_PRESETS[name]
    assert set(next(iter(PRESETS.values()))) <= set(base), "missing a key that presets.py entries have"
    known = {k: v for k, v in base.items() if k in SweepSpec.model_fields}
    assert known == base, f"keys the sweep spec does not know: {set(base) - set(known)}"
    spec = parse_spec({**known, "maps": ["grid:4x4:1"]}, source=f"preset {name}")
    assert [s.name for s in spec.strategies] == list(OPEN_WORLD_STRATEGIES)
    duration = 7200.0 if name.endswith("-quick") else 10800.0
    assert spec.duration == [duration] and spec.agents == [4, 8, 12] and spec.runs == 5
    for s in OPEN_WORLD_STRATEGIES:
        get_strategy(s)  # every strategy is registered


@pytest.mark.parametrize("n", [4, 8, 12])
def test_resilience_fails_half_the_team_at_one_hour(n: int) -> None:
    (events,) = OPEN_WORLD_PRESETS["resilience"]["events"]
    for seed in range(5):
        out = prepare_events(events, G, n, 10800.0, seed)
        assert len(out) == n // 2 and {e.at for e in out} == {3600.0}, out
        tl = TeamTimeline.from_events(out, n)
        assert tl.n_alive([3599.0, 3600.0]).tolist() == [n, n // 2]
        starts = list(range(10, 10 + n))
        fresh = tl.fresh_team_starts(starts, 3600.0)
        survivors = [r for r in range(n) if r not in {e.robot for e in out}]
        assert fresh == [starts[r] for r in survivors], "baseline: the survivors on their own starts"
    assert baseline_agents("resilience", n) == n // 2


@pytest.mark.parametrize("n", [4, 8, 12])
def test_reinforce_plan_starts_half_and_joins_the_rest(n: int) -> None:
    full = list(range(3, 3 + n))
    starts, joins = reinforce_plan(full, **OPEN_WORLD_PRESETS["reinforce"]["team_plan"])
    assert starts == full[: n // 2] and [j["vertex"] for j in joins] == full[n // 2:]
    out = prepare_events(joins, G, len(starts), 10800.0, 0)
    tl = TeamTimeline.from_events(out, len(starts))
    assert tl.n_possible == n and tl.n_alive([3599.0, 3600.0]).tolist() == [n // 2, n]
    assert tl.join_vertex[n // 2:].tolist() == full[n // 2:], "joined robots keep their full-team ids"
    assert tl.fresh_team_starts(starts, 3600.0) == full, "baseline: the full team on its start set"
    assert tl.fresh_team_starts(starts, 3599.0) == starts
    assert baseline_agents("reinforce", n) == n


def test_reinforce_plan_and_baseline_errors() -> None:
    assert reinforce_plan([5]) == ([5], []), "a team of one cannot be split"
    assert reinforce_plan([1, 2, 3], initial_fraction=0.5)[0] == [1, 2], "the initial part rounds up"
    with pytest.raises(ConfigError, match="no start"):
        reinforce_plan([])
    with pytest.raises(ConfigError, match="initial_fraction"):
        reinforce_plan([1, 2], initial_fraction=0)
    with pytest.raises(ConfigError, match="unknown open-world preset"):
        baseline_agents("nope", 4)
    with pytest.raises(ConfigError, match="no team of 5"):
        baseline_agents("resilience", 5)


# ------------------------------------------------------------------ wiring into the sweep
from mrpatrol.experiments.expand import baselines, plan  # noqa: E402
from mrpatrol.experiments.presets import preset_spec  # noqa: E402
from mrpatrol.experiments.presets_open_world import BASELINE_AGENTS  # noqa: E402
from tests.conftest import MAPS, need  # noqa: E402


@pytest.mark.parametrize("name", ["resilience", "reinforce", "resilience-quick", "reinforce-quick"])
def test_preset_expands_to_540_runs_each_with_its_own_baseline(name: str) -> None:
    need(MAPS / "DIAG_floor1.graph")
    spec = preset_spec(name, maps_dir=MAPS)
    assert spec.baseline == "fresh_team" and spec.preset == name
    runs = plan(spec).runs
    base = baselines(runs)
    assert len(runs) == 4 * 3 * 5 * 9 == 540, len(runs)
    assert len(base) == 540, f"{len(base)} distinct baselines: every run needs its own fresh team"
    assert all(r.baseline is not None and r.role == "run" for r in runs)
    assert {r.scenario_id for r in runs}.isdisjoint(b.scenario_id for b in base)
    duration = 7200.0 if name.endswith("quick") else 10800.0
    for r in runs:
        b, sc = r.baseline, r.scenario
        assert sc.duration == duration and b.scenario.duration == duration
        assert b.role == "baseline" and b.scenario.events == () and b.team_size == r.team_size
        assert b.scenario.n_agents == BASELINE_AGENTS[name][r.team_size], (r.team_size, b.scenario.n_agents)
        assert (b.scenario.strategy, b.scenario.seed, b.scenario.map) == (sc.strategy, sc.seed, sc.map)
        assert r.window == (3600.0, duration)
    n8 = [r for r in runs if r.team_size == 8 and r.map_name == "grid" and r.strategy == "mns"]
    assert [r.starts for r in n8] == [f"grid_8_{k}" for k in range(5)]


def test_reinforce_runs_start_half_the_start_set_and_join_the_rest() -> None:
    need(MAPS / "grid.graph")
    from mrpatrol.graph.io import load_graph
    from mrpatrol.sim.api import resolve_starts
    from mrpatrol.sim.scenario import Scenario

    spec = preset_spec("reinforce", maps_dir=MAPS).model_copy(update={"maps": [str(MAPS / "grid.graph")]})
    runs = plan(spec).runs
    g = load_graph(MAPS / "grid.graph")
    for r in runs[:15]:
        full = resolve_starts(g, Scenario(map=r.scenario.map, n_agents=r.team_size, starts=r.starts,
                                          poses_file=str(MAPS / "initial_poses.txt")))
        half = r.team_size // 2
        assert r.scenario.n_agents == half and r.scenario.starts == full[:half], r.starts
        joins = [e for e in r.scenario.events if e.kind == "join"]
        assert [(e.at, e.vertex) for e in joins] == [(3600.0, v) for v in full[half:]]
        assert r.baseline.scenario.starts == full, "the baseline is the full team on MAP_N_k"


def test_resilience_baseline_is_the_survivors_on_their_starts() -> None:
    need(MAPS / "grid.graph")
    spec = preset_spec("resilience", maps_dir=MAPS).model_copy(update={"maps": [str(MAPS / "grid.graph")]})
    from mrpatrol.graph.io import load_graph
    from mrpatrol.sim.api import resolve_starts

    g = load_graph(MAPS / "grid.graph")
    for r in plan(spec).runs[:15]:
        sc = r.scenario
        concrete = prepare_events(sc.events, g, sc.n_agents, sc.duration, sc.seed)
        dead = {e.robot for e in concrete}
        starts = resolve_starts(g, sc)
        assert r.baseline.scenario.starts == [v for i, v in enumerate(starts) if i not in dead]


def test_spec_keys_team_plan_and_baseline_are_checked() -> None:
    base = {"maps": ["grid:4x4:5"], "agents": [4], "strategies": ["cr"], "duration": 600}
    with pytest.raises(ConfigError, match=r"team_plan\.join_at"):
        parse_spec({**base, "team_plan": {"initial_fraction": 0.5}})
    known = r"unknown field 'team_plan\.at' \(known: initial_fraction, join_at\)"
    with pytest.raises(ConfigError, match=known):
        parse_spec({**base, "team_plan": {"at": 5, "join_at": 10}})
    with pytest.raises(ConfigError, match="baseline"):
        parse_spec({**base, "baseline": "yes"})
    spec = parse_spec({**base, "team_plan": {"join_at": "5min"}, "baseline": "fresh_team"})
    assert spec.team_plan.join_at == 300.0 and spec.team_plan.initial_fraction == 0.5


def test_a_bad_event_fails_the_spec_up_front_naming_the_run() -> None:
    spec = parse_spec({"maps": ["grid:4x4:5"], "agents": [2], "strategies": ["cr"], "duration": 600,
                       "events": [[{"kind": "fail", "at": 100, "robot": 5}]]})
    with pytest.raises(ConfigError, match=r"events of map 'grid:4x4:5', 2 robots, run 0: .*events\[0\]"):
        plan(spec)


def test_runs_whose_team_all_fails_have_no_baseline() -> None:
    spec = parse_spec({"maps": ["grid:4x4:5"], "agents": [2], "strategies": ["cr"], "duration": 600,
                       "baseline": "fresh_team",
                       "events": [[{"kind": "fail", "at": 100, "robot": 0},
                                   {"kind": "fail", "at": 100, "robot": 1}], []]})
    runs = plan(spec).runs
    assert len(runs) == 2 and all(r.baseline is None for r in runs), [r.baseline for r in runs]


def test_each_duration_gets_its_own_window_and_event_check() -> None:
    spec = parse_spec({"maps": ["grid:4x4:5"], "agents": [2], "strategies": ["cr"], "baseline": "fresh_team",
                       "duration": [600, 1200], "events": [[{"kind": "fail", "at": 300, "robot": 0}]]})
    windows = sorted(r.window for r in plan(spec).runs)
    assert windows == [(300.0, 600.0), (300.0, 1200.0)], windows
    late = parse_spec({"maps": ["grid:4x4:5"], "agents": [2], "strategies": ["cr"],
                       "duration": [1200, 600], "events": [[{"kind": "fail", "at": 900, "robot": 0}]]})
    with pytest.raises(ConfigError, match="events of map"):
        plan(late)
