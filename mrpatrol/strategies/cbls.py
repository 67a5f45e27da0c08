"""CBLS, the Concurrent Bayesian Learning Strategy (Portugal & Rocha 2016; baselines.md §10).

Each robot learns, per directed edge c→w, a weight ``h(c→w)`` (start 1, clamped to
[0.5, 2]) whose share of all weights, ``λ(c→w) = h / Σh``, is the likelihood of taking
that edge; the prior comes from idleness statistics. It shares arrivals and intentions
(``intent(reached, next)``, patrolling_sim type 32).

**Statistics.** ``L`` last visits (L = 0, L(start) = 0.1), visit counts ``n``
(n(start) = 1), an "average" ``A`` and a "current average" ``C``, all from own visits
and reported arrivals. A visit to v at time t (own or reported): ``n(v) += 1``, A(v)
updated from ``Î``, the idleness v had at the robot's *previous* such event, then
``L(v) = t``; C(u) is a function of A(u), n(u) and I(u) = t − L(u) at the latest event.
``averages="fork"`` (default, faithful to the jward0 fork)::

    A ← (A·(n−1) + ½Î²) / (2·A·(n−1) + Î)        C = (A·n + ½I²) / (2·A·n + I)

(0/0 = 0); ``averages="upstream"``: A is the running mean of Î and
``C = (A·n + I) / (n + 1)`` (davidbsp/patrolling_sim).

**Decision at c.** Candidates K = neighbours no other robot intends (all neighbours,
flagged "all occupied", if there are none; |K| = 1: take it). Look-ahead prior
``π(w) = C(w)`` if deg(w) = 1 or ``m(w) ≤ 0.001``, else
``0.75·C(w) + 0.25·m(w)``, with ``m(w)`` = max(0, C(u)) over neighbours u of w no
other robot intends (0 when all occupied); normalised, or uniform if Σπ ≤ 0.001.
Posterior ``q(w) = π(w)·λ(c→w)``; argmax, and on an exact tie the cheapest edge, among
equal costs the later candidate (adjacency = increasing id order here; patrolling_sim
uses file order). No randomness. Entropy ``H = −Σ p log2 p`` of the normalised q,
``H_norm = min(1, H / log2|K|)``.

**Learning**, at the next own arrival (I just updated, so I(g) = 0), for the stored
(c, K, H_norm) when |K| > 1: ``s(w) = +1`` where I(w) equals ``max(0, max_K I)``, then
``s(w) = −1`` where I(w) equals ``min_K I`` (overriding); ``h(c→w) += s(w)·(1 − H_norm)``,
clamped. ``reward="idleness"`` (default) is that rule, which is what the C++ computes:
its visit-count comparison is written with "or" for "and", so every candidate ties on
counts and only idleness decides. ``reward="counts"`` is the intended rule: reward the
least visited candidate by ``n(w)/deg(w)`` (ties: the idlest of them), punish the most
visited (ties: the least idle), in the C++'s order.

Priorities (docs/priorities.md): C(u) in the prior and the idleness in the learning rule
are weighted by ``w_u / mean w``.

Choices: every delivered message is applied at its delivery time (patrolling_sim keeps
only the last one per 33 ms tick); ``0·log 0 = 0`` in the entropy (the C++ computes NaN,
which would poison h for ever); the team size is R, not the C++'s growing TEAMSIZE.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from mrpatrol.strategies.base import Message, Strategy
from mrpatrol.strategies.costs import arc_costs
from mrpatrol.strategies.intentions import (
    DEFAULT_INTENT_TTL,
    FAIL,
    INTENT,
    IntentExpiry,
    clear_slot,
    grow_slots,
)
from mrpatrol.strategies.shared_idleness import START_BIAS


class CBLSParams(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    #: weight of C(w) in the look-ahead prior (the rest goes to the best 2nd-layer C)
    lookahead_weight: float = Field(0.75, ge=0.0, le=1.0)
    h_init: float = Field(1.0, gt=0.0)
    h_min: float = Field(0.5, gt=0.0)
    h_max: float = Field(2.0, gt=0.0)
    averages: Literal["fork", "upstream"] = "fork"
    reward: Literal["idleness", "counts"] = "idleness"
    #: intentions expire after this many travel times of the announced edge (None: never;
    #: see :mod:`mrpatrol.strategies.intentions`)
    intent_ttl: float | None = Field(DEFAULT_INTENT_TTL, gt=0)

    @model_validator(mode="after")
    def _bounds(self) -> CBLSParams:
        if not self.h_min <= self.h_init <= self.h_max:
            raise ValueError("need h_min <= h_init <= h_max")
        return self


class CBLS(Strategy):
    name = "cbls"
    Params = CBLSParams
    uses_messages = True
    lazy_messages = True

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        g = self.graph
        n = g.n_vertices
        p = self.params
        self.last = [0.0] * n
        self.count = [0] * n
        self.avg = [0.0] * n
        #: time of the latest visit event (own or reported); None before the first
        self.t_event: float | None = None
        self.h = [[float(p.h_init)] * len(nb) for nb in g.adjacency]
        self.h_sum = float(p.h_init) * len(g.indices)
        self._adj_ids = g.adjacency  # the adjacency h is indexed by
        self.intent = [-1] * self.n_agents
        self.n_intent = [0] * n
        self.costs = arc_costs(g, "ps")
        self.expiry = IntentExpiry(g, p.intent_ttl, self.n_agents)
        #: the last decision: (vertex, candidate indices into its adjacency, H_norm)
        self.decision: tuple[int, tuple[int, ...], float] | None = None
        self._fork = p.averages == "fork"
        self._w1 = float(p.lookahead_weight)

    # ------------------------------------------------------------------ statistics
    def current_average(self, u: int) -> float:
        """C(u) as of the latest event."""
        te = self.t_event
        if te is None:
            return 0.0
        idle = te - self.last[u]
        if self._fork:
            an = self.avg[u] * self.count[u]
            den = 2.0 * an + idle
            return (an + 0.5 * idle * idle) / den if den != 0.0 else 0.0
        return (self.avg[u] * self.count[u] + idle) / (self.count[u] + 1)

    def visit(self, v: int, t: float) -> None:
        """A visit event: own arrival or a reported one."""
        te = self.t_event
        stale = 0.0 if te is None else te - self.last[v]
        self.count[v] += 1
        k = self.count[v] - 1
        if self._fork:
            ak = self.avg[v] * k
            den = 2.0 * ak + stale
            self.avg[v] = (ak + 0.5 * stale * stale) / den if den != 0.0 else 0.0
        else:
            self.avg[v] = (self.avg[v] * k + stale) / self.count[v]
        self.last[v] = t
        self.t_event = t

    # ------------------------------------------------------------------ callbacks
    def on_start(self, vertex: int, t: float) -> list[Message]:
        self.last[vertex] = t + START_BIAS
        self.count[vertex] = 1
        self.expiry.set_graph(self.graph, self.speed)
        return []

    def on_graph_change(self, t: float, changed: Sequence[tuple[int, int]]) -> list[Message] | None:
        """The map view changed: carry the learnt weights h over by neighbour id (a new
        arc starts at ``h_init``), rebuild the arc costs; a pending lesson about a vertex
        whose arcs changed is dropped."""
        old_adj = [tuple(self._adj_ids[c]) for c in range(len(self._adj_ids))]
        g = self.graph
        h_init = float(self.params.h_init)
        new_h = []
        for c, nbrs in enumerate(g.adjacency):
            old = dict(zip(old_adj[c], self.h[c], strict=True))
            new_h.append([old.get(w, h_init) for w in nbrs])
        self.h = new_h
        self.h_sum = float(sum(sum(row) for row in new_h))
        self._adj_ids = list(g.adjacency)
        self.costs = arc_costs(g, "ps")
        self.expiry.set_graph(g)
        if self.decision is not None and old_adj[self.decision[0]] != g.adjacency[self.decision[0]]:
            c, _, h_norm = self.decision
            self.decision = (c, (), h_norm)
        return None

    def read_inbox(self) -> None:
        # the hot path (every arrival reaches n − 1 robots): :meth:`visit` inlined
        intent, cnt, me = self.intent, self.n_intent, self.agent_id
        last, count, avg, fork = self.last, self.count, self.avg, self._fork
        te = self.t_event
        ex = self.expiry
        held = ex.held if ex.ttl is not None else [None] * len(intent)
        for item in self.inbox:
            msg, t = item
            if msg.kind != INTENT or msg.sender == me:
                if msg.kind == FAIL:
                    clear_slot(intent, cnt, msg.sender)
                continue
            reached, nxt = msg.data
            stale = 0.0 if te is None else te - last[reached]
            k = count[reached]
            count[reached] = k + 1
            if fork:
                ak = avg[reached] * k
                den = 2.0 * ak + stale
                avg[reached] = (ak + 0.5 * stale * stale) / den if den != 0.0 else 0.0
            else:
                avg[reached] = (avg[reached] * k + stale) / (k + 1)
            last[reached] = te = t
            s = msg.sender
            try:
                old = intent[s]
            except IndexError:  # a robot that joined (zero cost on the common path)
                grow_slots(s + 1, intent, ex, held)
                old = -1
            held[s] = item
            if old != nxt:
                if old >= 0:
                    cnt[old] -= 1
                intent[s] = nxt
                cnt[nxt] += 1
        self.t_event = te
        self.inbox.clear()


    def on_pass(self, vertex: int, t: float) -> None:
        if self.inbox:
            self.read_inbox()
        self.visit(vertex, t)

    def on_arrival(self, vertex: int, t: float) -> tuple[int, list[Message]]:
        if self.inbox:
            self.read_inbox()
        if self.decision is not None:  # not the first decision
            self.visit(vertex, t)
            self.learn(t)
        self.expiry.expire(self.intent, self.n_intent, t)
        if not self.graph.adjacency[vertex]:  # a closed vertex: wait (nothing left to learn)
            if self.decision is not None:
                self.decision = (vertex, (), self.decision[2])
            return vertex, []
        nxt = self.decide(vertex)
        return nxt, [Message(self.agent_id, INTENT, (vertex, nxt))]

    # ------------------------------------------------------------------ decision
    def decide(self, c: int) -> int:
        adj = self.graph.adjacency
        nbrs = adj[c]
        cnt = self.n_intent
        cand = tuple(i for i, w in enumerate(nbrs) if not cnt[w])
        all_occupied = not cand
        if all_occupied:
            cand = tuple(range(len(nbrs)))
        if len(cand) == 1:
            old_h = self.decision[2] if self.decision is not None else 1.0
            self.decision = (c, cand, old_h)
            return nbrs[cand[0]]
        cavg = self.current_average
        sc = self.weight_scale
        if sc is not None:  # priorities: the statistics of heavy vertices count more
            def cavg(u: int, _c=self.current_average, _s=sc) -> float:
                return _c(u) * _s[u]
        w1 = self._w1
        priors = []
        for i in cand:
            w = nbrs[i]
            second = 0.0
            if not all_occupied and len(adj[w]) > 1:
                for u in adj[w]:
                    if not cnt[u]:
                        cu = cavg(u)
                        if cu > second:
                            second = cu
            cw = cavg(w)
            priors.append(cw if second <= 0.001 else w1 * cw + (1.0 - w1) * second)
        total = sum(priors)
        if total <= 0.001:
            priors = [1.0 / len(cand)] * len(cand)
        else:
            priors = [p / total for p in priors]
        hc, hs = self.h[c], self.h_sum
        post = [p * (hc[i] / hs) for p, i in zip(priors, cand, strict=True)]
        best = max(post)
        ties = [i for i, q in zip(cand, post, strict=True) if q == best]
        if len(ties) == 1:
            chosen = ties[0]
        else:  # the cheapest edge; among equal costs the later one (C++: "<=")
            costs = self.costs[c]
            chosen = ties[0]
            for i in ties[1:]:
                if costs[i] <= costs[chosen]:
                    chosen = i
        self.decision = (c, cand, normalised_entropy(post))
        return nbrs[chosen]

    def learn(self, t: float) -> None:
        """Reward/punish the edges of the previous decision (called after its arrival)."""
        c, cand, h_norm = self.decision
        if len(cand) <= 1:
            return
        nbrs = self.graph.adjacency[c]
        last = self.last
        sc = self.weight_scale
        idle = ([t - last[nbrs[i]] for i in cand] if sc is None
                else [(t - last[nbrs[i]]) * sc[nbrs[i]] for i in cand])
        if self.params.reward == "idleness":
            signs = idleness_signs(idle)
        else:
            adj = self.graph.adjacency
            norm = [self.count[nbrs[i]] / len(adj[nbrs[i]]) for i in cand]
            signs = count_signs(norm, idle)
        step = 1.0 - h_norm
        lo, hi = self.params.h_min, self.params.h_max
        hc = self.h[c]
        for i, s in zip(cand, signs, strict=True):
            old = hc[i]
            new = min(hi, max(lo, old + s * step))
            if new != old:
                hc[i] = new
                self.h_sum += new - old


def normalised_entropy(post: list[float]) -> float:
    """``min(1, H / log2 k)`` of the normalised posteriors, with 0·log 0 = 0."""
    total = sum(post)
    k = len(post)
    if not total > 0.0:
        return 1.0
    h = 0.0
    for q in post:
        p = q / total
        if p > 0.0:
            h -= p * math.log2(p)
    eq = 1.0 / k
    h_max = -(k * (eq * math.log2(eq)))
    return min(1.0, h / h_max)


def idleness_signs(idle: list[float]) -> list[int]:
    """What the C++ computes: +1 at the idlest (≥ 0) candidates, then −1 at the least idle."""
    imax = max(0.0, max(idle))
    imin = min(idle)
    return [-1 if i == imin else 1 if i == imax else 0 for i in idle]


def count_signs(norm: list[float], idle: list[float], tol: float = 0.001) -> list[int]:
    """The intended rule on degree-normalised visit counts, ties broken by idleness.

    Order as in ``update_likelihood_new``: unique minimum +1, unique maximum −1, tied
    minima (the idlest of them) +1, tied maxima (the least idle of them) −1.
    """
    k = len(norm)
    signs = [0] * k
    nmin, nmax = min(norm), max(norm)
    idx_min = max(i for i in range(k) if norm[i] <= nmin)
    idx_max = max(i for i in range(k) if norm[i] >= nmax)
    at_min = [i for i in range(k) if abs(norm[i] - nmin) <= tol]
    at_max = [i for i in range(k) if abs(norm[i] - nmax) <= tol]
    if len(at_min) == 1:
        signs[idx_min] = 1
    if len(at_max) == 1:
        signs[idx_max] = -1
    if len(at_min) > 1:
        top = max(0.0, max(idle[i] for i in at_min))
        for i in at_min:
            if idle[i] == top:
                signs[i] = 1
    if len(at_max) > 1:
        bottom = min(idle[i] for i in at_max)
        for i in at_max:
            if idle[i] == bottom:
                signs[i] = -1
    return signs
