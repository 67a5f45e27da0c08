"""CR, Conscientious Reactive (Machado et al. 2002; baselines.md §3).

Each robot goes to the neighbour with the highest idleness in its *own* belief (its own
visits only, no messages); exact ties are broken at random, so the first decision, when
every idleness is 0, picks a random neighbour. With priorities (docs/priorities.md) the
idleness is weighted, ``I(w) · w_w / mean w``.
"""

from __future__ import annotations

from mrpatrol.strategies.base import IdlenessBelief, Message, Strategy


class ConscientiousReactive(Strategy):
    name = "cr"

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.belief = IdlenessBelief(self.graph.n_vertices)

    def on_pass(self, vertex: int, t: float) -> None:
        self.belief.visit(vertex, t)

    def on_arrival(self, vertex: int, t: float) -> tuple[int, list[Message]]:
        self.belief.visit(vertex, t)
        nbrs = self.graph.adjacency[vertex]
        if not nbrs:  # a closed vertex (open world): wait
            return vertex, []
        if len(nbrs) == 1:
            return nbrs[0], []
        last, sc = self.belief.last, self.weight_scale
        if sc is not None:  # priorities: the highest weighted idleness
            return self.choose(nbrs, [(t - last[w]) * sc[w] for w in nbrs]), []
        # highest idleness = earliest last visit
        return self.choose(nbrs, [-last[w] for w in nbrs]), []
