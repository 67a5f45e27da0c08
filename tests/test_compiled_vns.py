"""VNS on the compiled fast path (issue 16) gives exactly the Python engine's traces.

The differential scenarios of tests/test_compiled_engine.py (maps, teams, seeds, loss per
recipient and per message, range, delay, speed, fails and attrition) and of
tests/test_compiled_events.py (joins, sign-offs, the radio models) drawn for VNS, with
MNS's neural parameters and VNS weights of 3 to 17 neurons (numpy's pairwise sum from 8);
every Trace array must be the Python engine's. Deterministic cases check that the runs
reach the branches that matter (the gap inference, the stale and empty-cell fallbacks,
the heard-nobody rule, the cell step) and what still falls back.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mrpatrol
from mrpatrol import generators
from mrpatrol.sim.compiled import unsupported_reason
from mrpatrol.strategies.registry import get_strategy
from mrpatrol.strategies.vns import VNS
from tests import test_compiled_events as events_test
from tests.conftest import map_path, need
from tests.test_compiled_engine import NEURAL, _check, assert_same_trace, run_both, scenarios

pytest.importorskip("numba")


def random_weights(n_neurons: int, seed: int, margin: float = 0.2) -> dict[str, Any]:
    """A VNS weights document with ``n_neurons`` random neurons (mixed signs and scales)."""
    rng = np.random.default_rng(seed)
    neurons = [{"a": float(rng.normal(0, 2)), "b": float(rng.normal(0, 1)), "g": float(rng.normal(0, 1)),
                "alpha": float(rng.uniform(-0.5, 0.5))} for _ in range(n_neurons)]
    return {"vns": {"neurons": neurons, "margin": margin}}


#: the packaged weights (4 neurons) and others: the sum's plain loop and its pairwise blocks
VNS_WEIGHTS = st.sampled_from([None, None, random_weights(3, 1, 0.0), random_weights(9, 2, 0.5),
                               random_weights(17, 3, 0.05)])


@st.composite
def vns_scenarios(draw: Any, maps: tuple[str, ...]) -> dict[str, Any]:
    """tests/test_compiled_engine.py's scenario for VNS with its parameters and weights."""
    kw = draw(scenarios(maps, ("vns",)))
    kw.update(draw(NEURAL))
    weights = draw(VNS_WEIGHTS)
    if weights is not None:
        kw["weights"] = weights
    return kw


@st.composite
def vns_open_world(draw: Any, maps: tuple[str, ...]) -> dict[str, Any]:
    """A VNS scenario with joins, fails with and without a sign-off, attrition or a radio
    model, drawn as tests/test_compiled_events.py's ``open_world`` draws them."""
    kw = draw(vns_scenarios(maps))
    events, joins = events_test.team_events(draw)
    kw["events"] = events
    kw["joins"] = bool(joins)
    if not joins:
        comm = draw(st.sampled_from(["ideal", "gilbert_elliott", "path_loss"]))
        if comm != "ideal":
            kw["comm"] = comm
            params = draw(events_test.GE_PARAMS if comm == "gilbert_elliott" else events_test.PL_PARAMS)
            if params:
                kw["comm_params"] = params
    return kw


GENERATED = ("grid", "cycle", "random", "detour", "irregular")


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(vns_scenarios(GENERATED))
def test_compiled_vns_equals_python_on_generated_maps(kw: dict[str, Any]) -> None:
    _check(kw)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.filter_too_much])
@given(vns_open_world(GENERATED))
def test_compiled_vns_with_events_and_radios_equals_python(kw: dict[str, Any]) -> None:
    events_test._check(kw)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.filter_too_much])
@given(vns_open_world(("DIAG_floor1", "grid", "example", "cumberland")))
def test_compiled_vns_equals_python_on_the_paper_maps(kw: dict[str, Any]) -> None:
    need(map_path("DIAG_floor1"))
    events_test._check(kw)


def test_unit_sums_the_neurons_in_numpys_order() -> None:
    """``decide_vns.unit`` gives VNSNetwork.utilities' numbers for 1 to 24 neurons (a plain
    sum below 8, numpy's pairwise blocks from 8 on; a sequential sum would differ there)."""
    from mrpatrol.models.vns_weights import VNSNetwork, parse_vns_weights
    from mrpatrol.sim.compiled.decide_vns import unit

    rng = np.random.default_rng(5)
    x = rng.uniform(-1, 2, (300, 3)) * rng.choice([1e-3, 1.0, 1e4], (300, 3))
    for k in range(1, 25):
        net = VNSNetwork(parse_vns_weights(random_weights(k, 100 + k)))
        neurons = np.array([(u.a, u.b, u.g, u.alpha) for u in net.weights.neurons])
        want = net.utilities(x[:, 0], x[:, 1], x[:, 2])
        got = np.array([unit(neurons, *row) for row in x.tolist()])
        bad = np.flatnonzero(got != want)
        assert not len(bad), f"{k} neurons: {len(bad)} utilities differ from numpy's, first at row {bad[0]}"


def _counting(monkeypatch: pytest.MonkeyPatch) -> dict[str, int]:
    """Count the Python VNS's branches: gap inferences, stale or empty-cell fallbacks,
    heard-nobody neighbour rules, cell steps, long-range steps."""
    calls = {"infer": 0, "fallback": 0, "unheard": 0, "cell": 0, "long": 0, "territory": 0}

    def wrap(name: str, key: str) -> None:
        real = getattr(VNS, name)

        def counted(self: VNS, *a: Any) -> Any:
            calls[key] += 1
            return real(self, *a)
        monkeypatch.setattr(VNS, name, counted)

    wrap("_infer_path", "infer")
    wrap("_neighbour_step", "fallback")
    wrap("_cell_step", "cell")
    wrap("_long_range_step", "long")
    wrap("_territory_step", "territory")
    real_local = VNS._local_step

    def local(self: VNS, c: int, t: float, inv_imax: float) -> int:
        calls["unheard"] += self._heard_nobody()
        return real_local(self, c, t, inv_imax)
    monkeypatch.setattr(VNS, "_local_step", local)
    return calls


@pytest.mark.parametrize("extra", [
    {"loss": 0.5, "intent_ttl": 2.0},
    {"loss": 0.3, "delay": 3.0},
    {"comm_range": 10.0, "loss_mode": "per_message", "loss": 0.2},
    {"loss": 0.9, "long_range": "no_intentions", "distance_norm": "current"},
])
def test_lossy_teams_reach_every_branch(monkeypatch: pytest.MonkeyPatch, extra: dict[str, Any]) -> None:
    """On DIAG_floor1 with lost messages the Python robots infer paths, fall back to the
    neighbour rule and step in their cells; the compiled run must match it throughout."""
    g = mrpatrol.load_graph(need(map_path("DIAG_floor1")))
    kw = dict(strategy="vns", n_agents=6, duration=1800.0, seed=11, **extra)
    calls = _counting(monkeypatch)
    py = mrpatrol.simulate(g, engine="python", **kw)
    unheard = "long" if extra.get("long_range") == "no_intentions" else "unheard"
    for key in ("infer", "fallback", "cell", unheard):
        assert calls[key] > 0, f"{extra}: the Python run never reached {key} ({calls})"
    co = mrpatrol.simulate(g, engine="compiled", **kw)
    assert_same_trace(py.trace, co.trace, f"vns {extra} on DIAG_floor1")


@pytest.mark.parametrize("extra", [
    {"loss": 0.9},  # heard, but under a third of the announcements
    {"loss": 1.0},  # never heard a teammate
    {"loss": 0.85, "delay": 2.0},  # delayed deliveries count too
    {"loss": 1.0, "events": [{"kind": "join", "at": 400.0, "vertex": 3}]},  # a joiner's own start
    {"loss": 0.8, "events": [{"kind": "fail", "at": 300.0, "robot": 2}]},
    # three of six fail under a poor radio: the survivors inherit their territories
    {"loss": 0.9, "events": [{"kind": "attrition", "fraction": 0.5, "between": [400.0, 400.0]}]},
    {"loss": 0.9, "territories": False},
])
def test_poor_radios_patrol_territories(monkeypatch: pytest.MonkeyPatch, extra: dict[str, Any]) -> None:
    """Under a poor radio the Python robots patrol their territories (VNS.poor_radio); the
    compiled run (decide_vns.poor_radio, territory_step) must match it throughout."""
    g = mrpatrol.load_graph(need(map_path("DIAG_floor1")))
    kw = dict(strategy="vns", n_agents=6, duration=1800.0, seed=11, **extra)
    calls = _counting(monkeypatch)
    py = mrpatrol.simulate(g, engine="python", **kw)
    if extra.get("territories", True):
        assert calls["territory"] > 0, f"{extra}: the Python run never patrolled a territory ({calls})"
    else:
        assert calls["territory"] == 0, f"{extra}: territories=False still patrolled one ({calls})"
    co = mrpatrol.simulate(g, engine="compiled", **kw)
    assert_same_trace(py.trace, co.trace, f"vns {extra} on DIAG_floor1")


def test_lone_robot_and_joiners() -> None:
    """A lone VNS robot aims over the whole graph and is silent until a robot joins."""
    g = generators.grid(5, 4, 3.0)
    for extra in ({}, {"delay": 2.0}, {"loss": 0.5, "long_range": "no_intentions"}):
        kw = dict(strategy="vns", n_agents=1, duration=500.0, seed=2,
                  events=[{"kind": "join", "at": 60.0, "vertex": 7},
                          {"kind": "join", "at": 90.0, "vertex": 12}], **extra)
        py, co = run_both(g, **kw)
        assert py.trace.messages_sent[0] > 0, f"{extra}: robot 0 should talk once it heard a joiner"
        assert_same_trace(py.trace, co.trace, f"a lone VNS robot and joiners {extra}")


def test_a_mid_sized_graph_without_recency_lists() -> None:
    """Above 256 vertices MNS reads its idlest vertex from recency lists; VNS, whose
    inference sets visits in the past, scans (and stays exact)."""
    from mrpatrol.sim.compiled.kernel import LRU_MIN_VERTICES

    g = generators.grid(18, 18, 2.5)
    assert g.n_vertices > LRU_MIN_VERTICES and g.paths.dense
    py, co = run_both(g, strategy="vns", n_agents=8, duration=900.0, seed=5, loss=0.4, delay=1.0)
    assert_same_trace(py.trace, co.trace, "vns with loss on an 18 × 18 grid")


def test_auto_runs_vns_compiled(monkeypatch: pytest.MonkeyPatch) -> None:
    """``engine="auto"`` takes the compiled path for VNS on the paper's 12-robot setting."""
    import mrpatrol.sim.compiled as compiled

    g = mrpatrol.load_graph(need(map_path("DIAG_floor1")))
    sc = mrpatrol.Scenario(map="DIAG_floor1", strategy="vns", n_agents=12, duration=600.0, loss=0.2)
    assert unsupported_reason(sc, g, get_strategy("vns")) is None, "VNS on DIAG_floor1 should be compiled"
    used = []
    real = compiled.run_compiled

    def spy(*a: Any, **k: Any) -> Any:
        used.append(1)
        return real(*a, **k)
    monkeypatch.setattr(compiled, "run_compiled", spy)
    auto = mrpatrol.simulate(g, strategy="vns", n_agents=12, duration=600.0, seed=1, loss=0.2)
    assert used, "engine='auto' did not run VNS on the compiled path"
    py = mrpatrol.simulate(g, strategy="vns", n_agents=12, duration=600.0, seed=1, loss=0.2, engine="python")
    assert_same_trace(py.trace, auto.trace, "vns auto vs python")


def _vns_golden() -> list[str]:
    from tests.test_engine_golden import GOLDEN

    return sorted(k for k in GOLDEN if k.startswith("vns/"))


@pytest.mark.parametrize("key", _vns_golden())
def test_compiled_vns_gives_the_golden_digests(key: str) -> None:
    """The Python engine's pinned VNS traces (tests/test_engine_golden.py) come out of the
    compiled engine too (settings with speed noise must name why they fall back)."""
    from tests.test_compiled_engine import test_compiled_gives_the_golden_digests

    test_compiled_gives_the_golden_digests(key)


@pytest.mark.parametrize(("graph", "fields", "reason"), [
    (lambda: generators.grid(50, 50, 2.0), {}, "dense-matrix limit"),
    (lambda: generators.grid(3, 3, 5.0), {"events": [{"kind": "close", "at": 50.0, "edge": [0, 1]}]},
     "map events"),
    (lambda: generators.grid(3, 3, 5.0), {"params": {"long_range": "never"}}, "long_range='never'"),
    (lambda: generators.grid(3, 3, 5.0), {"params": {"share_idleness_log": True}}, "share_idleness_log"),
    (lambda: generators.grid(3, 3, 5.0), {"speed": [1.0, 0.5]}, "per-robot speeds"),
])
def test_what_falls_back_is_named(graph: Any, fields: dict[str, Any], reason: str) -> None:
    sc = mrpatrol.Scenario(**{"map": "grid:3x3:5", "strategy": "vns", "n_agents": 2, "duration": 100.0,
                              **fields})
    why = unsupported_reason(sc, graph(), get_strategy("vns"))
    assert why is not None and reason in why, f"expected a reason naming {reason!r}, got {why!r}"


def test_vns_uses_the_one_kernel_signature() -> None:
    from mrpatrol.sim.compiled.kernel import run_full, run_static

    g = generators.grid(3, 4, 3.0)
    mrpatrol.simulate(g, strategy="vns", n_agents=3, duration=60.0, engine="compiled", loss=0.5)
    mrpatrol.simulate(g, strategy="cr", n_agents=2, duration=60.0, engine="compiled")
    for kernel in (run_static, run_full):
        n = len(kernel.signatures)
        assert n <= 1, f"{kernel.__name__} was compiled for {n} signatures"


def test_every_vns_parameter_is_compiled_or_named() -> None:
    from mrpatrol.sim.compiled.support import COMPILED_PARAMS
    from mrpatrol.strategies.vns import VNSParams

    left = set(VNSParams.model_fields) - COMPILED_PARAMS["vns"]
    assert left == {"share_idleness_log"}, f"VNS parameters neither compiled nor known to fall back: {left}"
