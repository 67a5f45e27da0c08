"""MAGESim compatibility: configs and sweeps in (as MAGESim's config_loader.jl reads them), logs out."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mrpatrol.compat.magesim import START_TABLE, detect_branch, load_config, start_sets
from mrpatrol.compat.magesim_logs import idleness_after_steps, julia_float, read_logs, write_logs
from mrpatrol.errors import ConfigError, FormatError, MapError
from mrpatrol.graph import generators
from mrpatrol.graph.io import write_magesim
from mrpatrol.sim.api import run_scenario
from mrpatrol.sim.scenario import Scenario
from tests.conftest import MAPS, need

# modelled on MAGESim main's configs/default.json
DEFAULT = {"world": "square", "headless": False, "n_agents": 2, "agent_starts": [1, 3, 4], "speedup": 10000,
           "timeout": 200, "multithreaded": True, "do_log": True, "comm_range": 9999, "check_los": False,
           "custom_config": False}


def _tree(root: Path, config: dict[str, Any] | None = None, name: str = "default") -> Path:
    """A MAGESim root: configs/<name>.json, maps/square.info (+ .json with one dummy bend node)."""
    (root / "configs").mkdir(parents=True, exist_ok=True)
    (root / "maps").mkdir(exist_ok=True)
    nodes = {"1": (0, 0, [2, 4]), "2": (20, 0, [1, 3]), "3": (20, 20, [2, -1]), "4": (0, 20, [-1, 1]),
             "-1": (10, 24, [3, 4])}
    data = {k: {"label": "", "position": {"x": x, "y": y}, "neighbours": nb, "values": ""}
            for k, (x, y, nb) in nodes.items()}
    (root / "maps" / "square.json").write_text(json.dumps(data))
    (root / "maps" / "square.info").write_text(json.dumps({"graph": "square.json", "image": "square.pgm",
                                                            "scale_factor": 0.5}))
    cfg = root / "configs" / f"{name}.json"
    cfg.write_text(json.dumps(DEFAULT if config is None else config))
    return cfg


def _grid_world(root: Path, name: str = "grid") -> None:
    (root / "maps").mkdir(parents=True, exist_ok=True)
    write_magesim(generators.grid(5, 5, 5.7), root / "maps" / f"{name}.json")
    (root / "maps" / f"{name}.info").write_text(json.dumps({"graph": f"{name}.json"}))


def _short(kw: dict[str, Any], duration: float = 120.0) -> Scenario:
    return Scenario.build(**{**kw, "duration": duration})


# ------------------------------------------------------------------ configs
def test_default_config_maps_onto_a_scenario_and_runs(tmp_path: Path) -> None:
    [run] = load_config(_tree(tmp_path))
    kw = run.scenario_kwargs()
    assert run.branch == "main" and run.write_logs
    assert kw["starts"] == [0, 2], "agent_starts are 1-based; only the first n_agents are used"
    assert kw["duration"] == 200.0 and kw["speed"] == 1.0 and kw["comm_range"] == 9999.0
    assert kw["map"].endswith("square.info") and kw["strategy"] == "random"
    res = run_scenario(_short(kw))
    assert res.trace.starts.tolist() == [0, 2]
    # scale_factor 0.5 and the dummy bend: 3→4 is 2·hypot(10, 4)·0.5 m
    assert math.isclose(res.trace.graph.edge_length(2, 3), 2 * math.hypot(10, 4) * 0.5)


def test_sweep_is_the_product_first_key_fastest(tmp_path: Path) -> None:
    cfg = _tree(tmp_path)
    sweep = tmp_path / "configs" / "default_sweep.json"
    sweep.write_text('{"comm_range": [5, 10], "check_los": [true, false]}')
    runs = load_config(cfg, sweep)
    assert [(r.config["comm_range"], r.config["check_los"]) for r in runs] == [
        (5, True), (10, True), (5, False), (10, False)]
    assert [r.scenario["seed"] for r in runs] == [0, 1, 2, 3]
    assert runs[0].los == {"image": str(tmp_path / "maps" / "square.pgm"), "scale_factor": 0.5}
    with pytest.raises(ConfigError, match="check_los"):
        runs[0].scenario_kwargs()
    for r in runs[2:]:
        assert run_scenario(_short(r.scenario_kwargs(), 60)).trace.n_visits > 0


def test_comm_failure_is_one_draw_per_message(tmp_path: Path) -> None:
    cfg = _tree(tmp_path, {**DEFAULT, "comm_failure": 0.25, "custom_config": {"source": "none"}})
    runs = load_config(cfg)
    assert len(runs) == 5 and all(r.branch == "dynamic_environment" for r in runs)
    kw = runs[0].scenario_kwargs()
    assert kw["loss"] == 0.25 and kw["loss_mode"] == "per_message" and kw["strategy"] == "suns"
    assert kw["params"] == {"distance_norm": "current", "long_range": "never"}, \
        "SPNS as the authors' Julia code runs it on dynamic_environment (always do_sebs_style)"
    run_scenario(_short(kw, 60))


@pytest.mark.parametrize("rng", [0, -1])
def test_no_range_delivers_nothing(tmp_path: Path, rng: int) -> None:
    [run] = load_config(_tree(tmp_path, {**DEFAULT, "comm_range": rng}), strategy="SEBS")
    res = run_scenario(_short(run.scenario_kwargs(), 60))
    assert run.scenario["comm_range"] is None and run.scenario["loss"] == 1.0
    assert int(np.sum(res.trace.messages_delivered)) == 0, "MAGESim sweeps use 0 / -1 for no communication"


def test_config_names_as_magesim_takes_them(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _tree(tmp_path)
    (tmp_path / "configs" / "default_sweep.json").write_text('{"comm_range": [5, 10]}')
    monkeypatch.chdir(tmp_path)
    runs = load_config("default", "default_sweep", params={"weights": None}, strategy="mns")
    assert [r.config["comm_range"] for r in runs] == [5, 10]
    assert runs[0].scenario["params"] == {"distance_norm": "current", "long_range": "no_intentions",
                                          "weights": None}
    with pytest.raises(ConfigError, match="nonesuch"):
        load_config("nonesuch")


def test_dynamic_environment_five_runs_shift_the_starts(tmp_path: Path) -> None:
    cfg = _tree(tmp_path, {**DEFAULT, "comm_failure": 0.0})
    runs = load_config(cfg)
    # magesim.jl: agent_starts = mod(agent_starts + (i - 1), N) + 1 before run i; shifts accumulate
    assert [r.config["agent_starts"][:2] for r in runs] == [[2, 4], [4, 2], [3, 1], [3, 1], [4, 2]]
    assert [r.repeat for r in runs] == [1, 2, 3, 4, 5]
    assert start_sets([1, 3, 4], 4) == [r.config["agent_starts"] for r in runs]
    assert runs[0].scenario["starts"] == [1, 3], "0-based starts of run 1"
    assert len(load_config(cfg, repeats=2)) == 2


def test_swept_team_size_takes_starts_from_the_loader_table(tmp_path: Path) -> None:
    _grid_world(tmp_path)
    cfg = _tree(tmp_path, {**DEFAULT, "world": "grid", "comm_failure": 0.0})
    runs = load_config(cfg, {"n_agents": [2, 4]}, repeats=1)
    assert [r.config["agent_starts"] for r in runs] == [[s % 25 + 1 for s in START_TABLE[n]["grid"]]
                                                         for n in (2, 4)]


def test_table_lookup_uses_the_world_the_dict_holds_then(tmp_path: Path) -> None:
    """config_loader.jl applies sweep keys in file order: n_agents before world sees the old world."""
    _grid_world(tmp_path)
    _grid_world(tmp_path, "other")
    cfg = _tree(tmp_path, {**DEFAULT, "world": "other", "comm_failure": 0.0})
    runs = load_config(cfg, {"n_agents": [2], "world": ["grid", "other"]}, repeats=1)
    assert [r.config["world"] for r in runs] == ["grid", "other"]
    assert runs[0].config["agent_starts"] == [2, 3], "world 'other' was current: its default [1, 2], shifted"
    assert runs[1].config["agent_starts"] == [8, 20], "world 'grid' was current: the table's [7, 19], shifted"


def test_patrolling_example_gains_become_sebs_parameters(tmp_path: Path) -> None:
    cfg = _tree(tmp_path, {**DEFAULT, "custom_config": [0.2, 50.0]})
    [run] = load_config(cfg)
    assert run.branch == "patrolling_example"
    kw = run.scenario_kwargs()
    assert kw["strategy"] == "sebs"
    assert kw["params"] == {"G1": 0.2, "G2": 50.0, "gain_units": "ms", "map_table": False}
    run_scenario(_short(kw, 60))
    [other] = load_config(cfg, strategy="MNS")
    assert other.scenario["strategy"] == "mns" and "G1" not in other.scenario["params"]


def test_blockages_become_slow_events_and_are_refused_to_run(tmp_path: Path) -> None:
    cc = {"source": "generate", "name": "t", "args": [0.0, 0.0, 1.0]}
    cfg = _tree(tmp_path, {**DEFAULT, "comm_failure": 0.0, "custom_config": cc})
    runs = load_config(cfg, repeats=1)
    ev = runs[0].events
    assert len(ev) == 4, "blockage chance 1: every one of the 4 edges is slowed"
    for e in ev:
        assert e["at"] == 0.0 and e["kind"] == "slow" and 1.0 <= e["factor"] <= 10.0, e
    assert {tuple(e["edge"]) for e in ev} == {(0, 1), (0, 3), (1, 2), (2, 3)}, "0-based real-node edges"
    with pytest.raises(ConfigError, match="4 timed event"):
        runs[0].scenario_kwargs()
    assert load_config(cfg, repeats=1)[0].events == ev, "the same seed draws the same blockages"


def test_unsupported_dynamic_sources_are_named(tmp_path: Path) -> None:
    noisy = _tree(tmp_path, {**DEFAULT, "comm_failure": 0.0,
                             "custom_config": {"source": "generate", "name": "t", "args": [0.1, 0.0, 0.0]}})
    [run] = load_config(noisy, repeats=1)
    assert run.events == [] and "per-step random edge speeds" in run.unsupported[0]
    with pytest.raises(ConfigError, match="per-step random edge speeds"):
        run.scenario_kwargs()
    loaded = _tree(tmp_path, {**DEFAULT, "custom_config": {"source": "load", "name": "p"}}, "l")
    assert "JLD" in load_config(loaded, repeats=1)[0].unsupported[0]
    bad = _tree(tmp_path, {**DEFAULT, "custom_config": {"source": "random"}}, "b")
    with pytest.raises(ConfigError, match="'random'"):
        load_config(bad)


@pytest.mark.parametrize(("change", "pattern"), [
    ({"n_agent": 2}, "unknown MAGESim key\\(s\\) n_agent"),
    ({"agent_starts": [1]}, "agent_starts has 1 node"),
    ({"agent_starts": [1, 9]}, "agent_starts \\[9\\]"),
    ({"timeout": 0}, "timeout 0"),
    ({"comm_failure": 1.5, "custom_config": {"source": "none"}}, "comm_failure 1.5"),
    ({"world": "atlantis"}, "atlantis"),
])
def test_bad_configs_fail_in_one_line(tmp_path: Path, change: dict[str, Any], pattern: str) -> None:
    cfg = _tree(tmp_path, {**DEFAULT, **change})
    with pytest.raises((ConfigError, MapError), match=pattern) as exc:
        load_config(cfg)
    assert "\n" not in str(exc.value)


def test_missing_keys_bad_json_and_bad_sweeps(tmp_path: Path) -> None:
    cfg = _tree(tmp_path, {k: v for k, v in DEFAULT.items() if k != "timeout"})
    with pytest.raises(ConfigError, match="timeout missing"):
        load_config(cfg)
    broken = tmp_path / "configs" / "broken.json"
    broken.write_text("{")
    with pytest.raises(ConfigError, match="not valid JSON"):
        load_config(broken)
    good = _tree(tmp_path, name="good")
    with pytest.raises(ConfigError, match="sweep key 'world' must be a list"):
        load_config(good, {"world": "grid"})
    with pytest.raises(ConfigError, match="unknown MAGESim key\\(s\\) speed"):
        load_config(good, {"speed": [1, 2]})


def test_branch_detection() -> None:
    assert detect_branch(DEFAULT) == "main"
    assert detect_branch({**DEFAULT, "comm_failure": 0.1}) == "dynamic_environment"
    assert detect_branch({**DEFAULT, "custom_config": [0.1, 100]}) == "patrolling_example"
    assert detect_branch({**DEFAULT, "agent_speed": 0.4, "custom_config": [0, 1, 1, 1]}) == "li_work"


def test_paper_world_by_name_from_shared_maps(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MRPATROL_MAPS", str(need(MAPS)))
    # dynamic_environment's default_dynamic.json names cumberland, whose .info was never committed
    cfg = _tree(tmp_path, {**DEFAULT, "world": "cumberland", "n_agents": 6,
                           "agent_starts": [1, 6, 11, 16, 21, 24], "comm_failure": 0.5,
                           "custom_config": {"source": "none"}})
    runs = load_config(cfg)
    assert runs[0].scenario["map"].endswith("cumberland.graph")
    assert runs[0].scenario["starts"] == [1, 6, 11, 16, 21, 24], "run 1 is shifted by one: 0-based = 1-based"
    run_scenario(_short(runs[0].scenario_kwargs(), 60))


# ------------------------------------------------------------------ logs
def test_logs_round_trip(tmp_path: Path) -> None:
    [run] = load_config(_tree(tmp_path), strategy="SPNS")
    res = run_scenario(_short(run.scenario_kwargs(), 40.5))
    d = write_logs(res.trace, tmp_path / "out", branch="dynamic_environment", config=run.config,
                   world_file=run.world_file, stamp="20240101_10:00:00")
    assert d == tmp_path / "out" / "logs" / "bin" / "20240101_10:00:00"
    assert (d / "agent_positions.csv").read_text().splitlines()[0] == "timestep,x1,y1,x2,y2"
    assert (d / "idleness.csv").read_text().splitlines()[0] == "timestep,node_1,node_2,node_3,node_4"
    logs = read_logs(d)
    assert logs["timestep"].tolist() == list(range(1, 41)), "one row per step 1..floor(duration)"
    assert np.abs(logs["positions"] - res.trace.positions[1:]).max() < 1e-8
    idl = idleness_after_steps(res.trace)
    assert np.array_equal(logs["idleness"], idl)
    assert logs["config"]["agent_starts"] == "[1, 3, 4]" and logs["config"]["comm_range"] == "9999.0"
    assert logs["config"]["world"] == "maps/square.json" and logs["config"]["timeout"] == "200"
    visited = res.trace.visit_vertex[res.trace.visit_time == 10.0]
    assert all(idl[9, v] == 0.0 for v in visited), "a vertex visited at step s shows idleness 0 after it"
    with pytest.raises(ConfigError, match="exists"):
        write_logs(res.trace, tmp_path / "out", config=run.config, stamp="20240101_10:00:00")
    main = write_logs(res.trace, tmp_path / "out", branch="main")
    assert main.parent == tmp_path / "out" / "logs" and (main / "world.csv").is_file()
    assert read_logs(main)["idleness"] is None


def test_log_reader_errors(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r"config\.txt missing"):
        read_logs(tmp_path)
    (tmp_path / "config.txt").write_text("world: maps/x.json\n")
    (tmp_path / "agent_positions.csv").write_text("timestep,x1,y1\n1,0.0\n")
    with pytest.raises(FormatError, match="line 2: expected 3 fields"):
        read_logs(tmp_path)


@pytest.mark.parametrize(("x", "text"), [(0.0, "0.0"), (1.0, "1.0"), (100000.0, "100000.0"), (1e6, "1.0e6"),
                                         (1e-4, "0.0001"), (1e-5, "1.0e-5"), (1234567.0, "1.234567e6"),
                                         (-2.5, "-2.5"), (0.1 + 0.2, "0.30000000000000004")])
def test_julia_float_examples(x: float, text: str) -> None:
    assert julia_float(x) == text


@settings(max_examples=300, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_julia_float_round_trips(x: float) -> None:
    s = julia_float(x)
    assert float(s) == x and "." in s, s
