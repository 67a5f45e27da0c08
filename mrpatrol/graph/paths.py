"""Shortest paths: dense all-pairs for small graphs, cached single-source rows for large ones.

DESIGN.md asks that a 10,000-vertex graph never needs an N × N matrix; below
``dense_limit`` vertices the full matrices are cheaper than any cache.

**Changed maps** (open-world runs, :mod:`mrpatrol.sim.world`): the paths of a map that
differs from an already solved one in a few edges are repaired, not recomputed
(:meth:`ShortestPaths.derive`). A source's shortest-path tree is kept when it uses no
edge that got longer (or closed) and no edge that got shorter (or opened) offers either
endpoint a path at most as long as the one it has; every other source is solved again
with the same Dijkstra. The kept rows are the ones a full recomputation would give, so the
result is the same arrays, bit for bit (a property test compares them), at the cost of the
sources the change touches.
"""

from __future__ import annotations

import heapq
import math
from collections import OrderedDict
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from scipy.sparse import csgraph

if TYPE_CHECKING:
    from mrpatrol.graph.core import PatrolGraph

DENSE_LIMIT = 2048


class ShortestPaths:
    """Distances and next hops on a :class:`PatrolGraph` (lengths in metres)."""

    def __init__(self, graph: PatrolGraph, dense_limit: int = DENSE_LIMIT, max_rows: int = 512):
        self.graph = graph
        self.dense = graph.n_vertices <= dense_limit
        self.max_rows = max_rows
        self._rows: OrderedDict[int, tuple[np.ndarray, np.ndarray]] = OrderedDict()
        self._ecc: dict[int, float] = {}
        #: (solved paths of a nearby map, its changed edges) to repair from; see :meth:`derive`
        self._parent: tuple[ShortestPaths, list[tuple[int, int, float, float]]] | None = None
        #: how many sources the last repair solved again (None: solved from scratch)
        self.repaired_sources: int | None = None

    def derive(self, parent: ShortestPaths, changed: list[tuple[int, int, float, float]]) -> None:
        """Compute this map's dense tables, when first needed, by repairing ``parent``'s.

        ``changed`` lists the edges whose length differs between the parent's map and this
        one as ``(u, v, old_length, new_length)``, ``inf`` for a closed edge. Only dense
        tables are repaired, and only if the parent's are already computed; otherwise this
        is a no-op and the tables are computed from scratch as usual.
        """
        if self.dense and parent.dense and "_dense" in parent.__dict__:
            self._parent = (parent, list(changed))

    # ----------------------------------------------------------------- dense data
    @cached_property
    def _dense(self) -> tuple[np.ndarray, np.ndarray]:
        if self._parent is not None:
            parent, changed = self._parent
            self._parent = None  # the parent's tables may be freed from now on
            return self._repair(*parent._dense, changed)
        dist, pred = csgraph.dijkstra(self.graph.csr, directed=False, return_predecessors=True)
        return dist, pred.astype(np.int32)

    def _repair(self, dist: np.ndarray, pred: np.ndarray,
                changed: list[tuple[int, int, float, float]]) -> tuple[np.ndarray, np.ndarray]:
        """The parent's ``(dist, pred)`` with every source the changes touch solved again."""
        touched = np.zeros(len(dist), dtype=bool)
        for u, v, old, new in changed:
            if new > old:  # longer or closed: the sources whose tree uses the edge
                touched |= (pred[:, v] == u) | (pred[:, u] == v)
            elif new < old:  # shorter or opened: the sources it offers a path no longer
                du, dv = dist[:, u], dist[:, v]
                touched |= ((du + new <= dv) & np.isfinite(du)) | ((dv + new <= du) & np.isfinite(dv))
        sources = np.flatnonzero(touched)
        self.repaired_sources = len(sources)
        if not len(sources):
            return dist, pred
        dist, pred = dist.copy(), pred.copy()
        d, p = csgraph.dijkstra(self.graph.csr, directed=False, indices=sources, return_predecessors=True)
        dist[sources] = d
        pred[sources] = p
        return dist, pred

    @cached_property
    def matrix(self) -> np.ndarray:
        """The full N × N distance matrix (computed on demand even for big graphs).

        Refused with a ConfigError when it would exceed the memory limit
        (:func:`mrpatrol.sim.budget.check_all_pairs`).
        """
        if self.dense:
            return self._dense[0]
        from mrpatrol.sim.budget import check_all_pairs

        check_all_pairs(self.graph.n_vertices)
        return csgraph.dijkstra(self.graph.csr, directed=False)

    # ------------------------------------------------------------------ per source
    def _row(self, source: int) -> tuple[np.ndarray, np.ndarray]:
        if self.dense:
            dist, pred = self._dense
            return dist[source], pred[source]
        hit = self._rows.get(source)
        if hit is not None:
            self._rows.move_to_end(source)
            return hit
        d, p = csgraph.dijkstra(self.graph.csr, directed=False, indices=source,
                                return_predecessors=True)
        hit = (d, p.astype(np.int32))
        self._rows[source] = hit
        if len(self._rows) > self.max_rows:
            self._rows.popitem(last=False)
        return hit

    def row(self, source: int) -> np.ndarray:
        """Distances from ``source`` to every vertex."""
        return self._row(source)[0]

    def distance(self, u: int, v: int) -> float:
        if self.dense:
            return float(self._dense[0][u, v])
        return float(self._row(v)[0][u]) if v in self._rows else float(self._row(u)[0][v])

    def next_hop(self, u: int, target: int) -> int:
        """First vertex after ``u`` on a shortest path to ``target`` (``target`` if u == target)."""
        if u == target:
            return target
        # predecessor of u on the tree rooted at target = next vertex from u towards target
        return int(self._row(target)[1][u])

    def path(self, u: int, target: int) -> list[int]:
        """Vertices after ``u`` up to and including ``target``."""
        pred = self._row(target)[1]
        out = []
        while u != target:
            u = int(pred[u])
            out.append(u)
        return out

    def eccentricity(self, v: int) -> float:
        """Largest shortest-path distance from ``v``."""
        if self.dense:
            return float(self._dense[0][v].max())
        if v not in self._ecc:
            self._ecc[v] = float(self.row(v).max())
        return self._ecc[v]

    def within(self, source: int, limit: float) -> dict[int, float]:
        """Exact distances to every vertex at most ``limit`` away (a bounded Dijkstra).

        Sparse graphs use a pure-Python search over the adjacency: the balls a robot
        needs hold a handful of vertices, far below the O(N) set-up of a csgraph call.
        """
        if self.dense:
            d = self._dense[0][source]
            idx = np.flatnonzero(d <= limit)
            return dict(zip(idx.tolist(), d[idx].tolist(), strict=True))
        adj = self.graph.adjacency_lengths
        best = {source: 0.0}
        done: dict[int, float] = {}
        heap = [(0.0, source)]
        while heap:
            d, u = heapq.heappop(heap)
            if u in done:
                continue
            done[u] = d
            for w, ln in adj[u].items():
                nd = d + ln
                if nd <= limit and nd < best.get(w, math.inf):
                    best[w] = nd
                    heapq.heappush(heap, (nd, w))
        return done
