"""Map events (close / open / slow) for the compiled kernel: every map state's arrays, packed.

Under ``graph_knowledge="global"`` every robot's map is the true map, so a run passes
through a known sequence of map states — one per map event, in application order
(:class:`~mrpatrol.sim.world.WorldMap`). For each distinct state this packs what the
kernel reads of its view: the CSR (closed edges removed, slowed lengths scaled), the
next hops of ``OpenWorld._motion`` (``view.paths.next_hop``, i.e. the transposed
predecessor matrix; negative when unreachable), the distances (``IntentExpiry.lifetime``
of an announced edge that closed) and, for SEBS, the :class:`~mrpatrol.strategies.bayes.BayesRule`
of the view and the expiry bound of ``IntentExpiry.set_graph``, and for MNS and SUNS the
view's mean edge length (SUNS's edge features) and each vertex's finite eccentricity (δ);
the kernel copies a state into its working arrays when its event fires and derives the
neural strategies' tables from its distances
(:func:`~mrpatrol.sim.compiled.mapkernel.load_neural`).

Under ``graph_knowledge="local"`` each robot knows its own map state, which copies the
true state of the edges at a vertex when it departs from it (``"shared"``: and what it
hears in the ``map`` messages of the others): :func:`solve_local` packs every combination
of the changed edges' states (the kernel keeps each robot's state index and loads a
robot's state before its callbacks and routes).

Shortest-path ties: the engine repairs a new view's tables from the nearest state solved
so far (``ShortestPaths.derive``), which state that is depends on when views are first
used; distances are the same either way, predecessors may differ between equal paths.
:func:`solve` repairs each state from every earlier one (:func:`solve_local`: from every
other one) and the run is compiled only when all agree (else it falls back, with that
reason).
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
#: the most map states local knowledge may combine (:func:`solve_local` checks every pair)
MAX_LOCAL_STATES = 16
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
    """:func:`_solve`, kept for the last few (graph, map events) pairs (:func:`_memo`)."""
    return _memo("global", graph, events, _solve)


def _memo(kind: str, graph: PatrolGraph, events: Sequence[Any], fn: Any) -> Any:
    """``fn(graph, events)``, kept for the last few (graph, map events) pairs: every compiled
    run with map events solves them twice (the support check, then the run)."""
    key = (kind, id(graph), tuple((e.kind, float(e.at), tuple(e.edge), float(getattr(e, "factor", 1.0)))
                                  for e in map_events(events)))
    hit = _MEMO.get(key)
    if hit is not None and hit[0] is graph:
        return hit[1]
    out = fn(graph, events)
    if len(_MEMO) >= 8:
        _MEMO.pop(next(iter(_MEMO)))
    _MEMO[key] = (graph, out)
    return out


def _solve(graph: PatrolGraph, events: Sequence[Any]) -> MapStates:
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


#: the last few results of :func:`solve` and :func:`solve_local` (:func:`_memo`)
_MEMO: dict[Any, tuple[PatrolGraph, Any]] = {}


def solve_local(graph: PatrolGraph, events: Sequence[Any], shared: bool = False
                ) -> tuple[MapStates, np.ndarray]:
    """:func:`_solve_local`, kept for the last few (graph, map events) pairs (its pairwise
    tie check is the costly part)."""
    return _memo("shared" if shared else "local", graph, events,
                 lambda g, ev: _solve_local(g, ev, shared))


def _solve_local(graph: PatrolGraph, events: Sequence[Any], shared: bool
                 ) -> tuple[MapStates, np.ndarray]:
    """The map states robots can know under ``graph_knowledge="local"`` (or ``"shared"``:
    ``shared``), and the changed edges.

    A robot's map copies the true state of an edge when it sees it, so each changed edge
    holds one of the states it takes during the run: the known maps are combinations of
    those, numbered in mixed radix (edge ``i`` in order of first change, its states in order
    of appearance, the map's own first: state ``s`` gives edge ``i`` the state
    ``(s // radix_i) % count_i``; 0 is the map itself). Returns the states (``changes``
    index the true state among them) and ``(u, v, radix, count, shared)`` per changed edge
    (a robot that shares what it sees tells the others the same states).

    The tables of each state are the ones a full solve gives; ``ambiguous`` is set when a
    repair from any other state (the engine repairs from whichever solved state is nearest,
    which depends on what the robots learned when) would give other tables.
    """
    from itertools import product

    from mrpatrol.sim.world import WorldMap, _with

    wm = WorldMap(graph)
    values: dict[tuple[int, int], list[tuple[bool, float]]] = {}
    true_states = []
    for ev in map_events(events):
        wm.apply(ev.kind, ev.edge, getattr(ev, "factor", 1.0))
        e = tuple(ev.edge)
        vals = values.setdefault(e, [(False, 1.0)])
        if wm.edge_state(e) not in vals:
            vals.append(wm.edge_state(e))
        true_states.append((wm.state, ev.kind == "close", *e))
    edges = list(values)
    counts = [len(values[e]) for e in edges]
    radix = np.cumprod([1, *counts[:-1]])
    states, graphs, dist, pred = [], [], [], []
    for digits in product(*[range(c) for c in reversed(counts)]):  # state index order
        digits = digits[::-1]
        st = frozenset()
        for e, d in zip(edges, digits, strict=True):
            st = _with(st, e, values[e][d])
        g = graph if not st else wm._build(st)
        d, pr = g.paths._dense
        states.append(st)
        graphs.append(g)
        dist.append(d)
        pred.append(pr)
    ambiguous = -1
    for q, st in enumerate(states):
        for p, other in enumerate(states):
            if p == q or ambiguous >= 0:
                continue
            g = wm._build(st)
            od, nd = dict(other), dict(st)
            changed = [(u, v, wm._length(other, (u, v)), wm._length(st, (u, v)))
                       for (u, v) in sorted(od.keys() | nd.keys()) if od.get((u, v)) != nd.get((u, v))]
            g.paths.derive(graphs[p].paths, changed)
            d, pr = g.paths._dense
            if not (np.array_equal(pr, pred[q]) and np.array_equal(d, dist[q])):
                ambiguous = q
    changes = [(states.index(st), closes, u, v) for st, closes, u, v in true_states]
    table = np.array([(u, v, r, c, shared)
                      for (u, v), r, c in zip(edges, radix.tolist(), counts, strict=True)],
                     dtype=np.int64).reshape(-1, 5)
    return (MapStates(graphs, dist, pred, np.array(changes, dtype=np.int64).reshape(-1, 4), ambiguous),
            table)


def local_state_count(events: Sequence[Any]) -> int:
    """How many map states :func:`solve_local` would build (before building them)."""
    seen: dict[tuple[int, int], set] = {}
    state: dict[tuple[int, int], tuple[bool, float]] = {}
    for ev in map_events(events):
        e = tuple(ev.edge)
        closed, f = state.get(e, (False, 1.0))
        if ev.kind == "close":
            closed = True
        elif ev.kind == "open":
            closed = False
        else:
            f = float(ev.factor)
        state[e] = (closed, f)
        seen.setdefault(e, {(False, 1.0)}).add((closed, f))
    return int(np.prod([len(v) for v in seen.values()])) if seen else 1


def pack_states(ms: MapStates, strategy: str, params: Any, n_agents: int, speed: float,
                edges: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """``(map_i, ms_indptr, ms_off, ms_indices, ms_lengths, ms_den, ms_nh, ms_dist, ms_par,
    ms_edges)``; ``ms_edges``: the changed edges of local or shared knowledge (:func:`solve_local`),
    or none;
    ``ms_par`` per state: expiry bound, G1, G2, log scale (SEBS), mean edge length, then
    (MNS, SUNS) each vertex's finite eccentricity."""
    n = ms.graphs[0].n_vertices
    s_count = len(ms.graphs)
    indptr = np.stack([np.asarray(g.indptr, dtype=np.int64) for g in ms.graphs])
    off = np.concatenate([[0], np.cumsum([len(g.indices) for g in ms.graphs])]).astype(np.int64)
    indices = np.concatenate([np.asarray(g.indices, dtype=np.int64) for g in ms.graphs])
    lengths = np.concatenate([np.asarray(g.lengths, dtype=np.float64) for g in ms.graphs])
    nh = np.stack([np.ascontiguousarray(p.T, dtype=np.int32) for p in ms.pred])
    dist = np.stack([np.asarray(d, dtype=np.float64) for d in ms.dist])
    neural = strategy in ("mns", "suns")
    par = np.zeros((s_count, N_PAR + (n if neural else 0)))
    den = np.zeros(len(indices))
    ttl = getattr(params, "intent_ttl", None)
    for s, g in enumerate(ms.graphs):
        par[s, 4] = g.mean_edge_length
        if neural:  # δ on this view (a joiner, distance_norm="current"): NeuralStrategy._eccentricity
            from mrpatrol.strategies.open_world import finite_eccentricity

            par[s, N_PAR:] = [finite_eccentricity(g, v) for v in range(n)]
        if ttl is not None:
            shortest = float(g.lengths.min()) / float(speed) if len(g.lengths) else 1.0
            par[s, 0] = ttl * max(1.0, shortest)
        if strategy == "sebs":
            from mrpatrol.strategies.bayes import BayesRule

            rule = BayesRule(params, g, n_agents)
            par[s, 1:4] = rule.G1, rule.G2, rule.log_scale
            den[off[s]:off[s + 1]] = [c for row in rule.denominators for c in row]
    assert nh.shape == (s_count, n, n)
    return ms.changes, indptr, off, indices, lengths, den, nh, dist, par, (_no_edges() if edges is None
                                                                           else edges)


def no_states() -> tuple[np.ndarray, ...]:
    """The arrays of a run without map events (one signature for every run)."""
    z1 = np.zeros(0, dtype=np.int64)
    return (np.zeros((0, 4), dtype=np.int64), np.zeros((0, 0), dtype=np.int64), z1, z1, np.zeros(0),
            np.zeros(0), np.zeros((0, 0, 0), dtype=np.int32), np.zeros((0, 0, 0)), np.zeros((0, N_PAR)),
            _no_edges())


def _no_edges() -> np.ndarray:
    return np.zeros((0, 5), dtype=np.int64)
