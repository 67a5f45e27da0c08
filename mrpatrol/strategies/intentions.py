"""Arrival/intention messages shared by SEBS-style strategies and by SUNS/MNS.

patrolling_sim's type-32 message ``intent(reached, next)`` (and GBS's type-31
``arrived(reached,)``): a receiver sets its last visit of ``reached`` to the delivery
time and records ``next`` as the sender's goal, keeping a count of how many other robots
announced each vertex. In patrolling_sim intention slots are never cleared, only
overwritten by the sender's next broadcast (baselines.md §1.2).

**Expiry (open world).** A robot that fails never sends again, so its last intention
would block its vertex for the rest of the run. Here an intention expires
``intent_ttl × max(1 s, τ)`` after its delivery, τ being the announced edge's travel time
(its length over the receiver's nominal speed): a live sender supersedes it after about τ
(plus delay), so a generous factor (:data:`DEFAULT_INTENT_TTL`) never expires a live
robot's intention in a static run, and a dead robot's intention is gone within
``intent_ttl`` edges' time. ``intent_ttl=None`` keeps patrolling_sim's never-cleared slots.
Sender ids beyond the initial team (robots that joined) get slots as they are heard.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from mrpatrol.graph.core import PatrolGraph
from mrpatrol.strategies.base import IdlenessBelief, Message

ARRIVED = "arrived"
INTENT = "intent"
KINDS = (ARRIVED, INTENT)
#: the last message of a robot that announces its failure (open world): its slot is cleared
FAIL = "fail"

#: intention time-to-live, in travel times of the announced edge (docs/strategies.md)
DEFAULT_INTENT_TTL = 100.0


class IntentExpiry:
    """Expiry of the intention slots of one robot (see the module docstring).

    The hot path (every delivered intention) only stores the sender's last queued
    ``(message, delivery time)`` pair in its slot of :attr:`held` (one store, written by
    :func:`apply_arrival_messages`: the message gives the announced edge, the pair its
    delivery time); :meth:`expire` first compares the oldest delivery with
    a lower bound on every time-to-live (``ttl × max(1 s, shortest edge's travel time)``),
    so a static run pays one ``min`` over the team per decision.

    Parameters
    ----------
    graph : PatrolGraph
        The robot's map (edge lengths give the announced legs' travel times).
    ttl : float or None
        Time-to-live in travel times of the announced edge; None: never expire.
    n_agents : int
        The initial team size (slots grow with the sender ids heard).
    """

    __slots__ = ("bound", "graph", "held", "next_check", "speed", "ttl")

    def __init__(self, graph: PatrolGraph, ttl: float | None, n_agents: int) -> None:
        self.ttl = ttl
        #: per sender, its last ``(intent message, delivery time)``; None: no intention held
        self.held: list[tuple[Message, float] | None] = [None] * n_agents
        self.speed = 1.0
        #: no slot can expire before this time (a lower bound, see :meth:`expire`)
        self.next_check = -math.inf
        self.set_graph(graph)

    def set_graph(self, graph: PatrolGraph, speed: float | None = None) -> None:
        """Use ``graph`` (a new map view) and ``speed`` (if given) from now on."""
        self.graph = graph
        if speed is not None:
            self.speed = float(speed)
        lengths = graph.lengths
        shortest = float(lengths.min()) / self.speed if len(lengths) else 1.0
        self.bound = math.inf if self.ttl is None else self.ttl * max(1.0, shortest)
        self.next_check = math.inf if self.ttl is None else -math.inf

    def grow(self, n: int) -> None:
        """Make room for sender ids below ``n``."""
        k = n - len(self.held)
        if k > 0:
            self.held.extend([None] * k)

    def lifetime(self, reached: int, nxt: int) -> float:
        """How long an intention ``reached → nxt`` lives, in seconds."""
        g = self.graph
        length = g.adjacency_lengths[reached].get(nxt)
        if length is None:
            length = g.paths.distance(reached, nxt)
        tau = length / self.speed if math.isfinite(length) else 1.0
        return self.ttl * max(1.0, tau)

    def expire(self, intent: list[int], counts: list[int], t: float) -> None:
        """Clear the slots whose time-to-live ended before ``t``.

        Every slot's delivery time only grows (or becomes inf when cleared), so
        ``min(delivered) + bound`` is a lower bound on the next expiry that stays valid
        until the next call: before :attr:`next_check` this returns at once, and a static
        run pays one comparison per decision.
        """
        if t <= self.next_check:
            return
        held = self.held
        oldest = min((item[1] for item in held if item is not None), default=math.inf)
        if oldest == math.inf:  # no intention held: any new one sets a finite time
            return
        if t - oldest <= self.bound:
            self.next_check = oldest + self.bound
            return
        bound = self.bound
        for s, item in enumerate(held):
            if item is None:
                continue
            nxt = intent[s]
            if nxt < 0:  # cleared by an announced failure
                held[s] = None
                continue
            msg, d = item
            age = t - d
            if age > bound and age > self.lifetime(msg.data[0], nxt):
                counts[nxt] -= 1
                intent[s] = -1
                held[s] = None
        self.next_check = -math.inf  # slots older than the bound remain: check again next time


def clear_slot(intent: list[int], counts: list[int], sender: int) -> None:
    """Forget ``sender``'s intention (it announced its failure)."""
    if 0 <= sender < len(intent) and intent[sender] >= 0:
        counts[intent[sender]] -= 1
        intent[sender] = -1


def apply_arrival_messages(box: list[tuple[Message, float]], belief: IdlenessBelief,
                           intent: list[int], counts: list[int], me: int,
                           kinds: Sequence[str] = KINDS, expiry: IntentExpiry | None = None) -> None:
    """Apply queued ``(msg, delivery_time)`` pairs in order and empty ``box``.

    The hot path of a team run (every decision reaches n − 1 robots), so it is one flat
    loop; own messages are ignored, as in the C++ agents. ``intent`` grows when a sender
    id beyond it is heard (a robot that joined); ``expiry`` records when each new
    intention ends.
    """
    last, amin = belief.last, belief.amin
    if expiry is not None and expiry.ttl is not None:
        held: list = expiry.held
    else:  # nothing expires: write into a scratch list (cheaper than a test per message)
        held = [None] * len(intent)
    for item in box:
        msg, t = item
        if msg.kind not in kinds or msg.sender == me:
            if msg.kind == FAIL:
                clear_slot(intent, counts, msg.sender)
            continue
        data = msg.data
        reached = data[0]
        if t > last[reached]:
            last[reached] = t
            if reached == amin:
                amin = -1
        if len(data) > 1:
            s, nxt = msg.sender, data[1]
            try:
                old = intent[s]
            except IndexError:  # a robot that joined (zero cost on the common path)
                grow_slots(s + 1, intent, expiry, held)
                old = -1
            if old != nxt:
                if old >= 0:
                    counts[old] -= 1
                intent[s] = nxt
                counts[nxt] += 1
            held[s] = item
    belief.amin = amin
    box.clear()


def apply_intent_messages(box: list[tuple[Message, float]], belief: IdlenessBelief,
                          intent: list[int], counts: list[int], me: int,
                          expiry: IntentExpiry | None = None) -> None:
    """:func:`apply_arrival_messages` for a team that sends only ``intent(reached, next)``
    (SUNS, MNS, SEBS): the same result, with one unpacking per message instead of a
    length test and two subscripts — the hottest loop of a team run."""
    last, amin = belief.last, belief.amin
    if expiry is not None and expiry.ttl is not None:
        held: list = expiry.held
    else:  # nothing expires: write into a scratch list (cheaper than a test per message)
        held = [None] * len(intent)
    for item in box:
        msg, t = item
        if msg.kind != INTENT or msg.sender == me:
            if msg.kind == FAIL:
                clear_slot(intent, counts, msg.sender)
            continue
        reached, nxt = msg.data
        if t > last[reached]:
            last[reached] = t
            if reached == amin:
                amin = -1
        s = msg.sender
        try:
            old = intent[s]
        except IndexError:  # a robot that joined (zero cost on the common path)
            grow_slots(s + 1, intent, expiry, held)
            old = -1
        if old != nxt:
            if old >= 0:
                counts[old] -= 1
            intent[s] = nxt
            counts[nxt] += 1
        held[s] = item
    belief.amin = amin
    box.clear()


def grow_slots(n: int, intent: list[int], expiry: IntentExpiry | None, scratch: list) -> None:
    """Make room for sender ids below ``n`` (a robot that joined) in ``intent``, in
    ``expiry``'s slots and in the ``scratch`` list standing in for them."""
    if len(intent) < n:
        intent.extend([-1] * (n - len(intent)))
    if expiry is not None:
        expiry.grow(n)
    if len(scratch) < n:
        scratch.extend([None] * (n - len(scratch)))
