"""patrolling_sim's common agent framework (baselines.md §1) for the message-sharing strategies.

Every robot keeps an :class:`IdlenessBelief` from its own visits and from the arrivals
other robots report, plus (for SEBS-style messages) the latest announced goal of every
other robot. At each arrival it records its visit, decides, and broadcasts

* ``arrived`` ``(reached,)`` — patrolling_sim message type 31 (GBS), or
* ``intent`` ``(reached, next)`` — type 32 (SEBS, CBLS, ER, SUNS, MNS).

A receiver sets its last visit of ``reached`` to the delivery time and records
``next`` as the sender's intention. With ``share_idleness_log=True`` (SEBS, GBS) a robot
also broadcasts its whole log (:mod:`mrpatrol.strategies.idleness_log`). In patrolling_sim
intention slots are never cleared, only overwritten by the sender's next broadcast; here
they also expire (``intent_ttl``, :mod:`mrpatrol.strategies.intentions`), so a failed
robot's goal does not stay blocked.

Choices (documented in docs/strategies.md):

* **Clean message handling.** patrolling_sim applies only the last message of each
  33 ms tick; here every delivered message is applied at its delivery time. In an event
  simulator with equal edge lengths, simultaneous messages are common, and dropping them
  would lose far more information than the ROS original ever did.
* **Start bias (faithful).** The start vertex begins with last visit 0.1 s
  (``PatrolAgent.cpp``), a small bias against going straight back.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

from mrpatrol.strategies import idleness_log
from mrpatrol.strategies.base import IdlenessBelief, Message, Strategy
from mrpatrol.strategies.intentions import (
    INTENT,
    IntentExpiry,
    apply_arrival_messages,
    apply_intent_messages,
)

#: patrolling_sim's initial last-visit time of the start vertex
START_BIAS = 0.1


def bias_start(belief: IdlenessBelief, vertex: int) -> None:
    """Mark the start vertex as visited at :data:`START_BIAS` (baselines.md §1.1)."""
    belief.last[vertex] = max(belief.last[vertex], START_BIAS)
    belief.amin = -1


class OwnIdleness(Strategy):
    """Base of strategies that use only their own visits (HCR, HPCC): no messages."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.belief = IdlenessBelief(self.graph.n_vertices)

    def on_start(self, vertex: int, t: float) -> list[Message]:
        bias_start(self.belief, vertex)
        return []

    def on_pass(self, vertex: int, t: float) -> None:
        self.belief.visit(vertex, t)

    def on_graph_change(self, t: float, changed: Sequence[tuple[int, int]]) -> list[Message] | None:
        """The map view changed: rebuild what was derived from the old graph."""
        self.rebuild_graph_caches()
        return None

    def rebuild_graph_caches(self) -> None:
        """Recompute every table derived from ``self.graph`` (subclasses extend this)."""


class SharedIdleness(OwnIdleness):
    """Base of GBS and SEBS: shared idleness, intentions, one broadcast per arrival.

    Subclasses implement :meth:`decide`. Messages are read lazily (the strategy never
    answers one), which gives the same result as applying each at delivery.
    """

    uses_messages = True
    lazy_messages = True
    #: ARRIVED (type 31) or INTENT (type 32)
    message_kind: ClassVar[str] = INTENT

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.intent = [-1] * self.n_agents
        #: number of *other* robots whose announced goal is each vertex
        self.n_intent = [0] * self.graph.n_vertices
        #: when each intention slot expires (``intent_ttl``; GBS sends no intentions)
        self.expiry = IntentExpiry(self.graph, getattr(self.params, "intent_ttl", None),
                                   self.n_agents)
        if getattr(self.params, "share_idleness_log", False):
            idleness_log.enable(self)

    def on_start(self, vertex: int, t: float) -> list[Message]:
        self.expiry.set_graph(self.graph, self.speed)
        return super().on_start(vertex, t)

    def rebuild_graph_caches(self) -> None:
        super().rebuild_graph_caches()
        self.expiry.set_graph(self.graph)

    def decide(self, c: int, t: float) -> int:
        raise NotImplementedError

    def read_inbox(self) -> None:
        if self.message_kind == INTENT:  # a team that sends only intentions: the fast loop
            apply_intent_messages(self.inbox, self.belief, self.intent, self.n_intent,
                                  self.agent_id, self.expiry)
        else:
            apply_arrival_messages(self.inbox, self.belief, self.intent, self.n_intent,
                                   self.agent_id, expiry=self.expiry)

    def on_pass(self, vertex: int, t: float) -> None:
        if self.inbox:
            self.read_inbox()
        self.belief.visit(vertex, t)

    def on_arrival(self, vertex: int, t: float) -> tuple[int, list[Message]]:
        if self.inbox:
            self.read_inbox()
        self.belief.visit(vertex, t)
        self.expiry.expire(self.intent, self.n_intent, t)
        if not self.graph.adjacency[vertex]:  # a closed vertex: wait
            return vertex, []
        nxt = self.decide(vertex, t)
        data = (vertex, nxt) if self.message_kind == INTENT else (vertex,)
        return nxt, [Message(self.agent_id, self.message_kind, data)]
