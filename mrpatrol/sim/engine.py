"""The event-driven, decentralized simulator core.

A heap of events ``(time, class, agent, seq, payload)``: at one instant the start (t = 0)
comes first, then deliveries, arrivals and timers (:data:`START` < :data:`DELIVER` <
:data:`ARRIVE` < :data:`TIMER`), agents in id order, ``seq`` last so runs replay bit for
bit. An arrival records the visit, asks that robot's strategy for its next goal and sends
its messages through the :class:`CommBus`; zero-delay messages are delivered on the spot,
so every decision handled after a send already sees it.

The loop handles the two frequent kinds inline (arrivals, deliveries) and dispatches every
other class to a handler registered with :meth:`Engine.on_event` — SimPy's model, where an
event carries what happens when it fires — so a new kind of event (a robot failing, an
edge closing) is a class number and a handler, not a longer loop. The engine reads a
strategy only through its callbacks' return values and its
:class:`~mrpatrol.strategies.base.RobotContext` (wake-ups, waits).

Robots are points moving at ``speed`` m/s along shortest paths; each vertex reached —
goal or passed through — is a visit. At t = 0 every robot stands on its start vertex
(a visit) and, after every robot's ``on_start``, makes its first decision in id order.

``Engine.run(until=t)`` processes the events before ``t`` and pauses; calling it again
resumes, and any split gives exactly the trace of one run.

Stepped runs (for the learning environments): a strategy whose ``on_arrival`` returns
:data:`~mrpatrol.strategies.base.DECISION_PENDING` leaves that robot waiting at its
vertex. :meth:`Engine.advance` processes events until every event of the current
instant is done and at least one robot is waiting, and returns those decisions;
:meth:`Engine.resume` supplies each goal. Robots that wait at the same instant decide
simultaneously (none sees the others' decision messages of that instant). ``run`` and
the stepped mode share one event loop, so both simulate exactly the same thing.
"""

from __future__ import annotations

import gc
import heapq
import math
import random
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any, overload

import numpy as np

from mrpatrol.errors import ConfigError
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.sim.budget import check_run_values
from mrpatrol.sim.speeds import resolve_speeds
from mrpatrol.sim.trace import Trace
from mrpatrol.strategies.base import DECISION_PENDING, Message, RobotContext, Strategy

#: event classes, in the order events of one instant fire: the t = 0 start, message
#: deliveries, arrivals (the robot reaches a vertex), timers (``Strategy.wake_at``)
START, DELIVER, ARRIVE, TIMER = -1, 0, 1, 2
#: world events (a robot fails or joins, an edge closes, opens or slows down): before
#: everything else of their instant, the t = 0 start included (docs/open-world.md)
WORLD = -2
#: mixed with the seed for the radio model's rng (``comm=``): SeedSequence([seed, CHANNEL_TAG]),
#: so that a model leaves every other draw of the run where it was
CHANNEL_TAG = 0x12C0
STAY_SECONDS = 1.0  # a robot whose goal is its current vertex decides again after this,
#                    unless its strategy asked for another time with ``stay_until``


class CommBus:
    """Broadcast channel with per-receiver (or per-message) loss, range and delay, and
    optionally a radio model (:mod:`mrpatrol.sim.channels`) deciding each copy."""

    def __init__(self, engine: Engine, loss: float, loss_mode: str, comm_range: float | None,
                 delay: float, rng: random.Random, channel: Any = None) -> None:
        self.engine = engine
        self.loss = loss
        self.per_message = loss_mode == "per_message"
        self.range2 = None if comm_range is None else comm_range * comm_range
        self.delay = delay
        self.rng = rng
        n = engine.n_agents
        self.sent = [0] * n
        self.delivered = [0] * n
        self.lost = [0] * n
        #: the radio model (``comm=``), applied after range and before loss; None: ideal
        self.channel = channel
        self.channel_xy = channel is not None and channel.name != "gilbert_elliott"
        #: lossless, unlimited, instantaneous: broadcasts skip all filtering
        self.ideal = loss == 0.0 and comm_range is None and delay == 0.0 and channel is None
        #: robots that failed (open-world runs): never receivers, counted as lost
        self.dead: set[int] = set()
        self.lazy = engine.lazy_delivery and all(st.lazy_messages for st in engine.strategies)
        self.rebuild()

    def rebuild(self) -> None:
        """Recompute every sender's recipient lists from the team alive now (a robot
        failed or joined); O(team²), once per such event."""
        eng = self.engine
        n, dead = len(eng.strategies), self.dead
        for c in (self.sent, self.delivered, self.lost):
            c.extend([0] * (n - len(c)))
        if self.channel is not None:  # links for the robots that joined (Channel.grow)
            self.channel.grow(n)
        alive = [r for r in range(n) if r not in dead]
        self.others = [tuple(r for r in alive if r != s) for s in range(n)]
        handlers, strategies = eng.handlers, eng.strategies
        self.other_handlers = [tuple((r, handlers[r]) for r in others) for others in self.others]
        self.other_inboxes = [tuple(strategies[r].inbox for r in others) for others in self.others]
        if dead:
            self.ideal = False  # the dead are counted as lost on the general path

    def send(self, sender: int, msgs: Sequence[Message], t: float) -> None:
        """Deliver (or schedule) ``msgs``; replies to zero-delay messages go out FIFO."""
        queue: deque[tuple[int, Message]] = deque()
        for m in msgs:
            self._route(sender, m, t, queue)
        while queue:
            s, m = queue.popleft()
            self._route(s, m, t, queue)

    def _route(self, s: int, m: Message, t: float, queue: deque) -> None:
        self.sent[s] += 1
        if self.ideal and m.to is None:  # the common case: everyone, now
            self.delivered[s] += len(self.others[s])
            if self.lazy:
                item = (m, t)
                for box in self.other_inboxes[s]:
                    box.append(item)
                return
            for r, h in self.other_handlers[s]:
                out = h(m, t)
                if out:
                    queue.extend((r, x) for x in out)
            return
        eng = self.engine
        recips: Sequence[int] = self.others[s] if m.to is None else [r for r in m.to if r != s]
        if self.dead:
            if m.to is None:
                self.lost[s] += len(self.dead)
            else:
                n0 = len(recips)
                recips = [r for r in recips if r not in self.dead]
                self.lost[s] += n0 - len(recips)
        if self.range2 is not None:
            sx, sy = eng.position(s, t)
            r2 = self.range2
            kept = []
            for r in recips:
                x, y = eng.position(r, t)
                if (x - sx) ** 2 + (y - sy) ** 2 <= r2:
                    kept.append(r)
            self.lost[s] += len(recips) - len(kept)
            recips = kept
        if self.channel is not None and recips:
            recips = self._radio(s, recips, t)
        loss = self.loss
        if loss > 0.0 and recips:
            n0 = len(recips)
            rnd = self.rng.random
            if self.per_message:
                recips = () if rnd() < loss else recips
            else:
                recips = [r for r in recips if rnd() >= loss]
            self.lost[s] += n0 - len(recips)
        if self.delay == 0.0:
            self.delivered[s] += len(recips)
            handlers = eng.handlers
            for r in recips:
                out = handlers[r](m, t)
                if out:
                    queue.extend((r, x) for x in out)
        else:
            when = t + self.delay
            for r in recips:
                eng.schedule(when, DELIVER, r, m)

    def _radio(self, s: int, recips: Sequence[int], t: float) -> list[int]:
        """The copies the radio model delivers (its own counts; losses also in ``lost``)."""
        eng = self.engine
        if self.channel_xy:
            pos = eng.position
            sxy = pos(s, t)
            rxy = np.array([pos(r, t) for r in recips], dtype=float)
        else:
            sxy, rxy = (0.0, 0.0), np.zeros((len(recips), 2))
        ok = self.channel.deliver_many(s, recips, t, sxy, rxy)
        kept = [r for r, k in zip(recips, ok.tolist(), strict=True) if k]
        self.lost[s] += len(recips) - len(kept)
        return kept


#: What happens when an event fires: ``handler(agent, time, payload)``.
EventHandler = Callable[[int, float, Any], None]


class Engine:
    """One run. Build it, call :meth:`run`, get a :class:`Trace`.

    Events are heap entries ``(time, class, agent, seq, payload)``; the class ranks events
    of one instant (:data:`START` < :data:`DELIVER` < :data:`ARRIVE` < :data:`TIMER`).
    Arrivals and deliveries, one per visit and per delayed message, are handled inline in
    the loop; every other class is dispatched to the handler registered for it with
    :meth:`on_event` (SimPy's model: an event carries what happens when it fires), so a new
    kind of event is a class number and a handler, not a new branch of the loop.
    """

    def __init__(
        self,
        graph: PatrolGraph,
        strategy_cls: type[Strategy],
        params: dict[str, Any],
        n_agents: int,
        starts: Sequence[int],
        *,
        duration: float,
        seed: int = 0,
        speed: float | Sequence[float] = 1.0,
        speed_noise: float = 0.0,
        loss: float = 0.0,
        loss_mode: str = "per_recipient",
        comm_range: float | None = None,
        delay: float = 0.0,
        progress: Callable[[float], None] | None = None,
        lazy_delivery: bool = True,
        events: Sequence[Any] = (),
        graph_knowledge: str = "global",
        join_speed: float | None = None,
        priorities: np.ndarray | None = None,
        motion: str = "point",
        dt: float = 1.0,
        kinematic: dict[str, Any] | None = None,
        visits: str = "all",
        interference: bool = False,
        interference_params: dict[str, Any] | None = None,
        comm: str = "ideal",
        comm_params: dict[str, Any] | None = None,
    ) -> None:
        """Build one run (nothing runs before :meth:`run` or :meth:`advance`).

        Parameters
        ----------
        graph, strategy_cls, params, n_agents, starts
            The map, the strategy class and its parameters, the team size and the start
            vertex of each robot.
        duration, seed, speed, speed_noise, loss, loss_mode, comm_range, delay
            As in :class:`~mrpatrol.sim.scenario.Scenario`.
        progress : callable, optional
            Called with the simulated time every 4,096 events and at the end.
        lazy_delivery : bool, default True
            Append messages to the inbox of ``lazy_messages`` strategies (applied at their
            next callback). False delivers every message by calling ``on_message`` at once;
            the result must be identical (:func:`mrpatrol.testing.check_strategy` checks it).
        events : sequence of concrete events, optional
            What :func:`~mrpatrol.sim.events.prepare_events` returns (validated, attrition
            expanded, in application order). Empty: the static engine, unchanged.
        graph_knowledge : {"global", "local"}
            What robots know of map changes (docs/open-world.md).
        join_speed : float, optional
            Speed of robots that join later (:func:`~mrpatrol.sim.speeds.resolve_speeds`).
        priorities : array-like, optional
            Vertex weights (N,) > 0 handed to every strategy through its context
            (:attr:`Strategy.priorities`; a strategy run with ``use_priorities=False``
            ignores them); equal weights are the same as none.

        ``speed`` is one number or one per robot (docs/priorities.md, "Mixed teams"): each
        robot's legs take ``length / its speed``; ``RobotContext.speed`` is its own speed.
        motion, dt, kinematic, visits, interference, interference_params, comm, comm_params
            The realism options of issue 12 (docs/realism.md), as in the Scenario. At their
            defaults the engine runs exactly the point model's code.
        """
        if len(starts) != n_agents:
            raise ConfigError(f"starts: {len(starts)} vertices for {n_agents} agents")
        for v in starts:
            if not 0 <= v < graph.n_vertices:
                raise ConfigError(f"starts: vertex {v} is outside 0..{graph.n_vertices - 1}")
        self.speeds = resolve_speeds(speed, n_agents, join_speed)
        check_run_values(duration, self.speeds.slowest, speed_noise)
        from mrpatrol.sim.events.model import GRAPH_KNOWLEDGE_CHOICES

        if graph_knowledge not in GRAPH_KNOWLEDGE_CHOICES:
            raise ConfigError(f"graph_knowledge: {graph_knowledge!r} is not one of "
                              f"{', '.join(GRAPH_KNOWLEDGE_CHOICES)}")
        self.graph = graph
        self.seed = int(seed)
        self.strategy_cls, self.params = strategy_cls, params
        self.n_agents = n_agents
        self.starts = [int(v) for v in starts]
        self.duration = float(duration)
        #: the team's speed (m/s); a mixed team's robots move at ``speeds.of(robot)``
        self.speed = self.speeds.join_speed if self.speeds.uniform else self.speeds.speeds[0]
        #: per-robot speeds of a mixed team (grows as robots join), None for a uniform team
        self.robot_speeds: list[float] | None = (None if self.speeds.uniform
                                                 else list(self.speeds.speeds))
        self.priorities = _strategy_weights(priorities, graph.n_vertices)
        self.speed_noise = float(speed_noise)
        self.progress = progress
        ss = np.random.SeedSequence(seed)
        motion_ss, comm_ss, *agent_ss = ss.spawn(2 + n_agents)
        self.motion_rng = random.Random(int(motion_ss.generate_state(1)[0]))
        self.strategies = [
            strategy_cls(a, graph, n_agents, np.random.default_rng(agent_ss[a]), **params)
            for a in range(n_agents)
        ]
        #: each robot's :class:`RobotContext`: all the engine reads of a strategy's state
        self.contexts = [self.new_context(a) for a in range(n_agents)]
        for st, ctx in zip(self.strategies, self.contexts, strict=True):
            st.bind(ctx)
        self.lazy_delivery = lazy_delivery
        self.handlers = [_handler(s, lazy_delivery) for s in self.strategies]
        #: the realism part (issue 12; None for the point model with ideal visits)
        self.realism: Any = None
        if motion != "point" or visits != "all" or interference or kinematic or interference_params:
            if events:
                raise ConfigError("events (fail/join/close/...) cannot be combined with motion, visits "
                                  "or interference options yet; leave those at their defaults")
            from mrpatrol.sim.realism import Realism

            self.realism = Realism(self, motion, dt, kinematic or {}, visits, interference,
                                   interference_params or {})
        channel = None
        if comm != "ideal" or comm_params:
            from mrpatrol.sim.channels import make_channel

            channel = make_channel(comm, n_agents, random.Random(int(np.random.SeedSequence(
                [self.seed, CHANNEL_TAG]).generate_state(1)[0])), graph=graph, params=comm_params)
        #: point legs are tracked for positions (range, radio models, interference)
        self.needs_positions = bool(interference) or comm in ("path_loss", "line_of_sight")
        self.bus = CommBus(self, loss, loss_mode, comm_range, delay,
                           random.Random(int(comm_ss.generate_state(1)[0])), channel)
        self._heap: list[tuple] = []
        self._seq = 0  # the tie-breaker of equal keys: scheduling order
        self.goal = list(self.starts)
        # current leg per agent, for positions at arbitrary times (comm range)
        xy = graph.positions.tolist()
        self._xy = xy
        self.leg = [(0.0, 0.0, *xy[v], *xy[v]) for v in self.starts]
        self._direct: dict[int, dict[int, bool]] = {}
        self._legs: list[tuple[int, float, float, int, int]] = []
        #: the visit log so far, (time, agent, vertex, is_goal); read-only for callers
        self.visits: list[tuple[float, int, int, bool]] = []
        # the event loop (one generator for run, run(until=) and advance/resume)
        self._gen: Any = None
        self._horizon = self.duration  # process events with time <= this, then pause
        self._until = self.duration
        self._now = 0.0
        self._waiting: list[tuple[int, int, float]] = []
        self._decided: dict[int, tuple[int, Sequence[Message]]] = {}
        #: decisions waiting for :meth:`resume`: (agent, vertex, time)
        self.pending: list[tuple[int, int, float]] = []
        #: the finished run's Trace, None before the end
        self.result: Trace | None = None
        self._fire: dict[int, EventHandler] = {START: self._fire_start, TIMER: self._fire_timer}
        self._depart = self._motion() if self.realism is None or self.realism.motion == "point" \
            else self.realism.depart()
        if self.realism is not None:
            self.realism.install()
        #: False for a robot that failed (open-world runs); indexed by robot id
        self.alive = [True] * n_agents
        #: the open-world part (None for static runs: they run exactly the static engine)
        self.world: Any = None
        if events:
            from mrpatrol.sim.open_world import OpenWorld

            self.world = OpenWorld(self, events, graph_knowledge)
        self.schedule(0.0, START, -1)

    # ---------------------------------------------------------------- events
    def schedule(self, t: float, cls: int, agent: int, payload: Any = None) -> None:
        """Put an event on the heap: at time ``t``, of class ``cls``, for ``agent``.

        Events fire in ``(t, cls, agent, order of scheduling)`` order; ``payload`` is
        handed to the handler of ``cls`` (the vertex reached, the message delivered, ...).
        An event cannot be scheduled before the time the run has reached (:attr:`now`).
        """
        if t < self._now:
            raise ConfigError(f"schedule: time {t} is before the current time {self._now}")
        self._seq += 1
        heapq.heappush(self._heap, (t, cls, agent, self._seq, payload))

    def on_event(self, cls: int, handler: EventHandler) -> None:
        """Register ``handler(agent, t, payload)`` as what happens when events of class
        ``cls`` fire. The class number also ranks the kind among the events of one instant
        (lower first); it must not be taken."""
        if cls in (DELIVER, ARRIVE) or cls in self._fire:
            raise ConfigError(f"event class {cls} is already taken; pick another number")
        self._fire[cls] = handler

    def peek(self) -> float:
        """The time of the next event (``inf`` if there is none)."""
        return self._heap[0][0] if self._heap else math.inf

    @property
    def now(self) -> float:
        """The time the run has reached: the last pause (``run(until=t)``: ``t``; a
        stepped run: the current decision instant), or the duration once done."""
        return self._now

    @property
    def done(self) -> bool:
        return self.result is not None

    # ---------------------------------------------------------------- helpers
    def new_context(self, a: int) -> RobotContext:
        """The :class:`RobotContext` of robot ``a`` (its own speed, the team's speeds, the
        vertex weights); also for robots that join (open world)."""
        return RobotContext(a, self.speeds.of(a), self.speeds.speeds, self.priorities)

    def position(self, a: int, t: float) -> tuple[float, float]:
        t0, t1, x0, y0, x1, y1 = self.leg[a]
        if t >= t1:
            return x1, y1
        f = (t - t0) / (t1 - t0)
        return x0 + f * (x1 - x0), y0 + f * (y1 - y0)

    def _direct_ok(self, v: int) -> dict[int, bool]:
        """Neighbours whose direct edge is a shortest path from ``v``."""
        from mrpatrol.strategies.local_view import local_views

        ok = self._direct.get(v)
        if ok is None:
            lens = self.graph.adjacency_lengths[v]
            dist = local_views(self.graph).neighbour_distances(v)
            ok = {w: lens[w] <= d * (1 + 1e-12)
                  for w, d in zip(self.graph.adjacency[v], dist, strict=True)}
            self._direct[v] = ok
        return ok

    def _check_goal(self, a: int, g: Any) -> int:
        if not isinstance(g, int | np.integer) or not 0 <= g < self.graph.n_vertices:
            raise RuntimeError(f"strategy {self.strategies[a].name!r} (agent {a}) returned an "
                               f"invalid goal {g!r}")
        return int(g)

    # ---------------------------------------------------------------- running
    @overload
    def run(self, until: None = None) -> Trace: ...

    @overload
    def run(self, until: float) -> Trace | None: ...

    def run(self, until: float | None = None) -> Trace | None:
        """Run to the end and return the :class:`Trace`; or, with ``until``, process every
        event before time ``until`` and pause (None), to be called again (SimPy's
        ``Environment.run``): any split of a run gives exactly the trace of one run.

        The cyclic GC is paused meanwhile: the run allocates hundreds of thousands of
        small acyclic tuples, and its passes over them cost up to a third of the wall time.
        """
        if self.result is not None:
            return self.result
        if self.pending:
            raise RuntimeError("Engine.run: robots wait for decisions; give them with "
                               "Engine.resume() and go on with Engine.advance()")
        self._set_horizon(until)
        enabled = gc.isenabled()
        gc.disable()
        try:
            try:
                batch = next(self._events())
            except StopIteration as stop:
                self.result = stop.value
                self.visits = []  # in the Trace now; don't keep the tuples alive
                return self.result
        finally:
            if enabled:
                gc.enable()
        if batch is not None:
            self.pending = batch
            raise RuntimeError("a strategy returned DECISION_PENDING in Engine.run(); "
                               "drive such runs with Engine.advance() and Engine.resume()")
        return None

    def _set_horizon(self, until: float | None) -> None:
        if until is None:
            self._horizon = self.duration
            return
        u = float(until)
        if not u > self._now:
            raise ConfigError(f"run(until={until!r}): until must be later than the current "
                              f"time {self._now}")
        self._until = u
        self._horizon = self.duration if u > self.duration else math.nextafter(u, -math.inf)

    def _events(self):
        if self._gen is None:
            self._gen = self._loop()
        return self._gen

    # ---------------------------------------------------------------- stepped runs
    def advance(self) -> list[tuple[int, int, float]]:
        """Simulate until robots wait for a decision; return them as (agent, vertex, t).

        Every decision returned by the previous call must have been given with
        :meth:`resume`. An empty list means the run has ended (:attr:`result` holds
        the Trace).
        """
        if self.result is not None:
            return []
        missing = [a for a, _, _ in self.pending if a not in self._decided]
        if missing:
            raise RuntimeError(f"Engine.advance: no decision given for agents {missing}")
        self._horizon = self.duration
        try:
            self.pending = next(self._events())
        except StopIteration as stop:
            self.pending = []
            self.result = stop.value
        return self.pending

    def resume(self, agent: int, goal: int, messages: Sequence[Message] = ()) -> None:
        """Give the goal of a waiting robot, and the messages it broadcasts on deciding."""
        if all(a != agent for a, _, _ in self.pending):
            raise RuntimeError(f"Engine.resume: agent {agent} is not waiting for a decision")
        self._decided[agent] = (self._check_goal(agent, goal), messages)

    # ---------------------------------------------------------------- robots
    def _motion(self) -> Callable[[int, int, float], None]:
        """Build ``depart(agent, vertex, t)``: the robot at ``vertex`` sets off along the
        next edge towards its goal, or waits there (1 s, or until its context's ``stay``);
        its next arrival is scheduled. A closure over the run's constants: it runs once
        per visit."""
        goal, contexts, heap, legs, xy = self.goal, self.contexts, self._heap, self._legs, self._xy
        adj_len, paths = self.graph.adjacency_lengths, self.graph.paths
        direct_cache, direct_ok = self._direct, self._direct_ok
        speed, noise, gauss = self.speed, self.speed_noise, self.motion_rng.gauss
        robot_speed = self.robot_speeds  # None: one speed for the team
        push = heapq.heappush
        track_legs = self.bus.range2 is not None or self.needs_positions

        def depart(a: int, v: int, t: float) -> None:
            gl = goal[a]
            if gl == v:
                until = contexts[a].take_stay()
                self._seq += 1
                push(heap, (until if until > t else t + STAY_SECONDS, ARRIVE, a, self._seq, v))
                return
            ok = direct_cache.get(v)
            if ok is None:
                ok = direct_ok(v)
            nxt = gl if ok.get(gl, False) else paths.next_hop(v, gl)
            dt = adj_len[v][nxt] / (speed if robot_speed is None else robot_speed[a])
            if noise:
                dt /= max(0.05, 1.0 + noise * gauss(0.0, 1.0))
            t1 = t + dt
            self._seq += 1
            push(heap, (t1, ARRIVE, a, self._seq, nxt))
            legs.append((a, t, t1, v, nxt))
            if track_legs:
                self.leg[a] = (t, t1, *xy[v], *xy[nxt])
        return depart

    def _take_wakeups(self, a: int) -> None:
        """Schedule the timers robot ``a`` asked for."""
        for tw in self.contexts[a].take_wakeups():
            self.schedule(float(tw), TIMER, a)

    def _apply(self, a: int, v: int, t: float, gl: Any, msgs: Sequence[Message]) -> None:
        """Carry out robot ``a``'s decision at ``v``: its goal (or a wait for an outside
        decision), its messages, its timers, its departure. The inline arrival path of
        :meth:`_loop` does the same for the common case of a plain goal."""
        waits = gl is DECISION_PENDING
        if waits:
            self._waiting.append((a, v, t))
        else:
            self.goal[a] = self._check_goal(a, gl)
        if msgs:
            self.bus.send(a, msgs, t)
        self._take_wakeups(a)
        if not waits:
            self._depart(a, v, t)

    def _fire_start(self, _agent: int, t: float, _payload: Any) -> None:
        """t = 0: every robot on its start vertex (a visit), then every ``on_start``, then
        every first decision, each in id order."""
        strategies, bus, alive = self.strategies, self.bus, self.alive
        team = [(a, v) for a, v in enumerate(self.starts) if alive[a]]  # a fail at 0 came first
        for a, v in team:
            self.visits.append((t, a, v, True))
        for a, v in team:
            msgs = strategies[a].on_start(v, t)
            if msgs:
                bus.send(a, msgs, t)
            self._take_wakeups(a)
        for a, v in team:
            gl, msgs = strategies[a].on_arrival(v, t)
            self._apply(a, v, t, gl, msgs)

    def _fire_timer(self, a: int, t: float, _payload: Any) -> None:
        out = self.strategies[a].on_timer(t)
        if out:
            self.bus.send(a, out, t)
        self._take_wakeups(a)

    # ---------------------------------------------------------------- main loop
    def _loop(self):
        """The event loop, as a generator. It yields a list of robots waiting for a decision
        (stepped runs), or None when the next event lies beyond the horizon set by
        ``run(until=)``; it returns the :class:`Trace` after the last event."""
        heap, pop, push = self._heap, heapq.heappop, heapq.heappush
        strategies, contexts, handlers, bus = self.strategies, self.contexts, self.handlers, self.bus
        goal, visits, waiting, decided = self.goal, self.visits, self._waiting, self._decided
        depart, apply, take_wakeups, fire = self._depart, self._apply, self._take_wakeups, self._fire
        progress, duration, n_vertices = self.progress, self.duration, self.graph.n_vertices
        n_events = 0
        horizon = self._horizon
        while True:
            if waiting and (not heap or heap[0][0] > waiting[0][2]):
                # every event of this instant is done: hand the waiting robots out
                batch = waiting[:]
                waiting.clear()
                self._now = batch[0][2]
                yield batch
                for a, v, tp in batch:
                    gl, msgs = decided.pop(a)
                    apply(a, v, tp, gl, msgs)
                horizon = self._horizon
                continue
            # CPython 3.11 specialises a comparison only when its jump is short (no
            # EXTENDED_ARG), so each test below jumps over the short branch
            if heap:
                t, cls, a, seq, payload = pop(heap)
                if t > horizon:
                    push(heap, (t, cls, a, seq, payload))  # beyond the horizon: not yet
                else:
                    n_events += 1
                    if progress is not None and not n_events & 0xFFF:
                        progress(t)
                    if cls != ARRIVE:
                        if cls == DELIVER:
                            bus.delivered[payload.sender] += 1
                            out = handlers[a](payload, t)
                            if out:
                                bus.send(a, out, t)
                            if contexts[a].wakeups:
                                take_wakeups(a)
                        else:  # the rare kinds: their registered handler
                            fire[cls](a, t, payload)
                            depart = self._depart  # a map change replaces it
                        continue
                    # the hot path, inline: robot a reaches vertex `payload`
                    v = payload
                    if v != goal[a]:
                        visits.append((t, a, v, False))
                        new = strategies[a].on_pass(v, t)
                        if new is not None:
                            goal[a] = self._check_goal(a, new)
                    else:
                        visits.append((t, a, v, True))
                        gl, msgs = strategies[a].on_arrival(v, t)
                        if gl.__class__ is not int or not 0 <= gl < n_vertices:
                            apply(a, v, t, gl, msgs)  # waits, or a goal to check
                            continue
                        goal[a] = gl
                        if msgs:
                            bus.send(a, msgs, t)
                    if contexts[a].wakeups:
                        take_wakeups(a)
                    depart(a, v, t)
                    continue
            if horizon >= duration:
                break
            self._now = self._until
            yield None
            horizon = self._horizon
        if progress is not None:
            progress(duration)
        self._now = duration
        trace = self._trace()
        self._legs.clear()  # in the Trace now; don't keep the tuples alive (nor GC-tracked)
        return trace

    def _trace(self) -> Trace:
        visits, legs = self.visits, self._legs
        if self.realism is not None and self.realism.visits == "goals":
            visits = [x for x in visits if x[3]]  # passed vertices are not visits
        n = len(self.strategies)  # possible agents: the initial team and every robot that joined
        if visits:
            vt, va, vv, vg = (np.array(c) for c in zip(*visits, strict=True))
        else:  # pragma: no cover - t = 0 always has visits
            vt, va, vv, vg = np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, bool)
        if legs:
            la, ls, le, lf, lt = (np.array(c) for c in zip(*legs, strict=True))
        else:
            la = lf = lt = np.zeros(0, np.int32)
            ls = le = np.zeros(0)
        return Trace(
            graph=self.graph, n_agents=n, duration=self.duration,
            starts=np.asarray(self.starts + (self.world.join_vertices if self.world else []), np.int32),
            visit_time=vt.astype(float), visit_agent=va.astype(np.int32),
            visit_vertex=vv.astype(np.int32), visit_goal=vg.astype(bool),
            leg_agent=la.astype(np.int32), leg_start=ls.astype(float), leg_end=le.astype(float),
            leg_from=lf.astype(np.int32), leg_to=lt.astype(np.int32),
            messages_sent=np.asarray(self.bus.sent), messages_delivered=np.asarray(self.bus.delivered),
            messages_lost=np.asarray(self.bus.lost),
            speeds=None if self.robot_speeds is None else np.asarray(self.robot_speeds),
            **(self.world.trace_fields() if self.world else {}),
            **({"realism": self._realism_fields()} if self.realism or self.bus.channel else {}),
        )

    def _realism_fields(self) -> dict[str, Any]:
        """The Trace's ``realism`` entry: interference counts, radio-model counts."""
        out: dict[str, Any] = {}
        mon = self.realism.monitor if self.realism is not None else None
        if mon is not None:
            out["interferences"] = mon.counts.tolist()
            out["interference_log"] = [list(x) for x in self.realism.log]
        if self.bus.channel is not None:
            out["comm"] = self.bus.channel.stats()
        return out


def _strategy_weights(priorities: Any, n_vertices: int) -> np.ndarray | None:
    """The weights strategies see: a read-only copy, or None (none, or all equal)."""
    if priorities is None:
        return None
    w = np.array(priorities, dtype=np.float64)
    if w.shape != (n_vertices,) or not (np.isfinite(w).all() and (w > 0).all()):
        raise ConfigError(f"priorities: expected {n_vertices} positive finite weights, got "
                          f"shape {w.shape}")
    if np.all(w == w[0]):
        return None
    w.setflags(write=False)
    return w


def _handler(strategy: Strategy, lazy: bool = True) -> Callable[[Message, float], list[Message] | None]:
    """What the bus calls to deliver a message to ``strategy``."""
    if not (lazy and strategy.lazy_messages):
        return strategy.on_message
    box = strategy.inbox

    def enqueue(msg: Message, t: float) -> None:
        box.append((msg, t))
    return enqueue


def random_starts(graph: PatrolGraph, n_agents: int, seed: int) -> list[int]:
    """Seeded distinct random start vertices (needs n_agents ≤ n_vertices)."""
    if n_agents > graph.n_vertices:
        raise ConfigError(f"starts: {n_agents} agents cannot start on distinct vertices of a "
                          f"{graph.n_vertices}-vertex graph; give starts explicitly")
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5747]))
    return [int(v) for v in rng.choice(graph.n_vertices, size=n_agents, replace=False)]
