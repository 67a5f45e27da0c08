"""The open-world part of the engine: world events applied to a running :class:`Engine`.

Built only when a run has events, so static runs execute exactly the static engine. Every
event is a heap entry of class :data:`~mrpatrol.sim.engine.WORLD` (before deliveries,
arrivals, timers and the t = 0 start of its instant; agent −1, so events of one instant
fire in application order) dispatched to :meth:`OpenWorld.fire`. docs/open-world.md has
the model; the engine-side choices:

* **fail** — the robot's pending arrival, timer and delivery entries are removed from the
  heap at once (O(heap), i.e. O(team + messages in flight), once per fail — nothing is
  paid per event of the run); deliveries removed that way, and every later message to it,
  count as lost. Its comm position is frozen where it is, mid-edge included; its current
  leg in the Trace ends at the fail time as a leg from its last vertex to itself (a Trace
  leg joins vertices). With ``announce`` it first broadcasts ``Message(kind="leaving",
  data={"t": t})`` through the comm model.
* **join** — robot ``len(strategies)`` (the next free id) with its own strategy instance,
  built with the *initial* team size as ``n_agents``, an rng from
  ``SeedSequence([seed, JOIN_TAG, id])`` (static runs' ``spawn(2 + n_agents)`` is
  untouched); a visit of its vertex, ``on_start``, then its first decision.
* **closed vertex** — a robot at a vertex all of whose edges are closed in its map waits
  there (a visit each second) without a decision being asked of its strategy.
* **close / open / slow** — the true map (:class:`~mrpatrol.sim.world.WorldMap`) changes;
  robots move on it from then on with a depart function that routes around closed edges
  and waits (1 s, then decides again) when its goal is unreachable in what it knows. A
  robot on an edge that closes turns back: its arrival is replaced by one at the vertex it
  came from, ``t − t_departure`` later (a visit); its Trace leg becomes a leg from that
  vertex to itself. ``global`` knowledge: every alive robot's ``strategy.graph`` becomes the
  true view and ``on_graph_change(t, [edge])`` is called, in id order. ``local``: a robot
  learns the true state of the edges at a vertex when it departs from it (so after every
  arrival, and after a turn-back) and then gets ``strategy.graph`` = its own view and
  ``on_graph_change``; it routes on its own view. ``shared``: as ``local``, and a robot that
  sees a change itself broadcasts ``Message(kind="map", data=((u, v, closed, factor, t), …))``
  through the comm model (loss, range, delay; counted in ``messages_sent``); a receiver
  adopts every edge state newer than what it knows (by observation time ``t``), gets its
  new view and ``on_graph_change``, and does not relay it. The engine handles ``map``
  messages itself (strategies never see them), so every strategy shares maps alike; the
  bus then delivers through the per-robot handlers (no lazy-inbox shortcut).
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from mrpatrol.sim.events import EdgeTimeline, TeamTimeline, event_to_dict
from mrpatrol.sim.world import WorldMap, _with
from mrpatrol.strategies.base import Message

if TYPE_CHECKING:
    from mrpatrol.sim.engine import Engine

#: mixed with the seed for a joining robot's rng: SeedSequence([seed, JOIN_TAG, robot_id])
JOIN_TAG = 0x1013
#: the kind of the sign-off message of a robot failing with ``announce``
LEAVING = "leaving"
#: the kind of the map-sharing message under ``graph_knowledge="shared"``
MAP_MESSAGE = "map"


def _guard(st: Any) -> None:
    """A robot on a vertex whose edges are all closed (in its map) waits there and decides
    again 1 s later, without asking its strategy (which has no neighbour to choose)."""
    decide = st.on_arrival

    def on_arrival(vertex: int, t: float) -> tuple[int, list[Message]]:
        if not st.graph.adjacency[vertex]:
            return vertex, []
        return decide(vertex, t)
    st.on_arrival = on_arrival


class OpenWorld:
    """World events of one run, applied to ``engine`` (see the module notes)."""

    def __init__(self, engine: Engine, events: Sequence[Any], graph_knowledge: str) -> None:
        from mrpatrol.sim.engine import WORLD

        self.engine = engine
        self.events = tuple(events)
        self.knowledge = graph_knowledge
        self.local = graph_knowledge in ("local", "shared")
        self.share = graph_knowledge == "shared"
        self.map = WorldMap(engine.graph)
        self.join_vertices: list[int] = []
        #: per robot, the map state it knows (local knowledge)
        self.known: list[Any] = [frozenset()] * engine.n_agents
        #: per robot, when what it knows of each changed edge was observed (shared knowledge)
        self.seen: list[dict[tuple[int, int], float]] = [{} for _ in range(engine.n_agents)]
        if self.share:
            engine.handlers[:] = [self._hearing(a, h) for a, h in enumerate(engine.handlers)]
            engine.bus.lazy = False
            engine.bus.rebuild()
        self.changed = False  # has the map changed yet
        for st in engine.strategies:
            _guard(st)
        engine.on_event(WORLD, self.fire)
        for ev in self.events:
            engine.schedule(float(ev.at), WORLD, -1, ev)

    # ---------------------------------------------------------------- dispatch
    def fire(self, _agent: int, t: float, ev: Any) -> None:
        """Apply one event at time ``t``."""
        getattr(self, "_" + ev.kind)(t, ev)

    def _fail(self, t: float, ev: Any) -> None:
        from mrpatrol.sim.engine import DELIVER

        eng, r = self.engine, int(ev.robot)
        if ev.announce:
            eng.bus.send(r, [Message(r, LEAVING, {"t": t})], t)
        eng.alive[r] = False
        heap = eng._heap
        lost = eng.bus.lost
        keep = []
        for e in heap:
            if e[2] == r and e[1] >= DELIVER:
                if e[1] == DELIVER:
                    lost[e[4].sender] += 1
                continue
            keep.append(e)
        heap[:] = keep
        heapq.heapify(heap)
        eng._waiting[:] = [w for w in eng._waiting if w[0] != r]
        self._cut_leg(r, t, freeze=True)
        eng.bus.dead.add(r)
        eng.bus.rebuild()

    def _join(self, t: float, ev: Any) -> None:
        from mrpatrol.sim.engine import _handler

        eng = self.engine
        r, v = len(eng.strategies), int(ev.vertex)
        rng = np.random.default_rng(np.random.SeedSequence([eng.seed, JOIN_TAG, r]))
        graph = self.map.view(frozenset() if self.local else None)
        st = eng.strategy_cls(r, graph, eng.n_agents, rng, **eng.params)
        ctx = eng.new_context(r)
        if eng.robot_speeds is not None:
            eng.robot_speeds.append(ctx.speed)
        st.bind(ctx)
        _guard(st)
        eng.strategies.append(st)
        eng.contexts.append(ctx)
        h = _handler(st, eng.lazy_delivery)
        eng.handlers.append(self._hearing(r, h) if self.share else h)
        self.seen.append({})
        eng.goal.append(v)
        eng.alive.append(True)
        x, y = eng._xy[v]
        eng.leg.append((t, t, x, y, x, y))
        self.known.append(frozenset())
        self.join_vertices.append(v)
        eng.bus.rebuild()
        eng.visits.append((t, r, v, True))
        msgs = st.on_start(v, t)
        if msgs:
            eng.bus.send(r, msgs, t)
        eng._take_wakeups(r)
        gl, msgs = st.on_arrival(v, t)
        eng._apply(r, v, t, gl, msgs)

    def _close(self, t: float, ev: Any) -> None:
        self._map_change(t, ev.kind, ev.edge, 1.0)

    def _open(self, t: float, ev: Any) -> None:
        self._map_change(t, ev.kind, ev.edge, 1.0)

    def _slow(self, t: float, ev: Any) -> None:
        self._map_change(t, ev.kind, ev.edge, ev.factor)

    # ---------------------------------------------------------------- the map
    def _map_change(self, t: float, kind: str, edge: tuple[int, int], factor: float) -> None:
        eng = self.engine
        self.map.apply(kind, edge, factor)
        if not self.changed:
            self.changed = True
        eng._depart = self._motion()
        if kind == "close":
            for a in range(len(eng.strategies)):
                if eng.alive[a]:
                    self._turn_back_if_on(a, t, edge)
        if not self.local:
            view = self.map.view()
            for a, st in enumerate(eng.strategies):
                if eng.alive[a]:
                    st.graph = view
                    self._tell(a, t, [edge])

    def _tell(self, a: int, t: float, edges: list[tuple[int, int]]) -> None:
        eng = self.engine
        out = eng.strategies[a].on_graph_change(t, edges)
        if out:
            eng.bus.send(a, out, t)
        eng._take_wakeups(a)

    def _learn(self, a: int, v: int, t: float) -> None:
        """Local knowledge: robot ``a`` at ``v`` sees the true state of the edges at ``v``."""
        mine = self.known[a]
        edges = [(min(v, w), max(v, w)) for w in self.map.base.adjacency[v]]
        changed = [e for e in edges if self.map.edge_state(e, mine) != self.map.edge_state(e)]
        if changed:
            self.known[a] = self.map.learn(mine, changed)
            self.engine.strategies[a].graph = self.map.view(self.known[a])
            if self.share:
                seen = self.seen[a]
                data = []
                for e in changed:
                    seen[e] = t
                    closed, factor = self.map.edge_state(e)
                    data.append((e[0], e[1], closed, factor, t))
                self.engine.bus.send(a, [Message(a, MAP_MESSAGE, tuple(data))], t)
            self._tell(a, t, changed)

    def _hearing(self, a: int, inner: Any) -> Any:
        """Robot ``a``'s delivery handler with ``map`` messages applied to its map (shared)."""
        def deliver(msg: Message, t: float) -> list[Message] | None:
            if msg.kind != MAP_MESSAGE:
                return inner(msg, t)
            return self._hear(a, msg.data, t)
        return deliver

    def _hear(self, a: int, data: tuple, t: float) -> list[Message] | None:
        """Adopt the edge states in ``data`` newer than what robot ``a`` knows; its replies."""
        eng = self.engine
        if not eng.alive[a]:
            return None
        seen, state, changed = self.seen[a], self.known[a], []
        for u, v, closed, factor, t_obs in data:
            e = (u, v)
            if t_obs <= seen.get(e, -1.0):
                continue
            seen[e] = t_obs
            if self.map.edge_state(e, state) != (closed, factor):
                state = _with(state, e, (closed, factor))
                changed.append(e)
        if not changed:
            return None
        self.known[a] = state
        st = eng.strategies[a]
        st.graph = self.map.view(state)
        out = st.on_graph_change(t, changed)
        eng._take_wakeups(a)
        return out or None

    def _last_leg(self, a: int) -> int:
        legs = self.engine._legs
        for i in range(len(legs) - 1, -1, -1):
            if legs[i][0] == a:
                return i
        return -1

    def _cut_leg(self, a: int, t: float, freeze: bool) -> tuple[int, float] | None:
        """End robot ``a``'s current leg at ``t`` if it is mid-edge: (from vertex, depart time)."""
        eng = self.engine
        i = self._last_leg(a)
        if i < 0:
            return None
        _, t0, t1, u, w = eng._legs[i]
        if not t1 > t:
            return None
        f = (t - t0) / (t1 - t0)
        (x0, y0), (x1, y1) = eng._xy[u], eng._xy[w]
        xm, ym = x0 + f * (x1 - x0), y0 + f * (y1 - y0)
        back = t + (t - t0)
        eng._legs[i] = (a, t0, t if freeze else back, u, u)
        eng.leg[a] = (t, t, xm, ym, xm, ym) if freeze else (t, back, xm, ym, x0, y0)
        return u, t0

    def _turn_back_if_on(self, a: int, t: float, edge: tuple[int, int]) -> None:
        from mrpatrol.sim.engine import ARRIVE

        eng = self.engine
        i = self._last_leg(a)
        if i < 0:
            return
        _, t0, t1, u, w = eng._legs[i]
        if not (t1 > t and (min(u, w), max(u, w)) == edge):
            return
        self._cut_leg(a, t, freeze=False)
        heap = eng._heap
        heap[:] = [e for e in heap if not (e[2] == a and e[1] == ARRIVE)]
        heapq.heapify(heap)
        eng.schedule(t + (t - t0), ARRIVE, a, u)

    def _motion(self):
        """``depart(agent, vertex, t)`` on the changed map (see the module notes)."""
        from mrpatrol.sim.engine import ARRIVE, STAY_SECONDS

        eng, world, local = self.engine, self.map, self.local
        goal, contexts, heap, legs, xy = eng.goal, eng.contexts, eng._heap, eng._legs, eng._xy
        true_view = world.view()
        true_len = true_view.adjacency_lengths
        speed, noise, gauss = eng.speed, eng.speed_noise, eng.motion_rng.gauss
        robot_speed = eng.robot_speeds  # None: one speed for the team
        push = heapq.heappush
        track_legs = eng.bus.range2 is not None
        learn = self._learn

        def depart(a: int, v: int, t: float) -> None:
            if local:
                learn(a, v, t)
            gl = goal[a]
            if gl == v:
                until = contexts[a].take_stay()
                eng._seq += 1
                push(heap, (until if until > t else t + STAY_SECONDS, ARRIVE, a, eng._seq, v))
                return
            view = world.view(self.known[a]) if local else true_view
            nxt = view.paths.next_hop(v, gl)
            dt = true_len[v].get(nxt) if nxt >= 0 else None
            if dt is None:  # unreachable in what it knows: wait, decide again
                goal[a] = v
                eng._seq += 1
                push(heap, (t + STAY_SECONDS, ARRIVE, a, eng._seq, v))
                return
            dt /= speed if robot_speed is None else robot_speed[a]
            if noise:
                dt /= max(0.05, 1.0 + noise * gauss(0.0, 1.0))
            t1 = t + dt
            eng._seq += 1
            push(heap, (t1, ARRIVE, a, eng._seq, nxt))
            legs.append((a, t, t1, v, nxt))
            if track_legs:
                eng.leg[a] = (t, t1, *xy[v], *xy[nxt])
        return depart

    # ---------------------------------------------------------------- trace
    def trace_fields(self) -> dict[str, Any]:
        """The Trace's open-world fields: events, team intervals, edge timeline."""
        team = TeamTimeline.from_events(self.events, self.engine.n_agents)
        return {"events": [event_to_dict(e) for e in self.events],
                "team": team.to_columns(),
                "edge_timeline": EdgeTimeline.from_events(self.events).to_rows(),
                "graph_knowledge": self.knowledge}
