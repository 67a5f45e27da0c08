"""DTAP on the compiled fast path (issue 16) gives exactly the Python engine's traces.

A differential test over hypothesis-generated scenarios — generated and paper maps (maps
whose direct edges are not always shortest paths among them), teams, seeds, loss per
recipient and per message, range, delay, speed, robot fails, and every DTAP parameter
(timeout, utility weights, hysteresis, ties, initial idleness, cost unit — non-integral
costs exercise the pairwise sums —, quantisation, passes, silence timeout) — compares every
Trace array bit for bit; the Python engine's golden DTAP digests must come out too.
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
from mrpatrol.sim.compiled import unsupported_reason
from mrpatrol.strategies.registry import get_strategy
from mrpatrol.testing import trace_digest
from tests.test_compiled_engine import _check, assert_same_trace, run_both
from tests.test_compiled_engine import scenarios as engine_scenarios

pytest.importorskip("numba")



def scenarios(maps: tuple[str, ...]) -> st.SearchStrategy[dict[str, Any]]:
    """tests/test_compiled_engine.py's scenarios (teams, seeds, loss, range, delay, speed,
    fails, attrition), drawing DTAP and every DTAP parameter."""
    return engine_scenarios(maps, ("dtap",))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(("grid", "cycle", "random", "detour", "irregular")))
def test_compiled_dtap_equals_python_on_generated_maps(kw: dict[str, Any]) -> None:
    _check(kw)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(("DIAG_floor1", "grid", "example", "cumberland")))
def test_compiled_dtap_equals_python_on_the_paper_maps(kw: dict[str, Any]) -> None:
    _check(kw)


def test_a_long_busy_run_with_delays_reuses_the_vector_rows() -> None:
    """Many idleness vectors in flight at once (delay, 8 robots): the pool grows and its
    rows are reused; a robot also fails, dropping deliveries still in the heap."""
    g = generators.grid(5, 5, 2.0)
    py, co = run_both(g, strategy="dtap", n_agents=8, duration=1500.0, seed=3, delay=4.0, loss=0.1,
                      events=[{"kind": "fail", "at": 600.0, "robot": 2}])
    assert py.trace.messages_lost.sum() > 0, "the scenario should lose messages"
    assert_same_trace(py.trace, co.trace, "dtap, 8 robots, delay 4 s, a fail at 600 s")


# ----------------------------------------------------------------- the golden digests
def _golden_dtap() -> list[str]:
    from tests.test_engine_golden import GOLDEN

    return sorted(k for k in GOLDEN if k.startswith("dtap/"))


@pytest.mark.parametrize("key", _golden_dtap())
def test_compiled_dtap_gives_the_golden_digests(key: str) -> None:
    from tests.test_engine_golden import GOLDEN, SETTINGS
    from tests.test_engine_golden import _graph as golden_graph

    _, map_name, setting, n, seed = key.split("/")
    diag = map_name == "DIAG_floor1"
    kw = dict(strategy="dtap", n_agents=int(n), seed=int(seed), duration=3600.0 if diag else 1800.0,
              starts="DIAG_floor1_12_0" if diag else None, **SETTINGS[setting])
    graph = golden_graph(map_name)
    if SETTINGS[setting].get("speed_noise"):
        with pytest.raises(ConfigError, match="speed_noise is not compiled"):
            mrpatrol.simulate(graph, engine="compiled", **kw)
        return
    got = trace_digest(mrpatrol.simulate(graph, engine="compiled", **kw).trace)
    assert got == GOLDEN[key], f"{key}: the compiled DTAP trace is not the golden one ({got[:16]}…)"


# ----------------------------------------------------------------- pieces and coverage
def test_pairwise_sum_is_numpys_sum() -> None:
    from mrpatrol.sim.compiled.decide_dtap import pairwise_sum

    rng = np.random.default_rng(7)
    for n in [*range(0, 300), 464, 465, 911, 913, 1807, 1809, 2048, 5000, 100_003]:
        x = rng.standard_normal(n + 3) * 10.0 ** rng.uniform(-3, 6, n + 3)
        got, want = pairwise_sum(x, 3, n), x[3:].sum()
        assert got == want, f"pairwise_sum of {n} values: {got!r} != numpy's {want!r}"


def test_constants_match_the_strategy() -> None:
    from mrpatrol.sim import engine
    from mrpatrol.sim.compiled import decide_dtap, kernel_dtap
    from mrpatrol.strategies import dta_common, dtap

    assert (decide_dtap.NO_BID, decide_dtap.NOBODY) == (dtap.NO_BID, dtap.NOBODY)
    assert (decide_dtap.INT16_MAX, decide_dtap.INT16_OVERFLOW) == (dta_common.INT16_MAX,
                                                                   dta_common.INT16_OVERFLOW)
    assert kernel_dtap.TIMER == engine.TIMER
    compiled = set(__import__("mrpatrol.sim.compiled.support", fromlist=["x"]).COMPILED_PARAMS["dtap"])
    assert compiled == set(dtap.DTAPParams.model_fields), "every DTAP parameter must be compiled or listed"


def test_auto_runs_dtap_compiled_on_the_paper_protocol() -> None:
    sc = mrpatrol.Scenario(map="grid:4x4:3", strategy="dtap", n_agents=3, duration=100.0)
    assert unsupported_reason(sc, generators.grid(4, 4, 3.0), get_strategy("dtap")) is None


def test_dtap_above_the_dense_limit_is_named() -> None:
    graph = generators.random_euclidean(2100, 2940, 2.0, 10.0, seed=1)
    sc = mrpatrol.Scenario(map="grid:4x4:3", strategy="dtap", n_agents=2, duration=100.0)
    why = unsupported_reason(sc, graph, get_strategy("dtap"))
    assert why is not None and "dense-matrix limit" in why, f"expected the dense-matrix limit, got {why!r}"
