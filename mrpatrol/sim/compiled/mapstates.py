"""Map events (close / open / slow) for the compiled kernel: every map state's arrays, packed.

Under ``graph_knowledge="global"`` every robot's map is the true map, so a run passes
through a known sequence of map states — one per map event, in application order
(:class:`~mrpatrol.sim.world.WorldMap`). For each distinct state this packs what the
kernel reads of its view: the CSR (closed edges removed, slowed lengths scaled), the
next hops of ``OpenWorld._motion`` (``view.paths.next_hop``, i.e. the transposed
predecessor matrix; negative when unreachable), the distances (``IntentExpiry.lifetime``
of an announced edge that closed) and, for SEBS, the :class:`~mrpatrol.strategies.bayes.BayesRule`
of the view and the expiry bound of ``IntentExpiry.set_graph``, and for MNS and SUNS the
view's mean edge length (SUNS's edge features); the kernel copies a state into its working
arrays when its event fires and derives the neural strategies' tables from its distances
(:func:`~mrpatrol.sim.compiled.mapkernel.load_neural`).

Shortest-path ties: the engine repairs a new view's tables from the nearest state solved
so far (``ShortestPaths.derive``), which state that is depends on when views are first
used; distances are the same either way, predecessors may differ between equal paths.
:func:`ambiguous_ties` repairs each state from every earlier one and the run is compiled
only when all agree (else it falls back, with that reason).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mrpatrol.graph.core import PatrolGraph

MAP_KINDS = ("close", "open", "slow")
#: the largest map the kernel takes map events on, and the most table entries (states × N²)
MAX_MAP_VERTICES = 1024
MAX_TABLE_ENTRIES = 1 << 25
#: columns of ``ms_par`` (:func:`pack_states`)
N_PAR = 5


@dataclass
class MapStates:
    """The distinct map states of a run (0: the map itself) and their shortest-path tables."""

    graphs: list[PatrolGraph]
    dist: list[np.ndarray]
    pred: list[np.ndarray]
    #: per map event (application order): (state index, 1 if it closes an edge, u, v)
    changes: np.ndarray
    #: a state whose predecessors depend on the order views are solved in, or -1
    ambiguous: int = -1


def map_events(events: Sequence[Any]) -> list[Any]:
    return [e for e in events if e.kind in MAP_KINDS]


def solve(graph: PatrolGraph, events: Sequence[Any]) -> MapStates:
    """Walk the map events through a :class:`WorldMap`; repair each new state's tables from
    every earlier state (see the module notes) and keep them when all repairs agree."""
    from mrpatrol.sim.world import WorldMap

    wm = WorldMap(graph)
    states: list[frozenset] = [wm.state]
    graphs = [graph]
    dense = graph.paths._dense
    dist, pred = [dense[0]], [dense[1]]
    changes = []
    ambiguous = -1
    for ev in map_events(events):
        wm.apply(ev.kind, ev.edge, getattr(ev, "factor", 1.0))
        if wm.state not in states:
            s = len(states)
            d0 = p0 = None
            for p, other in enumerate(states):
                g = wm._build(wm.state)
                od, nd = dict(other), dict(wm.state)
                changed = [(u, v, wm._length(other, (u, v)), wm._length(wm.state, (u, v)))
                           for (u, v) in sorted(od.keys() | nd.keys()) if od.get((u, v)) != nd.get((u, v))]
                g.paths.derive(graphs[p].paths, changed)
                d, pr = g.paths._dense
                if p0 is None:
                    d0, p0, g0 = d, pr, g
                elif not (np.array_equal(pr, p0) and np.array_equal(d, d0)) and ambiguous < 0:
                    ambiguous = s
            states.append(wm.state)
            graphs.append(g0)
            dist.append(d0)
            pred.append(p0)
        changes.append((states.index(wm.state), ev.kind == "close", *ev.edge))
    return MapStates(graphs, dist, pred, np.array(changes, dtype=np.int64).reshape(-1, 4), ambiguous)


def pack_states(ms: MapStates, strategy: str, params: Any, n_agents: int, speed: float
                ) -> tuple[np.ndarray, ...]:
    """``(map_i, ms_indptr, ms_off, ms_indices, ms_lengths, ms_den, ms_nh, ms_dist, ms_par)``;
    ``ms_par`` per state: expiry bound, G1, G2, log scale (SEBS), mean edge length."""
    n = ms.graphs[0].n_vertices
    s_count = len(ms.graphs)
    indptr = np.stack([np.asarray(g.indptr, dtype=np.int64) for g in ms.graphs])
    off = np.concatenate([[0], np.cumsum([len(g.indices) for g in ms.graphs])]).astype(np.int64)
    indices = np.concatenate([np.asarray(g.indices, dtype=np.int64) for g in ms.graphs])
    lengths = np.concatenate([np.asarray(g.lengths, dtype=np.float64) for g in ms.graphs])
    nh = np.stack([np.ascontiguousarray(p.T, dtype=np.int32) for p in ms.pred])
    dist = np.stack([np.asarray(d, dtype=np.float64) for d in ms.dist])
    par = np.zeros((s_count, N_PAR))
    den = np.zeros(len(indices))
    ttl = getattr(params, "intent_ttl", None)
    for s, g in enumerate(ms.graphs):
        par[s, 4] = g.mean_edge_length
        if ttl is not None:
            shortest = float(g.lengths.min()) / float(speed) if len(g.lengths) else 1.0
            par[s, 0] = ttl * max(1.0, shortest)
        if strategy == "sebs":
            from mrpatrol.strategies.bayes import BayesRule

            rule = BayesRule(params, g, n_agents)
            par[s, 1:4] = rule.G1, rule.G2, rule.log_scale
            den[off[s]:off[s + 1]] = [c for row in rule.denominators for c in row]
    assert nh.shape == (s_count, n, n)
    return ms.changes, indptr, off, indices, lengths, den, nh, dist, par


def no_states() -> tuple[np.ndarray, ...]:
    """The arrays of a run without map events (one signature for every run)."""
    z1 = np.zeros(0, dtype=np.int64)
    return (np.zeros((0, 4), dtype=np.int64), np.zeros((0, 0), dtype=np.int64), z1, z1, np.zeros(0),
            np.zeros(0), np.zeros((0, 0, 0), dtype=np.int32), np.zeros((0, 0, 0)), np.zeros((0, N_PAR)))
