"""The compiled fast path (issue 16) gives exactly the Python engine's traces.

A differential test over hypothesis-generated scenarios (generated and paper maps, maps
whose direct edges are not always shortest paths, teams, seeds, loss per recipient and per
message, range, delay, speed, and the strategies' parameters, intention expiry included)
compares every Trace array bit for bit; the golden digests of the Python engine
(tests/test_engine_golden.py) must come out of the compiled engine too.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mrpatrol
from mrpatrol import generators
from mrpatrol.errors import ConfigError
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.sim.compiled import unsupported_reason
from mrpatrol.strategies.registry import get_strategy
from mrpatrol.testing import irregular_graph, trace_digest
from tests.conftest import PAPER_MAPS, WEIGHTS, map_path, need

pytest.importorskip("numba")

ARRAYS = ("starts", "visit_time", "visit_agent", "visit_vertex", "visit_goal", "leg_agent", "leg_start",
          "leg_end", "leg_from", "leg_to", "messages_sent", "messages_delivered", "messages_lost")


def assert_same_trace(a: mrpatrol.Trace, b: mrpatrol.Trace, what: str) -> None:
    """Every array of the two traces equal, value for value and in dtype."""
    assert (a.n_agents, a.duration) == (b.n_agents, b.duration), f"{what}: team or duration differ"
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype, f"{what}: {name} dtype {y.dtype} (compiled) != {x.dtype} (python)"
        if not np.array_equal(x, y):
            n = min(len(x), len(y))
            first = int(np.flatnonzero(x[:n] != y[:n])[0]) if (x[:n] != y[:n]).any() else n
            raise AssertionError(f"{what}: {name} differs (python {len(x)} rows, compiled {len(y)}; "
                                 f"first difference at row {first})")
    assert a.events == b.events and a.edge_timeline == b.edge_timeline, f"{what}: world events differ"
    assert a.graph_knowledge == b.graph_knowledge, f"{what}: graph_knowledge differs"
    assert (a.team is None) == (b.team is None), f"{what}: one trace has a team timeline, one not"
    for key in a.team or {}:
        assert np.array_equal(a.team[key], b.team[key]), f"{what}: team timeline column {key} differs"


def run_both(graph: PatrolGraph, **kw: Any) -> tuple[Any, Any]:
    py = mrpatrol.simulate(graph, engine="python", **kw)
    co = mrpatrol.simulate(graph, engine="compiled", **kw)
    return py, co


def detour_graph(seed: int) -> PatrolGraph:
    """A random Euclidean graph with some edges three times longer than the straight line,
    so that their direct edge is not a shortest path (robots then pass through vertices)."""
    g = generators.random_euclidean(14, 24, seed=seed)
    e = g.edges
    lengths = g.edge_lengths.copy()
    lengths[:: 3] *= 3.0
    return PatrolGraph.from_edges(g.positions, e, lengths, name=f"detour{seed}")


def _graph(kind: str, seed: int) -> PatrolGraph:
    if kind == "grid":
        return generators.grid(3 + seed % 3, 4, 3.0)
    if kind == "cycle":
        return generators.cycle(5 + seed % 4, 4.0)
    if kind == "random":
        return generators.random_euclidean(16, 26, seed=seed)
    if kind == "detour":
        return detour_graph(seed)
    if kind == "irregular":
        return irregular_graph()
    return mrpatrol.load_graph(map_path(kind))


NEURAL = st.fixed_dictionaries({}, optional={
    "distance_norm": st.sampled_from(["start", "current"]),
    "long_range": st.sampled_from(["single_agent", "no_intentions"]),
    "intention_penalty": st.sampled_from([999.0, 0.5, 0.0]),
    "intent_ttl": st.sampled_from([None, 100.0, 0.3, 2.0]),
})
SEBS = st.fixed_dictionaries({}, optional={
    "G1": st.sampled_from([0.1, 0.5]), "G2": st.sampled_from([None, 3.0, 100.0]),
    "gain_units": st.sampled_from(["ps", "ms"]), "edge_min": st.sampled_from([None, 0.0, 5.0]),
    "intent_ttl": st.sampled_from([None, 100.0, 0.3]),
})
DTAP_PARAMS = st.fixed_dictionaries({}, optional={
    "timeout": st.sampled_from([3.0, 0.5, 1.0, 10.0]),
    "theta_idleness": st.sampled_from([1.0, 0.5, 2.0]),
    "theta_hop": st.sampled_from([-2.0, 0.0, -0.5]),
    "hist": st.sampled_from([0.0, 0.1]),
    "ties": st.sampled_from(["lowest_id", "replace"]),
    "initial_idleness": st.sampled_from([None, 0.0, 50.0]),
    "cost_unit": st.sampled_from([None, 0.05, 0.3, 1.0]),
    "quantise": st.booleans(),
    "learn_passes": st.booleans(),
    "silence_timeout": st.sampled_from([300.0, None, 20.0, 2.0]),
})
CBLS = st.fixed_dictionaries({}, optional={
    "lookahead_weight": st.sampled_from([0.75, 0.0, 1.0, 0.3]), "h_init": st.sampled_from([1.0, 0.7]),
    "h_min": st.sampled_from([0.5, 0.1]), "h_max": st.sampled_from([2.0, 1.5]),
    "averages": st.sampled_from(["fork", "upstream"]), "reward": st.sampled_from(["idleness", "counts"]),
    "intent_ttl": st.sampled_from([None, 100.0, 0.3, 2.0]),
})
#: the strategies the compiled engine covers, and one it does not
COMPILED = ("random", "cr", "sebs", "mns", "suns", "cbls")
UNCOMPILED = "hpcc"


@st.composite
def scenarios(draw: Any, maps: tuple[str, ...], strategies: tuple[str, ...] = COMPILED) -> dict[str, Any]:
    strategy = draw(st.sampled_from(strategies))
    kw: dict[str, Any] = {"strategy": strategy, "map": draw(st.sampled_from(maps)),
                          "map_seed": draw(st.integers(0, 5)),
                          "n_agents": draw(st.integers(1, 6)), "seed": draw(st.integers(0, 2**31)),
                          "duration": draw(st.sampled_from([120.0, 400.0, 900.5])),
                          "speed": draw(st.sampled_from([1.0, 0.7, 2.3])),
                          "loss": draw(st.sampled_from([0.0, 0.0, 0.25, 0.9, 1.0])),
                          "loss_mode": draw(st.sampled_from(["per_recipient", "per_message"])),
                          "comm_range": draw(st.sampled_from([None, None, 4.0, 12.0])),
                          "delay": draw(st.sampled_from([0.0, 0.0, 0.5, 3.0, 1.0]))}
    if strategy in ("mns", "suns"):
        kw.update(draw(NEURAL), weights=str(WEIGHTS))
        if strategy == "mns":
            act = st.sampled_from(["cpp", "julia"])
            kw.update(draw(st.fixed_dictionaries({}, optional={"activation": act})))
    elif strategy == "sebs":
        kw.update(draw(SEBS))
    elif strategy == "cbls":
        kw.update(draw(CBLS))
    elif strategy == "dtap":
        kw.update(draw(DTAP_PARAMS))
    fails = draw(st.lists(st.tuples(st.integers(0, 5), st.sampled_from([0.0, 0.5, 37.0, 100.25, 119.0])),
                          max_size=3, unique_by=lambda x: x[0]))
    kw["events"] = [{"kind": "fail", "at": at, "robot": r} for r, at in fails]
    if draw(st.booleans()) and not fails:
        kw["events"] = [{"kind": "attrition", "fraction": 0.5, "between": [10.0, 110.0]}]
    return kw


def _check(kw: dict[str, Any]) -> None:
    kw = dict(kw)
    graph = _graph(kw.pop("map"), kw.pop("map_seed"))
    kw["n_agents"] = min(kw["n_agents"], graph.n_vertices)
    kw["events"] = [e for e in kw["events"] if e.get("robot", 0) < kw["n_agents"]]
    what = f"{kw['strategy']} on {graph.name or 'graph'}: {kw}"
    py, co = run_both(graph, **kw)
    assert_same_trace(py.trace, co.trace, what)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(("grid", "cycle", "random", "detour", "irregular")))
def test_compiled_equals_python_on_generated_maps(kw: dict[str, Any]) -> None:
    need(WEIGHTS)
    _check(kw)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(("DIAG_floor1", "grid", "example", "cumberland")))
def test_compiled_equals_python_on_the_paper_maps(kw: dict[str, Any]) -> None:
    need(WEIGHTS)
    _check(kw)


def test_large_graph_uses_the_bounded_searches() -> None:
    """Above the dense-matrix limit distances come from the compiled bounded Dijkstra."""
    from mrpatrol.sim.compiled.pack import eccentricities

    g = generators.random_euclidean(2300, 4000, seed=3)
    assert not g.paths.dense
    some = np.array([0, 7, 1999, 2299])
    got = eccentricities(g, some)
    want = [g.paths.eccentricity(int(v)) for v in some]
    assert got.tolist() == want, f"compiled eccentricities {got.tolist()} != csgraph's {want}"
    for strategy in ("mns", "suns", "sebs", "cr", "cbls"):
        extra = {"weights": str(need(WEIGHTS))} if strategy in ("mns", "suns") else {}
        py, co = run_both(g, strategy=strategy, n_agents=5, duration=150.0, seed=4, delay=0.5, **extra)
        assert_same_trace(py.trace, co.trace, f"{strategy} on a 2,300-vertex graph")


@pytest.mark.parametrize("name", PAPER_MAPS)
def test_one_robot_suns_on_the_paper_maps(name: str) -> None:
    """SUNS's long-range step (the vectorised SUN over the whole graph) in the kernel.

    ``engine="compiled"`` raises if the scenario falls back, so this also checks support."""
    g = mrpatrol.load_graph(map_path(name))
    for weights in (None, str(need(WEIGHTS))):
        for kw in ({"n_agents": 1}, {"n_agents": 3, "long_range": "no_intentions", "loss": 0.6}):
            py, co = run_both(g, strategy="suns", duration=1800.0, seed=7, weights=weights, **kw)
            assert_same_trace(py.trace, co.trace, f"suns {kw} on {name} with weights {weights}")


def test_suns_long_range_above_the_dense_limit_is_named() -> None:
    g = generators.grid(50, 50, 2.0)
    assert not g.paths.dense
    sc = mrpatrol.Scenario(map="grid:50x50:2", strategy="suns", n_agents=1, duration=100.0)
    why = unsupported_reason(sc, g, get_strategy("suns"))
    assert why is not None and "SUNS's long-range" in why, f"expected SUNS's long-range reason, got {why!r}"


def test_recency_lists_on_a_mid_sized_graph() -> None:
    """Above 256 vertices the neural robots' idlest vertex comes from recency lists."""
    from mrpatrol.sim.compiled.kernel import LRU_MIN_VERTICES

    g = generators.grid(18, 18, 2.5)
    assert g.n_vertices > LRU_MIN_VERTICES and g.paths.dense
    for strategy, extra in (("mns", {"delay": 2.0, "loss": 0.2}), ("suns", {"comm_range": 9.0})):
        py, co = run_both(g, strategy=strategy, n_agents=7, duration=700.0, seed=5,
                          weights=str(need(WEIGHTS)), **extra)
        assert_same_trace(py.trace, co.trace, f"{strategy} on an 18 × 18 grid")


def test_robots_passing_vertices_on_detours() -> None:
    """Direct edges that are not shortest paths: robots pass vertices (visits with goal False)."""
    g = detour_graph(1)
    py, co = run_both(g, strategy="cr", n_agents=3, duration=600.0, seed=2)
    assert (~py.trace.visit_goal).any(), "the detour graph should make robots pass vertices"
    assert_same_trace(py.trace, co.trace, "cr on the detour graph")


# ----------------------------------------------------------------- the golden digests
def _golden_cases() -> list[str]:
    from tests.test_engine_golden import GOLDEN

    return sorted(k for k in GOLDEN if k.split("/")[0] in COMPILED)


@pytest.mark.parametrize("key", _golden_cases())
def test_compiled_gives_the_golden_digests(key: str) -> None:
    from tests.test_engine_golden import GOLDEN, SETTINGS
    from tests.test_engine_golden import _graph as golden_graph

    name, map_name, setting, n, seed = key.split("/")
    diag = map_name == "DIAG_floor1"
    graph = golden_graph(map_name)
    weights = {"weights": str(need(WEIGHTS))} if name in ("mns", "suns") else {}
    kw = dict(strategy=name, n_agents=int(n), seed=int(seed), duration=3600.0 if diag else 1800.0,
              starts="DIAG_floor1_12_0" if diag else None, **SETTINGS[setting], **weights)
    if SETTINGS[setting].get("speed_noise"):
        with pytest.raises(ConfigError, match="speed_noise is not compiled"):
            mrpatrol.simulate(graph, engine="compiled", **kw)
        return
    got = trace_digest(mrpatrol.simulate(graph, engine="compiled", **kw).trace)
    assert got == GOLDEN[key], f"{key}: the compiled engine's trace is not the golden one ({got[:16]}…)"


# ----------------------------------------------------------------- selection and fallback
def test_auto_falls_back_silently_and_compiled_names_why() -> None:
    g = generators.grid(3, 3, 5.0)
    auto = mrpatrol.simulate(g, strategy=UNCOMPILED, n_agents=2, duration=300.0)
    py = mrpatrol.simulate(g, strategy=UNCOMPILED, n_agents=2, duration=300.0, engine="python")
    same = trace_digest(auto.trace) == trace_digest(py.trace)
    assert same, f"auto must fall back to Python for {UNCOMPILED}"
    with pytest.raises(ConfigError) as exc:
        mrpatrol.simulate(g, strategy=UNCOMPILED, n_agents=2, duration=300.0, engine="compiled")
    msg = str(exc.value)
    assert "\n" not in msg and UNCOMPILED in msg and "not compiled" in msg, f"unhelpful error: {msg!r}"


def test_a_subclass_of_a_compiled_strategy_runs_on_python() -> None:
    from mrpatrol.strategies.cr import ConscientiousReactive
    from mrpatrol.strategies.registry import register, unregister

    class Lazy(ConscientiousReactive):
        name = "lazycr_h16"

        def on_arrival(self, vertex: int, t: float):
            nbrs = self.graph.adjacency[vertex]
            return nbrs[0], []

    register(Lazy)
    try:
        sc = mrpatrol.Scenario(map="grid:3x3:5", strategy="lazycr_h16", n_agents=2, duration=100.0)
        why = unsupported_reason(sc, generators.grid(3, 3, 5.0), Lazy)
        assert why is not None and "lazycr_h16" in why, f"a subclass must not be compiled ({why!r})"
        r = mrpatrol.simulate(generators.grid(3, 3, 5.0), strategy="lazycr_h16", n_agents=2, duration=100.0)
        assert r.trace.n_visits > 0
    finally:
        unregister("lazycr_h16")


@pytest.mark.parametrize(("extra", "reason"), [
    ({"speed_noise": 0.1}, "speed_noise"),
    ({"strategy": "cbls", "events": [{"kind": "slow", "at": 50.0, "edge": [0, 1], "factor": 2.0}],
      "graph_knowledge": "local"}, "map events"),
])
def test_unsupported_scenarios_are_named(extra: dict[str, Any], reason: str) -> None:
    fields = {"map": "grid:3x3:5", "strategy": "cr", "n_agents": 2, "duration": 100.0, **extra}
    if fields["strategy"] == "suns":
        fields["params"] = {"weights": str(need(WEIGHTS))}
    sc = mrpatrol.Scenario(**fields)
    g = generators.grid(3, 3, 5.0)
    why = unsupported_reason(sc, g, get_strategy(sc.strategy))
    assert why is not None and reason in why, f"expected a reason naming {reason!r}, got {why!r}"


def test_engine_choice_does_not_change_the_scenario_id() -> None:
    a = mrpatrol.Scenario(map="grid:3x3:5", strategy="cr", n_agents=2)
    b = mrpatrol.Scenario(map="grid:3x3:5", strategy="cr", n_agents=2, engine="python")
    assert a.scenario_id() == b.scenario_id(), "the engine must not change a run's id"
    assert "engine" not in a.canonical()
    with pytest.raises(ConfigError, match="engine"):
        mrpatrol.Scenario(engine="fast")


def test_cli_engine_flag(tmp_path: Any) -> None:
    from typer.testing import CliRunner

    from mrpatrol.cli import app

    bad = CliRunner().invoke(app, ["run", "--map", "grid:3x3:5", "--strategy", UNCOMPILED, "--agents", "2",
                                   "--duration", "60", "--engine", "compiled"])
    assert bad.exit_code == 2, bad.output
    assert bad.output.startswith("error: engine 'compiled' cannot run this scenario"), bad.output
    ok = CliRunner().invoke(app, ["run", "--map", "grid:3x3:5", "--strategy", "cr", "--agents", "2",
                                  "--duration", "60", "--engine", "compiled"])
    assert ok.exit_code == 0, ok.output


def test_constants_match_the_python_engine() -> None:
    from mrpatrol.sim import engine
    from mrpatrol.sim.compiled import kernel
    from mrpatrol.strategies import shared_idleness

    assert kernel.STAY_SECONDS == engine.STAY_SECONDS
    assert kernel.START_BIAS == shared_idleness.START_BIAS


def test_cache_directory_choice(monkeypatch: pytest.MonkeyPatch, tmp_path: Any) -> None:
    from mrpatrol.sim.compiled import cachedir

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert cachedir.configure() == str(tmp_path / "mine"), "a user's NUMBA_CACHE_DIR must win"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    digest = cachedir.source_digest()
    assert len(digest) == 16 and int(digest, 16) >= 0
    assert cachedir.user_cache_dir() == tmp_path / "xdg" / "mrpatrol" / "numba"


def test_random_streams_replay_python_and_numpy() -> None:
    import random

    from mrpatrol.sim.compiled.rng import mt_random, mt_state, pcg_integers, pcg_state

    for seed in (0, 1, 2**32 - 1, 123456789):
        r = random.Random(seed)
        st = mt_state(r)
        for i in range(700):  # past one twist of the 624-word state
            assert mt_random(st) == r.random(), f"MT19937 differs from random.Random({seed}) at draw {i}"
    for seed in (0, 5, 99):
        g = np.random.default_rng(seed)
        st = pcg_state(g)[None, :].copy()
        for i in range(3000):
            n = 1 + (i * 7919) % 17
            got = pcg_integers(st, 0, n)
            assert got == g.integers(n), f"PCG64 integers({n}) differs (seed {seed}, draw {i})"


def test_compiled_idleness_matrix_equals_the_reference() -> None:
    from mrpatrol import metrics
    from mrpatrol.sim.compiled.idleness import idleness_matrix

    for duration, speed in ((10.0, 1.0), (37.25, 0.7), (600.5, 2.3)):
        tr = mrpatrol.simulate("cycle:5:2.5", "cr", n_agents=2, duration=duration, speed=speed).trace
        a, b = metrics.idleness_matrix(tr), idleness_matrix(tr)
        same = a.dtype == b.dtype and np.array_equal(a, b)
        assert same, f"idleness matrices differ ({duration} s, {speed} m/s)"


def test_one_kernel_signature_for_every_run() -> None:
    """Every strategy, map and setting runs the same compiled kernel (compiled once)."""
    from mrpatrol.sim.compiled.kernel import run_full, run_static

    w = {"weights": str(need(WEIGHTS))}
    mrpatrol.simulate(generators.grid(3, 4, 3.0), strategy="cr", n_agents=2, duration=60.0, engine="compiled")
    mrpatrol.simulate(irregular_graph(), strategy="suns", n_agents=3, duration=60.0, delay=0.5,
                      engine="compiled", **w)
    mrpatrol.simulate(detour_graph(2), strategy="mns", n_agents=1, duration=60.0, engine="compiled", **w)
    mrpatrol.simulate(generators.random_euclidean(2100, 2940, seed=1), strategy="sebs", n_agents=2,
                      duration=60.0, comm_range=5.0, loss=0.5, engine="compiled")
    for kernel in (run_static, run_full):
        n = len(kernel.signatures)
        assert n <= 1, f"{kernel.__name__} was compiled for {n} signatures"


def test_options_added_after_the_kernel_fall_back_to_python():
    """Strategy options and scenario settings the kernel does not implement never run compiled."""
    import pytest

    from mrpatrol.errors import ConfigError
    from mrpatrol.graph.generators import grid
    from mrpatrol.sim.api import run_scenario
    from mrpatrol.sim.scenario import Scenario

    g = grid(3, 3)
    cases = [
        ("sebs", {"share_idleness_log": True}, {}, "share_idleness_log"),
        ("mns", {"long_range": "never"}, {}, "long_range='never'"),
        ("cr", {}, {"speed": [1.0, 0.5]}, "per-robot speeds"),
        ("cr", {}, {"priorities": {0: 5}}, "vertex priorities"),
    ]
    for strategy, params, extra, why in cases:
        base = dict(map="grid:3x3", strategy=strategy, params=params, n_agents=2, duration=120, **extra)
        with pytest.raises(ConfigError, match=why):
            run_scenario(Scenario(**base, engine="compiled"), graph=g)
        auto = run_scenario(Scenario(**base), graph=g).trace
        ref = run_scenario(Scenario(**base, engine="python"), graph=g).trace
        assert auto.equals(ref), f"{strategy} {params} {extra}: auto differs from the Python engine"
