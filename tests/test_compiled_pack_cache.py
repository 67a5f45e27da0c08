"""The per-process caches of the compiled path and of sweeps give what a fresh computation gives.

* :func:`~mrpatrol.sim.compiled.pack.cached_graph_arrays` (a sweep worker packs each map
  once): equal to :func:`graph_arrays`, never written by the kernel, recomputed for a
  graph with new arrays, and not used for writable arrays.
* the random streams of :func:`~mrpatrol.sim.compiled.pack.team_arrays`: equal to a
  fresh SeedSequence spawn, and the kernel's in-place advance of one run's copy leaves
  the next run's start state alone.
"""

from __future__ import annotations

import random

import numpy as np
import pytest

import mrpatrol
from mrpatrol import generators
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.sim.compiled import pack as P
from mrpatrol.sim.compiled.rng import mt_state, pcg_state
from tests.conftest import WEIGHTS, need

pytest.importorskip("numba")

CODES = (P.RANDOM, P.CR, P.SEBS, P.MNS, P.SUNS)


def assert_same_arrays(a: dict[str, np.ndarray], b: dict[str, np.ndarray], what: str) -> None:
    assert a.keys() == b.keys(), f"{what}: keys {sorted(a)} != {sorted(b)}"
    for k in a:
        assert a[k].dtype == b[k].dtype, f"{what}: {k} dtype {a[k].dtype} != {b[k].dtype}"
        assert np.array_equal(a[k], b[k]), f"{what}: {k} differs"


def _detour(n: int, seed: int) -> PatrolGraph:
    """Some direct edges longer than the shortest path (hop tables are not empty)."""
    g = generators.random_euclidean(n, int(n * 1.6), seed=seed)
    lengths = g.edge_lengths.copy()
    lengths[::3] *= 3.0
    return PatrolGraph.from_edges(g.positions, g.edges, lengths, name=f"detour{n}")


@pytest.mark.parametrize("n", [20, 2100])  # dense distance matrix, then bounded searches
def test_cached_graph_arrays_equal_fresh_ones_for_every_strategy(n: int) -> None:
    g = _detour(n, 3)
    for code in CODES:
        for dense in (False, True):
            fresh = P.graph_arrays(g, code, dense)
            first = P.cached_graph_arrays(g, code, dense)
            again = P.cached_graph_arrays(g, code, dense)
            assert_same_arrays(fresh, first, f"code {code}, dense {dense}, first call")
            assert all(first[k] is again[k] for k in first), \
                f"code {code}: the second call computed the tables again instead of reusing them"
    assert len(P.graph_arrays(g, P.CR, False)["hop_keys"]) > 0, "the detour graph should need hop tables"


def test_a_graph_with_new_arrays_gets_new_tables() -> None:
    g = _detour(20, 4)
    before = P.cached_graph_arrays(g, P.SUNS, False)
    longer = np.array(g.lengths * 1.5)
    longer.setflags(write=False)
    g.lengths = longer  # what a caller replacing the graph's lengths does
    after = P.cached_graph_arrays(g, P.SUNS, False)
    assert not np.array_equal(before["lengths"], after["lengths"]), "stale tables after new lengths"
    assert_same_arrays(P.graph_arrays(g, P.SUNS, False), after, "after new lengths")


def test_writable_graph_arrays_are_never_cached() -> None:
    g = _detour(20, 5)
    pos = np.array(g.positions)  # writable: the caller may change it in place
    g.positions = pos
    P.cached_graph_arrays(g, P.CR, False)
    assert "compiled:graph_arrays" not in g.__dict__.get("_memo", {}), \
        "tables of a graph with writable arrays were cached"
    pos[0, 0] += 1.0
    b = P.cached_graph_arrays(g, P.CR, False)
    assert b["positions"][0, 0] == pos[0, 0], "tables of writable arrays were reused after a change"


@pytest.mark.parametrize("strategy", ["sebs", "mns", "suns", "cr"])
def test_runs_sharing_the_cached_tables_do_not_change_them(strategy: str) -> None:
    weights = {"weights": str(need(WEIGHTS))} if strategy in ("mns", "suns") else {}
    g = _detour(30, 6)
    kw = dict(strategy=strategy, n_agents=4, duration=900.0, loss=0.3, engine="compiled", **weights)
    first = mrpatrol.simulate(g, seed=1, **kw).trace
    mrpatrol.simulate(g, seed=2, **kw)
    again = mrpatrol.simulate(g, seed=1, **kw).trace
    for name in ("visit_time", "visit_vertex", "visit_agent", "leg_start", "leg_to", "messages_lost"):
        assert np.array_equal(getattr(first, name), getattr(again, name)), \
            f"{strategy}: the same run differs once the tables are cached ({name})"
    _owner, memo = g.__dict__["_memo"]["compiled:graph_arrays"]
    assert memo, f"{strategy}: the runs did not cache their tables"
    for (code, dense), tables in memo.items():
        assert_same_arrays(P.graph_arrays(g, code, dense), tables, f"{strategy}: tables after runs")


def test_cached_eccentricities_equal_fresh_searches_and_follow_new_lengths() -> None:
    from mrpatrol.sim.compiled.dijkstra import eccentricities as searches

    g = _detour(2100, 8)  # above the dense limit: compiled searches
    vs = np.array([0, 5, 17, 2099], dtype=np.int64)

    def fresh() -> np.ndarray:
        return searches(P.plain(g.indptr, np.int64), P.plain(g.indices, np.int64),
                        P.plain(g.lengths, np.float64), vs)

    assert np.array_equal(P.eccentricities(g, vs), fresh()), "first call differs from the searches"
    assert np.array_equal(P.eccentricities(g, vs[::-1]), fresh()[::-1]), "cached values differ or misorder"
    assert np.array_equal(P.eccentricities(g, vs[:2]), fresh()[:2])
    doubled = np.array(g.lengths * 2.0)
    doubled.setflags(write=False)
    g.lengths = doubled
    assert np.array_equal(P.eccentricities(g, vs), fresh()), "stale eccentricities after new lengths"


def _fresh_streams(n_agents: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    ss = np.random.SeedSequence(seed)
    _motion, comm, *agents = ss.spawn(2 + n_agents)
    mt = mt_state(random.Random(int(comm.generate_state(1)[0])))
    return mt, np.stack([pcg_state(np.random.default_rng(s)) for s in agents])


@pytest.mark.parametrize("n_agents,seed", [(1, 0), (3, 7), (12, 123456789)])
def test_team_streams_are_fresh_copies_of_the_spawned_states(n_agents: int, seed: int) -> None:
    mt, pcg = _fresh_streams(n_agents, seed)
    a = P.team_arrays(n_agents, seed, list(range(n_agents)))
    assert np.array_equal(a["mt"], mt) and np.array_equal(a["pcg"], pcg), "cached streams differ from a spawn"
    assert a["mt"].flags.writeable and a["pcg"].flags.writeable, "the kernel needs writable states"
    a["mt"][:] = 0  # what the kernel's in-place advance does to its copy
    a["pcg"][:] = 0
    b = P.team_arrays(n_agents, seed, list(range(n_agents)))
    assert np.array_equal(b["mt"], mt) and np.array_equal(b["pcg"], pcg), \
        "changing one run's streams changed the next run's start state"
