"""VNS, the Voronoi-cell network strategy (issue 14): contract, weights file, decisions."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import mrpatrol
from mrpatrol.errors import ConfigError
from mrpatrol.graph import generators
from mrpatrol.learn.vns_search import from_vector, to_vector
from mrpatrol.models.vns_weights import (
    VNSNetwork,
    default_vns_path,
    load_vns_weights,
    parse_vns_weights,
)
from mrpatrol.strategies.base import Message
from mrpatrol.strategies.intentions import INTENT
from mrpatrol.strategies.vns import VNS
from mrpatrol.testing import check_strategy


def test_vns_passes_the_strategy_contract() -> None:
    passed = check_strategy("vns")
    assert "determinism" in passed and "no_messages" in passed, f"checks run: {passed}"


def test_same_seed_gives_the_same_run_also_under_loss() -> None:
    g = generators.random_euclidean(30, 45, 2.0, 12.0, np.random.default_rng(3))
    for loss in (0.0, 0.5):
        a = mrpatrol.simulate(g, strategy="vns", n_agents=4, duration=900, seed=7, loss=loss)
        b = mrpatrol.simulate(g, strategy="vns", n_agents=4, duration=900, seed=7, loss=loss)
        for f in ("visit_time", "visit_agent", "visit_vertex", "visit_goal"):
            assert np.array_equal(getattr(a.trace, f), getattr(b.trace, f)), \
                f"loss {loss}: two runs with one seed differ in {f}"
        assert a.mean_idleness == b.mean_idleness


def test_the_packaged_weights_load_and_stay_small() -> None:
    path = default_vns_path()
    assert path.is_file(), f"{path} is not shipped"
    w = load_vns_weights(path)
    assert len(w.neurons) >= 1 and w.n_parameters <= 100, f"{w.n_parameters} parameters"
    assert w.margin >= 0
    doc = json.loads(path.read_text())
    assert "command" in doc["meta"], "the shipped file must say how it was made"


@pytest.mark.parametrize(("doc", "needle"), [
    ({"mns": {"neurons": []}}, "no 'vns' section"),
    ({"vns": {"neurons": [{"a": 1, "b": 2, "alpha": 0.1}]}}, "vns.neurons.0.g"),
    ({"vns": {"neurons": [{"a": float("nan"), "b": 0, "g": 0, "alpha": 0}]}}, "not finite"),
    ({"vns": {"neurons": [{"a": 1, "b": 0, "g": 0, "alpha": 0}], "margin": -1}}, "margin"),
    ([1, 2], "JSON object"),
])
def test_bad_weights_are_refused_in_one_line(doc, needle) -> None:
    with pytest.raises(ConfigError) as exc:
        parse_vns_weights(doc, source="w.json")
    msg = str(exc.value)
    assert needle in msg and "\n" not in msg, msg


def test_a_missing_or_broken_weights_file_is_a_config_error(tmp_path) -> None:
    with pytest.raises(ConfigError, match="not found"):
        mrpatrol.simulate("cycle:6:5", strategy="vns", n_agents=2, duration=30,
                          weights=str(tmp_path / "none.json"))
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(ConfigError, match="invalid JSON"):
        load_vns_weights(bad)


def test_vector_round_trip() -> None:
    w = from_vector(to_vector(load_vns_weights(default_vns_path())))  # rounded to 10 digits
    assert from_vector(to_vector(w)) == w, "decoding an encoded candidate changed it"
    with pytest.raises(ConfigError, match="4 numbers per neuron"):
        from_vector([1.0, 2.0, 3.0])


def test_network_matches_its_formula() -> None:
    w = parse_vns_weights({"vns": {"neurons": [{"a": 2, "b": -1, "g": 0.5, "alpha": 0.1},
                                               {"a": -1, "b": 0, "g": 1, "alpha": 3}]}})
    idle, dist, gap = np.array([1.0, 0.2]), np.array([0.5, 1.0]), np.array([1.0, 0.0])

    def act(z, a):
        return z if z > 0 else a * z
    want = [act(2 * i - d + 0.5 * q, 0.1) + act(-i + q, 3) for i, d, q in zip(idle, dist, gap, strict=True)]
    assert np.allclose(VNSNetwork(w).utilities(idle, dist, gap), want)


def _line() -> mrpatrol.PatrolGraph:
    """The path 0-1-...-9 with 1 m edges."""
    return mrpatrol.PatrolGraph.from_edges([(i, 0) for i in range(10)], [(i, i + 1) for i in range(9)])


def _robot(graph, n_agents: int = 2, agent: int = 0) -> VNS:
    r = VNS(agent, graph, n_agents, np.random.default_rng(0))
    r.on_start(0, 0.0)
    return r


def test_the_target_stays_in_the_robots_own_cell() -> None:
    # a 10-vertex path 0-1-...-9; robot 0 at vertex 4, its teammate heading to vertex 6:
    # vertex 9 is the idlest but the teammate's; the robot must head the other way
    g = _line()
    r = _robot(g)
    r.belief.last = [5.0, 5.0, 5.0, 5.0, 9.0, 9.0, 9.0, 0.0, 0.0, 0.0]
    r.belief.amin = -1
    r.inbox.append((Message(1, INTENT, (5, 6)), 9.5))
    goal, msgs = r.on_arrival(4, 10.0)
    assert goal == 3, f"went to {goal}: the idle end 7-9 is nearer the teammate's goal 6"
    assert msgs and msgs[0].data == (4, 3)


def test_lost_messages_are_bridged_along_a_shortest_path() -> None:
    g = _line()
    r = _robot(g)
    r.speed = 1.0
    r.on_message(Message(1, INTENT, (2, 3)), 10.0)  # teammate leaves 2 for 3 at t = 10
    r.on_message(Message(1, INTENT, (6, 7)), 20.0)  # next heard at 6: 3-4-5 were crossed
    last = r.belief.last
    assert last[3] == pytest.approx(11.0) and last[4] == pytest.approx(12.0), last
    assert last[5] == pytest.approx(13.0) and last[6] == 20.0, last
    assert last[8] == 0.0, "vertices beyond the teammate's reach stay unvisited"


def test_a_late_message_never_moves_visits_past_its_delivery() -> None:
    g = _line()
    r = _robot(g)
    r.speed = 1.0
    r.on_message(Message(1, INTENT, (0, 1)), 10.0)
    r.on_message(Message(1, INTENT, (8, 9)), 12.5)  # impossible at speed 1: bridge only to t
    assert all(v < 12.5 for v in r.belief.last[1:8]), r.belief.last
    assert r.belief.last[4] == 0.0 and math.isclose(r.belief.last[2], 12.0)


def test_the_shipped_weights_score_their_recorded_search_objective() -> None:
    """The packaged file is the best candidate of the recorded CMA-ES run: re-scoring it on
    that run's search set (random training graphs, ideal and lossy) gives the recorded
    objective exactly (the search is a function of its seeds; ~48 short runs)."""
    from mrpatrol.learn.mns_search import SearchSet
    from mrpatrol.learn.vns_search import objective

    meta = json.loads(default_vns_path().read_text())["meta"]
    ss = SearchSet(**meta["search_set"])
    got = objective(load_vns_weights(default_vns_path()), ss, tuple(meta["losses"]))
    assert got == meta["objective"], f"re-scored {got!r}, the file records {meta['objective']!r}"


def test_the_recorded_search_rederives_the_shipped_weights_bit_for_bit() -> None:
    """The packaged weights are exactly what their recorded command writes: the CMA-ES
    search of ``meta.command`` (start file, search set, losses, free indices, 10 × 10
    candidates, seed 0) run again gives the same numbers (about 10 s on the compiled
    engine)."""
    from pathlib import Path

    from mrpatrol.learn.mns_search import SearchSet
    from mrpatrol.learn.vns_search import search_vns, team_indices

    doc = json.loads(default_vns_path().read_text())
    meta = doc["meta"]
    cmd = meta["command"].split()
    opt = {cmd[i]: cmd[i + 1] for i in range(len(cmd) - 1) if cmd[i].startswith("--")}
    root = Path(__file__).resolve().parents[1]
    start = load_vns_weights(root / meta["start"])
    free = team_indices(start, int(opt["--frozen-neurons"]))
    assert free == meta["free_indices"], f"free indices {free}, recorded {meta['free_indices']}"
    res = search_vns(start, SearchSet(**meta["search_set"]), losses=tuple(meta["losses"]),
                     generations=int(opt["--generations"]), sigma=float(opt["--sigma"]),
                     popsize=int(opt["--popsize"]), seed=int(opt["--seed"]), free=free)
    assert res.score == meta["objective"], f"search best {res.score!r}, recorded {meta['objective']!r}"
    shipped = load_vns_weights(default_vns_path())
    assert res.weights == shipped, "the re-run search found other weights than the packaged ones"


def test_a_team_robot_that_knows_no_teammates_goal_uses_the_neighbour_rule() -> None:
    """A VNS robot of a team that heard teammates, but holds no goal of theirs now (their
    intentions expired), knows no teammate: its cell would be the whole graph and the team
    would chase one idlest vertex, so it ranks its neighbours as MNS does instead (in a team
    of 12 on DIAG_floor1 at loss 1 the whole-graph cell was 1.77× MNS's idleness)."""
    from mrpatrol.strategies.neural import NeuralStrategy

    g = generators.grid(6, 6, 5.0)
    rng = np.random.default_rng(0)
    r = VNS(0, g, 4, np.random.default_rng(1))
    r.on_start(14, 0.0)
    r._last_heard[1] = (0, 1, 0.0)  # heard once (so not radio silence), nothing held now
    r.n_heard = 1
    for v in range(g.n_vertices):  # a far, never visited corner against a fairly idle neighbour
        if v not in (13, 0):
            r.belief.visit(v, float(rng.uniform(92.0, 98.0)))
    r.belief.visit(13, 80.0)  # (vertex 0, the far corner, is never visited)
    t = 100.0
    r.belief.visit(14, t)
    imax = t - r.belief.oldest_visit()
    want = NeuralStrategy._local_step(r, 14, t, 1.0 / imax)
    cell = r._cell_step(14, t, 1.0 / imax)
    assert cell != want, f"the state should tell the two rules apart (both give {want})"
    got, msgs = r.on_arrival(14, t)
    assert got == want, f"heard nobody: neighbour rule gives {want}, VNS chose {got} (cell step: {cell})"
    assert msgs and msgs[0].data == (14, got), f"a team robot still announces its step: {msgs}"


def test_a_teammate_silent_for_longer_than_delta_is_presumed_gone() -> None:
    """A failed robot's last intention stays held until it expires (intent_ttl edges' time);
    while it aged, every survivor counted the team's positions as stale and ranked its
    neighbours (resilience, grid with 12 robots: mean-max 1.48× MNS). A teammate unheard for
    longer than δ of travel (its team proximity is 0 by then) is now left out of G and of
    the staleness test, so the survivors go back to their cells."""
    g = _line()  # δ = eccentricity of the start vertex 0 = 9 m; speed 1 m/s
    r = _robot(g, n_agents=3)
    r.speed = 1.0
    r.on_message(Message(2, INTENT, (8, 9)), 1.0)  # teammate 2: last heard at t = 1
    r.on_message(Message(1, INTENT, (5, 6)), 11.5)  # teammate 1: fresh
    r.read_inbox()
    assert r.intent[2] == 9 and r.intent[1] == 6, f"both intentions are held: {r.intent}"
    team = r._team_distance(12.0, g.n_vertices)  # teammate 2's slack: 1·11 − 1 = 10 m ≥ δ
    assert not r._stale, "a teammate silent for longer than δ of travel must not make the team stale"
    assert list(team) == [6, 5, 4, 3, 2, 1, 0, 1, 2, 3], f"G must be the distance to 6 alone: {team}"
    r._team_distance(9.5, g.n_vertices)  # 8.5 − 1 = 7.5 m < δ: still a teammate, and stale
    assert r._stale, "a teammate unheard for 7.5 m of travel (< δ) still counts, and is stale"


def test_a_team_whose_teammates_all_fell_silent_uses_the_neighbour_rule() -> None:
    g = _line()
    r = _robot(g, n_agents=2)
    r.speed = 1.0
    r.on_message(Message(1, INTENT, (8, 9)), 1.0)
    r.read_inbox()
    team = r._team_distance(12.0, g.n_vertices)
    assert r._stale, "every teammate presumed gone: stale (neighbour rule), not a lone robot's cell"
    assert np.isinf(team).all(), team


def test_missed_announcements_are_counted_from_the_time_between_messages() -> None:
    """A teammate announces one edge per edge it walks: between two of its messages heard
    25 s apart, on a grid of 5 m edges at 1 m/s, it walked 25 m, 5 m of them on the edge the
    first message announced, so 4 announcements were lost."""
    g = generators.grid(6, 6, 5.0)
    r = VNS(0, g, 3, np.random.default_rng(1))
    r.on_start(14, 0.0)
    r.inbox = [(Message(1, INTENT, (0, 1)), 0.0), (Message(1, INTENT, (3, 4)), 25.0),
               (Message(1, INTENT, (4, 5)), 30.0)]
    r.read_inbox()
    assert (r.n_heard, r.n_missed) == (3, 4), f"heard/missed {(r.n_heard, r.n_missed)}, expected (3, 4)"


@pytest.mark.parametrize(("heard", "missed", "poor"), [
    (16, 34, True),   # 32 % of 50 heard
    (17, 33, False),  # 34 %
    (10, 30, False),  # 25 %, but only 40 counted
    (0, 0, False),    # heard once (below), nothing counted yet
])
def test_poor_radio_is_under_a_third_of_at_least_fifty_announcements(heard: int, missed: int,
                                                                     poor: bool) -> None:
    from mrpatrol.strategies.vns import POOR_DELIVERY, POOR_MIN_ANNOUNCEMENTS

    assert (POOR_DELIVERY, POOR_MIN_ANNOUNCEMENTS) == (1 / 3, 50), "the cases below assume 1/3 of 50"
    r = VNS(0, generators.grid(4, 4, 5.0), 3, np.random.default_rng(1))
    r.on_start(0, 0.0)
    r._last_heard[1] = (0, 1, 0.0)
    r.n_heard, r.n_missed = heard, missed
    assert r.poor_radio(5000.0) is poor, f"{heard} heard, {missed} missed: poor radio should be {poor}"


def test_a_robot_that_never_heard_a_teammate_patrols_its_territory_after_delta() -> None:
    """Radio silence from the start: for δ of travel a team robot ranks its neighbours (its
    teammates' first messages may still come), then it aims at its own territory."""
    from mrpatrol.strategies.territories import territories

    g = generators.grid(6, 6, 5.0)
    r = VNS(1, g, 4, np.random.default_rng(1))
    r.on_start(0, 0.0)
    delta = 1.0 / r.inv_delta  # δ in metres at speed 1
    assert not r.poor_radio(0.99 * delta), "silence shorter than δ of travel is not yet a poor radio"
    assert r.poor_radio(delta), "silence for δ of travel from the start should be a poor radio"
    own = set(np.flatnonzero(territories(g, 4) == 1).tolist())
    assert 0 not in own, f"the test wants robot 1 to start outside its territory {sorted(own)}"
    t, c = delta, 0
    for _ in range(12):  # it walks into its territory and stays there
        r.belief.visit(c, t)
        c, msgs = r.on_arrival(c, t)
        assert msgs and msgs[0].kind == INTENT, "a robot under a poor radio still announces its steps"
        t += 5.0
    assert c in own, f"after 12 steps robot 1 is at {c}, outside its territory {sorted(own)}"


def test_a_silent_team_keeps_to_its_territories() -> None:
    """At loss 1 on a 6 × 6 grid, after the first δ of travel (plus the walk there) each of
    four robots makes at least 80 % of its visits inside its own territory; with the
    neighbour rule alone they would be spread over the map (about a quarter each)."""
    from mrpatrol.strategies.territories import territories

    g = generators.grid(6, 6, 5.0)
    res = mrpatrol.simulate(g, strategy="vns", n_agents=4, duration=3600.0, seed=3, loss=1.0)
    tr = res.trace
    owner = territories(g, 4)
    late = tr.visit_time > 600.0
    for a in range(4):
        mine = late & (tr.visit_agent == a)
        inside = float(np.mean(owner[tr.visit_vertex[mine]] == a))
        assert inside >= 0.8, f"robot {a}: {inside:.0%} of its visits after 600 s are in its territory"
    assert tr.messages_delivered.sum() == 0, "loss 1 should deliver nothing"


@pytest.mark.parametrize("why", ["silent", "elsewhere"])
def test_a_part_nobody_holds_under_a_poor_radio_goes_to_the_nearest_held_part(why: str) -> None:
    """Under a poor radio (a quarter of 200 announcements heard) a teammate holds its part
    while its last heard message is at most six mean intervals between heard messages old
    and announced an edge touching the part. Robot 3's part is not held — it fell silent,
    or it is heard but outside its part (its own radio estimate keeps it in its cell) — so
    it goes to the part with the nearest held centre, and only to that one."""
    from mrpatrol.strategies.territories import territories, territory_gaps

    g = generators.grid(8, 8, 5.0)
    owner, gaps = territories(g, 4), territory_gaps(g, 4)
    gone = 3
    heir = int(np.argmin(np.where(np.arange(4) != gone, gaps[gone], np.inf)))
    t = 5000.0
    window = 6.0 * g.mean_edge_length * 200 / 50  # SILENT_INTERVALS · mean edge · total / heard
    inside = [int(np.flatnonzero(owner == p)[0]) for p in range(4)]
    outside = int(np.flatnonzero(owner == heir)[0])
    picks = {}
    for me in range(3):
        r = VNS(me, g, 4, np.random.default_rng(1))
        r.on_start(inside[me], 0.0)
        for s in range(4):
            if s == me:
                continue
            if s != gone:
                r._last_heard[s] = (inside[s], inside[s], t - 10.0)
            elif why == "silent":
                r._last_heard[s] = (inside[s], inside[s], t - window - 1.0)
            else:
                r._last_heard[s] = (outside, outside, t - 10.0)
        r.n_heard, r.n_missed = 50, 150
        assert r.poor_radio(t), "a quarter of 200 announcements heard should be a poor radio"
        seen: list[np.ndarray] = []
        r._aim = _recording(r._aim, seen)
        start = int(np.flatnonzero(owner == me)[0])
        r.on_arrival(start, t)
        picks[me] = set(np.flatnonzero(seen[0]).tolist()) | {start}  # (its own vertex: no candidate)
    for me in range(3):
        want = set(np.flatnonzero((owner == me) | ((owner == gone) & (me == heir))).tolist())
        assert picks[me] == want, (f"robot {me} (heir {heir}) aims over {sorted(picks[me])}, "
                                   f"expected {sorted(want)}")


def _recording(aim, seen: list):
    """``VNS._aim`` that also records its candidate mask."""
    def wrapped(c, row, idle, mine, team):
        seen.append(mine.copy())
        return aim(c, row, idle, mine, team)
    return wrapped


def test_territories_false_is_vns_before_the_territory_rule() -> None:
    """``territories=False`` keeps the neighbour rule under a poor radio: the trace is the
    golden digest VNS gave before the rule existed (tests/test_engine_golden.py's
    pm_range_noise case, whose comm range makes the radio poor)."""
    from mrpatrol.testing import trace_digest
    from tests.test_engine_golden import SETTINGS, _graph

    r = mrpatrol.simulate(_graph("irregular"), strategy="vns", n_agents=3, seed=3, engine="python",
                          duration=1800.0, territories=False, **SETTINGS["pm_range_noise"])
    want = "4bc7b43238b332411e64e02871f4b407d6d410080a37d40ee955de604c909479"
    assert trace_digest(r.trace) == want, "territories=False should give VNS's trace before the rule"


def test_a_teammate_heard_in_a_part_nobody_was_heard_from_still_holds_its_own() -> None:
    """A territory robot that inherited a silent teammate's part is heard there, outside its
    own part: that must not make its own part look abandoned (a cascade would follow),
    while being heard in a part whose robot is heard is."""
    from mrpatrol.strategies.territories import territories

    g = generators.grid(8, 8, 5.0)
    owner = territories(g, 4)
    inside = [int(np.flatnonzero(owner == p)[0]) for p in range(4)]
    r = VNS(0, g, 4, np.random.default_rng(1))
    r.on_start(inside[0], 0.0)
    t, window = 5000.0, 100.0
    recent = np.array([True, True, False, True])  # robot 2 unheard for longer than the window
    r._last_heard[3] = (inside[2], inside[2], t - 10.0)
    assert r._holds(3, 3, owner, recent, t, window), "heard in a silent robot's part: still holds its own"
    r._last_heard[3] = (inside[1], inside[1], t - 10.0)
    assert not r._holds(3, 3, owner, recent, t, window), "heard in a held part: its own part is not held"
    r._last_heard[3] = (inside[3], inside[3], t - window - 1.0)
    assert not r._holds(3, 3, owner, recent, t, window), "unheard for longer than the window: not held"
