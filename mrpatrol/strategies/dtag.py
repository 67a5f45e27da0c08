"""DTAG, Dynamic Task Assignment — Greedy (Farinelli et al. 2017; baselines.md §11).

Each robot keeps a global idleness estimate g (starting at 100 s), merged with the
vectors the others broadcast. At its goal c it zeroes g(c) and goes to the vertex — any
vertex, not just a neighbour — with the highest utility

    U(v) = θ_idl·g(v) + θ_nav·sp(c, v) + θ_od·‖o − p_v‖,

first index on ties; sp is in cost units (the map's pixel; see ``cost_unit``) and the
distance from the robot's origin o (its start vertex's position) in metres. After
deciding it broadcasts g in tenths of a second (Int16, 32000 when too large) with the
entry of its new goal forced to 0 — that is how it claims the goal — and the goal id.

A receiver merges ``g ← min(g, received)``. If the sender's goal is its own goal, it
gives it up at once, as patrolling_sim does: it takes that goal as its current vertex
(no visit, quirk: later path costs are measured from a vertex it never reached), zeroes
it, decides again and heads for the new goal without telling anyone. In this simulator
the robot turns at the next vertex it reaches (robots move vertex to vertex).

With priorities (docs/priorities.md) the idleness term is weighted, ``θ_idl·g(v)·w_v/mean w``.

Choices (faithful by default): vertices passed on the way to a distant goal are not
visits for the robot's own estimate (``learn_passes=False``, baselines.md §1.5; the
metrics still count them); messages carry Int16 tenths (``quantise``). The Int16 cap is
applied above 32767: patrolling_sim caps above 32768, so exactly 32768 overflows there.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from mrpatrol.strategies.base import Message, Strategy
from mrpatrol.strategies.dta_common import (
    IDLENESS,
    MAX_CACHED_ROWS,
    SharedIdleness,
    cost_table,
    cost_unit,
)
from mrpatrol.strategies.open_world import is_cut


class DTAGParams(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    theta_idleness: float = 1.0
    theta_navigation: float = -0.75
    theta_distance_from_origin: float = -5.0
    #: g of every vertex at t = 0, seconds
    initial_idleness: float = Field(100.0, ge=0)
    #: metres per cost unit for sp (None: the map's resolution, else 1 m)
    cost_unit: float | None = Field(None, gt=0)
    #: send idleness as Int16 tenths of a second, as patrolling_sim
    quantise: bool = True
    #: count vertices passed on the way as own visits (clean) or not (faithful)
    learn_passes: bool = False


class DTAGreedy(Strategy):
    name = "dtag"
    Params = DTAGParams
    uses_messages = True
    #: the robot acts on a message (giving up a goal) only at its next vertex, so messages
    #: are queued and replayed in order, with their delivery times, at its next callback
    lazy_messages = True

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        p = self.params
        n = self.graph.n_vertices
        self.idle = SharedIdleness(n, p.initial_idleness, p.quantise)
        self.costs = cost_table(self.graph, cost_unit(self.graph, p.cost_unit))
        self.current = -1
        self.next = -1
        self.origin_term = np.zeros(n)
        self._static: dict[int, np.ndarray] = {}
        self._u = np.empty(n)
        self._theta_idl = float(p.theta_idleness)
        self._scale: np.ndarray | None = None
        self.redirect: int | None = None
        self._outbox: list[Message] = []
        #: True once the map view changed (open world: distances may be infinite)
        self._changed_map = is_cut(self.graph)  # built on a cut view (a joiner)
        #: alone in the team: no messages (until another robot is heard; a joiner never is)
        self._solo = self.n_agents == 1 and self.agent_id == 0

    # ------------------------------------------------------------------ decision
    def decide(self, t: float) -> int:
        """Zero g at the current vertex and return the best other vertex."""
        c = self.current
        idle = self.idle
        idle.zero(c, t)
        u = self._u
        np.subtract(t, idle.last, out=u)
        if self._scale is not None:  # priorities: θ_idl · g(v) · w_v / mean w
            u *= self._scale
        if self._theta_idl != 1.0:
            u *= self._theta_idl
        u += self._static_term(c)
        u[c] = -np.inf
        best = int(u.argmax())
        if self._changed_map and not u[best] > -np.inf:
            return c  # nothing else reachable: wait here
        return best

    def _static_term(self, c: int) -> np.ndarray:
        """θ_nav·sp(c, ·) + θ_od·‖o − p_·‖, the part of U that does not change with time."""
        row = self._static.get(c)
        if row is None:
            if len(self._static) >= MAX_CACHED_ROWS:
                self._static.clear()
            cost = self.costs.row(c)
            row = self.params.theta_navigation * cost + self.origin_term
            if self._changed_map:  # never a goal that cannot be reached
                row[~np.isfinite(cost)] = -np.inf
            self._static[c] = row
        return row

    def on_graph_change(self, t: float, changed: Sequence[tuple[int, int]]) -> list[Message] | None:
        """The map view changed: new path costs (static utility terms are rebuilt); a goal
        that became unreachable is replaced at the next vertex (see :meth:`on_pass`)."""
        self._changed_map = True
        self.costs = cost_table(self.graph, cost_unit(self.graph, self.params.cost_unit))
        self._static.clear()
        return None

    def _arrive(self, v: int, t: float) -> tuple[int, list[Message]]:
        self.current = v
        self.next = self.decide(t)
        if self._solo:
            return self.next, []
        vector = self.idle.encode(t, claim=self.next)
        return self.next, [Message(self.agent_id, IDLENESS, (vector, self.next))]

    def bind(self, context: Any) -> None:
        super().bind(context)
        self._scale = None if self.weight_scale is None else np.asarray(self.weight_scale)

    # ------------------------------------------------------------------ callbacks
    def on_start(self, vertex: int, t: float) -> list[Message]:
        d = self.graph.positions - self.graph.positions[vertex]
        self.origin_term = self.params.theta_distance_from_origin * np.hypot(d[:, 0], d[:, 1])
        return []

    def read_inbox(self) -> None:
        box = self.inbox
        if not box:
            return
        last = self.idle.last
        self._solo = False
        for msg, t in box:
            if msg.kind != IDLENESS:
                continue
            vector, sender_next = msg.data
            np.maximum(last, vector.stamps if t == vector.sent_at else t - vector.seconds,
                       out=last)
            if sender_next == self.next and self.next >= 0:
                self._give_up(t)
        box.clear()

    def _give_up(self, t: float) -> None:
        """Another robot announced our goal: treat it as reached and choose again."""
        self.current = self.next
        self.next = self.redirect = self.decide(t)

    def on_arrival(self, vertex: int, t: float) -> tuple[int, list[Message]]:
        self.read_inbox()
        if self.redirect is not None:  # the goal was given up: just a vertex on the way
            return self._passing(vertex, t), []
        return self._arrive(vertex, t)

    def on_pass(self, vertex: int, t: float) -> int | None:
        self.read_inbox()
        return self._passing(vertex, t)

    def _passing(self, v: int, t: float) -> int | None:
        if self.params.learn_passes:
            self.idle.zero(v, t)
        if (self._changed_map and self.redirect is None and self.next >= 0
                and not np.isfinite(self.graph.paths.distance(v, self.next))):
            self.current = v  # the goal became unreachable: choose again from here
            self.redirect = self.next = self.decide(t)
        goal, self.redirect = self.redirect, None
        if goal == v:  # the new goal is right here: arrive now, send from a timer
            goal, self._outbox = self._arrive(v, t)
            if self._outbox:
                self.wake_at(t)
        return goal

    def on_timer(self, t: float) -> list[Message] | None:
        self.read_inbox()
        out, self._outbox = self._outbox, []
        return out

