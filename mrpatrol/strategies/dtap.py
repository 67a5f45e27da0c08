"""DTAP, Dynamic Task Assignment with Partitioning (Farinelli et al. 2017; baselines.md §12).

patrolling_sim's ``DTASSIPart``: a sequential single-item auction in which each robot's
bids grow with the distance from the centre of the vertices it currently holds, so a
compact partition of the graph emerges from who holds the lowest bid for each vertex.

**State per robot**: a global idleness estimate g (starts at 2N, merged with the vectors
others broadcast, :class:`~mrpatrol.strategies.dta_common.SharedIdleness`), a bid table
``bids[v] = (value, holder)`` (starts at (999999, nobody); bids never expire), its tasks
(vertices it holds), their centre, and its goals ``next`` and ``next_next``.

**Utility** of v seen from a: ``U(a, v) = θ_idl·g(v) + θ_hop·hops(a, v)·N``.
**Bid** for v: 0 if v is ``next`` or ``next_next``, else ``sp(v, centre)·(1 + n_tasks)``
in cost units (the map's pixel, see ``cost_unit``).

**Auction for the goal after a** (runs while the robot travels to a): advance g (which
zeroes the current vertex), clear the marks, mark the current vertex and a; select the
unmarked v of highest U(a, ·) (first index), mark it, store the own bid for it and
broadcast ``TR(v, ⌊bid⌋)``; wait ``min(timeout, 1 + 0.1·n_tasks)`` s (a timer). Then: if
the robot still holds v it wins (tasks refreshed); else if v is adjacent, far idler than
usual (``g(v) > mean g + 2·std g``) and unclaimed (stored bid ≠ 0) it takes v anyway;
else it selects the next best v (when every vertex is marked, the marks are cleared and
only the current vertex re-marked), bids, broadcasts and waits again.

**Receiving** ``TR(v, b)`` from r: store (b, r) unless the stored bid beats it, then the
same with the own bid; if this robot now holds v it broadcasts ``BID(v, ⌊value⌋)`` —
every robot stores every BID it hears the same way. An idleness vector is merged. A bid
beats another when it is lower by the hysteresis factor ``1 + hist``; equal bids are
ordered by robot id (``ties="lowest_id"``, default) or, as in patrolling_sim, the newer
replaces the stored one (``ties="replace"``: robots that start on one vertex then take
each other's auctions for ever and never leave; see docs/strategies-planning.md).
Whenever the tasks change the centre is recomputed: the candidate (current vertex first,
then the task vertices other than the old centre, by id) with the smallest sum of costs
to all tasks (strict <).

**Arrival at next**: if the auction for ``next_next`` is still running the robot waits at
the vertex until it ends (:meth:`Strategy.stay_until`). Then it zeroes g of the vertex it
*left* (quirk "stale zero", kept: the vertex reached is only zeroed when the next auction
starts), sets current, ``next ← next_next``, zeroes g(next) (its claim), broadcasts its
idleness vector (Int16 tenths) and starts the auction for the new ``next_next``. The very
first decision at t = 0 runs one auction at the start vertex, which therefore waits at
least 1 s (as in patrolling_sim). All messages go through the simulator's communication
model; with loss, delay or range limits robots simply hold stale bids. A lost TR means
nobody answers, the timer fires and the auctioneer keeps its own bid, so with loss = 1
every robot wins every auction and patrols greedily on its own estimate.

Priorities and mixed teams (docs/priorities.md): the utility's idleness term is weighted,
``θ_idl·g(v)·w_v/mean w``, and bids are multiplied by ``v_team / v_own`` (bids in time).

Choices (faithful unless said, baselines.md §1.5, §12 quirks): the "repeat goal" quirk is
kept (when all vertices get marked, ``next`` itself can win with bid 0 and the robot makes
a zero-length leg, here a 1 s stay); vertices passed on the way are not own visits
(``learn_passes``); bids and idleness are sent as truncated Int16 (``quantise``). Timing
follows patrolling_sim (real timers, not instantaneous auctions). The unused
``theta_navigation`` and ``threshold`` of DTASSI.params are not parameters here.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from mrpatrol.strategies.base import Message, Strategy
from mrpatrol.strategies.dta_common import (
    IDLENESS,
    SharedIdleness,
    cost_table,
    cost_unit,
    hop_table,
    hop_terms,
    int16_field,
)
from mrpatrol.strategies.open_world import is_cut

TASK_REQUEST = "dtap_task_request"
BID = "dtap_bid"
NO_BID = 999999.0
NOBODY = -1
#: seconds without a message after which a teammate's tasks are re-auctioned (open world)
DEFAULT_SILENCE_TIMEOUT = 300.0
#: the kind of the last message of a robot that announces its failure (open world)
FAIL = "fail"


class DTAPParams(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    #: cap on each wait for bids, seconds
    timeout: float = Field(3.0, gt=0)
    theta_idleness: float = 1.0
    theta_hop: float = -2.0
    #: hysteresis: a stored bid is replaced only by one at most value / (1 + hist)
    hist: float = Field(0.0, ge=0)
    #: who holds a vertex when bids are equal: "lowest_id" (clean, default) orders bids by
    #: (value, robot id), so all robots agree; "replace" (patrolling_sim) lets an equal
    #: bid replace the stored one, which deadlocks robots that start on one vertex here
    ties: Literal["lowest_id", "replace"] = "lowest_id"
    #: g of every vertex at t = 0, seconds (None: 2 × number of vertices)
    initial_idleness: float | None = Field(None, ge=0)
    #: metres per cost unit for bids (None: the map's resolution, else 1 m)
    cost_unit: float | None = Field(None, gt=0)
    #: send idleness as Int16 tenths and bids as truncated Int16, as patrolling_sim
    quantise: bool = True
    #: count vertices passed on the way as own visits (clean) or not (faithful)
    learn_passes: bool = False
    #: a robot not heard for this many seconds is taken as gone and the vertices it holds
    #: are open to auction again (None: never; open world, docs/strategies-planning.md)
    silence_timeout: float | None = Field(DEFAULT_SILENCE_TIMEOUT, gt=0)


class Auction:
    """One running auction: the vertex it is for the goal after ``origin``."""

    __slots__ = ("deadline", "origin", "vertex")

    def __init__(self, origin: int, vertex: int, deadline: float) -> None:
        self.origin = origin
        self.vertex = vertex
        self.deadline = deadline


class DTAP(Strategy):
    name = "dtap"
    Params = DTAPParams
    uses_messages = True

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        p = self.params
        n = self.graph.n_vertices
        self.n = n
        init = 2.0 * n if p.initial_idleness is None else p.initial_idleness
        self.idle = SharedIdleness(n, init, p.quantise)
        self.costs = cost_table(self.graph, cost_unit(self.graph, p.cost_unit))
        self.hops = hop_table(self.graph)
        self.hop_term = hop_terms(self.graph, p.theta_hop * n)
        self._theta_idl = float(p.theta_idleness)
        self._scale: np.ndarray | None = None
        self._time_factor = 1.0
        self._gain = 1.0 + p.hist
        self._replace_ties = p.ties == "replace"
        self.bid_value = [NO_BID] * n
        self.bid_holder = [NOBODY] * n
        self.tasks = np.zeros(n, dtype=bool)
        self.n_tasks = 0
        self._dirty: list[int] = []  # bids changed since the tasks were last refreshed
        self.center = -1
        #: costs from the centre; infinite until the robot has a position (on_start), so a
        #: robot that hears a request before it starts (a joiner) never outbids anyone
        self._center_costs: list[float] = [float('inf')] * n
        #: 0 for unmarked vertices, -inf for marked ones (added to the utilities)
        self._mark = np.zeros(n)
        self._n_marked = 0
        self._u = np.empty(n)
        self.current = -1
        self.next = -1
        self.next_next = -1
        self.auction: Auction | None = None
        self.started = False
        #: when each other robot was last heard (open world: silence detection)
        self.heard: dict[int, float] = {}
        #: alone in the team: no messages (until another robot is heard)
        self._solo = self.n_agents == 1 and self.agent_id == 0  # a joiner is never alone
        self._changed_map = is_cut(self.graph)  # built on a cut view (a joiner)

    # ------------------------------------------------------------------ bids and tasks
    def bid(self, v: int) -> float:
        if v == self.next or v == self.next_next:
            return 0.0
        b = self._center_costs[v] * (1 + self.n_tasks)
        return b if self._time_factor == 1.0 else b * self._time_factor

    def bind(self, context: Any) -> None:
        """Priorities weight the utility's idleness term; in a mixed team bids are in travel
        time relative to the team (``· v_team / v_own``: a slow robot bids higher)."""
        super().bind(context)
        self._scale = None if self.weight_scale is None else np.asarray(self.weight_scale)
        self._time_factor = self.time_factor()

    def wire(self, value: float) -> float:
        """A bid as it travels in a message."""
        return int16_field(value) if self.params.quantise else value

    def force_bid(self, v: int, value: float) -> None:
        self.bid_value[v] = value
        self.bid_holder[v] = self.agent_id
        self._dirty.append(v)

    def update_bid(self, v: int, value: float, holder: int) -> None:
        """Store (value, holder) for v if it beats the stored bid; then refresh the tasks."""
        stored, needed = self.bid_value[v], self._gain * value
        if stored > needed or (stored == needed and (self._replace_ties
                                                     or holder < self.bid_holder[v])):
            self.bid_value[v] = value
            self.bid_holder[v] = holder
            self._dirty.append(v)
        if self._dirty:
            self.refresh_tasks()

    def answer_request(self, v: int, value: float, sender: int) -> list[Message] | None:
        """A task request: store the sender's bid, then the own one; announce if held.
        (``update_bid`` twice, written out: this runs for every robot at every round.)"""
        values, holders, gain, replace = self.bid_value, self.bid_holder, self._gain, \
            self._replace_ties
        stored, needed = values[v], gain * value
        if stored > needed or (stored == needed and (replace or sender < holders[v])):
            values[v] = value
            holders[v] = sender
            self._dirty.append(v)
        if self._dirty:
            self.refresh_tasks()
        me = self.agent_id
        mine = 0.0 if v == self.next or v == self.next_next else \
            self._center_costs[v] * (1 + self.n_tasks)
        stored, needed = values[v], gain * mine
        if stored > needed or (stored == needed and (replace or me < holders[v])):
            values[v] = mine
            holders[v] = me
            self._dirty.append(v)
            self.refresh_tasks()
        if holders[v] == me:
            return [Message(me, BID, (v, self.wire(values[v])))]
        return None

    def refresh_tasks(self) -> None:
        """tasks[v] = (I hold v); recompute the centre if any entry changed."""
        me, tasks, holder = self.agent_id, self.tasks, self.bid_holder
        changed = False
        for v in self._dirty:
            mine = holder[v] == me
            if tasks[v] != mine:
                tasks[v] = mine
                self.n_tasks += 1 if mine else -1
                changed = True
        self._dirty.clear()
        if changed:
            self.recompute_center()

    def set_center(self, c: int) -> None:
        self.center = c
        self._center_costs = self.costs.row_list(c)

    def recompute_center(self) -> None:
        held = np.flatnonzero(self.tasks)
        if len(held) == 0:
            self.set_center(self.current)
            return
        candidates = [self.current, *(int(v) for v in held if v != self.center)]
        sums = [float(self.costs.row(u)[held].sum()) for u in candidates]
        self.set_center(candidates[int(np.argmin(sums))])

    # ------------------------------------------------------------------ auctions
    def mark(self, v: int) -> None:
        if self._mark[v] == 0.0:
            self._mark[v] = -np.inf
            self._n_marked += 1

    def clear_marks(self) -> None:
        self._mark.fill(0.0)
        self._n_marked = 0

    def select(self, a: int, t: float) -> int:
        if self._n_marked == self.n:
            self.clear_marks()
            self.mark(self.current)
        u = self._u
        np.subtract(t, self.idle.last, out=u)
        if self._scale is not None:  # priorities: θ_idl · g(v) · w_v / mean w
            u *= self._scale
        if self._theta_idl != 1.0:
            u *= self._theta_idl
        u += self.hop_term[a]
        u += self._mark
        if self._changed_map:  # never a vertex that cannot be reached from a
            u[~np.isfinite(self.costs.row(a))] = -np.inf
        v = int(u.argmax())
        if not u[v] > -np.inf:
            v = a  # nothing reachable left to offer: repeat the goal (a 1 s stay)
        self.mark(v)
        return v

    def _offer(self, a: int, t: float) -> list[Message]:
        """Select, bid, broadcast a task request and set the timer."""
        v = self.select(a, t)
        b = self.bid(v)
        self.force_bid(v, b)
        wait = min(self.params.timeout, 1.0 + 0.1 * self.n_tasks)
        self.auction = Auction(a, v, t + wait)
        self.wake_at(t + wait)
        if self._solo:
            return []
        return [Message(self.agent_id, TASK_REQUEST, (v, self.wire(b)))]

    def start_auction(self, a: int, t: float) -> list[Message]:
        self.release_silent(t)
        self.idle.zero(self.current, t)  # "advance": g(current) = 0
        self.clear_marks()
        self.mark(self.current)
        self.mark(a)
        return self._offer(a, t)

    def greedy(self, a: int, v: int, t: float) -> bool:
        if self.hops.row(a)[v] > 1 or self.bid_value[v] == 0:
            return False
        g = self.idle.values(t)
        return bool(g[v] > g.mean() + 2.0 * g.std())

    def settle(self, t: float) -> tuple[int | None, list[Message]]:
        """The timer of the running auction has expired: its winner, or the next round."""
        auc = self.auction
        assert auc is not None
        v = auc.vertex
        if self.bid_holder[v] == self.agent_id:
            self.refresh_tasks()
        elif not self.greedy(auc.origin, v, t):
            return None, self._offer(auc.origin, t)
        self.auction = None
        return v, []

    def _due(self, t: float) -> bool:
        return self.auction is not None and t >= self.auction.deadline

    # ------------------------------------------------------------------ callbacks
    def on_start(self, vertex: int, t: float) -> list[Message]:
        self.current = vertex
        self.set_center(vertex)
        return []

    def on_timer(self, t: float) -> list[Message] | None:
        if not self._due(t):
            return None  # a stale timer: that auction already ended or moved on
        won, msgs = self.settle(t)
        if won is not None:
            self._won(won)
        return msgs

    def _won(self, v: int) -> None:
        if self.started:
            self.next_next = v
        else:
            self.next = v

    def on_arrival(self, vertex: int, t: float) -> tuple[int, list[Message]]:
        msgs: list[Message] = []
        if not self.started and self.auction is None and self.next < 0:
            msgs = self.start_auction(vertex, t)  # the first decision: auction at the start
        if self._due(t):
            won, more = self.settle(t)
            msgs += more
            if won is not None:
                self._won(won)
        if self.auction is not None:  # wait here until the auction ends
            self.stay_until(self.auction.deadline)
            return vertex, msgs
        if self.started:
            self.idle.zero(self.current, t)  # quirk: zeroes the vertex just left
            self.current = vertex
            self.next = self.next_next
            self.idle.zero(self.next, t)  # claim it
        if self._changed_map and not np.isfinite(self.graph.paths.distance(vertex, self.next)):
            self.next = vertex  # won before the map changed, unreachable now: stay
        self.started = True
        if not self._solo:
            msgs.append(Message(self.agent_id, IDLENESS, (self.idle.encode(t), self.next)))
        msgs += self.start_auction(self.next, t)
        return self.next, msgs

    def on_pass(self, vertex: int, t: float) -> None:
        if self.params.learn_passes:
            self.idle.zero(vertex, t)

    # ------------------------------------------------------------------ open world
    def release(self, robot: int) -> None:
        """Forget every bid held by ``robot``: its vertices are auctioned again."""
        holders, values = self.bid_holder, self.bid_value
        for v in range(self.n):
            if holders[v] == robot:
                holders[v] = NOBODY
                values[v] = NO_BID
        self.heard.pop(robot, None)

    def release_silent(self, t: float) -> None:
        """Release the tasks of every robot not heard for ``silence_timeout`` seconds."""
        timeout = self.params.silence_timeout
        if timeout is None or not self.heard:
            return
        for r in [r for r, h in self.heard.items() if t - h > timeout]:
            self.release(r)

    def on_graph_change(self, t: float, changed: Sequence[tuple[int, int]]) -> list[Message] | None:
        """The map view changed: new costs and hop tables, centre costs recomputed;
        unreachable vertices are never selected from then on."""
        p, g = self.params, self.graph
        self._changed_map = True
        self.costs = cost_table(g, cost_unit(g, p.cost_unit))
        self.hops = hop_table(g)
        self.hop_term = hop_terms(g, p.theta_hop * self.n)
        if self.current >= 0:
            self.recompute_center()
        return None

    def on_message(self, msg: Message, t: float) -> list[Message] | None:
        sender = msg.sender
        if sender != self.agent_id:
            self.heard[sender] = t
            self._solo = False
        kind = msg.kind
        if kind == FAIL:
            self.release(sender)
            return None
        if kind == TASK_REQUEST:
            v, b = msg.data
            return self.answer_request(v, b, msg.sender)
        if kind == BID:
            v, b = msg.data
            self.update_bid(v, b, msg.sender)
        elif kind == IDLENESS:
            self.idle.receive(t, msg.data[0])
        return None

