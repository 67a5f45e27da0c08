"""Broadcasting the whole idleness log, a strategy option (``share_idleness_log=True``).

The option is MAGESim's message content (github jward0/magesim), made a parameter of every
strategy that keeps an :class:`~mrpatrol.strategies.base.IdlenessBelief` (SUNS, MNS, SEBS,
GBS) rather than a MAGESim special case:

* **Sender.** MAGESim's SPNS/MNS agent (dynamic_environment 2021a93,
  ``src/agent/strategies.jl``, ``make_decisions_SPNS!``; gnn_test f7ab1d6,
  ``src/agent/agent.jl``, ``make_decisions!``) enqueues two messages per decision: an
  ``IdlenessLogMessage`` holding its whole ``idleness_log`` and a ``GoingToMessage`` holding
  its target. Here a decision sends ``Message(kind="idleness_log", data=last)`` — the
  sender's last-visit time of every vertex, a tuple — *before* the strategy's own message
  (``intent(reached, next)``, or nothing more for GBS, whose ``arrived`` says nothing the log
  does not). They are two broadcasts, so each has its own loss draw, as in MAGESim's
  ``pass_messages!`` (``src/agent/message_passer.jl``), which draws once per message taken
  from an outbox.
* **Receiver.** MAGESim pools a received log with its own by ``min.(own, received)``
  (``observe_world!`` on dynamic_environment, ``make_decisions!`` on gnn_test): the lower
  idleness, i.e. the *later* visit time, wins per vertex (:func:`merge_log`). From an
  intention it then takes only the goal — the visit the sender reports travels in its log,
  as a ``GoingToMessage`` carries only the target — so a receiver that lost the log but got
  the intention learns the goal and nothing about the sender's vertex, as in MAGESim.

MAGESim keeps idleness as a per-step counter, so a received log is one step stale there;
mrpatrol's log holds visit *times*, which are exact whenever they arrive.

Off (the default), nothing here runs: :func:`enable` replaces the instance's ``on_arrival``
and ``read_inbox`` only when the option is on, so static runs execute exactly the code
they did before.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pydantic import BaseModel, ConfigDict

from mrpatrol.strategies.base import IdlenessBelief, Message
from mrpatrol.strategies.intentions import ARRIVED, KINDS, apply_arrival_messages

#: the kind of a whole-log message
IDLENESS_LOG = "idleness_log"


class IdlenessLogParams(BaseModel):
    """The option, for the ``Params`` of strategies that can share their log."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    #: broadcast the whole idleness log (last-visit times) with every decision, and merge
    #: received logs (the later visit per vertex); intentions then carry only the goal
    share_idleness_log: bool = False


def log_message(sender: int, belief: IdlenessBelief) -> Message:
    """The whole-log broadcast of ``sender``: its last-visit times as a tuple (immutable,
    so a receiver cannot reach the sender's live belief)."""
    return Message(sender, IDLENESS_LOG, tuple(belief.last))


def merge_log(belief: IdlenessBelief, log: tuple[float, ...]) -> None:
    """Keep, per vertex, the later of ``belief``'s last visit and ``log``'s.

    Examples
    --------
    >>> b = IdlenessBelief(3)
    >>> b.last[:] = [5.0, 0.0, 9.0]
    >>> merge_log(b, (2.0, 7.0, 9.5))
    >>> b.last
    [5.0, 7.0, 9.5]
    """
    last = belief.last
    n = min(len(last), len(log))  # the same vertex set, unless a log is malformed
    last[:n] = map(max, last[:n], log[:n])  # in place: callers hold references to the list
    belief.amin = -1


def enable(strategy: Any, kinds: Sequence[str] = KINDS) -> None:
    """Switch ``strategy`` to log sharing.

    ``strategy`` is an instance with ``belief``, ``intent``, ``n_intent`` and ``expiry``
    whose own ``read_inbox`` is :func:`apply_arrival_messages` over the message ``kinds``.
    """
    base_arrival = strategy.on_arrival
    me = strategy.agent_id
    # where the intentions' "reached" visits go: nowhere the robot reads (module notes)
    scratch = IdlenessBelief(strategy.graph.n_vertices)

    def on_arrival(vertex: int, t: float) -> tuple[int, list[Message]]:
        goal, msgs = base_arrival(vertex, t)
        if not msgs:  # a lone robot that talks to nobody stays silent
            return goal, msgs
        own = [m for m in msgs if m.kind != ARRIVED]  # GBS's arrival is in the log
        return goal, [log_message(me, strategy.belief), *own]

    def read_inbox() -> None:
        box, belief = strategy.inbox, strategy.belief
        for msg, _t in box:
            if msg.kind == IDLENESS_LOG and msg.sender != me:
                merge_log(belief, msg.data)
        apply_arrival_messages(box, scratch, strategy.intent, strategy.n_intent, me, kinds,
                               strategy.expiry)

    strategy.on_arrival = on_arrival
    strategy.read_inbox = read_inbox
