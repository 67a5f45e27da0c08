"""A patrol run stepped decision by decision: the shared core of every learning env.

:class:`PatrolSession` is the simulator itself (:class:`~mrpatrol.sim.engine.Engine`
with :class:`~mrpatrol.learn.control.ExternalControl` robots) run in stepped mode: the
graph, motion, communication and idleness are the simulator's, nothing is re-simulated.
On top it keeps the *true* last-visit time of every vertex (from the engine's visit log)
to pay rewards: on every visit a robot earns that vertex's instantaneous idleness
(Ward, McConville, Hunt, arXiv:2412.11916: "reward proportional to the idleness of the
vertex reached"), divided by ``idleness_scale`` so that rewards are O(1) on any graph
(``reward="absolute"``), or divided by the largest idleness of any vertex at that moment
(``reward="relative"``: the vertex's normalised idleness, the very input feature the
network sees, in [0, 1]).

Open-world sessions (``events=``, docs/open-world.md): the engine applies the events as in
any run — a failed robot stops deciding and earning, a joining robot (the next free id)
waits for its first decision at its join time, map changes reach the robots' graphs by
``graph_knowledge``. ``n_possible`` counts every robot that may ever exist (PettingZoo's
``possible_agents``); attrition is expanded from each episode's seed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from mrpatrol.errors import ConfigError
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.learn.control import ExternalControl
from mrpatrol.sim.engine import Engine, random_starts
from mrpatrol.sim.events import parse_event_arg, parse_events, prepare_events
from mrpatrol.sim.scenario import ENGINE_FIELDS, Scenario

#: event kinds that change the map (the rest change the team)
MAP_KINDS = ("close", "open", "slow")


def session_events(events: Any) -> tuple[Any, ...]:
    """Event dicts, models or CLI short forms (``"60:fail:0"``) → validated models."""
    if events is None:
        return ()
    if isinstance(events, str | dict):
        raise ConfigError("events must be a list of events (dicts or short forms like '60:fail:0')")
    items = [parse_event_arg(e, f"events[{i}]") if isinstance(e, str) else e for i, e in enumerate(events)]
    return parse_events(items)


def default_idleness_scale(graph: PatrolGraph, n_agents: int, speed: float = 1.0) -> float:
    """Rough time for a team to sweep the graph once: N · mean edge / (speed · robots)."""
    return graph.n_vertices * graph.mean_edge_length / (speed * n_agents)


def default_duration(graph: PatrolGraph, n_agents: int, speed: float = 1.0,
                     sweeps: float = 6.0) -> float:
    """An episode long enough for ``sweeps`` sweeps of the graph (see above)."""
    return sweeps * default_idleness_scale(graph, n_agents, speed)


class PatrolSession:
    """One stepped patrol of ``n_agents`` externally controlled robots on ``graph``."""

    def __init__(self, graph: PatrolGraph, n_agents: int = 1, *, duration: float | None = None,
                 starts: Sequence[int] | None = None, idleness_scale: float | None = None,
                 distance_norm: str = "start", reward: str = "absolute", events: Any = (),
                 **scenario: Any) -> None:
        """``scenario``: any Scenario field the Engine takes (``speed``, ``loss``,
        ``comm_range``, ``delay``, ``speed_noise``, ``graph_knowledge``, ...), validated as
        in a Scenario. ``events``: timed world events (a list of dicts or short forms),
        validated against the graph, team and duration here (one line naming ``events[i]``)."""
        if isinstance(n_agents, bool) or not isinstance(n_agents, int) or n_agents < 1:
            raise ConfigError(f"n_agents must be a whole number ≥ 1, got {n_agents!r}")
        if starts is not None and len(starts) != n_agents:
            raise ConfigError(f"starts: {len(starts)} vertices for {n_agents} agents")
        own = {"duration", "seed"}   # the episode length is the session's, the seed reset()'s
        bad = sorted(set(scenario) - (set(ENGINE_FIELDS) - own))
        if bad:
            raise ConfigError(f"PatrolSession: unknown setting {bad[0]!r} (known: "
                              f"{', '.join(f for f in ENGINE_FIELDS if f not in own)})")
        sc = Scenario(strategy="cr", n_agents=n_agents, **scenario)
        #: the Engine keywords besides duration and seed (motion, communication, ...)
        self.engine_options = {k: v for k, v in sc.engine_kwargs().items() if k not in own}
        self.graph = graph
        self.n_agents = n_agents
        speed = sc.speed
        if isinstance(speed, list):
            raise ConfigError("PatrolSession: per-robot speeds (mixed teams) are not supported by "
                              "the learning sessions; give one speed")
        self.speed = float(speed)
        self.duration = float(duration if duration is not None
                              else default_duration(graph, n_agents, speed))
        if not self.duration > 0:
            raise ConfigError(f"duration must be positive, got {self.duration}")
        self.fixed_starts = None if starts is None else [int(v) for v in starts]
        self.events = session_events(events)
        # validate now (seed 0), so a bad event fails at construction, not at reset
        concrete = prepare_events(self.events, graph, n_agents, self.duration, 0)
        #: every robot that may ever exist: the team and one per join
        self.n_possible = n_agents + sum(1 for e in concrete if e.kind == "join")
        #: the largest slow-down factor any event sets (1 without slow-downs)
        self.max_factor = max([float(e.factor) for e in self.events if e.kind == "slow"] + [1.0])
        self.min_factor = min([float(e.factor) for e in self.events if e.kind == "slow"] + [1.0])
        self.map_changes = any(e.kind in MAP_KINDS for e in self.events)
        self.idleness_scale = float(idleness_scale if idleness_scale is not None
                                    else default_idleness_scale(graph, n_agents, speed))
        if reward not in ("absolute", "relative"):
            raise ConfigError(f"reward must be 'absolute' or 'relative', got {reward!r}")
        self.relative = reward == "relative"
        self.params = {"distance_norm": distance_norm}
        self.engine: Engine | None = None
        self.waiting: list[int] = []
        self.last_visit = np.zeros(graph.n_vertices)
        self._seen = 0

    # ------------------------------------------------------------------ running
    def reset(self, seed: int) -> list[int]:
        """A fresh run (seeded starts unless fixed); returns the robots waiting at t = 0."""
        starts = self.fixed_starts or random_starts(self.graph, self.n_agents, seed)
        concrete = (prepare_events(self.events, self.graph, self.n_agents, self.duration, seed)
                    if self.events else ())
        self.engine = Engine(self.graph, ExternalControl, self.params, self.n_agents, starts,
                             duration=self.duration, seed=seed, events=concrete,
                             **self.engine_options)
        self.last_visit[:] = 0.0
        self._seen = 0
        self.waiting = [a for a, _, _ in self.engine.advance()]
        self._collect()
        return self.waiting

    def step(self, targets: Mapping[int, int]) -> tuple[list[int], np.ndarray]:
        """Apply the waiting robots' actions (a target vertex each; others are ignored),
        simulate to the next decision instant, and return (waiting robots, rewards per
        robot earned meanwhile). After the end, waiting is empty."""
        eng = self._engine()
        if eng.done:
            raise RuntimeError("the episode is over; call reset()")
        for a in self.waiting:
            if a not in targets:
                raise ConfigError(f"robot {a} waits for a decision but got no action")
            target = int(targets[a])
            if not 0 <= target < self.graph.n_vertices:
                raise ConfigError(f"robot {a}: action {target} is not a vertex "
                                  f"(0..{self.graph.n_vertices - 1})")
            goal, msgs = self.controller(a).decide(target)
            eng.resume(a, goal, msgs)
        self.waiting = [a for a, _, _ in eng.advance()]
        return self.waiting, self._collect()

    def _collect(self) -> np.ndarray:
        """Rewards for the visits logged since the last call (true idleness / scale)."""
        rew = np.zeros(self.n_possible)
        visits = self._engine().visits
        last = self.last_visit
        inv = 1.0 / self.idleness_scale
        for t, a, v, _ in visits[self._seen:]:
            idle = t - last[v]
            if self.relative:
                imax = t - last.min()
                rew[a] += idle / imax if imax > 0 else 0.0
            else:
                rew[a] += idle * inv
            last[v] = t
        self._seen = len(visits)
        return rew

    # ------------------------------------------------------------------ reading
    def _engine(self) -> Engine:
        if self.engine is None:
            raise RuntimeError("call reset() first")
        return self.engine

    @property
    def done(self) -> bool:
        return self._engine().done

    @property
    def time(self) -> float:
        """The current decision instant (the duration once the run is over)."""
        eng = self._engine()
        return eng.pending[0][2] if eng.pending else eng.duration

    def alive(self, agent: int) -> bool:
        """Has robot ``agent`` joined, and not failed, by the current decision instant?"""
        eng = self._engine()
        return agent < len(eng.alive) and eng.alive[agent]

    @property
    def joined(self) -> int:
        """How many robots exist so far (the team and those that joined)."""
        return len(self._engine().strategies)

    @property
    def controllers(self) -> list[ExternalControl]:
        return self._engine().strategies  # type: ignore[return-value]

    def controller(self, agent: int) -> ExternalControl:
        return self._engine().strategies[agent]  # type: ignore[return-value]

    def observation(self, agent: int) -> np.ndarray:
        """Robot ``agent``'s SUN input at its latest decision, float32 (N, 2)."""
        return self.controller(agent).observation().astype(np.float32)

    def true_idleness(self) -> np.ndarray:
        """Instantaneous idleness of every vertex at the current decision instant."""
        return self.time - self.last_visit
