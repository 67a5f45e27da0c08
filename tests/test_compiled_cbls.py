"""CBLS on the compiled fast path (issue 16) gives exactly the Python engine's traces.

The differential scenarios of tests/test_compiled_engine.py drawn for CBLS alone (every
parameter: averages, reward, weights' bounds, look-ahead weight, intention expiry), on
generated and paper maps with loss, delay, range and robot fails; plus the builtin-sum
replica the posteriors and the entropy depend on.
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
