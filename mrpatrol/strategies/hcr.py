"""HCR, Heuristic Conscientious Reactive (Almeida et al. 2004; baselines.md §4).

Each robot uses only its own visits. At c, over the neighbours w (one neighbour: go
there), with ``Imax = max I(w)`` and ``Cmax = max c(c,w)``:

    score(w) = (Cmax − c(c,w)) / Cmax + (I(w) / Imax if Imax > 0 else 0)

and it goes to the argmax, exact ties at random. The distance term is ``1 − c/Cmax``,
not a min–max scaling: the farthest neighbour always scores 0 on distance. At the first
decision every idleness is 0, so it goes to the nearest neighbour (equally near ones are
a random tie).

Faithful to ``heuristic_conscientious_reactive()`` in patrolling_sim: costs are the
file's pixel costs (the units cancel; integers keep exact ties exact), and the start
vertex begins with last visit 0.1 s. With priorities I is the weighted idleness
``I · w / mean w`` (docs/priorities.md).
"""

from __future__ import annotations

from typing import Any

from mrpatrol.strategies.base import Message
from mrpatrol.strategies.costs import arc_costs
from mrpatrol.strategies.shared_idleness import OwnIdleness


class HCR(OwnIdleness):
    name = "hcr"

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.costs = arc_costs(self.graph, "ps")

    def rebuild_graph_caches(self) -> None:
        self.costs = arc_costs(self.graph, "ps")

    def on_arrival(self, vertex: int, t: float) -> tuple[int, list[Message]]:
        self.belief.visit(vertex, t)
        return self.decide(vertex, t), []

    def decide(self, c: int, t: float) -> int:
        nbrs = self.graph.adjacency[c]
        if not nbrs:  # a closed vertex (open world): wait
            return c
        if len(nbrs) == 1:
            return nbrs[0]
        last, costs = self.belief.last, self.costs[c]
        sc = self.weight_scale
        idle = ([t - last[w] for w in nbrs] if sc is None
                else [(t - last[w]) * sc[w] for w in nbrs])  # priorities: weighted idleness
        imax, cmax = max(idle), max(costs)
        if imax == 0.0:
            scores = [(cmax - d) / cmax for d in costs]
        else:
            scores = [(cmax - d) / cmax + i / imax for d, i in zip(costs, idle, strict=True)]
        return self.choose(nbrs, scores)
