"""The compiled fast path with open-world events and radio models equals the Python engine.

Extends the differential test of tests/test_compiled_engine.py: hypothesis-generated
scenarios (its maps, teams, seeds, loss, range, delay, strategies and parameters) with
robots joining, robots failing with and without a sign-off, attrition, map events (close,
open, slow) under global, local and shared knowledge for MNS, SUNS, CR, SEBS and the random walk,
and the realism radio models ``gilbert_elliott``, ``path_loss`` and (on the paper maps, whose
floor plans it reads) ``line_of_sight``; every Trace array, the open-world fields and the radio
model's counts must be those of the Python engine.
"""

from __future__ import annotations

import math
import random
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import mrpatrol
from mrpatrol import generators
from mrpatrol.errors import ConfigError
from mrpatrol.sim.compiled import unsupported_reason
from mrpatrol.sim.compiled.support import MAP_EVENT_STRATEGIES
from mrpatrol.sim.events import prepare_events
from mrpatrol.strategies.registry import get_strategy
from tests.conftest import WEIGHTS, map_path, need
from tests.test_compiled_engine import COMPILED, _graph, assert_same_trace, run_both, scenarios

pytest.importorskip("numba")

TIMES = st.sampled_from([0.0, 0.5, 20.0, 37.0, 100.25, 119.0])
GE_PARAMS = st.sampled_from([None, {"p_gb": 0.3, "p_bg": 0.7}, {"p_gb": 0.05, "p_bg": 0.2, "loss_good": 0.1,
                                                                  "loss_bad": 0.8}])
# exponents 6 and 8 put the median range at 9 m and 6 m: losses on the test maps
PL_PARAMS = st.sampled_from([None, {"exponent": 6.0}, {"exponent": 8.0},
                             {"exponent": 8.0, "shadowing_sigma_db": 0.0}, {"exponent": 6.0, "d0": 2.0}])
LOS_PARAMS = st.sampled_from([None, {"sample_cells": 0.0}, {"sample_cells": 1.5}, {"block_unknown": True},
                              {"sample_cells": 9.0, "cache_size": 0}])
RADIO_PARAMS = {"gilbert_elliott": GE_PARAMS, "path_loss": PL_PARAMS, "line_of_sight": LOS_PARAMS}


def team_events(draw: Any) -> tuple[list[dict[str, Any]], list[tuple[float, int]]]:
    """Drawn joins (up to 3), fails with or without a sign-off (up to 3), or else maybe an
    attrition of half the team: the events and the joins."""
    joins = draw(st.lists(st.tuples(TIMES, st.integers(0, 40)), max_size=3))
    fails = draw(st.lists(st.tuples(st.integers(0, 8), TIMES, st.booleans()), max_size=3,
                          unique_by=lambda x: x[0]))
    events = [{"kind": "join", "at": at, "vertex": v} for at, v in joins]
    events += [{"kind": "fail", "at": at, "robot": r, "announce": ann} for r, at, ann in fails]
    if not fails and draw(st.booleans()):
        events.append({"kind": "attrition", "fraction": 0.5, "between": [10.0, 110.0],
                       "announce": draw(st.booleans())})
    return events, joins


@st.composite
def open_world(draw: Any, maps: tuple[str, ...], strategies: tuple[str, ...] = COMPILED,
               min_map_events: int = 0, knowledge: Any = None,
               radios: tuple[str, ...] = ("gilbert_elliott", "path_loss", "path_loss")) -> dict[str, Any]:
    """A scenario of tests/test_compiled_engine.py with joins, sign-offs, map events (at least
    ``min_map_events`` closures; ``graph_knowledge`` drawn, or ``knowledge``: a value or a
    strategy to draw it from) and a radio model (one of ``radios``; ``line_of_sight`` needs
    maps with a floor plan)."""
    kw = draw(scenarios(maps, strategies))
    events, joins = team_events(draw)
    if kw["strategy"] in MAP_EVENT_STRATEGIES:  # map events (global knowledge)
        for i, at, reopen in draw(st.lists(st.tuples(st.integers(0, 99), TIMES, st.sampled_from(
                [None, 0.5, 30.0])), min_size=min_map_events, max_size=3, unique_by=lambda x: x[0])):
            events.append({"kind": "close", "at": at, "edge": i})
            if reopen is not None:
                events.append({"kind": "open", "at": at + reopen, "edge": i})
        for i, at, f in draw(st.lists(st.tuples(st.integers(0, 99), TIMES, st.sampled_from([3.0, 0.5, 1.0])),
                                      max_size=2)):
            events.append({"kind": "slow", "at": at, "edge": i, "factor": f})
    kw["events"] = events
    kw["joins"] = bool(joins)
    if any("edge" in e for e in events):
        if knowledge is None:
            knowledge = st.sampled_from(["global", "local", "shared"])
        kw["graph_knowledge"] = draw(knowledge) if isinstance(knowledge, st.SearchStrategy) else knowledge
    if not any("edge" in e for e in events):  # radio models (joiners too; not with map events)
        comm = draw(st.sampled_from(["ideal", *radios]))
        if comm != "ideal":
            kw["comm"] = comm
            params = draw(RADIO_PARAMS[comm])
            if params:
                kw["comm_params"] = params
    return kw


def _check(kw: dict[str, Any]) -> None:
    kw = dict(kw)
    kw.pop("joins")
    graph = _graph(kw.pop("map"), kw.pop("map_seed"))
    kw["n_agents"] = min(kw["n_agents"], graph.n_vertices)
    edges = graph.edges.tolist()
    for e in kw["events"]:
        if e["kind"] == "join":
            e["vertex"] %= graph.n_vertices
        if "edge" in e:
            e["edge"] = edges[e["edge"] % len(edges)]
    try:  # a fail of a robot that does not exist (yet) then is not a scenario
        prepare_events(kw["events"], graph, kw["n_agents"], kw["duration"], kw["seed"])
    except ConfigError:
        assume(False)
    what = f"{kw['strategy']} on {graph.name or 'graph'}: {kw}"
    sc = mrpatrol.Scenario(map="x", **{k: v for k, v in kw.items() if k in mrpatrol.Scenario.model_fields},
                           params={k: v for k, v in kw.items() if k not in mrpatrol.Scenario.model_fields})
    why = unsupported_reason(sc, graph, get_strategy(kw["strategy"]))
    # ties: the engine's own solve order decides those; local knowledge combines at most
    # MAX_LOCAL_STATES map states
    skip = ("ties", "too many map states")
    assume(why is None or not any(w in why for w in skip))
    py, co = run_both(graph, **kw)
    assert_same_trace(py.trace, co.trace, what)
    assert py.trace.realism == co.trace.realism, \
        f"{what}: radio counts differ: python {py.trace.realism}, compiled {co.trace.realism}"


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.filter_too_much])
@given(open_world(("grid", "cycle", "random", "detour", "irregular")))
def test_open_world_and_radio_equal_python_on_generated_maps(kw: dict[str, Any]) -> None:
    need(WEIGHTS)
    _check(kw)


@settings(max_examples=14, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.filter_too_much])
@given(open_world(("DIAG_floor1", "example", "cumberland"),
                  radios=("gilbert_elliott", "path_loss", "line_of_sight", "line_of_sight")))
def test_open_world_and_radio_equal_python_on_the_paper_maps(kw: dict[str, Any]) -> None:
    need(WEIGHTS)
    _check(kw)


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.filter_too_much])
@given(open_world(("grid", "cycle", "random", "detour", "irregular"), ("mns", "suns"), min_map_events=1))
def test_mns_and_suns_on_a_changing_map_equal_python(kw: dict[str, Any]) -> None:
    """MNS and SUNS with closures, reopenings and slow-downs (global knowledge), with the
    drawn loss, range, delay, fails, sign-offs and joins: the views' neighbour and two-hop
    distances, edge features, δ, intention expiry and the masked long-range step."""
    need(WEIGHTS)
    _check(kw)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.filter_too_much])
@given(open_world(("DIAG_floor1", "example", "cumberland"), ("mns", "suns"), min_map_events=1))
def test_mns_and_suns_on_a_changing_paper_map_equal_python(kw: dict[str, Any]) -> None:
    need(WEIGHTS)
    _check(kw)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.filter_too_much])
@given(open_world(("grid", "cycle", "random", "detour", "irregular"), MAP_EVENT_STRATEGIES, min_map_events=1,
                  knowledge="local"))
def test_local_knowledge_equals_python(kw: dict[str, Any]) -> None:
    """``graph_knowledge="local"``: each robot's own map state (learnt at departures), its
    routes, decisions, SEBS's rule, the neural tables and expiry on it."""
    need(WEIGHTS)
    _check(kw)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.filter_too_much])
@given(open_world(("grid", "cycle", "random", "detour", "irregular"), MAP_EVENT_STRATEGIES, min_map_events=1,
                  knowledge="shared"))
def test_shared_knowledge_equals_python(kw: dict[str, Any]) -> None:
    """``graph_knowledge="shared"``: as local, and a robot that sees a change tells the
    others in a ``map`` message through the comm model (loss, range, delay, counted); a
    receiver adopts what is newer than what it knows."""
    need(WEIGHTS)
    _check(kw)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.filter_too_much])
@given(open_world(("DIAG_floor1", "example", "cumberland"), MAP_EVENT_STRATEGIES, min_map_events=1,
                  knowledge=st.sampled_from(["local", "shared"])))
def test_local_and_shared_knowledge_on_the_paper_maps_equal_python(kw: dict[str, Any]) -> None:
    need(WEIGHTS)
    _check(kw)


@pytest.mark.parametrize("strategy", ["mns", "suns"])
def test_neural_robots_on_a_map_that_cuts_a_vertex_off(strategy: str) -> None:
    """A vertex cut off (both its edges closed) and reopened, a slowed edge, a robot that
    joins on the cut map: the lone robot's long-range step masks the unreachable vertex,
    δ of the joiner and of ``distance_norm="current"`` leaves it out, expiry reads the
    announced edges on the view (closed: the view's distance)."""
    g = generators.cycle(6, 4.0)
    events = [{"kind": "close", "at": 2.0, "edge": [0, 1]}, {"kind": "close", "at": 2.0, "edge": [0, 5]},
              {"kind": "slow", "at": 3.0, "edge": [2, 3], "factor": 4.0},
              {"kind": "open", "at": 60.0, "edge": [0, 1]}]
    joined = [*events, {"kind": "join", "at": 30.0, "vertex": 4}]
    w = str(need(WEIGHTS))
    for extra in ({"n_agents": 1, "starts": [2]},
                  {"n_agents": 1, "starts": [2], "events": joined, "distance_norm": "current"},
                  {"n_agents": 3, "starts": [0, 1, 3], "intent_ttl": 0.3, "delay": 0.5},
                  {"n_agents": 3, "long_range": "no_intentions", "loss": 0.5, "events": joined}):
        kw = dict(strategy=strategy, duration=200.0, seed=4, weights=w, **{"events": events, **extra})
        py, co = run_both(g, **kw)
        tr = py.trace
        cut = (tr.visit_time > 3.0) & (tr.visit_time < 60.0) & (tr.visit_agent != 0)
        assert len(set(tr.visit_vertex[cut].tolist())) >= 2 or extra["n_agents"] == 1, \
            f"{strategy} {extra}: the robots away from vertex 0 should keep patrolling"
        assert_same_trace(py.trace, co.trace, f"{strategy} {extra} on a cycle with a vertex cut off")


@pytest.mark.parametrize("strategy", ["cr", "sebs", "mns", "suns"])
def test_robots_learn_a_change_where_they_see_it(strategy: str) -> None:
    """``graph_knowledge="local"``: each robot routes and decides on its own map until it
    departs from an endpoint of a changed edge (a run that differs from the global one);
    ``"shared"``: it also tells the others (more messages)."""
    g = generators.grid(4, 4, 3.0)
    events = [{"kind": "close", "at": 10.0, "edge": [5, 6]}, {"kind": "slow", "at": 20.0, "edge": [9, 10],
                                                              "factor": 5.0},
              {"kind": "close", "at": 30.0, "edge": [1, 2]}, {"kind": "open", "at": 150.0, "edge": [5, 6]},
              {"kind": "join", "at": 40.0, "vertex": 15}]
    extra = {"weights": str(need(WEIGHTS))} if strategy in ("mns", "suns") else {}
    for more in ({}, {"intent_ttl": 2.0, "delay": 0.5, "loss": 0.3}, {"n_agents": 1}):
        if strategy == "cr" and "intent_ttl" in more:
            more = {"delay": 0.5, "loss": 0.3}
        kw = {"strategy": strategy, "duration": 400.0, "seed": 5, "events": events, "n_agents": 3, **extra,
              **more}
        for knowledge in ("local", "shared"):
            py, co = run_both(g, graph_knowledge=knowledge, **kw)
            assert_same_trace(py.trace, co.trace, f"{strategy} {more} with {knowledge} knowledge")
        local = mrpatrol.simulate(g, engine="python", graph_knowledge="local", **kw)
        if strategy == "cr":  # CR sends nothing: the shared run's messages are map messages
            assert local.trace.messages_sent.sum() == 0 < py.trace.messages_sent.sum(), \
                f"{more}: CR robots that share what they see should send map messages"
        glob = mrpatrol.simulate(g, engine="compiled", graph_knowledge="global", **kw)
        assert not (np.array_equal(glob.trace.visit_time, local.trace.visit_time)
                    and np.array_equal(glob.trace.visit_vertex, local.trace.visit_vertex)), \
            f"{strategy} {more}: local knowledge should change the run"


def test_a_lone_mns_robot_hears_a_joiner() -> None:
    """One MNS robot goes long-range and sends nothing until a robot joins and it hears it."""
    g = generators.grid(4, 4, 3.0)
    for extra in ({}, {"delay": 2.0}, {"long_range": "no_intentions"}):
        kw = dict(strategy="mns", n_agents=1, duration=400.0, seed=2, weights=str(need(WEIGHTS)),
                  events=[{"kind": "join", "at": 50.0, "vertex": 7}], **extra)
        py, co = run_both(g, **kw)
        assert py.trace.messages_sent[0] > 0, f"{extra}: robot 0 should talk once it heard the joiner"
        assert_same_trace(py.trace, co.trace, f"a lone MNS robot and a joiner {extra}")


def test_sign_offs_are_counted_like_any_message() -> None:
    g = generators.cycle(8, 4.0)
    for extra in ({}, {"delay": 1.5, "loss": 0.5}, {"comm_range": 5.0}):
        kw = dict(strategy="sebs", n_agents=4, duration=300.0, seed=1,
                  events=[{"kind": "fail", "at": 60.0, "robot": 2, "announce": True},
                          {"kind": "fail", "at": 60.0, "robot": 0, "announce": True}], **extra)
        py, co = run_both(g, **kw)
        quiet = mrpatrol.simulate(g, engine="python", **{**kw, "events": [
            {**e, "announce": False} for e in kw["events"]]})
        assert py.trace.messages_sent.sum() == quiet.trace.messages_sent.sum() + 2, \
            f"{extra}: the two sign-offs should be two more messages sent"
        assert_same_trace(py.trace, co.trace, f"sign-offs {extra}")


def test_robots_turn_back_wait_and_reroute_on_a_changing_map() -> None:
    """A robot on an edge that closes turns back (a leg from its vertex to itself), a robot
    whose vertex is cut off waits there, and routes follow the slowed lengths."""
    g = generators.cycle(6, 4.0)
    events = [{"kind": "close", "at": 2.0, "edge": [0, 1]}, {"kind": "close", "at": 2.0, "edge": [0, 5]},
              {"kind": "slow", "at": 3.0, "edge": [2, 3], "factor": 4.0},
              {"kind": "open", "at": 60.0, "edge": [0, 1]}]
    for strategy, extra in (("cr", {}), ("sebs", {"intent_ttl": 0.3, "delay": 0.5}), ("random", {})):
        kw = dict(strategy=strategy, n_agents=3, duration=200.0, seed=4, starts=[0, 1, 3], events=events,
                  **extra)
        py, co = run_both(g, **kw)
        tr = py.trace
        back = (tr.leg_from == tr.leg_to) & (tr.leg_end > tr.leg_start)
        assert back.any(), f"{strategy}: a robot on a closing edge should turn back"
        assert_same_trace(py.trace, co.trace, f"{strategy} on a changing cycle")


def test_path_loss_on_a_paper_map() -> None:
    """The default path-loss model on DIAG_floor1 (distances of tens of metres) and delay."""
    g = mrpatrol.load_graph(need(map_path("DIAG_floor1")))
    for strategy in ("mns", "sebs"):
        kw = dict(strategy=strategy, n_agents=6, duration=1200.0, seed=7, comm="path_loss", delay=0.5,
                  **({"weights": str(need(WEIGHTS))} if strategy == "mns" else {}))
        py, co = run_both(g, **kw)
        assert py.trace.realism["comm"]["lost"].get("path_loss", 0) > 0, "expected path-loss losses"
        assert py.trace.realism == co.trace.realism, f"{strategy}: radio counts differ"
        assert_same_trace(py.trace, co.trace, f"{strategy} with path loss on DIAG_floor1")


@pytest.mark.parametrize("comm", ["gilbert_elliott", "path_loss"])
@pytest.mark.parametrize("strategy", ["sebs", "mns", "suns", "cr"])
def test_radio_models_with_joins_equal_python(strategy: str, comm: str) -> None:
    """Robots join (one at t = 0, two later, one of them where another robot stands) under a
    radio model, with a sign-off and delay: the joiners' links start unused like the initial
    team's (``Channel.grow``; the kernel's matrix is sized for every robot up front)."""
    g = generators.grid(4, 4, 3.0)
    events = [{"kind": "join", "at": 0.0, "vertex": 5}, {"kind": "join", "at": 40.5, "vertex": 9},
              {"kind": "join", "at": 90.0, "vertex": 0},
              {"kind": "fail", "at": 120.0, "robot": 1, "announce": True}]
    params = {"gilbert_elliott": {"p_gb": 0.2, "p_bg": 0.3}, "path_loss": {"exponent": 8.0}}[comm]
    extra = {"weights": str(need(WEIGHTS))} if strategy in ("mns", "suns") else {}
    for more in ({}, {"delay": 1.5, "loss": 0.2}, {"comm_range": 7.0}):
        kw = dict(strategy=strategy, n_agents=3, duration=600.0, seed=11, comm=comm, comm_params=params,
                  events=events, **extra, **more)
        fields = mrpatrol.Scenario.model_fields
        sc = mrpatrol.Scenario(map="x", **{k: v for k, v in kw.items() if k in fields}, params=extra)
        assert unsupported_reason(sc, g, get_strategy(strategy)) is None, "this scenario should compile"
        py, co = run_both(g, **kw)
        what = f"{strategy} with {comm} and joins {more}"
        assert py.trace.n_agents == 6 and py.trace.realism["comm"]["sent"] > 0, what
        if strategy != "cr":
            assert py.trace.messages_sent[3:].min() > 0, f"{what}: every joiner should send"
        assert py.trace.realism == co.trace.realism, \
            f"{what}: radio counts differ: python {py.trace.realism}, compiled {co.trace.realism}"
        assert_same_trace(py.trace, co.trace, what)


def test_hypot_and_gauss_replay_cpython() -> None:
    from mrpatrol.sim.compiled.radio import N_RF, py_gauss, py_hypot
    from mrpatrol.sim.compiled.rng import mt_state

    rng = np.random.default_rng(0)
    xs = np.concatenate([rng.normal(0, 50, 4000), rng.uniform(-1e-3, 1e-3, 500), [0.0, -0.0, 3.0, 1e-310],
                         rng.normal(0, 1e200, 100)])
    ys = np.concatenate([rng.normal(0, 50, 4000), rng.uniform(-1, 1, 500), [0.0, 4.0, -4.0, 2e-310],
                         rng.normal(0, 1e200, 100)])
    for x, y in zip(xs.tolist(), ys.tolist(), strict=True):
        assert py_hypot(x, y) == math.hypot(x, y), f"hypot({x!r}, {y!r}) differs from CPython's"
    r = random.Random(42)
    mt, rf = mt_state(r), np.zeros(N_RF)
    for i in range(1001):
        sigma = 1.0 + i % 7
        assert py_gauss(mt, rf, sigma) == r.gauss(0.0, sigma), f"gauss draw {i} differs"


@pytest.mark.parametrize(("extra", "reason"), [
    ({"comm": "line_of_sight", "comm_params": {"sample_cells": 300.0}}, "sample_cells"),
    ({"strategy": "cbls", "events": [{"kind": "close", "at": 50.0, "edge": [0, 1]}]}, "map events"),
    ({"graph_knowledge": "local", "events": [
        {"kind": "slow", "at": float(i), "edge": [0, 1], "factor": 2.0 + i} for i in range(17)]},
     "too many map states"),
    ({"comm": "path_loss", "events": [{"kind": "open", "at": 50.0, "edge": [0, 1]},
                                      {"kind": "close", "at": 5.0, "edge": [0, 1]}]}, "comm model"),
    ({"strategy": "dtap", "events": [{"kind": "join", "at": 5.0, "vertex": 1}]}, "DTAP with world event"),
    ({"strategy": "dtap", "events": [{"kind": "fail", "at": 5.0, "robot": 1, "announce": True}]},
     "fail with announce"),
    ({"strategy": "dtap", "comm": "gilbert_elliott"}, "DTAP with the comm model"),
])
def test_what_still_falls_back_is_named(extra: dict[str, Any], reason: str) -> None:
    fields = {"map": "grid:3x3:5", "strategy": "cr", "n_agents": 2, "duration": 100.0, **extra}
    if fields["strategy"] == "mns":
        fields["params"] = {"weights": str(need(WEIGHTS))}
    sc = mrpatrol.Scenario(**fields)
    why = unsupported_reason(sc, generators.grid(3, 3, 5.0), get_strategy(sc.strategy))
    assert why is not None and reason in why, f"expected a reason naming {reason!r}, got {why!r}"


def test_events_and_radio_models_use_the_one_kernel_signature() -> None:
    from mrpatrol.sim.compiled.kernel import run_full, run_static

    g = generators.grid(3, 4, 3.0)
    for extra in ({"comm": "gilbert_elliott"}, {"comm": "path_loss", "delay": 1.0},
                  {"events": [{"kind": "join", "at": 5.0, "vertex": 2},
                              {"kind": "fail", "at": 9.0, "robot": 0, "announce": True}]}):
        mrpatrol.simulate(g, strategy="sebs", n_agents=2, duration=60.0, engine="compiled", **extra)
    mrpatrol.simulate(g, strategy="cr", n_agents=2, duration=60.0, engine="compiled")
    for kernel in (run_static, run_full):
        n = len(kernel.signatures)
        assert n <= 1, f"{kernel.__name__} was compiled for {n} signatures"
