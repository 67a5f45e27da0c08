"""The adversary on runs with world events: features of the world as it is at each second
(failed robots stop visiting and stop counting, joiners count from their join, closed edges
cut distances, slowed edges lengthen them), and ``mrpatrol attack`` end to end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.sparse import csgraph, csr_matrix
from typer.testing import CliRunner

import mrpatrol
from mrpatrol.adversary.features import vertex_features
from mrpatrol.adversary.location import locate_agents
from mrpatrol.cli import app
from mrpatrol.generators import grid
from mrpatrol.sim.events import EdgeTimeline, parse_events

D_MIN = 0.5


@pytest.fixture(scope="module")
def world_trace():
    """3 robots on a 3 × 3 grid (5 m): robot 1 fails at 100 s, robot 3 joins at 150 s on 8,
    edges 0-1 and 0-3 close at 200 s (vertex 0 is cut off) and reopen at 400 s, 4-5 runs at
    a third of the speed from 50 s."""
    events = ["100:fail:1", "150:join:8", "200:close:0-1", "200:close:0-3", "400:open:0-1",
              "400:open:0-3", "50:slow:4-5:3"]
    from mrpatrol.sim.events import parse_event_arg

    res = mrpatrol.simulate(grid(3, 3, 5.0), "cr", n_agents=3, duration=600, seed=2,
                            starts=[0, 4, 8], events=[parse_event_arg(e) for e in events])
    return res.trace


def brute_distances(trace, t: float, edges_tl: EdgeTimeline, agent: int) -> np.ndarray:
    """Shortest path distance at sample t from the agent's point to every vertex, by Dijkstra
    on the map of that instant with the agent's point added as a node."""
    g = trace.graph
    n = g.n_vertices
    rows, cols, vals = [], [], []
    for (u, v), length in zip(g.edges.tolist(), g.edge_lengths.tolist(), strict=True):
        if edges_tl.is_closed((u, v), t):
            continue
        w = length * edges_tl.factor_at((u, v), t)
        rows += [u, v]
        cols += [v, u]
        vals += [w, w]
    sel = np.flatnonzero((trace.leg_agent == agent) & (trace.leg_start <= t) & (t < trace.leg_end))
    if len(sel):
        k = sel[-1]
        a, b = int(trace.leg_from[k]), int(trace.leg_to[k])
        f = (t - trace.leg_start[k]) / (trace.leg_end[k] - trace.leg_start[k])
        length = g.adjacency_lengths[a].get(b, 0.0) * edges_tl.factor_at((a, b), t)
        rows += [n, a, n, b]
        cols += [a, n, b, n]
        vals += [max(f * length, 1e-12), max(f * length, 1e-12), max((1 - f) * length, 1e-12),
                 max((1 - f) * length, 1e-12)]
        src = n
    else:  # on a vertex: where its last leg ended (or its start)
        done = np.flatnonzero((trace.leg_agent == agent) & (trace.leg_end <= t))
        src = int(trace.leg_to[done[-1]]) if len(done) else int(trace.starts[agent])
    m = csr_matrix((vals, (rows, cols)), shape=(n + 1, n + 1))
    return csgraph.dijkstra(m, directed=True, indices=src)[:n]


def test_distance_metric_counts_present_robots_on_the_map_of_the_moment(world_trace) -> None:
    tr = world_trace
    feats = vertex_features(tr, warmup="none", d_min=D_MIN)
    team = tr.team_timeline()
    edges_tl = EdgeTimeline.from_events(parse_events(tr.events))
    loc = locate_agents(tr)
    assert loc.present[[99, 100, 149, 150]].tolist() == [[True, True, True, False],
                                                         [True, False, True, False],
                                                         [True, False, True, False],
                                                         [True, False, True, True]]
    for t in (20, 60, 99, 120, 160, 250, 300, 450, 599):
        want = np.zeros(tr.n_vertices)
        for a in team.alive_ids(float(t)):
            d = brute_distances(tr, float(t), edges_tl, a)
            with np.errstate(divide="ignore"):
                want += np.where(np.isfinite(d), 1.0 / np.maximum(d, D_MIN), 0.0)
        np.testing.assert_allclose(feats.distance[t], want, rtol=1e-5, atol=1e-6,
                                   err_msg=f"DM at t = {t}")
    # while 0 is cut off nobody can reach it: no distance, no closing speed, nearest = inf;
    # unless a robot stands on it (then it is stuck there and 0 is its own vertex)
    cut = np.arange(201, 400)
    on_zero = (loc.u[cut] == 0) & (loc.length[cut] == 0) & loc.present[cut]
    lonely = cut[~on_zero.any(axis=1)]
    assert len(lonely) > 0
    assert (feats.distance[lonely, 0] == 0).all() and (feats.velocity[lonely, 0] == 0).all()
    assert np.isinf(feats.nearest[lonely, 0]).all()
    assert np.isfinite(feats.velocity).all() and np.isfinite(feats.distance).all()


def test_idleness_and_vulnerability_follow_the_visits(world_trace) -> None:
    tr = world_trace
    feats = vertex_features(tr, warmup="none")
    assert not ((tr.visit_agent == 1) & (tr.visit_time > 100)).any(), "robot 1 visits after failing"
    # vertex 0 keeps accumulating idleness while it is cut off (unless a robot is stuck on it)
    v0 = tr.visit_time[(tr.visit_vertex == 0) & (tr.visit_time > 200) & (tr.visit_time < 400)]
    if len(v0) == 0:
        np.testing.assert_allclose(np.diff(feats.idleness[201:400, 0]), 1.0)
    # U is the time to the next visit, wherever it comes from
    for t in (50, 150, 300):
        nxt = tr.visit_time[(tr.visit_vertex == 8) & (tr.visit_time >= t)].min()
        assert feats.vulnerability[t, 8] == pytest.approx(nxt - t)


def test_static_run_features_are_unchanged_by_the_open_world_path() -> None:
    """Events that never change anything do not change the features (the same motion)."""
    g = grid(3, 3, 5.0)
    static = mrpatrol.simulate(g, "cr", n_agents=2, duration=300, seed=1, starts=[0, 8]).trace
    noop = mrpatrol.simulate(g, "cr", n_agents=2, duration=300, seed=1, starts=[0, 8],
                             events=[{"kind": "slow", "at": 299, "edge": [0, 1], "factor": 1.0}]).trace
    a, b = vertex_features(static, warmup="none"), vertex_features(noop, warmup="none")
    for name in ("idleness", "distance", "velocity", "vulnerability", "nearest"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("adversary", ["ia", "random", "farthest", "waiting"])
def test_attack_cli_on_a_run_with_fail_join_and_close(tmp_path: Path, adversary: str) -> None:
    run = tmp_path / "run"
    cli = CliRunner()
    res = cli.invoke(app, ["run", "--map", "grid:4x4:5", "-s", "cr", "-k", "3", "-d", "3000",
                           "--starts", "0,5,15", "--event", "800:fail:1", "--event", "1200:join:10",
                           "--event", "1500:close:0-1", "--event", "2400:open:0-1", "--out",
                           str(run), "--json"])
    assert res.exit_code == 0, res.output
    res = cli.invoke(app, ["attack", str(run), "-a", adversary, "--durations", "25,50",
                           "--window", "300", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    rows = out["rows"]
    assert [r["D"] for r in rows] == [25.0, 50.0]
    assert all(0.0 <= r["p_s"] <= 1.0 for r in rows), rows
    assert all(r["n_agents"] == 3 and r["n_events"] == 4 for r in rows)


def test_runs_with_other_events_are_other_scenarios(tmp_path: Path) -> None:
    """In a sweep, runs with and without events never train each other's adversary."""
    import pandas as pd

    from mrpatrol.adversary.evaluate import attack, discover

    root = tmp_path / "sw"
    (root / "results").mkdir(parents=True)
    for events in ([], [{"kind": "fail", "at": 600.0, "robot": 0, "announce": False}]):
        for run in range(2):
            sc = mrpatrol.Scenario.build(map="grid:4x4:5", strategy="cr", n_agents=2, duration=1800,
                                         seed=run, events=events)
            sid = sc.scenario_id()
            mrpatrol.run_scenario(sc).trace.save(root / "traces" / sid)
            row = {"scenario_id": sid, "map": "grid:4x4:5", "map_name": "grid4", "strategy": "cr",
                   "params": "{}", "n_agents": 2, "run": run, "seed": run, "starts": "random",
                   "loss": 0.0, "duration": 1800.0, "speed": 1.0, "events": json.dumps(events),
                   "graph_knowledge": "global", "n_events": len(events), "error": None}
            pd.DataFrame([row]).to_parquet(root / "results" / f"{sid}.parquet")
    runs, _ = discover(root)
    assert len({r.group for r in runs}) == 2, "runs with and without events were pooled"
    table = attack(root, "random", durations=(25,), window=300)
    assert sorted(table["n_events"].tolist()) == [0, 0, 1, 1]
    assert set(table["split"]) == {"runs"} and set(table["n_train_runs"]) == {1}
