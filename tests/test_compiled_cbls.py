"""CBLS on the compiled fast path (issue 16) gives exactly the Python engine's traces.

The differential scenarios of tests/test_compiled_engine.py drawn for CBLS alone (every
parameter: averages, reward, weights' bounds, look-ahead weight, intention expiry), on
generated and paper maps with loss, delay, range, robot fails and robots joining (a
joiner's ``on_start``: its vertex's last visit at the join's time + START_BIAS and a visit
count of 1); plus the builtin-sum replica the posteriors and the entropy depend on.
"""

from __future__ import annotations

import random
import sys
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mrpatrol
from tests.conftest import map_path
from tests.test_compiled_engine import _check, assert_same_trace, detour_graph, run_both, scenarios

pytest.importorskip("numba")

ONLY_CBLS = ("cbls",)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(("grid", "cycle", "random", "detour", "irregular"), ONLY_CBLS))
def test_compiled_cbls_equals_python_on_generated_maps(kw: dict[str, Any]) -> None:
    _check(kw)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(("DIAG_floor1", "grid", "example", "cumberland"), ONLY_CBLS))
def test_compiled_cbls_equals_python_on_the_paper_maps(kw: dict[str, Any]) -> None:
    map_path("DIAG_floor1")
    _check(kw)


@st.composite
def joining(draw: Any, maps: tuple[str, ...]) -> dict[str, Any]:
    """A CBLS scenario of tests/test_compiled_engine.py plus one to three robots joining."""
    kw = draw(scenarios(maps, ONLY_CBLS))
    at = st.sampled_from([0.0, 0.5, 20.0, 37.0, 100.25, 119.0])
    kw["events"] += [{"kind": "join", "at": t, "vertex": v}
                     for t, v in draw(st.lists(st.tuples(at, st.integers(0, 40)), min_size=1, max_size=3))]
    return kw


def _check_joins(kw: dict[str, Any]) -> None:
    from tests.test_compiled_engine import _graph

    n = _graph(kw["map"], kw["map_seed"]).n_vertices
    kw = {**kw, "events": [{**e, "vertex": e["vertex"] % n} if e["kind"] == "join" else e
                           for e in kw["events"]]}
    _check(kw)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(joining(("grid", "cycle", "random", "detour", "irregular")))
def test_compiled_cbls_with_robots_joining_equals_python(kw: dict[str, Any]) -> None:
    _check_joins(kw)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(joining(("DIAG_floor1", "grid", "example", "cumberland")))
def test_compiled_cbls_with_robots_joining_on_the_paper_maps(kw: dict[str, Any]) -> None:
    map_path("DIAG_floor1")
    _check_joins(kw)


def test_a_cbls_joiner_starts_its_statistics_like_the_initial_team() -> None:
    """The smallest case the missing join ``on_start`` broke (a lone robot and a joiner at
    t = 0, the joiner's decisions diverged at row 69), and joiners in a longer run."""
    from mrpatrol import generators

    py, co = run_both(generators.grid(3, 4, 3.0), strategy="cbls", n_agents=1, duration=120.0, seed=0,
                      delay=0.5, events=[{"kind": "join", "at": 0.0, "vertex": 0}])
    assert_same_trace(py.trace, co.trace, "a lone CBLS robot and a joiner at t = 0")
    g = mrpatrol.load_graph(map_path("DIAG_floor1"))
    events = [{"kind": "join", "at": 600.0, "vertex": 5}, {"kind": "join", "at": 1800.0, "vertex": 40},
              {"kind": "fail", "at": 900.0, "robot": 2, "announce": True}]
    for extra in ({}, {"averages": "upstream", "reward": "counts", "delay": 0.5, "comm": "gilbert_elliott"}):
        py, co = run_both(g, strategy="cbls", n_agents=6, duration=2400.0, seed=3, events=events, **extra)
        assert py.trace.n_agents == 8 and (py.trace.visit_agent >= 6).sum() > 10, "the joiners should patrol"
        assert_same_trace(py.trace, co.trace, f"cbls with joiners on DIAG_floor1 {extra}")


def test_compiled_cbls_on_a_paper_setting() -> None:
    """A paper-main-like run: 12 robots on DIAG_floor1 from the paper's starts, one hour."""
    g = mrpatrol.load_graph(map_path("DIAG_floor1"))
    for extra in ({}, {"averages": "upstream", "reward": "counts", "delay": 1.5, "loss": 0.1}):
        py, co = run_both(g, strategy="cbls", n_agents=12, duration=3600.0, seed=7,
                          starts="DIAG_floor1_12_0", **extra)
        assert_same_trace(py.trace, co.trace, f"cbls, 12 robots on DIAG_floor1 {extra}")


def test_compiled_cbls_passes_vertices_on_detours() -> None:
    """``on_pass`` counts a visit in CBLS's statistics: robots must pass vertices here."""
    g = detour_graph(3)
    py, co = run_both(g, strategy="cbls", n_agents=4, duration=900.0, seed=1, delay=0.5)
    assert (~py.trace.visit_goal).any(), "the detour graph should make robots pass vertices"
    assert_same_trace(py.trace, co.trace, "cbls on the detour graph")


def _neumaier(xs: list[float]) -> float:
    """CPython 3.12's builtin ``sum`` of floats (Python/bltinmodule.c), start 0."""
    acc, c = 0.0, 0.0
    for x in xs:
        t = acc + x
        c += (acc - t) + x if abs(acc) >= abs(x) else (x - t) + acc
        acc = t
    return acc + c if c and np.isfinite(c) else acc


def _plain(xs: list[float]) -> float:
    acc = 0.0
    for x in xs:
        acc += x
    return acc


@settings(deadline=None)  # the first example may compile the replicas
@given(st.lists(st.floats(-1e12, 1e12, allow_nan=False) | st.sampled_from([1e-17, -0.0, 1.0, 1e16]),
                min_size=0, max_size=12))
def test_builtin_sum_replicas(xs: list[float]) -> None:
    from mrpatrol.sim.compiled.decide_cbls import COMPENSATED_SUM, builtin_sum

    a = np.array([*xs, 0.0], dtype=np.float64)
    n = len(xs)
    assert builtin_sum(a, n, False) == _plain(xs), f"plain sum of {xs}"
    assert builtin_sum(a, n, True) == _neumaier(xs), f"compensated sum of {xs}"
    assert builtin_sum(a, n, COMPENSATED_SUM) == sum(xs), f"the sum of {xs} is not this interpreter's"
    compensated = sys.version_info >= (3, 12)
    assert compensated == COMPENSATED_SUM, "the compiled sum must follow this interpreter's version"


def test_builtin_sum_replicas_differ_where_python_versions_do() -> None:
    """The case that makes the per-version choice matter (both replicas are exercised)."""
    from mrpatrol.sim.compiled.decide_cbls import builtin_sum

    xs = [1.0, 1e16, -1e16, 1e-17] * 3
    rng = random.Random(3)
    xs += [rng.uniform(-1, 1) * 10 ** rng.randint(-8, 8) for _ in range(40)]
    a = np.array(xs)
    assert builtin_sum(a, len(xs), False) == _plain(xs) and builtin_sum(a, len(xs), True) == _neumaier(xs)
    assert _plain(xs) != _neumaier(xs), "this list should tell the two sums apart"
