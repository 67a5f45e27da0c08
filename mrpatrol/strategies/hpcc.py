"""HPCC, conscientious cognitive patrolling (Machado et al. 2002; Almeida et al. 2004;
patrolling_sim's ``Conscientious_Cognitive_Agent``; baselines.md §5).

Each robot uses only its own visits (no messages, no coordinator). When it has no goal
left it picks a target anywhere in the graph and travels there; a new target is chosen
only on reaching it. Two parameters select the rule:

* ``target="idleness"`` (default, as issue 3 describes the strategy): the vertex with
  the highest own idleness, exact ties at random (the current vertex excluded).
  ``target="heuristic"``: patrolling_sim's score
  ``(Dmax − D(v)) / Dmax + I(v) / Imax`` over all vertices v ≠ c, where D is the direct
  edge length for neighbours (even if a detour is shorter) and the shortest-path length
  otherwise, ties at random; at the first decision (all I = 0) that is the nearest vertex.
* ``path="shortest"`` (default): the simulator's shortest path, every vertex passed
  counting as a visit. ``path="heuristic"``: patrolling_sim's plan, a Dijkstra over the
  direction-dependent costs
  ``c'(u→w) = (Imax − I(w)) / Imax + (c(u,w) − Cmin) / (Cmax − Cmin)``
  (idleness snapshot at planning time, Cmin/Cmax over the whole graph), followed one
  vertex at a time, each an arrival.

``target="heuristic", path="heuristic"`` is patrolling_sim's HPCC. With priorities every
idleness above is the weighted one, ``I · w / mean w`` (docs/priorities.md). Differences kept
deliberately: the current vertex is never a target (patrolling_sim can pick it on a
degenerate tie and plan a zero-length path), and Dijkstra ties follow scipy's order,
not the C++'s lowest index.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp
from pydantic import BaseModel, ConfigDict
from scipy.sparse import csgraph

from mrpatrol.strategies.base import Message
from mrpatrol.strategies.costs import pixel_lengths, resolution_of
from mrpatrol.strategies.open_world import is_cut
from mrpatrol.strategies.shared_idleness import OwnIdleness


class HPCCParams(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    target: Literal["idleness", "heuristic"] = "idleness"
    path: Literal["shortest", "heuristic"] = "shortest"


class HPCC(OwnIdleness):
    name = "hpcc"
    Params = HPCCParams

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.plan: list[int] = []
        self._heuristic_target = self.params.target == "heuristic"
        self._heuristic_path = self.params.path == "heuristic"
        #: the current target, and whether the map view ever changed (open world)
        self.target = -1
        self._changed_map = is_cut(self.graph)  # built on a cut view (a joiner)
        self.rebuild_graph_caches()

    def rebuild_graph_caches(self) -> None:
        if self._heuristic_path:
            g = self.graph
            px = pixel_lengths(g, resolution_of(g))
            lo, hi = (float(px.min()), float(px.max())) if len(px) else (0.0, 0.0)
            self._cost_term = (px - lo) / (hi - lo) if hi > lo else np.zeros_like(px)
            # one matrix per robot whose data is replaced per plan; explicit zeros stay
            # edges in csgraph, so zero-cost arcs are kept
            self._mat = sp.csr_matrix((self._cost_term.copy(), g.indices, g.indptr),
                                      shape=(g.n_vertices, g.n_vertices))

    def on_graph_change(self, t: float, changed: Sequence[tuple[int, int]]) -> list[Message] | None:
        """The map view changed: new cost tables; a heuristic plan is dropped (the robot
        chooses again at its next vertex)."""
        self._changed_map = True
        self.rebuild_graph_caches()
        self.plan = []
        return None

    def on_pass(self, vertex: int, t: float) -> int | None:
        self.belief.visit(vertex, t)
        if self._changed_map and self.target >= 0 \
                and not np.isfinite(self.graph.paths.distance(vertex, self.target)):
            return self._new_target(vertex, t)
        return None

    def on_arrival(self, vertex: int, t: float) -> tuple[int, list[Message]]:
        self.belief.visit(vertex, t)
        if self.plan:
            return self.plan.pop(), []
        return self._new_target(vertex, t), []

    def _new_target(self, vertex: int, t: float) -> int:
        target = self.target = self.choose_target(vertex, t)
        if target == vertex:  # nothing reachable: wait
            self.plan = []
            return vertex
        if not self._heuristic_path:
            return target
        self.plan = self.plan_path(vertex, target, t)[::-1]  # popped from the end
        return self.plan.pop()

    # ------------------------------------------------------------------ decisions
    def weighted_idleness(self, t: float) -> np.ndarray:
        """Own idleness of every vertex, times ``w / mean w`` with priorities."""
        idle = self.belief.as_array(t)
        if self.weight_scale is not None:
            idle *= self._scale_array
        return idle

    def bind(self, context: Any) -> None:
        super().bind(context)
        self._scale_array = None if self.weight_scale is None else np.asarray(self.weight_scale)

    def choose_target(self, c: int, t: float) -> int:
        idle = self.weighted_idleness(t)
        if self._heuristic_target:
            scores = self._heuristic_scores(c, idle)
        else:
            scores = idle
        scores[c] = -np.inf
        if self._changed_map:  # never a target that cannot be reached
            scores[~np.isfinite(self.graph.paths.row(c))] = -np.inf
            if not scores.max() > -np.inf:
                return c
        ties = np.flatnonzero(scores == scores.max())
        return int(ties[0] if len(ties) == 1 else ties[int(self.rng.integers(len(ties)))])

    def _heuristic_scores(self, c: int, idle: np.ndarray) -> np.ndarray:
        dist = self.graph.paths.row(c).copy()
        for w, ln in self.graph.adjacency_lengths[c].items():
            dist[w] = ln  # the direct edge, even where a detour is shorter
        dist[c] = 0.0
        if self._changed_map:  # unreachable vertices: -inf (masked by choose_target)
            finite = np.isfinite(dist)
            dmax = float(dist[finite].max()) or 1.0
            dist[~finite] = np.inf
        else:
            dmax = dist.max()
        imax = idle.max()
        scores = (dmax - dist) / dmax
        if imax != 0.0:
            scores += idle / imax
        return scores

    def plan_path(self, c: int, target: int, t: float) -> list[int]:
        """Vertices after ``c`` up to ``target`` on patrolling_sim's idleness-aware path."""
        g = self.graph
        idle = self.weighted_idleness(t)
        imax = idle.max()
        cost = self._cost_term
        if imax != 0.0:
            cost = cost + (imax - idle[g.indices]) / imax
        mat = self._mat
        mat.data = cost
        _, pred = csgraph.dijkstra(mat, directed=True, indices=c, return_predecessors=True)
        out = [target]
        while (p := int(pred[out[-1]])) != c:
            out.append(p)
        return out[::-1]
