"""Partitions for MSP: k connected parts whose patrol tours are about equally long.

MSP (Portugal & Rocha 2010, "MSP algorithm: multi-robot patrolling based on territory
allocation using balanced graph partitioning") splits the graph with METIS and gives each
robot one part to cycle. A robot's idleness period is its part's tour length, so the
team is only as good as its longest tour. Two stages:

1. **METIS** (``pymetis``), contiguous parts, with vertex weight = half the length of
   the edges at the vertex (a part's tour walks roughly its edges, so equal weights mean
   roughly equal tours) and edge weight ∝ 1 / length (long corridors are cheap to cut).
   A few METIS settings (k-way / recursive bisection × imbalance tolerance) are tried and
   the partition with the shortest longest tour is kept.
2. **Refinement by tour length**: repeatedly move one boundary vertex out of the part
   with the longest tour into an adjacent part, whenever that lowers the objective
   (longest tour, then the sum of tours). Candidate moves are ranked by an exact cheap
   bound — drop the vertex from its tour by a shortcut, insert it into the other tour at
   the cheapest place, both real tours — and checked with LKH; parts stay connected and
   non-empty. It stops when no move helps or after ``max_moves``.

Mixed teams: with per-part capacities (the robots' speeds) both stages balance cycle *time*,
``length / speed`` — METIS gets the speeds as target part weights, the refinement moves
vertices out of the part with the longest cycle time.

Tours are TSP tours on the metric closure (:mod:`mrpatrol.strategies.tours`), so a
robot may cut through a neighbouring part on its way between two of its own vertices.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

import numpy as np

from mrpatrol.graph.core import PatrolGraph
from mrpatrol.strategies.tours import Tour, canonical, quiet_c_output, require, solve_order

Objective = tuple[float, float]


def _cycle_length(order: list[int], dist: Callable[[int, int], float]) -> float:
    n = len(order)
    if n < 2:
        return 0.0
    return sum(dist(order[j], order[(j + 1) % n]) for j in range(n))


def _component(start: int, vertices: set[int], adjacency: list[tuple[int, ...]]) -> set[int]:
    seen = {start}
    stack = [start]
    while stack:
        u = stack.pop()
        for w in adjacency[u]:
            if w in vertices and w not in seen:
                seen.add(w)
                stack.append(w)
    return seen


def _connected(vertices: set[int], adjacency: list[tuple[int, ...]]) -> bool:
    if not vertices:
        return False
    return len(_component(next(iter(vertices)), vertices, adjacency)) == len(vertices)


def make_contiguous(parts: list[set[int]], adjacency: list[tuple[int, ...]]) -> list[set[int]]:
    """Keep each part's largest component; hand every other component to the adjacent part
    it has most edges to (lowest index on ties). METIS's ``contig`` option is best effort.
    Each hand-over merges a component into another, so this terminates."""
    parts = [set(p) for p in parts]
    changed = True
    while changed:
        changed = False
        for i in range(len(parts)):
            rest = set(parts[i])
            comps = []
            while rest:
                c = _component(min(rest), parts[i], adjacency)
                comps.append(c)
                rest -= c
            if len(comps) < 2:
                continue
            comps.sort(key=lambda c: (-len(c), min(c)))
            owner = {v: j for j, p in enumerate(parts) for v in p}
            for c in comps[1:]:
                links: dict[int, int] = {}
                for u in c:
                    for w in adjacency[u]:
                        j = owner[w]
                        if j != i:
                            links[j] = links.get(j, 0) + 1
                j = min(links, key=lambda j: (-links[j], j))
                parts[i] -= c
                parts[j] |= c
                for u in c:
                    owner[u] = j
            changed = True
    return parts


def base_vertex_weights(graph: PatrolGraph) -> np.ndarray:
    """Half the length of the edges at each vertex, in units of the mean edge length."""
    half = np.add.reduceat(graph.lengths, graph.indptr[:-1]) / 2
    return half / float(graph.lengths.mean())


def metis_parts(graph: PatrolGraph, k: int, weights: np.ndarray, *, ufactor: int = 30,
                targets: list[float] | None = None) -> list[set[int]]:
    """One contiguous k-way METIS partition (some parts may come back empty on tiny graphs).

    ``weights`` are relative vertex weights (scaled to integers here); ``targets`` the
    parts' shares of the total weight (default equal; mixed teams). METIS is not
    asked what it cannot do: one part is the whole graph, and with at least as many
    parts as vertices each vertex is a part (the rest empty).
    """
    n = graph.n_vertices
    if k < 1:
        raise ValueError(f"metis_parts: need k >= 1, got {k}")
    if k == 1:
        return [set(range(n))]
    if k >= n:
        return [{v} for v in range(n)] + [set() for _ in range(k - n)]
    pymetis = require("pymetis", "the msp partition")
    lens = graph.lengths
    eweights = np.maximum(1, np.rint(100 * float(lens.mean()) / lens)).astype(int).tolist()
    vweights = np.maximum(1, np.rint(100 * weights / weights.mean())).astype(int).tolist()
    opts = pymetis.Options(contig=1, ufactor=ufactor, seed=0)
    adj = pymetis.CSRAdjacency(adj_starts=graph.indptr.tolist(), adjacent=graph.indices.tolist())
    with quiet_c_output():  # METIS prints "***Cannot bisect ..." on tiny sub-problems
        res = pymetis.part_graph(k, adj, vweights=vweights, eweights=eweights, options=opts,
                                 tpwgts=targets)
    parts: list[set[int]] = [set() for _ in range(k)]
    for v, p in enumerate(res.vertex_part):
        parts[p].add(v)
    return parts


class _Balancer:
    """Holds parts with their tours and improves the (longest, total) tour length."""

    def __init__(self, graph: PatrolGraph, runs: int, capacities: list[float] | None = None) -> None:
        self.graph = graph
        self.runs = runs
        #: each part's capacity (its robot's speed; None: all equal): the objective is the
        #: longest cycle *time*, length / capacity
        self.cap = capacities
        self.dist = graph.paths.distance
        self.adj = graph.adjacency
        self._memo: dict[frozenset[int], tuple[list[int], float]] = {}

    def tour(self, vertices: Iterable[int]) -> tuple[list[int], float]:
        key = frozenset(vertices)
        hit = self._memo.get(key)
        if hit is None:
            order = solve_order(self.graph, sorted(key), self.runs)
            hit = self._memo[key] = (order, _cycle_length(order, self.dist))
        return hit

    def objective(self, lengths: list[float]) -> Objective:
        if self.cap is None:
            return max(lengths), sum(lengths)
        return max(ln / c for ln, c in zip(lengths, self.cap, strict=True)), sum(lengths)

    def load(self, lengths: list[float]) -> list[float]:
        """Each part's cycle time (length / capacity; the length with equal capacities)."""
        return lengths if self.cap is None else [ln / c for ln, c in zip(lengths, self.cap, strict=True)]

    def repair(self, parts: list[set[int]]) -> list[set[int]]:
        """Fill empty parts with a vertex from the largest part that stays connected."""
        parts = [set(p) for p in parts]
        for empty in [i for i, p in enumerate(parts) if not p]:
            donor = max(range(len(parts)), key=lambda i: (len(parts[i]), -i))
            for v in sorted(parts[donor]):
                rest = parts[donor] - {v}
                if _connected(rest, self.adj):
                    parts[donor] = rest
                    parts[empty] = {v}
                    break
        return parts

    def reweighted(self, k: int, rounds: int) -> list[set[int]]:
        """METIS, re-run with the weights of each part scaled by its tour length over the
        mean (square root, clamped to [0.5, 2]); the best partition seen is kept."""
        weights = base_vertex_weights(self.graph)
        best: tuple[Objective, list[set[int]]] | None = None
        seen: set[frozenset[frozenset[int]]] = set()
        for _ in range(max(1, rounds)):
            targets = None if self.cap is None else [c / sum(self.cap) for c in self.cap]
            parts = self.repair(make_contiguous(metis_parts(self.graph, k, weights, targets=targets),
                                                self.adj))
            key = frozenset(frozenset(p) for p in parts)
            if key in seen:  # the weights have settled on a partition already tried
                break
            seen.add(key)
            lengths = [self.tour(p)[1] for p in parts]
            obj = self.objective(lengths)
            if best is None or obj < best[0]:
                best = (obj, parts)
            loads = self.load(lengths)
            mean = sum(loads) / len(loads)
            if mean <= 0:
                break
            weights = weights.copy()
            for p, ln in zip(parts, loads, strict=True):
                idx = list(p)
                weights[idx] *= min(2.0, max(0.5, math.sqrt(ln / mean)))
        assert best is not None
        return best[1]

    def _moves(self, parts: list[set[int]], src: int) -> list[tuple[int, int]]:
        owner = {v: i for i, p in enumerate(parts) for v in p}
        out = []
        if len(parts[src]) < 2:
            return out
        for v in sorted(parts[src]):
            dests = sorted({owner[w] for w in self.adj[v]} - {src})
            if dests and _connected(parts[src] - {v}, self.adj):
                out.extend((v, q) for q in dests)
        return out

    def _shortcut(self, order: list[int], v: int) -> tuple[list[int], float]:
        rest = [u for u in order if u != v]
        return rest, _cycle_length(rest, self.dist)

    def _insert(self, order: list[int], v: int) -> tuple[list[int], float]:
        d = self.dist
        n = len(order)
        if n < 2:
            new = [*order, v]
            return new, _cycle_length(new, d)
        best_j, best_c = 0, math.inf
        for j in range(n):
            a, b = order[j], order[(j + 1) % n]
            c = d(a, v) + d(v, b) - d(a, b)
            if c < best_c:
                best_j, best_c = j, c
        new = [*order[:best_j + 1], v, *order[best_j + 1:]]
        return new, _cycle_length(new, d)

    def refine(self, parts: list[set[int]], max_moves: int, lkh_checks: int = 3
               ) -> tuple[list[set[int]], list[list[int]], list[float]]:
        parts = [set(p) for p in parts]
        tours = [self.tour(p) for p in parts]
        orders = [t[0] for t in tours]
        lengths = [t[1] for t in tours]
        for _ in range(max_moves):
            current = self.objective(lengths)
            loads = self.load(lengths)
            src = max(range(len(parts)), key=lambda i: (loads[i], -i))
            ranked = []
            for v, q in self._moves(parts, src):
                po, pl = self._shortcut(orders[src], v)
                qo, ql = self._insert(orders[q], v)
                trial = list(lengths)
                trial[src], trial[q] = pl, ql
                ranked.append((self.objective(trial), v, q, po, pl, qo, ql))
            ranked.sort(key=lambda r: (r[0], r[1], r[2]))
            chosen = None
            for obj, v, q, po, pl, qo, ql in ranked[:max(1, lkh_checks)]:
                # LKH on both changed parts; keep the better of it and the cheap tours
                so, sl = self.tour(parts[src] - {v})
                to, tl = self.tour(parts[q] | {v})
                if sl < pl:
                    po, pl = so, sl
                if tl < ql:
                    qo, ql = to, tl
                trial = list(lengths)
                trial[src], trial[q] = pl, ql
                obj = self.objective(trial)
                if obj[0] < current[0] - 1e-9 or (obj[0] <= current[0] + 1e-9
                                                   and obj[1] < current[1] - 1e-9):
                    chosen = (v, q, po, pl, qo, ql)
                    break
            if chosen is None:
                break
            v, q, po, pl, qo, ql = chosen
            parts[src].discard(v)
            parts[q].add(v)
            orders[src], lengths[src] = po, pl
            orders[q], lengths[q] = qo, ql
        return parts, orders, lengths


def balanced_tours(graph: PatrolGraph, k: int, *, tsp_runs: int = 1, reweight_rounds: int = 12,
                   refine: bool = True, max_moves: int = 500,
                   capacities: list[float] | None = None) -> list[Tour]:
    """k part tours (sorted by their smallest vertex), computed once per graph and k.

    With k ≥ the number of vertices every vertex is its own part. With ``capacities`` (one
    per part, e.g. the robots' speeds of a mixed team; not all equal) the parts are balanced
    by cycle time ``length / capacity`` and returned in the order of ``capacities``: tour i
    is sized for capacity i.
    """
    if capacities is not None and (len(capacities) != k or all(c == capacities[0] for c in capacities)):
        capacities = None
    caps = None if capacities is None else [float(c) for c in capacities]
    key = f"msp_tours:{k}:{tsp_runs}:{reweight_rounds}:{refine}:{max_moves}" + (f":{caps}" if caps else "")
    return graph.cache(key, lambda: _balanced_tours(graph, k, tsp_runs, reweight_rounds, refine,
                                                    max_moves, caps))


def _balanced_tours(graph: PatrolGraph, k: int, runs: int, reweight_rounds: int, refine: bool,
                    max_moves: int, capacities: list[float] | None = None) -> list[Tour]:
    n = graph.n_vertices
    if k >= n:
        capacities = None
    bal = _Balancer(graph, runs, capacities)
    if k == 1:
        parts = [set(range(n))]
    elif k >= n:
        parts = [{v} for v in range(n)]
    else:
        parts = bal.reweighted(k, rounds=reweight_rounds)
    if refine and 1 < k < n:
        parts, orders, _ = bal.refine(parts, max_moves)
    else:
        orders = [bal.tour(p)[0] for p in parts]
    tours = [Tour.from_order(graph, canonical(o)) for o in orders]
    if capacities is not None:
        return tours  # part i for capacity i
    return sorted(tours, key=lambda tr: min(tr.order))
