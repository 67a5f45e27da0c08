"""Priorities, deadlines and mixed teams end to end (issue 13; docs/priorities.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import mrpatrol
from mrpatrol import Trace
from mrpatrol.adversary.weighted import priority_loss
from mrpatrol.adversary.windows import Outcomes
from mrpatrol.cli import app
from mrpatrol.errors import ConfigError
from mrpatrol.experiments import load_results
from mrpatrol.experiments.presets import PRIORITY_STRATEGIES, preset_spec
from mrpatrol.sim.engine import Engine
from mrpatrol.sim.scenario import Scenario
from mrpatrol.strategies.registry import get_strategy

runner = CliRunner()
ALL = ("random", *PRIORITY_STRATEGIES)
CYCLE = mrpatrol.generators.cycle(12, 10.0)


def run(strategy: str, **kw):
    return mrpatrol.simulate(CYCLE, strategy, n_agents=2, duration=1500, seed=3, **kw)


# ------------------------------------------------------------------ weights 1 ⇒ today's runs
@pytest.mark.parametrize("strategy", ALL)
def test_equal_weights_or_use_priorities_false_give_todays_trace_bit_for_bit(strategy) -> None:
    base = run(strategy)
    ones = run(strategy, priorities={v: 1 for v in range(12)})
    threes = run(strategy, priorities={v: 3.0 for v in range(12)})
    off = run(strategy, priorities={5: 20}, use_priorities=False)
    for other, what in ((ones, "weights 1"), (threes, "equal weights 3"), (off, "use_priorities=false")):
        assert base.trace.equals(other.trace), f"{strategy}: {what} changed the run"
    s, w = base.summary(), ones.summary()
    assert "weighted_mean_idleness" not in s, "a run without priorities grew weighted metrics"
    assert w["weighted_mean_idleness"] == s["mean_idleness"]
    assert w["weighted_mean_max_idleness"] == s["mean_max_idleness"]
    assert w["worst_weighted_idleness"] == s["worst_idleness"]


def test_weighted_metrics_of_streamed_and_matrix_paths_agree_with_weights_one() -> None:
    from mrpatrol.metrics import summary
    from mrpatrol.metrics.weighted import weighted_summary

    trace = run("cr", priorities={0: 1}).trace
    full = summary(trace)
    streamed = weighted_summary(trace, np.ones(12), matrix_bytes=0)
    assert streamed["weighted_mean_max_idleness"] == full["mean_max_idleness"]
    assert streamed["worst_weighted_idleness"] == full["worst_idleness"]


# ------------------------------------------------------------------ priority-aware strategies
@pytest.mark.parametrize("strategy", PRIORITY_STRATEGIES)
def test_a_heavy_vertex_on_a_cycle_is_visited_more_often(strategy) -> None:
    heavy = 3  # inside one of MSP's two parts (its end is visited once per cycle whatever the tour)
    with_p = run(strategy, priorities={heavy: 30})
    without = run(strategy, priorities={heavy: 30}, use_priorities=False)
    n_with = int(np.sum(with_p.trace.visit_vertex == heavy))
    n_without = int(np.sum(without.trace.visit_vertex == heavy))
    assert n_with > n_without, (f"{strategy}: the weight-30 vertex got {n_with} visits with "
                                f"priorities, {n_without} without")


def test_strategies_see_the_weights_through_their_context() -> None:
    eng = Engine(CYCLE, get_strategy("cr"), {}, 2, [0, 6], duration=10,
                 priorities=np.r_[np.ones(11), 4.0])
    st = eng.strategies[0]
    assert st.priorities is not None and st.priorities[11] == 4.0 and not st.priorities.flags.writeable
    assert st.weight_scale[11] == pytest.approx(4.0 / (15 / 12))
    off = Engine(CYCLE, get_strategy("cr"), {"use_priorities": False}, 2, [0, 6], duration=10,
                 priorities=np.r_[np.ones(11), 4.0])
    assert off.strategies[0].priorities is None and off.strategies[0].weight_scale is None


# ------------------------------------------------------------------ mixed teams
def test_a_half_speed_robots_legs_take_twice_as_long_and_the_trace_records_speeds(tmp_path) -> None:
    res = mrpatrol.simulate(CYCLE, "cr", n_agents=2, duration=400, starts=[0, 6], speed=[1.0, 0.5])
    tr = res.trace
    for agent, expected in ((0, 10.0), (1, 20.0)):
        legs = tr.leg_end[tr.leg_agent == agent] - tr.leg_start[tr.leg_agent == agent]
        assert len(legs) > 5 and np.allclose(legs, expected), f"robot {agent}: legs {np.unique(legs)}"
    assert tr.speeds.tolist() == [1.0, 0.5]
    back = Trace.load(tr.save(tmp_path / "t"))
    assert back.speeds.tolist() == [1.0, 0.5] and back.equals(tr)
    assert back.scenario["speed"] == [1.0, 0.5]


def test_each_robot_context_carries_its_own_speed_and_the_team() -> None:
    eng = Engine(CYCLE, get_strategy("cgg"), {}, 3, [0, 4, 8], duration=10, speed=[1.0, 1.0, 0.5])
    assert [c.speed for c in eng.contexts] == [1.0, 1.0, 0.5]
    assert eng.contexts[0].team_speeds == (1.0, 1.0, 0.5)
    assert eng.strategies[0].pace == 0.5, "CGG slots must move at the slowest robot's speed"
    assert eng.strategies[2].time_factor() == pytest.approx((2.5 / 3) / 0.5)


def test_a_uniform_speed_list_is_the_number_and_keeps_the_scenario_id() -> None:
    assert Scenario(n_agents=2, speed=[0.5, 0.5]).speed == 0.5
    same = Scenario(n_agents=2, speed=0.5).scenario_id()
    assert Scenario(n_agents=2, speed=[0.5, 0.5]).scenario_id() == same
    assert Scenario().scenario_id() == "20a1ca9c3da68723"   # defaults: ids of earlier releases
    assert Scenario(n_agents=4, speed="mixed").speed == [1.0, 1.0, 0.5, 0.5]


@pytest.mark.parametrize(("fields", "fragment"), [
    ({"n_agents": 2, "speed": [1.0, 0.5, 0.5]}, "scenario field 'speed': got 3 speeds for a team of 2"),
    ({"speed": [1.0, -1.0, 1, 1]}, "greater than 0"),
    ({"speed": "1,fast"}, "'fast' is not a number"),
    ({"priorities": {"a": 2}}, "scenario field 'priorities': priorities: unknown key 'a'"),
    ({"priorities": {3: 0}}, "weight of vertex 3: Input should be greater than 0"),
    ({"priorities": "missing.yaml"}, "missing.yaml: priorities file not found"),
    ({"deadlines": -5}, "scenario field 'deadlines'"),
    ({"deadlines": {2: "soon"}}, "deadline of vertex 2"),
])
def test_bad_scenario_values_are_one_config_error_line(fields, fragment) -> None:
    with pytest.raises(ConfigError) as exc:
        Scenario(**fields)
    assert fragment in str(exc.value) and "\n" not in str(exc.value), str(exc.value)


def test_a_vertex_off_the_map_is_refused_before_the_run() -> None:
    with pytest.raises(ConfigError, match=r"priorities: vertex 40 is not on the map \(vertices are 0..11\)"):
        run("cr", priorities={40: 2})
    with pytest.raises(ConfigError, match="deadline for vertex 12"):
        run("cr", deadlines={12: 30})


# ------------------------------------------------------------------ deadlines
def test_deadline_compliance_on_a_cycle_is_d_over_the_period() -> None:
    # one robot on the 12-cycle of 10 m edges revisits every vertex every 120 s
    res = mrpatrol.simulate(CYCLE, "cr", n_agents=1, duration=1200, starts=[0], deadlines=90)
    s = res.summary()
    assert s["n_deadlines"] == 12
    assert 0.70 <= s["compliance_mean"] <= 0.80, s["compliance_mean"]       # ~ 90/120
    assert s["compliance_worst"] <= s["compliance_mean"]


# ------------------------------------------------------------------ sources
def test_side_file_beside_the_map_is_found(tmp_path) -> None:
    m = tmp_path / "ring.graphml"
    import networkx as nx

    g = nx.cycle_graph(6)
    for u, v in g.edges:
        g.edges[u, v]["length"] = 5.0
    g.nodes[2]["priority"] = 4.0
    for n in g.nodes:
        g.nodes[n]["x"], g.nodes[n]["y"] = float(n), 0.0
    nx.write_graphml(g, m)
    (tmp_path / "ring.priorities.yaml").write_text("deadlines: {1: 30}\n")
    res = mrpatrol.simulate(str(m), "cr", n_agents=1, duration=200)
    assert res.trace.scenario["resolved_priorities"][2] == 4.0
    assert res.trace.scenario["resolved_deadlines"][1] == 30.0


# ------------------------------------------------------------------ CLI
def test_cli_run_with_priorities_deadlines_and_speeds(tmp_path) -> None:
    p = tmp_path / "p.yaml"
    p.write_text("3: 5\n7: 2\n")
    res = runner.invoke(app, ["run", "-m", "cycle:10:5", "-s", "cr", "-k", "2", "-d", "600",
                              "--priorities", str(p), "--deadlines", "40", "--speed", "1,0.5", "--json"])
    assert res.exit_code == 0, res.output
    rec = json.loads(res.stdout)
    assert rec["worst_weighted_idleness"] >= rec["worst_idleness"]
    assert 0 < rec["compliance_mean"] <= 1 and rec["scenario"]["speed"] == [1.0, 0.5]
    table = runner.invoke(app, ["run", "-m", "cycle:10:5", "-k", "2", "-d", "60", "--priorities", "{3: 5}"])
    assert table.exit_code == 0 and "worst weighted idleness" in table.output


@pytest.mark.parametrize(("content", "fragment"), [
    ("3: -5\n", "weight of vertex 3: Input should be greater than 0"),
    ("3: [5\n", "invalid YAML"),
    ("nonsense: 1\n", "unknown key 'nonsense'"),
    ("30: 2\n", "vertex 30 is not on the map"),
])
def test_cli_bad_priorities_file_is_one_error_line_and_exit_2(tmp_path, content, fragment) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text(content)
    out = tmp_path / "o"
    res = runner.invoke(app, ["run", "-m", "cycle:10:5", "-k", "2", "-d", "60", "--priorities", str(p),
                              "--out", str(out)])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and fragment in lines[0], res.stderr
    assert not out.exists()


# ------------------------------------------------------------------ sweeps, report, presets
def test_sweep_axes_and_report_sections(tmp_path) -> None:
    spec = {"maps": ["cycle:10:5"], "agents": [2], "duration": 600, "runs": 1,
            "strategies": ["cr", {"name": "cr", "label": "cr-noprio", "params": {"use_priorities": False}}],
            "priorities": [{"select": {"fraction": 0.2, "weight": 5}}, {"3": 5, "7": 5}],
            "speed": [1.0, [1.0, 0.5]], "deadlines": 60}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(spec))
    out = tmp_path / "sw"
    res = runner.invoke(app, ["sweep", str(tmp_path / "s.yaml"), "--out", str(out), "--workers", "1",
                              "--save-traces"])
    assert res.exit_code == 0, res.output
    df = load_results(out)
    assert len(df) == 8 and df["error"].isna().all()
    assert df["weighted_mean_idleness"].notna().all() and df["compliance_mean"].notna().all()
    assert set(df["speed"]) == {"1.0", "[1.0, 0.5]"}
    rep = runner.invoke(app, ["report", str(out), "--figures", "--out", str(tmp_path / "rep")])
    assert rep.exit_code == 0, rep.output
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "## Priorities" in md and "worst weighted idleness" in md and "## Mixed teams" in md
    assert "1×1 m/s + 1×0.5 m/s" in md
    assert (tmp_path / "rep" / "figures" / "idleness_by_weight.png").is_file()


def test_presets_priorities_and_mixed_expand() -> None:
    from mrpatrol.experiments.expand import expand
    from tests.conftest import MAPS, need

    need(MAPS / "grid.graph")
    pri = expand(preset_spec("priorities", maps_dir=MAPS))
    assert {r.scenario.params.get("use_priorities", True) for r in pri} == {True, False}
    assert all(r.scenario.priorities == {"select": {"fraction": 0.1, "weight": 5}} for r in pri)
    mixed = expand(preset_spec("mixed", maps_dir=MAPS))
    teams = {json.dumps(r.scenario.speed) for r in mixed if r.scenario.n_agents == 4}
    assert teams == {"1.0", "[1.0, 1.0, 0.5, 0.5]"}


# ------------------------------------------------------------------ adversary
def test_expected_loss_weights_success_by_priority() -> None:
    out = Outcomes(np.array([[1.0, 0.0, np.nan], [1.0, 1.0, np.nan]]), np.ones((2, 3), bool), True)
    loss = priority_loss(out, np.array([2.0, 1.0, 9.0]))
    assert loss["weighted_q"] == pytest.approx((2 * 1.0 + 1 * 0.5) / 3)
    assert loss["expected_loss"] == 2.0
    assert np.isnan(priority_loss(out, None)["weighted_q"])
    assert np.isnan(priority_loss(Outcomes(out.success, out.attacked, False), np.ones(3))["expected_loss"])


def test_analyses_accept_a_mixed_team_trace(tmp_path) -> None:
    from mrpatrol.adversary.features import vertex_features
    from mrpatrol.learn.session import PatrolSession

    trace = mrpatrol.simulate(CYCLE, "cr", n_agents=2, duration=600, speed=[1.0, 0.5],
                              priorities={3: 4}).trace
    f = vertex_features(trace)
    assert f.meta["speed"] == 0.75
    with pytest.raises(ConfigError, match="per-robot speeds"):
        PatrolSession(CYCLE, 2, speed=[1.0, 0.5])


def test_a_joined_robot_of_a_mixed_team_moves_at_join_speed() -> None:
    res = mrpatrol.simulate("cycle:10:5", "cr", n_agents=2, duration=300, speed=[1.0, 0.5],
                            join_speed=2.0, events=[{"kind": "join", "at": 100, "vertex": 3}])
    tr = res.trace
    assert tr.speeds.tolist() == [1.0, 0.5, 2.0]
    legs = tr.leg_end[tr.leg_agent == 2] - tr.leg_start[tr.leg_agent == 2]
    assert len(legs) and np.allclose(legs, 2.5), f"joined robot's legs: {np.unique(legs)}"


_speed = st.floats(min_value=0.01, max_value=100, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(_speed, min_size=1, max_size=8))
def test_speed_lists_round_trip_through_the_cli_text(speeds) -> None:
    n = len(speeds)
    text = ",".join(repr(s) for s in speeds)
    a, b = Scenario(n_agents=n, speed=speeds), Scenario(n_agents=n, speed=text)
    assert a.speed == b.speed
    if all(s == speeds[0] for s in speeds):
        assert a.speed == speeds[0], "a uniform list must be the number"
    else:
        assert a.speed == speeds
    assert Scenario.model_validate_json(a.model_dump_json()).scenario_id() == a.scenario_id()


@settings(max_examples=40, deadline=None)
@given(st.dictionaries(st.integers(0, 11), st.floats(0.1, 50, allow_nan=False), min_size=1, max_size=5))
def test_priority_mappings_are_validated_and_recorded(prio) -> None:
    sc = Scenario(map="cycle:12:10", n_agents=1, duration=60, strategy="cr", priorities=prio)
    from mrpatrol.sim.api import run_priorities

    w = run_priorities(CYCLE, sc).weights
    assert all(w[v] == float(x) for v, x in prio.items())
    assert np.count_nonzero(w != 1.0) <= len(prio)
