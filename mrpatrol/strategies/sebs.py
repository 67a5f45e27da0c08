"""SEBS, the State Exchange Bayesian Strategy (Portugal & Rocha 2013; baselines.md §9).

GBS's posterior (:mod:`mrpatrol.strategies.bayes`) plus the robots' intentions: every
robot broadcasts ``intent(reached, next)`` (patrolling_sim type 32) at each arrival, and
a neighbour w that n_w > 0 *other* robots announced as their goal has its posterior
multiplied by ``2^(R − n_w) / (2^R − 1)`` (R = team size; 2/3 for one intention at
R = 2, tending to ½ as R grows). Exact ties are broken at random.

Faithful to ``SEBS_Agent.cpp`` (simulator-notes.md §2.9): G1 = 0.1, G2 = 100,
edge_min = 1 *always* — the per-map G2 table is compiled out in SEBS (``map_table=True``
turns GBS's table on); gains in seconds per pixel (``gain_units="ps"``; ``"ms"`` gives
MAGESim's seconds per metre). The factor is applied only when n_w > 0, as in
patrolling_sim (MAGESim applies it to every neighbour, which changes the n = 0 : n = 1
ratio from 2 − 2^(1−R) to 2). With one robot SEBS is GBS with G2 = 100, edge_min = 1.
"""

from __future__ import annotations

from typing import Any

from pydantic import Field

from mrpatrol.strategies.bayes import BayesParams, BayesRule
from mrpatrol.strategies.idleness_log import IdlenessLogParams
from mrpatrol.strategies.intentions import DEFAULT_INTENT_TTL, INTENT
from mrpatrol.strategies.shared_idleness import SharedIdleness


class SEBSParams(BayesParams, IdlenessLogParams):
    map_table: bool = False
    #: intentions expire after this many travel times of the announced edge (None: never;
    #: see :mod:`mrpatrol.strategies.intentions`)
    intent_ttl: float | None = Field(DEFAULT_INTENT_TTL, gt=0)


def intention_factors(n_agents: int) -> list[float]:
    """``2^(R − n) / (2^R − 1)`` for n = 0..R (entry 0 unused: no intention, no factor)."""
    r = n_agents
    if r <= 1:
        return [1.0] * (r + 1)
    if r < 1000:
        den = 2.0 ** r - 1.0
        return [1.0] + [2.0 ** (r - n) / den for n in range(1, r + 1)]
    return [1.0] + [2.0 ** -n for n in range(1, r + 1)]  # 2^R / (2^R − 1) == 1.0 here


class SEBS(SharedIdleness):
    name = "sebs"
    Params = SEBSParams
    message_kind = INTENT

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.rule = BayesRule(self.params, self.graph, self.n_agents)
        self.factors = intention_factors(self.n_agents)

    def rebuild_graph_caches(self) -> None:
        super().rebuild_graph_caches()
        self.rule = BayesRule(self.params, self.graph, self.n_agents)

    def decide(self, c: int, t: float) -> int:
        nbrs = self.graph.adjacency[c]
        if len(nbrs) == 1:
            return nbrs[0]
        post = self.rule.posteriors(self.belief.last, nbrs, self.rule.denominators[c], t,
                                    self.weight_scale)
        cnt, fac = self.n_intent, self.factors
        for i, w in enumerate(nbrs):
            k = cnt[w]
            if k:  # more announcements than the initial team (robots joined): keep halving
                post[i] *= fac[k] if k < len(fac) else fac[-1] * 0.5 ** (k + 1 - len(fac))
        return self.choose(nbrs, post)
