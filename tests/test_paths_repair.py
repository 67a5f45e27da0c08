"""Repaired shortest paths of a changed map equal a full recomputation, bit for bit
(mrpatrol.graph.paths.ShortestPaths.derive via mrpatrol.sim.world.WorldMap)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mrpatrol.graph.generators import grid, random_euclidean
from mrpatrol.graph.paths import ShortestPaths
from mrpatrol.sim.world import WorldMap

CHANGE = st.tuples(st.sampled_from(["close", "open", "slow"]), st.integers(0, 10_000),
                   st.sampled_from([0.5, 1.0, 2.0, 3.0]))


def _edges(g):
    return [tuple(int(x) for x in e) for e in g.edges]


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(["grid", "random"]), st.integers(0, 50), st.lists(CHANGE, min_size=1, max_size=8))
def test_repaired_paths_equal_fresh_ones(kind, seed, changes):
    base = grid(4, 5) if kind == "grid" else random_euclidean(25, 40, seed=seed)
    world = WorldMap(base)
    _ = world.view().paths.matrix  # the solved state every repair starts from
    edges = _edges(base)
    for kind_, i, factor in changes:
        world.apply(kind_, edges[i % len(edges)], factor)
        view = world.view()
        got_d, got_p = view.paths._dense
        want_d, want_p = ShortestPaths(view)._dense
        assert np.array_equal(got_d, want_d), f"distances differ after {kind_} {edges[i % len(edges)]}"
        assert np.array_equal(got_p, want_p), f"predecessors differ after {kind_} {edges[i % len(edges)]}"


def test_a_far_edge_touches_few_sources():
    g = grid(10, 10)
    world = WorldMap(g)
    _ = world.view().paths.matrix
    world.apply("slow", (0, 1), 2.0)  # a corner edge: only sources routing through it
    view = world.view()
    _ = view.paths.matrix
    n = view.paths.repaired_sources
    assert n is not None, "the new map's paths were not repaired from the solved one"
    assert 0 < n < g.n_vertices // 2, f"a corner edge touched {n} of {g.n_vertices} sources"
    assert np.array_equal(view.paths.matrix, ShortestPaths(view).matrix), "repair differs from scratch"
