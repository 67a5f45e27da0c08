"""The mutable map of an open-world run: closed edges and slow-down factors over the map.

A *map state* is the set of edges that differ from the run's map — closed, or open with a
length factor — as a frozenset of ``((u, v), (closed, factor))`` items. :class:`WorldMap`
holds the true state and builds, per state, a :class:`~mrpatrol.graph.core.PatrolGraph`
*view*: the map with closed edges removed and slowed lengths scaled (travel time is what a
robot plans by). Views are cached per state, so robots that know the same map share one
view object and its lazily computed shortest paths, and a state seen before (an edge that
closes and reopens) costs nothing.

Cost of a change (docs/open-world.md "Engine"): a new state builds a new CSR by masking
the map's arrays — O(E) numpy work, no Python loop over edges — and the view's cached
properties (adjacency, shortest paths, local views) start empty and are computed lazily on
first use, as NetworkX resets its cached properties. The shortest paths of a new state are
repaired from those of the nearest state already solved (fewest differing edges): only the
sources whose shortest-path trees the changed edges touch are solved again
(:meth:`mrpatrol.graph.paths.ShortestPaths.derive`), with the same result as a full
recomputation.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from mrpatrol.graph.core import PatrolGraph

EdgeKey = tuple[int, int]
#: one edge's state: (closed, length factor); (False, 1.0) is the map's own edge
EdgeState = tuple[bool, float]
MapState = frozenset


def _with(state: MapState, edge: EdgeKey, value: EdgeState) -> MapState:
    d = dict(state)
    if value == (False, 1.0):
        d.pop(edge, None)
    else:
        d[edge] = value
    return frozenset(d.items())


class WorldMap:
    """The true map state of a run and the views of any map state."""

    def __init__(self, base: PatrolGraph) -> None:
        self.base = base
        self.state: MapState = frozenset()
        self._views: dict[MapState, PatrolGraph] = {self.state: base}
        n = base.n_vertices
        self._src = np.repeat(np.arange(n), np.diff(base.indptr))

    def edge_state(self, edge: EdgeKey, state: MapState | None = None) -> EdgeState:
        """``(closed, factor)`` of ``edge`` in ``state`` (default: the true state)."""
        return dict(self.state if state is None else state).get(edge, (False, 1.0))

    def apply(self, kind: str, edge: EdgeKey, factor: float = 1.0) -> None:
        """Change the true state: ``close``, ``open`` or ``slow`` (the factor is kept while closed)."""
        closed, f = self.edge_state(edge)
        if kind == "close":
            closed = True
        elif kind == "open":
            closed = False
        else:
            f = float(factor)
        self.state = _with(self.state, edge, (closed, f))

    def learn(self, state: MapState, edges: Iterable[EdgeKey]) -> MapState:
        """``state`` with the true state of ``edges`` copied in (what a robot sees there)."""
        for e in edges:
            state = _with(state, e, self.edge_state(e))
        return state

    def view(self, state: MapState | None = None) -> PatrolGraph:
        """The map as it is in ``state`` (default: the true state), built once per state."""
        key = self.state if state is None else state
        g = self._views.get(key)
        if g is None:
            g = self._views[key] = self._build(key)
            self._link_paths(key, g)
        return g

    def _length(self, state: MapState, edge: EdgeKey) -> float:
        closed, f = dict(state).get(edge, (False, 1.0))
        return math.inf if closed else self.base.adjacency_lengths[edge[0]][edge[1]] * f

    def _link_paths(self, state: MapState, view: PatrolGraph) -> None:
        """Let ``view``'s shortest paths be repaired from the solved state nearest to ``state``."""
        target = dict(state)
        best: tuple[int, MapState] | None = None
        for other, g in self._views.items():
            if other == state or "_dense" not in g.paths.__dict__:
                continue
            d = dict(other)
            n_diff = sum(1 for e in target.keys() | d.keys() if target.get(e) != d.get(e))
            if best is None or n_diff < best[0]:
                best = (n_diff, other)
        if best is None:
            return
        other = best[1]
        d = dict(other)
        changed = [(u, v, self._length(other, (u, v)), self._length(state, (u, v)))
                   for (u, v) in sorted(target.keys() | d.keys()) if target.get((u, v)) != d.get((u, v))]
        view.paths.derive(self._views[other].paths, changed)

    def _build(self, state: MapState) -> PatrolGraph:
        base, src, dst = self.base, self._src, self.base.indices
        keep = np.ones(len(dst), dtype=bool)
        lengths = np.array(base.lengths, dtype=float)
        for (u, v), (closed, f) in state:
            mask = ((src == u) & (dst == v)) | ((src == v) & (dst == u))
            if closed:
                keep &= ~mask
            else:
                lengths[mask] *= f
        counts = np.bincount(src[keep], minlength=base.n_vertices)
        indptr = np.concatenate([[0], np.cumsum(counts)]).astype(base.indptr.dtype)
        return PatrolGraph(np.array(base.positions), indptr, np.array(dst[keep]), lengths[keep],
                           name=base.name, meta={**base.meta, "open_world_state": len(state)})
