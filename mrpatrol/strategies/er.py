"""ER, Expected Reactive (the jward0 fork of patrolling_sim, ``ER_Agent.cpp``; baselines.md §13).

Each robot keeps ``E(v)``, an "expected visit time" starting at 0. At c and time t (one
neighbour: go there) it scores each neighbour w by

    u(w) = | t + e(c,w) − E(w) |

(e = straight-line distance in metres, standing for the travel time at 1 m/s) and goes
to the argmax, exact ties at random. After deciding it sets ``E(c) = max(E(c), t)`` and
broadcasts ``intent(reached=c, next)`` (patrolling_sim type 32).

**The quirk that dominates** (``messages``): ER's receive handler accepts only message
type 20 while every ER robot sends type 32, so in patrolling_sim no ER robot ever applies
another's message. ``messages="ignore"`` (default, faithful) keeps that: E(w) is the
robot's own last visit (0 if never), so ``u(w)`` is own idleness *plus* the edge length
(longer edges are favoured). ``messages="shared"`` fixes the type and applies the handler
as coded: ``E(a) = max(E(a), t)`` for the reported vertex a and
``E(b) = min(E(b), t + e(a,b))`` for the announced goal b — that min never changes E(b)
(E never exceeds the current time), so the rule becomes shared idleness plus edge
length. The apparent intent (a neighbour someone is about to reach scores low) is
realised by neither; this port does not invent a third rule.

With priorities (docs/priorities.md) the idleness part is weighted: ``u(w) = |t − E(w)| ·
w_w / mean w + e(c, w)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict

from mrpatrol.strategies.base import Message, Strategy
from mrpatrol.strategies.costs import neighbour_euclid
from mrpatrol.strategies.intentions import INTENT


class ERParams(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    messages: Literal["ignore", "shared"] = "ignore"


class ER(Strategy):
    name = "er"
    Params = ERParams
    uses_messages = True
    lazy_messages = True

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.expected = [0.0] * self.graph.n_vertices
        self.euclid = neighbour_euclid(self.graph)
        self._shared = self.params.messages == "shared"
        self._xy = self.graph.positions.tolist()

    def on_graph_change(self, t: float, changed: Sequence[tuple[int, int]]) -> list[Message] | None:
        """The map view changed: straight-line lengths of the new adjacency."""
        self.euclid = neighbour_euclid(self.graph)
        return None

    def read_inbox(self) -> None:
        box = self.inbox
        if self._shared:
            exp, xy = self.expected, self._xy
            for msg, t in box:
                if msg.kind != INTENT:
                    continue
                a, b = msg.data
                if t > exp[a]:
                    exp[a] = t
                exp[b] = min(exp[b], t + math.dist(xy[a], xy[b]))
        box.clear()


    def on_pass(self, vertex: int, t: float) -> None:
        if self.inbox:
            self.read_inbox()
        if t > self.expected[vertex]:
            self.expected[vertex] = t

    def on_arrival(self, vertex: int, t: float) -> tuple[int, list[Message]]:
        if self.inbox:
            self.read_inbox()
        nxt = self.decide(vertex, t)
        if t > self.expected[vertex]:
            self.expected[vertex] = t
        return nxt, [Message(self.agent_id, INTENT, (vertex, nxt))]

    def decide(self, c: int, t: float) -> int:
        nbrs = self.graph.adjacency[c]
        if not nbrs:  # a closed vertex (open world): wait
            return c
        if len(nbrs) == 1:
            return nbrs[0]
        exp, sc = self.expected, self.weight_scale
        if sc is not None:  # priorities: the idleness part weighted, |t − E(w)|·s_w + e
            return self.choose(nbrs, [abs(t - exp[w]) * sc[w] + e
                                      for w, e in zip(nbrs, self.euclid[c], strict=True)])
        return self.choose(nbrs, [abs(t + e - exp[w])
                                  for w, e in zip(nbrs, self.euclid[c], strict=True)])
