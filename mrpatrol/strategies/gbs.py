"""GBS, the Greedy Bayesian Strategy (Portugal & Rocha 2013; baselines.md §8).

Each robot shares its arrivals (``arrived`` messages, patrolling_sim type 31) and goes to
the neighbour with the highest posterior ``P(w)`` of :mod:`mrpatrol.strategies.bayes`,
exact ties at random (so the first decision, when every gain is 0, is a random
neighbour). Because P rises strictly with the gain below G2, GBS maximises idleness per
unit cost, except that every neighbour whose gain reaches G2 ties.

Faithful to ``GBS_Agent.cpp``: G1 = 0.1; G2 and edge_min from its per-map table on the
grid, example and cumberland maps (``map_table``), else G2 = 100 and edge_min = 1; gains
in seconds per pixel (``gain_units="ps"``). Intentions are not used.
"""

from __future__ import annotations

from typing import Any

from mrpatrol.strategies.bayes import BayesParams, BayesRule
from mrpatrol.strategies.idleness_log import IdlenessLogParams
from mrpatrol.strategies.intentions import ARRIVED
from mrpatrol.strategies.shared_idleness import SharedIdleness


class GBSParams(BayesParams, IdlenessLogParams):
    """GBS's parameters: the Bayesian rule's and ``share_idleness_log``."""


class GBS(SharedIdleness):
    name = "gbs"
    Params = GBSParams
    message_kind = ARRIVED

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.rule = BayesRule(self.params, self.graph, self.n_agents)

    def rebuild_graph_caches(self) -> None:
        super().rebuild_graph_caches()
        self.rule = BayesRule(self.params, self.graph, self.n_agents)

    def decide(self, c: int, t: float) -> int:
        nbrs = self.graph.adjacency[c]
        if len(nbrs) == 1:
            return nbrs[0]
        return self.choose(nbrs, self.rule.posteriors(self.belief.last, nbrs,
                                                      self.rule.denominators[c], t,
                                                      self.weight_scale))
