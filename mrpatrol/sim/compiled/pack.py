"""Graph, team and strategy → the plain arrays the compiled kernel reads.

Everything here is computed the way the Python engine and the strategies compute it, so
the kernel starts from the very same numbers: shortest distances from the dense matrix
(graphs up to :data:`~mrpatrol.graph.paths.DENSE_LIMIT` vertices) or from the same bounded
Dijkstra :meth:`ShortestPaths.within` runs (larger graphs, :func:`ball_distances`), the
direct-edge rule of ``Engine._direct_ok``, the network weights as the strategies load
them, SEBS's gain denominators from :class:`~mrpatrol.strategies.bayes.BayesRule`, and
each robot's random streams from the engine's SeedSequence spawn.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from mrpatrol.graph.core import PatrolGraph
from mrpatrol.sim.compiled.dijkstra import ball_distances, two_hop_distances
from mrpatrol.sim.compiled.rng import mt_state, pcg_state

#: strategy codes of the kernel
RANDOM, CR, SEBS, MNS, SUNS = 0, 1, 2, 3, 4
CBLS = 5
VNS = 6
CODES = {"random": RANDOM, "cr": CR, "sebs": SEBS, "mns": MNS, "suns": SUNS, "cbls": CBLS, "vns": VNS}
#: the neural strategies (NeuralStrategy's beliefs, intentions and long-range modes)
NEURAL = (MNS, SUNS, VNS)
#: MNS activations: the unrolled three-neuron C++ form, the C++ loop, Flux's max(αz, z)
ACT_CPP3, ACT_CPP, ACT_JULIA = 0, 1, 2
#: long-range modes of the neural strategies: never, always (one robot), when nobody heard
LONG_NEVER, LONG_ALWAYS, LONG_UNHEARD = 0, 1, 2


@dataclass
class Packed:
    """The kernel's inputs for one run (see :func:`pack`)."""

    code: int
    graph: dict[str, np.ndarray]
    team: dict[str, np.ndarray]
    fpar: np.ndarray
    ipar: np.ndarray
    net: dict[str, np.ndarray] = field(default_factory=dict)


def _empty2(dtype: Any = np.float64) -> np.ndarray:
    return np.zeros((0, 0), dtype=dtype)


def plain(a: np.ndarray, dtype: Any) -> np.ndarray:
    """``a`` as a writable C-contiguous array of ``dtype`` (copied only when it is not):
    the kernel then has one signature, compiled once, whatever the graph's arrays' flags."""
    a = np.asarray(a)
    if a.dtype != dtype or not a.flags.c_contiguous or not a.flags.writeable:
        a = np.array(a, dtype=dtype, order="C")
    return a


def graph_arrays(graph: PatrolGraph, code: int, need_dense: bool) -> dict[str, np.ndarray]:
    """CSR arrays, per-arc shortest distance to the neighbour and direct-edge flag, the
    hop table of the arcs that are not shortest paths, and what the strategy reads."""
    indptr = plain(graph.indptr, np.int64)
    indices = plain(graph.indices, np.int64)
    lengths = plain(graph.lengths, np.float64)
    n = graph.n_vertices
    paths = graph.paths
    rows = np.repeat(np.arange(n), np.diff(indptr))
    dense = paths.dense
    dmat = paths.matrix if dense else None
    if dense:
        nbdist = np.ascontiguousarray(dmat[rows, indices])
    else:
        nbdist = ball_distances(indptr, indices, lengths)
    direct = lengths <= nbdist * (1 + 1e-12)
    hop_keys, hop_vals = _hop_table(graph, indptr, indices, direct)
    out = {"indptr": indptr, "indices": indices, "lengths": lengths,
           "positions": plain(graph.positions, np.float64),
           "nbdist": nbdist, "direct": direct, "hop_keys": hop_keys, "hop_vals": hop_vals,
           "dmat": plain(dmat, np.float64) if (dense and need_dense) else _empty2(),
           "two_off": np.zeros(0, np.int64), "two_d": np.zeros(0), "efeat": np.zeros(0)}
    if code == SUNS:
        out["two_off"] = np.concatenate([[0], np.cumsum(np.diff(indptr)[indices])]).astype(np.int64)
        if dense:
            # for arc c→i, D(c, j) for each arc i→j
            deg = np.diff(indptr)
            cnt = deg[indices]
            c_rep = np.repeat(rows, cnt)
            q = np.concatenate([np.arange(indptr[i], indptr[i + 1]) for i in indices.tolist()]) \
                if len(indices) else np.zeros(0, np.int64)
            out["two_d"] = np.ascontiguousarray(dmat[c_rep, indices[q]])
        else:
            out["two_d"] = two_hop_distances(indptr, indices, lengths, out["two_off"])
        # e_ij / mean edge, as SUNS's LocalViews.two_hop computes it (lens[i][j] / m)
        out["efeat"] = lengths / graph.mean_edge_length
    return out


def _graph_memo(graph: PatrolGraph, key: str) -> dict[Any, Any] | None:
    """A dict kept on ``graph`` (:meth:`PatrolGraph.cache`) for what this module derives
    from its arrays, valid while the graph holds the same read-only array objects: a
    graph given new arrays gets an empty one; None (nothing cached) while any of its
    arrays is writable, since they could then change in place."""
    arrays = (graph.indptr, graph.indices, graph.lengths, graph.positions)
    if any(a.flags.writeable for a in arrays):
        return None
    held = graph.cache(f"compiled:{key}", lambda: [None, {}])
    owner = held[0]
    if owner is None or any(a is not b for a, b in zip(owner, arrays, strict=True)):
        held[0], held[1] = arrays, {}
    return held[1]


def cached_graph_arrays(graph: PatrolGraph, code: int, need_dense: bool) -> dict[str, np.ndarray]:
    """:func:`graph_arrays`, computed once per graph (and strategy code and dense flag) in a
    process: a sweep worker runs many scenarios on each map.

    Kept on the graph by :func:`_graph_memo` (recomputed for new or writable arrays). The
    kernel never writes the graph's arrays (tests/test_compiled_pack_cache.py checks it),
    so runs share them; the returned dict is a new one each call.
    """
    memo = _graph_memo(graph, "graph_arrays")
    if memo is None:
        return graph_arrays(graph, code, need_dense)
    key = (code, bool(need_dense))
    if key not in memo:
        memo[key] = graph_arrays(graph, code, need_dense)
    return dict(memo[key])


def _hop_table(graph: PatrolGraph, indptr: np.ndarray, indices: np.ndarray,
               direct: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Next hops ``(u, goal) → vertex`` along the routes of the arcs whose direct edge is
    not a shortest path, following the engine's rule at every vertex on the way (the goal
    directly if that edge is a shortest path, else ``paths.next_hop``)."""
    bad = np.flatnonzero(~direct)
    if not len(bad):
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    n = graph.n_vertices
    rows = np.repeat(np.arange(n), np.diff(indptr))
    table: dict[int, int] = {}
    paths = graph.paths
    for arc in bad.tolist():
        u, w = int(rows[arc]), int(indices[arc])
        while u != w:
            lo, hi = int(indptr[u]), int(indptr[u + 1])
            k = lo + int(np.searchsorted(indices[lo:hi], w))
            if k < hi and indices[k] == w and direct[k]:
                nxt = w
            else:
                nxt = paths.next_hop(u, w)
                table[u * n + w] = nxt
            u = nxt
    keys = np.array(sorted(table), dtype=np.int64)
    return keys, np.array([table[k] for k in keys.tolist()], dtype=np.int64)


def eccentricities(graph: PatrolGraph, vertices: np.ndarray) -> np.ndarray:
    """``paths.eccentricity(v)`` for each vertex (δ of the neural strategies); on large
    graphs from compiled full Dijkstra searches (the same distances as the csgraph rows
    ``ShortestPaths`` computes, see :mod:`.dijkstra`)."""
    if graph.paths.dense or len(vertices) == 0:
        return np.array([graph.paths.eccentricity(int(v)) for v in vertices.tolist()], dtype=np.float64)
    from mrpatrol.sim.compiled.dijkstra import eccentricities as ecc

    memo = _graph_memo(graph, "eccentricities")  # each vertex's search once per graph
    known = {} if memo is None else memo
    todo = np.array([v for v in vertices.tolist() if v not in known], dtype=np.int64)
    if len(todo):
        found = ecc(plain(graph.indptr, np.int64), plain(graph.indices, np.int64),
                    plain(graph.lengths, np.float64), todo)
        known.update(zip(todo.tolist(), found.tolist(), strict=True))
    return np.array([known[v] for v in vertices.tolist()], dtype=np.float64)


def team_arrays(n_agents: int, seed: int, starts: list[int], n_joins: int = 0) -> dict[str, np.ndarray]:
    """The engine's random streams (SeedSequence spawn: motion, comm, one per robot), then
    those of the ``n_joins`` robots that join (:func:`.world.join_streams`).

    The initial team's start states depend on ``(n_agents, seed)`` only and are kept per
    process (a sweep repeats each seed for every strategy and loss); the kernel advances
    the states in place, so every call returns fresh copies."""
    mt, pcg = _streams(n_agents, seed)
    if n_joins:
        from mrpatrol.sim.compiled.world import join_streams

        pcg = np.concatenate([pcg, np.stack([pcg_state(g) for g in join_streams(seed, n_agents, n_joins)])])
    return {"starts": np.asarray(starts, dtype=np.int64), "mt": mt.copy(), "pcg": pcg.copy()}


@lru_cache(maxsize=256)
def _streams(n_agents: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    ss = np.random.SeedSequence(seed)
    _motion_ss, comm_ss, *agent_ss = ss.spawn(2 + n_agents)
    mt = mt_state(random.Random(int(comm_ss.generate_state(1)[0])))
    pcg = np.stack([pcg_state(np.random.default_rng(s)) for s in agent_ss])
    mt.setflags(write=False)
    pcg.setflags(write=False)
    return mt, pcg


# indices into fpar / ipar
F_SPEED, F_DURATION, F_LOSS, F_RANGE2, F_DELAY, F_PENALTY, F_TTL, F_BOUND, F_G1, F_G2, \
    F_LOGK, F_C0, F_C1, F_SLOPE, F_OB1, F_OB2 = range(16)
I_PER_MESSAGE, I_HAS_RANGE, I_HAS_TTL, I_NORM_CURRENT, I_LONG, I_ACT, I_UNHEARD = range(7)
# CBLS: lookahead_weight, h_init, h_min, h_max; averages == "fork", reward == "counts"
F_CB_W1, F_CB_H0, F_CB_HMIN, F_CB_HMAX = range(16, 20)
I_CB_FORK, I_CB_COUNTS = range(7, 9)
# VNS: 1 + margin, the slack of the robot's Voronoi cell (decide_vns); the mean edge
# length, and VNS.poor_radio's POOR_DELIVERY and POOR_MIN_ANNOUNCEMENTS
F_VNS_SLACK, F_VNS_MEAN_EDGE, F_VNS_POOR, F_VNS_POOR_MIN, F_VNS_SILENT = range(20, 25)
I_VNS_TERRITORIES = 9  # VNSParams.territories
N_F, N_I = 25, 10


def pack(graph: PatrolGraph, strategy: str, params: Any, n_agents: int, starts: list[int],
         *, duration: float, seed: int, speed: float, loss: float, loss_mode: str,
         comm_range: float | None, delay: float, join_vertices: Sequence[int] = ()) -> Packed:
    """Everything the kernel needs for one run. ``params``: the strategy's parsed Params;
    ``join_vertices``: where robots join (open world), in application order."""
    code = CODES[strategy]
    fpar = np.zeros(N_F)
    ipar = np.zeros(N_I, dtype=np.int64)
    fpar[F_SPEED], fpar[F_DURATION], fpar[F_LOSS], fpar[F_DELAY] = speed, duration, loss, delay
    fpar[F_RANGE2] = 0.0 if comm_range is None else comm_range * comm_range
    ipar[I_PER_MESSAGE] = loss_mode == "per_message"
    ipar[I_HAS_RANGE] = comm_range is not None
    net: dict[str, np.ndarray] = {}
    need_dense = False
    if code in NEURAL:
        net, need_dense = _neural(graph, strategy, params, n_agents, fpar, ipar)
    if code in (*NEURAL, SEBS, CBLS):
        ttl = params.intent_ttl
        ipar[I_HAS_TTL] = ttl is not None
        if ttl is not None:
            shortest = float(graph.lengths.min()) / float(speed)
            fpar[F_TTL], fpar[F_BOUND] = ttl, ttl * max(1.0, shortest)
    g = cached_graph_arrays(graph, code, need_dense)
    if code == SEBS:
        net = _sebs(graph, params, n_agents, fpar)
    if code == CBLS:
        net = _cbls(graph, params, fpar, ipar)
    if code in NEURAL:
        which = (np.arange(graph.n_vertices) if ipar[I_NORM_CURRENT]
                 else np.asarray([*starts, *join_vertices], dtype=np.int64))
        ecc = eccentricities(graph, np.unique(which))
        full = np.zeros(graph.n_vertices)
        full[np.unique(which)] = ecc
        net["ecc"] = full
    return Packed(code, g, team_arrays(n_agents, seed, starts, len(join_vertices)), fpar, ipar, net)


def _neural(graph: PatrolGraph, strategy: str, params: Any, n_agents: int,
            fpar: np.ndarray, ipar: np.ndarray) -> tuple[dict[str, np.ndarray], bool]:
    from mrpatrol.strategies.neural import resolve_weights

    fpar[F_PENALTY] = float(params.intention_penalty)
    ipar[I_NORM_CURRENT] = params.distance_norm == "current"
    if n_agents == 1:
        ipar[I_LONG] = LONG_ALWAYS
    elif params.long_range == "no_intentions":
        ipar[I_LONG] = LONG_UNHEARD
    ipar[I_UNHEARD] = params.long_range == "no_intentions"  # for the robots joining a lone one
    if strategy == "vns":
        return _vns(graph, params, n_agents, fpar, ipar), True
    model = "mns" if strategy == "mns" else "sun"
    w = resolve_weights(params.weights, model, strategy)
    net: dict[str, np.ndarray] = {}
    if strategy == "mns":
        neurons = np.array([(n.a, n.b, n.alpha) for n in w.neurons], dtype=np.float64).reshape(-1, 3)
        act = params.activation
        ipar[I_ACT] = (ACT_CPP3 if len(neurons) == 3 else ACT_CPP) if act == "cpp" else ACT_JULIA
        net["neurons"] = neurons
    else:
        net["f1"] = _mlp_rows(w.f1_hidden, w.f1_out)
        net["f2"] = _mlp_rows(w.f2_hidden, w.f2_out)
        fpar[F_C0], fpar[F_C1], fpar[F_SLOPE] = w.c0, w.c1, w.slope
        fpar[F_OB1] = w.f1_out.bias[0] if w.f1_out.bias else 0.0
        fpar[F_OB2] = w.f2_out.bias[0] if w.f2_out.bias else 0.0
    return net, ipar[I_LONG] != LONG_NEVER


def _vns(graph: PatrolGraph, params: Any, n_agents: int, fpar: np.ndarray,
         ipar: np.ndarray) -> dict[str, np.ndarray]:
    """VNS's network as rows ``(a, b, g, alpha)`` (in ``neurons``), its cell slack ``1 + margin``,
    the poor-radio rule's numbers, ``nh``, the next hops along ``paths.path`` (the dense
    predecessor matrix transposed, in the map-state table's layout,
    :func:`.mapstates.pack_states`), ``territory``, each vertex's part of
    :func:`~mrpatrol.strategies.territories.territories` for the initial team, and
    ``territory_gaps``, the distances between the parts' centres."""
    from mrpatrol.models.vns_weights import VNSNetwork, resolve_vns_weights
    from mrpatrol.strategies.territories import territories, territory_gaps
    from mrpatrol.strategies.vns import POOR_DELIVERY, POOR_MIN_ANNOUNCEMENTS, SILENT_INTERVALS

    net = VNSNetwork(resolve_vns_weights(params.weights))
    fpar[F_VNS_SLACK] = 1.0 + net.margin  # VNS._slack
    fpar[F_VNS_MEAN_EDGE] = graph.mean_edge_length
    fpar[F_VNS_POOR], fpar[F_VNS_POOR_MIN] = POOR_DELIVERY, POOR_MIN_ANNOUNCEMENTS
    fpar[F_VNS_SILENT] = SILENT_INTERVALS
    ipar[I_VNS_TERRITORIES] = bool(params.territories)
    neurons = np.array([(u.a, u.b, u.g, u.alpha) for u in net.weights.neurons], dtype=np.float64)
    return {"neurons": neurons.reshape(-1, 4), "nh": next_hops(graph),
            "territory": territories(graph, n_agents).copy(),
            "territory_gaps": territory_gaps(graph, n_agents).copy()}


def next_hops(graph: PatrolGraph) -> np.ndarray:
    """``(1, N, N)`` int32: ``[0, u, target]`` is the vertex after ``u`` on ``paths.path(u,
    target)`` (dense graphs; kept per graph)."""
    def build() -> np.ndarray:  # writable, as every kernel array (one signature); never written
        return np.array(graph.paths._dense[1].T, dtype=np.int32, order="C")[None]

    memo = _graph_memo(graph, "next_hops")
    if memo is None:
        return build()
    if "nh" not in memo:
        memo["nh"] = build()
    return memo["nh"]


def _mlp_rows(hidden: Any, out: Any) -> np.ndarray:
    """Rows ``(w_0, …, w_{in-1}, bias, w_out)`` per hidden unit, as ``_scalar_mlp`` has them."""
    hb = hidden.bias or [0.0] * hidden.n_out
    return np.array([(*w, b, wo) for w, b, wo in zip(hidden.W, hb, out.W[0], strict=True)],
                    dtype=np.float64)


def _sebs(graph: PatrolGraph, params: Any, n_agents: int, fpar: np.ndarray) -> dict[str, np.ndarray]:
    from mrpatrol.strategies.bayes import BayesRule
    from mrpatrol.strategies.sebs import intention_factors

    rule = BayesRule(params, graph, n_agents)
    fpar[F_G1], fpar[F_G2], fpar[F_LOGK] = rule.G1, rule.G2, rule.log_scale
    den = np.fromiter((c for row in rule.denominators for c in row), dtype=np.float64,
                      count=len(graph.indices))
    return {"den": den, "factors": np.asarray(intention_factors(n_agents), dtype=np.float64)}


def _cbls(graph: PatrolGraph, params: Any, fpar: np.ndarray, ipar: np.ndarray) -> dict[str, np.ndarray]:
    """CBLS's constants, and its tie-break costs (``arc_costs(graph, "ps")``, CSR order) in
    ``den``, the kernel's per-arc strategy array."""
    from mrpatrol.strategies.costs import arc_costs

    fpar[F_CB_W1], fpar[F_CB_H0] = float(params.lookahead_weight), float(params.h_init)
    fpar[F_CB_HMIN], fpar[F_CB_HMAX] = float(params.h_min), float(params.h_max)
    ipar[I_CB_FORK] = params.averages == "fork"
    ipar[I_CB_COUNTS] = params.reward == "counts"
    costs = np.fromiter((c for row in arc_costs(graph, "ps") for c in row), dtype=np.float64,
                        count=len(graph.indices))
    return {"den": costs}
