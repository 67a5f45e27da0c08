"""Radio models (``comm=``) with robots that join: the joiners get links like the initial team.

``Channel.grow`` (called by ``CommBus.rebuild`` when the team changes) gives a joined robot
zero counts and, for Gilbert–Elliott, unused links whose first state is drawn from the
stationary distribution when first crossed — what the initial team's links get — with no
draw at the join. So a channel grown for a joiner decides every later copy exactly as a
channel built for the whole team from the start would.
"""

from __future__ import annotations

import json
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import mrpatrol
import tests.probes  # noqa: F401  (registers the 'probe' strategy)
from mrpatrol import generators
from mrpatrol.cli import app
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.sim.channels import GilbertElliott, make_channel
from tests.conftest import map_path
from tests.probes import Probe
from tests.test_channels import synthetic_map
from tests.test_compiled_engine import assert_same_trace

JOIN = [{"kind": "join", "at": 5.0, "vertex": 1}]
GE_PARAMS = {"p_gb": 0.3, "p_bg": 0.4, "loss_good": 0.1, "loss_bad": 0.9}


def _channel(name: str, n: int, seed: int):
    params = GE_PARAMS if name == "gilbert_elliott" else {"exponent": 6.0}
    return make_channel(name, n, random.Random(seed), params=params)


@settings(max_examples=80, deadline=None)
@given(name=st.sampled_from(["gilbert_elliott", "path_loss"]), seed=st.integers(0, 2**32 - 1),
       before=st.lists(st.tuples(st.integers(0, 1), st.integers(0, 1)), max_size=30),
       after=st.lists(st.tuples(st.integers(0, 3), st.integers(0, 3)), min_size=1, max_size=60))
def test_a_grown_channel_decides_like_one_built_for_the_whole_team(
        name: str, seed: int, before: list[tuple[int, int]], after: list[tuple[int, int]]) -> None:
    """Copies among the first two robots, two robots join, copies among all four: the
    decisions, counts and link states equal those of a channel built for four robots."""
    full, grown = _channel(name, 4, seed), _channel(name, 2, seed)
    xy = {0: (0.0, 0.0), 1: (5.0, 0.0), 2: (0.0, 7.0), 3: (9.0, 9.0)}

    def decide(ch: Any, calls: list[tuple[int, int]]) -> list[bool]:
        return [ch.deliver(s, r, 1.0, xy[s], xy[r]) for s, r in calls if s != r]

    assert decide(full, before) == decide(grown, before), "decisions before the join differ"
    grown.grow(4)
    assert decide(full, after) == decide(grown, after), "a joiner's links decide differently"
    assert full.stats() == grown.stats(), f"counts differ: {full.stats()} vs {grown.stats()}"
    assert np.array_equal(full.sent, grown.sent) and np.array_equal(full.delivered, grown.delivered)
    if name == "gilbert_elliott":
        assert np.array_equal(full.state, grown.state), "link states differ after the same copies"


def test_grow_draws_nothing_keeps_the_old_links_and_never_shrinks() -> None:
    rng = random.Random(3)
    ch = GilbertElliott(2, rng)
    for _ in range(20):
        ch.deliver(0, 1, 0.0, (0, 0), (0, 0))
    old, draws = ch.state.copy(), rng.getstate()
    ch.grow(3)
    assert rng.getstate() == draws, "grow must not draw from the model's stream"
    assert ch.state.shape == (3, 3) and np.array_equal(ch.state[:2, :2], old), "old links must be kept"
    assert (ch.state[2, :] == -1).all() and (ch.state[:, 2] == -1).all(), "a joiner's links start unused"
    assert ch.sent.tolist()[2] == 0 and ch.delivered.tolist()[2] == 0
    ch.grow(2)
    assert ch.n == 3 and ch.state.shape == (3, 3), "grow to a smaller team must change nothing"


def _floorplan_graph(tmp_path: Path) -> PatrolGraph:
    """Three vertices on the synthetic floor plan (a wall at x = 5 with a door above y = 3)."""
    yaml = synthetic_map(tmp_path)
    return PatrolGraph.from_edges([[1.0, 1.0], [4.0, 1.0], [1.0, 4.0], [9.0, 4.0]],
                                  [(0, 1), (0, 2), (2, 3)], meta={"path": str(yaml.with_suffix(".graph"))})


@pytest.mark.parametrize("comm", ["gilbert_elliott", "path_loss", "line_of_sight"])
def test_joined_robots_send_and_receive_with_each_radio_model(comm: str, tmp_path: Path) -> None:
    g = _floorplan_graph(tmp_path) if comm == "line_of_sight" else generators.grid(3, 3, 5.0)
    params = {"gilbert_elliott": GE_PARAMS, "path_loss": {"exponent": 6.0}, "line_of_sight": None}[comm]
    events = [*JOIN, {"kind": "join", "at": 30.0, "vertex": 2}]
    Probe.log.clear()
    res = mrpatrol.simulate(g, strategy="probe", n_agents=2, duration=300.0, seed=1, comm=comm,
                            comm_params=params, events=events, engine="python")
    tr = res.trace
    assert tr.n_agents == 4, f"{comm}: expected 2 + 2 robots, got {tr.n_agents}"
    heard = {(e[1], e[2]) for e in Probe.log if e[0] == "msg"}  # (receiver, sender)
    for j in (2, 3):
        assert tr.messages_sent[j] > 0, f"{comm}: joined robot {j} sent nothing"
        assert any(r == j for r, _ in heard), f"{comm}: joined robot {j} received nothing"
        assert any(s == j for _, s in heard), f"{comm}: nobody received joined robot {j}'s messages"
    stats = tr.realism["comm"]
    assert stats["model"] == comm and stats["sent"] == stats["delivered"] + sum(stats["lost"].values())
    assert stats["sent"] == int(tr.messages_delivered.sum() + tr.messages_lost.sum()), \
        f"{comm}: every copy the bus decided should pass the radio model: {stats}"


@pytest.mark.parametrize("comm", ["gilbert_elliott", "path_loss", "line_of_sight"])
def test_radio_runs_with_joins_replay_from_the_seed(comm: str, tmp_path: Path) -> None:
    g = _floorplan_graph(tmp_path) if comm == "line_of_sight" else generators.grid(4, 4, 4.0)
    kw = dict(strategy="sebs", n_agents=3, duration=400.0, comm=comm, events=JOIN, engine="python")
    a, b = (mrpatrol.simulate(g, seed=5, **kw) for _ in range(2))
    assert_same_trace(a.trace, b.trace, f"{comm} with a join, run twice")
    assert a.trace.realism == b.trace.realism, f"{comm}: radio counts of two equal runs differ"
    if comm == "gilbert_elliott":
        c = mrpatrol.simulate(g, seed=6, **kw)
        assert c.trace.realism != a.trace.realism, "another seed should draw other losses"


def test_line_of_sight_with_a_join_on_a_paper_map() -> None:
    g = mrpatrol.load_graph(map_path("DIAG_floor1"))
    res = mrpatrol.simulate(g, strategy="sebs", n_agents=3, duration=600.0, seed=2, comm="line_of_sight",
                            events=[{"kind": "join", "at": 100.0, "vertex": 7}], engine="python")
    lost = res.trace.realism["comm"]["lost"].get("no_line_of_sight", 0)
    assert res.trace.messages_sent[3] > 0 and lost > 0, f"expected walls to block: {res.trace.realism}"


@pytest.mark.parametrize("comm", ["gilbert_elliott", "path_loss"])
def test_cli_runs_a_radio_model_with_a_join(comm: str) -> None:
    res = CliRunner().invoke(app, ["run", "--map", "grid:3x3:5", "--strategy", "sebs", "--agents", "2",
                                   "--duration", "100", "--comm", comm, "--event", "5:join:1", "--json"])
    assert res.exit_code == 0, f"{comm} with a join: {res.output}"
    rec = json.loads(res.output)
    assert rec["comm_sent"] > 0 and rec["scenario"]["events"][0]["kind"] == "join", rec
