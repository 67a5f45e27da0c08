"""``semantics="magesim"`` (issue 15): one loss draw per broadcast, the whole-log messages of
MAGESim's strategies (``share_idleness_log``), the Scenario bundle, and a MAGESim config run
end to end with ``--semantics magesim``."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from mrpatrol.cli import app
from mrpatrol.compat.magesim import load_config
from mrpatrol.compat.semantics import PARAMS
from mrpatrol.errors import ConfigError
from mrpatrol.graph import generators
from mrpatrol.sim.api import run_scenario, simulate
from mrpatrol.sim.engine import Engine
from mrpatrol.sim.scenario import Scenario
from mrpatrol.strategies.base import IdlenessBelief, Message, Strategy
from mrpatrol.strategies.idleness_log import IDLENESS_LOG, merge_log
from mrpatrol.strategies.intentions import INTENT
from mrpatrol.strategies.registry import get_strategy
from mrpatrol.testing import check_strategy
from tests.test_compat_magesim import DEFAULT, _tree

runner = CliRunner()


# ------------------------------------------------------------------ one draw per broadcast
class Shouter(Strategy):
    """Walks the cycle and broadcasts a numbered message at every arrival; logs what it hears."""

    name = "shouter"
    uses_messages = True

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.heard: list[tuple[int, int]] = []
        self.count = 0

    def on_arrival(self, vertex: int, t: float) -> tuple[int, list[Message]]:
        self.count += 1
        return self.graph.adjacency[vertex][0], [Message(self.agent_id, "n", (self.count,))]

    def on_message(self, msg: Message, t: float) -> None:
        self.heard.append((msg.sender, msg.data[0]))


def _receivers_per_broadcast(loss_mode: str, n: int = 5) -> tuple[Counter, int]:
    g = generators.cycle(12, 5.0)
    eng = Engine(g, Shouter, {}, n, [0, 2, 4, 6, 8][:n], duration=900.0, seed=3, loss=0.5,
                 loss_mode=loss_mode)
    trace = eng.run()
    got: Counter = Counter()
    for st_ in eng.strategies:
        got.update(st_.heard)
    sent = int(np.sum(trace.messages_sent))
    # every broadcast: how many of the n - 1 others received it (0 when none did)
    per = Counter(got.get((a, k), 0) for a, s in enumerate(eng.strategies) for k in range(1, s.count + 1))
    return per, sent


def test_per_message_loss_drops_a_broadcast_for_every_receiver_at_once() -> None:
    per, sent = _receivers_per_broadcast("per_message")
    assert sum(per.values()) == sent > 500
    assert set(per) == {0, 4}, f"a broadcast reached some but not all receivers: {dict(per)}"
    lost = per[0] / sent
    assert 0.45 < lost < 0.55, f"loss 0.5 per broadcast dropped {lost:.1%} of the broadcasts"
    # the same setting per receiver gives partial deliveries: the test above can fail
    per_r, _ = _receivers_per_broadcast("per_recipient")
    assert set(per_r) - {0, 4}, "per-receiver loss should sometimes reach only some receivers"


def test_magesim_semantics_runs_one_draw_per_broadcast() -> None:
    sc = Scenario(map="cycle:8:5", strategy="mns", n_agents=3, duration=300, loss=0.5,
                  semantics="magesim")
    assert sc.loss_mode == "per_message", "MAGESim's pass_messages! draws once per message"
    assert sc.engine_kwargs()["loss_mode"] == "per_message"


# ------------------------------------------------------------------ idleness-log merge
@given(st.lists(st.tuples(st.floats(0, 1e6), st.floats(0, 1e6)), min_size=1, max_size=40))
def test_merge_keeps_the_latest_visit_time_per_vertex(pairs: list[tuple[float, float]]) -> None:
    own, received = (list(x) for x in zip(*pairs, strict=True))
    b = IdlenessBelief(len(own))
    b.last[:] = own
    held = b.last
    b.oldest_visit()  # cache the idlest vertex, which the merge may change
    merge_log(b, tuple(received))
    assert b.last is held, "the merge must update the list in place (strategies hold it)"
    assert b.last == [max(x, y) for x, y in pairs], "not the later visit time per vertex"
    assert b.oldest_visit() == min(b.last), "the cached idlest vertex is stale after a merge"


def _robot(name: str, **params: Any) -> Strategy:
    g = generators.grid(3, 3, 5.0)
    if name in ("suns", "mns"):
        params.setdefault("weights", None)
    cls = get_strategy(name)
    try:
        return cls(0, g, 3, np.random.default_rng(0), share_idleness_log=True, **params)
    except ConfigError:
        pytest.skip(f"{name}: no packaged weights")


@pytest.mark.parametrize("name", ["suns", "mns", "sebs", "gbs"])
def test_a_received_log_merges_and_an_intention_carries_only_the_goal(name: str) -> None:
    r = _robot(name)
    r.on_start(0, 0.0)
    r.belief.last[:] = [5.0, 0.0, 9.0, 3.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    log = (2.0, 7.0, 9.5, 3.0, 0.0, 0.0, 4.0, 0.0, 0.5)
    r.on_message(Message(1, IDLENESS_LOG, log), 10.0)
    assert r.belief.last == [5.0, 7.0, 9.5, 3.0, 0.0, 0.0, 4.0, 0.0, 1.0]
    if name == "gbs":
        return
    r.on_message(Message(2, INTENT, (4, 5)), 11.0)
    assert r.belief.last[4] == 0.0, "with logs shared, an intention must not mark its vertex visited"
    assert r.intent[2] == 5 and r.n_intent[5] == 1, "the intention's goal must be recorded"
    r.on_message(Message(1, IDLENESS_LOG, log), 12.0)
    assert r.intent[2] == 5, "a log must not touch the intentions"


@pytest.mark.parametrize("name", ["suns", "mns", "sebs", "gbs"])
def test_a_decision_broadcasts_the_log_then_the_goal(name: str) -> None:
    r = _robot(name)
    r.on_start(4, 0.0)
    goal, msgs = r.on_arrival(4, 3.0)
    assert msgs[0].kind == IDLENESS_LOG and isinstance(msgs[0].data, tuple)
    assert msgs[0].data == tuple(r.belief.last) and msgs[0].data[4] == 3.0, \
        "the log must hold the visit just made"
    kinds = [m.kind for m in msgs]
    assert kinds == ([IDLENESS_LOG] if name == "gbs" else [IDLENESS_LOG, INTENT]), kinds
    if name != "gbs":
        assert msgs[1].data == (4, goal)


@pytest.mark.parametrize("name", ["suns", "mns", "sebs", "gbs"])
def test_log_sharing_strategies_pass_the_conformance_kit(name: str) -> None:
    params = {"share_idleness_log": True}
    if name in ("suns", "mns"):
        try:
            get_strategy(name)(0, generators.grid(2, 2, 5.0), 1, np.random.default_rng(0))
        except ConfigError:
            pytest.skip(f"{name}: no packaged weights")
    passed = check_strategy(get_strategy(name), **params)  # every check, the open-world ones included
    assert "lazy_inbox" in passed and "event_join" in passed


def test_log_sharing_off_is_the_static_run() -> None:
    a = simulate("grid:4x4:5", "sebs", n_agents=3, duration=900, seed=2)
    b = simulate("grid:4x4:5", "sebs", n_agents=3, duration=900, seed=2, share_idleness_log=False)
    assert np.array_equal(a.trace.visit_time, b.trace.visit_time)
    assert np.array_equal(a.trace.visit_vertex, b.trace.visit_vertex)


# ------------------------------------------------------------------ the Scenario bundle
def test_semantics_sets_the_strategy_options_under_the_users() -> None:
    sc = Scenario(map="cycle:8:5", strategy="SPNS", n_agents=2, semantics="magesim",
                  params={"long_range": "no_intentions"})
    want = {**PARAMS["magesim"]["suns"], "long_range": "no_intentions"}
    assert sc.params == want, "semantics gives defaults; the user's own parameters win"
    assert Scenario.model_validate_json(sc.model_dump_json()) == sc, "a stored scenario must read back as is"
    sebs = Scenario(map="cycle:8:5", strategy="sebs", semantics="magesim")
    assert "share_idleness_log" not in sebs.params, "MAGESim's SEBS sends ArrivedAtNode, not its log"
    assert sebs.params["gain_units"] == "ms"
    cr = Scenario(map="cycle:8:5", strategy="cr", semantics="magesim")
    assert cr.params == {}, "a strategy MAGESim has no messages for gets no options"


def test_default_semantics_keeps_every_scenario_id() -> None:
    sc = Scenario(map="cycle:8:5", strategy="mns", n_agents=2)
    assert "semantics" not in sc.canonical(), "semantics='mrpatrol' must not enter the id"
    assert Scenario(map="cycle:8:5", strategy="mns", n_agents=2, semantics="mrpatrol").scenario_id() \
        == sc.scenario_id()
    assert Scenario(map="cycle:8:5", strategy="mns", n_agents=2, semantics="magesim").scenario_id() \
        != sc.scenario_id()


def test_bad_semantics_is_one_line_naming_the_field() -> None:
    with pytest.raises(ConfigError, match=r"scenario field 'semantics'.*'mrpatrol' or 'magesim'"):
        Scenario(semantics="ros")


# ------------------------------------------------------------------ end to end
def test_magesim_config_runs_with_its_semantics_through_the_cli(tmp_path: Path) -> None:
    conf = {**DEFAULT, "timeout": 300, "n_agents": 2, "agent_starts": [1, 3], "comm_failure": 0.25,
            "custom_config": {"source": "none"}}
    cfg = _tree(tmp_path, conf, name="default_dynamic")
    args = ["run", "--magesim-config", str(cfg), "--magesim-repeats", "2", "-s", "MNS",
            "-p", "weights=null", "--json"]
    res = runner.invoke(app, [*args, "--semantics", "magesim"])
    if res.exit_code != 0 and "needs weights" in res.output:
        pytest.skip("no packaged MNS weights")
    assert res.exit_code == 0, res.output
    runs = json.loads(res.stdout)["runs"]
    assert len(runs) == 2
    for rec, run in zip(runs, load_config(cfg, strategy="MNS", repeats=2), strict=True):
        sc = rec["scenario"]
        assert sc["semantics"] == "magesim" and sc["loss_mode"] == "per_message" and sc["loss"] == 0.25
        assert sc["params"]["share_idleness_log"] is True and sc["params"]["long_range"] == "never"
        assert rec["starts"] == run.scenario["starts"], "the config's shifted start sets"
        assert rec["messages_sent"] > 0
    plain = json.loads(runner.invoke(app, args).stdout)["runs"]
    assert [r["scenario"]["semantics"] for r in plain] == ["mrpatrol"] * 2
    assert plain[0]["messages_sent"] < runs[0]["messages_sent"], \
        "under MAGESim semantics MNS also broadcasts its log (two messages per decision)"
    kw = {**load_config(cfg, strategy="MNS", repeats=1)[0].scenario_kwargs(), "semantics": "magesim"}
    kw["params"] = {**kw["params"], "weights": None}
    assert run_scenario(Scenario(**kw)).mean_idleness == runs[0]["mean_idleness"], \
        "the CLI run must be the library's run of the same config"


# ------------------------------------------------------------------ stepped motion
def test_stepped_motion_loses_the_leftover_movement_of_a_step() -> None:
    """A 2.5 m edge takes three 1 m steps under MAGESim semantics (the last half step is lost
    at the vertex, ``calculate_next_position`` clips a step at the node), 2.5 s otherwise."""
    g = generators.cycle(4, 2.5)
    kw = {"strategy": "cr", "n_agents": 1, "duration": 120.0, "starts": [0]}
    stepped = run_scenario(Scenario(map="cycle:4:2.5", semantics="magesim", **kw), graph=g).trace
    point = run_scenario(Scenario(map="cycle:4:2.5", **kw), graph=g).trace
    assert Scenario(map="cycle:4:2.5", semantics="magesim", **kw).motion == "stepped"
    gaps = np.diff(stepped.visit_time)
    assert np.allclose(gaps, 3.0), f"each 2.5 m edge must take ceil(2.5) = 3 steps, got gaps {set(gaps)}"
    assert np.allclose(np.diff(point.visit_time), 2.5), "the event-driven run keeps the exact 2.5 s"
    assert np.allclose(stepped.visit_time % 1.0, 0.0), "visits fall on step boundaries"
    assert len(stepped.visit_time) == 1 + 120 // 3 and len(point.visit_time) == 1 + 120 // 2.5


# ------------------------------------------------------------------ patrolling_sim's interference column
def test_ps_results_take_the_interference_column_from_the_trace(tmp_path: Path) -> None:
    from mrpatrol.compat import read_results, write_results
    from mrpatrol.errors import MrpatrolWarning

    res = simulate("grid:4x4:5", "cr", n_agents=4, duration=1800, seed=1, interference=True)
    log = res.trace.realism["interference_log"]
    total = sum(res.trace.realism["interferences"])
    assert total == len(log) > 0, "four robots on a 4x4 grid should interfere"
    [run] = read_results(write_results(res.trace, tmp_path / "a", stamp="20260101_000000"))
    assert run.info is not None and run.info["interferences"] == total, \
        "info.csv's count must be the engine's interference count"
    idl = run.idleness
    assert idl is not None
    col, t = np.asarray(idl["Interferences"]), np.asarray(idl["Time"])
    times = np.sort([row[0] for row in log])
    for k in (0, len(t) // 2, len(t) - 1):   # each sample carries the interferences so far
        assert col[k] == np.searchsorted(times, t[k] + 0.05, side="right") or \
            col[k] == np.searchsorted(times, t[k] - 0.05, side="right"), f"row {k}: {col[k]} at {t[k]}"
    res.trace.realism = {"interferences": [2, 1]}   # counts without times: say so, write 0
    with pytest.warns(MrpatrolWarning, match="counts 3 interference"):
        [run] = read_results(write_results(res.trace, tmp_path / "b", stamp="20260101_000000"))
    assert run.info is not None and run.info["interferences"] == 0
