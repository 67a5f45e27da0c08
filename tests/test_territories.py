"""Territories (mrpatrol.strategies.territories): the split a silent VNS team agrees on."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mrpatrol.graph import generators
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.strategies.territories import territories
from mrpatrol.testing import irregular_graph


def _graph(kind: str, n: int, seed: int) -> PatrolGraph:
    if kind == "grid":
        return generators.grid(max(2, n // 4), 4, 3.0)
    if kind == "cycle":
        return generators.cycle(max(3, n), 2.0)
    if kind == "irregular":
        return irregular_graph()
    return generators.family_graph(kind, max(15, n), seed)


GRAPHS = st.tuples(st.sampled_from(["grid", "cycle", "irregular", "corridor", "gridlike", "street"]),
                   st.integers(3, 80), st.integers(0, 50))


def _connected(graph: PatrolGraph, part: set[int]) -> bool:
    start = next(iter(part))
    seen, stack = {start}, [start]
    while stack:
        for w in graph.adjacency[stack.pop()]:
            if w in part and w not in seen:
                seen.add(w)
                stack.append(w)
    return seen == part


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(GRAPHS, st.integers(1, 30))
def test_territories_split_the_map_into_connected_parts(spec: tuple[str, int, int], k: int) -> None:
    """Every vertex has one part in 0 … min(k, N) − 1, every part is non-empty and
    connected, and two computations agree (a team computes it alike without messages)."""
    graph = _graph(*spec)
    n = graph.n_vertices
    owner = territories(graph, k)
    m = min(k, n)
    assert owner.shape == (n,) and owner.dtype == np.int64, f"{spec}, k={k}: {owner.shape} {owner.dtype}"
    assert owner.min() >= 0 and owner.max() == m - 1, f"{spec}, k={k}: parts {sorted(set(owner.tolist()))}"
    for j in range(m):
        part = set(np.flatnonzero(owner == j).tolist())
        assert part, f"{spec}, k={k}: part {j} is empty"
        assert _connected(graph, part), f"{spec}, k={k}: part {j} ({sorted(part)}) is not connected"
    fresh = _graph(*spec)  # a new graph object: no cache shared
    assert np.array_equal(territories(fresh, k), owner), f"{spec}, k={k}: not deterministic"


def test_territories_are_balanced_on_a_grid() -> None:
    """On a 10 × 10 grid the parts' work (half the edge lengths at their vertices) is within
    30 % of the mean for 2 to 8 parts: region growing from k-medoid centres balances them."""
    graph = generators.grid(10, 10, 1.0)
    work = np.add.reduceat(graph.lengths, graph.indptr[:-1]) / 2
    for k in range(2, 9):
        load = np.bincount(territories(graph, k), weights=work)
        assert load.max() <= 1.3 * load.mean(), f"k={k}: part loads {load.round(1).tolist()}"


def test_a_territory_is_cached_on_the_graph() -> None:
    graph = generators.grid(5, 5, 1.0)
    assert territories(graph, 3) is territories(graph, 3), "the split should be computed once per graph"


def test_bad_part_count_is_refused() -> None:
    with pytest.raises(ValueError, match="k >= 1"):
        territories(generators.grid(3, 3, 1.0), 0)
