"""The Strategy API: one instance is one robot's brain (DESIGN.md, "Decentralization").

A strategy sees only the graph it was given, its own arrivals and the messages the
communication model delivered to it. The simulator calls:

* :meth:`Strategy.on_start` once per robot at t = 0 (all robots, in id order),
* :meth:`Strategy.on_arrival` when the robot reaches its goal (also at t = 0, right
  after every robot's ``on_start``), which returns the next goal and messages,
* :meth:`Strategy.on_pass` when it passes a vertex on the way to a distant goal,
* :meth:`Strategy.on_message` for every delivered message (or, for a
  ``lazy_messages`` strategy, appends it to :attr:`Strategy.inbox`),
* :meth:`Strategy.on_timer` at times the strategy asked for with :meth:`Strategy.wake_at`.

Everything else a strategy asks of the simulator goes through its
:class:`RobotContext` (:attr:`Strategy.context`): wake-up times (:meth:`Strategy.wake_at`)
and a wait at the current vertex (:meth:`Strategy.stay_until`). The engine gives each
robot its context with :meth:`Strategy.bind` before ``on_start`` and reads only the
context, never the strategy's own attributes; a strategy built outside an engine (a unit
test, another driver) has a default context of its own. The whole contract, and the
conformance kit that checks it, are described in docs/design.md ("Strategy contract")
and :func:`mrpatrol.testing.check_strategy`.

In a stepped run (``Engine.advance`` / ``Engine.resume``, used by the learning
environments) ``on_arrival`` may return :data:`DECISION_PENDING` as its goal: the robot
then waits at the vertex until an outside controller supplies the goal.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError

from mrpatrol.errors import ConfigError
from mrpatrol.graph.core import PatrolGraph


class _DecisionPending:
    """The type of :data:`DECISION_PENDING` (a singleton)."""

    __slots__ = ()

    def __repr__(self) -> str:
        return "DECISION_PENDING"


#: returned by ``on_arrival`` as the goal: "the decision comes from outside"
#: (see :meth:`mrpatrol.sim.engine.Engine.advance`).
DECISION_PENDING = _DecisionPending()


class Message:
    """A broadcast (``to is None``) or addressed message; ``kind`` names its type."""

    __slots__ = ("data", "kind", "sender", "to")

    def __init__(self, sender: int, kind: str, data: Any = None,
                 to: Sequence[int] | None = None) -> None:
        self.sender = sender
        self.kind = kind
        self.data = data
        self.to = to

    def __repr__(self) -> str:
        dest = "all" if self.to is None else list(self.to)
        return f"Message({self.sender}->{dest}, {self.kind!r}, {self.data!r})"


class IdlenessBelief:
    """One robot's last-visit times, from its own visits and from received messages.

    Every entry starts at 0 (all idleness is 0 at t = 0). ``visit`` only moves a time
    forward, so a delayed message about an old visit cannot make a vertex look idler.
    The idlest vertex is cached: times only grow, so the minimum can only change when
    the vertex holding it is visited (``amin`` is then reset to -1 and recomputed on
    demand) — on a 10,000-vertex graph this saves an O(N) scan per decision.
    """

    __slots__ = ("amin", "last")

    def __init__(self, n_vertices: int) -> None:
        self.last: list[float] = [0.0] * n_vertices
        self.amin = -1

    def visit(self, v: int, t: float) -> None:
        if t > self.last[v]:
            self.last[v] = t
            if v == self.amin:
                self.amin = -1

    def idleness(self, v: int, t: float) -> float:
        return t - self.last[v]

    def oldest_visit(self) -> float:
        """The earliest last-visit time over all vertices."""
        if self.amin < 0:
            m = min(self.last)
            self.amin = self.last.index(m)
            return m
        return self.last[self.amin]

    def max_idleness(self, t: float) -> float:
        return t - self.oldest_visit()

    def as_array(self, t: float) -> np.ndarray:
        return t - np.asarray(self.last)


class RobotContext:
    """The simulator's side of one robot: what its strategy asks for besides goals and messages.

    The engine creates one per robot and hands it over with :meth:`Strategy.bind`; the
    strategy fills it through :meth:`Strategy.wake_at` and :meth:`Strategy.stay_until`,
    and the engine drains it after every callback with :meth:`take_wakeups` and
    :meth:`take_stay`. It is the only robot state the engine reads besides the callbacks'
    return values (and, for ``lazy_messages`` strategies, the inbox it fills).

    Parameters
    ----------
    agent : int
        The robot's id.
    speed : float, default 1.0
        The robot's nominal speed in m/s (:attr:`Strategy.speed`).
    team_speeds : tuple of float, optional
        The nominal speeds of the initial team, by robot id (default: every robot at
        ``speed``), for strategies that plan for the team in time (mixed teams, issue 13).
    priorities : numpy.ndarray, optional
        The vertex weights the strategy should patrol by (read-only, (N,)), or None for
        none — no priorities given, all weights equal, or ``use_priorities=False``
        (:attr:`Strategy.priorities`, docs/priorities.md).

    Attributes
    ----------
    wakeups : list of float
        Requested :meth:`Strategy.on_timer` times not yet taken by the engine.
    stay : float
        Requested end of a wait at the current vertex (0: none, wait the default 1 s).
    """

    __slots__ = ("agent", "priorities", "speed", "stay", "team_speeds", "wakeups")

    def __init__(self, agent: int, speed: float = 1.0, team_speeds: Sequence[float] | None = None,
                 priorities: np.ndarray | None = None) -> None:
        self.agent = agent
        self.speed = float(speed)
        self.team_speeds: tuple[float, ...] | None = (None if team_speeds is None
                                                      else tuple(float(s) for s in team_speeds))
        self.priorities = priorities
        self.wakeups: list[float] = []
        self.stay = 0.0

    def take_wakeups(self) -> list[float]:
        """Return the requested wake-up times and forget them."""
        out, self.wakeups = self.wakeups, []
        return out

    def take_stay(self) -> float:
        """Return the requested end of a wait (0.0 if none) and forget it."""
        stay, self.stay = self.stay, 0.0
        return stay

    def __repr__(self) -> str:
        return (f"RobotContext(agent={self.agent}, speed={self.speed}, wakeups={self.wakeups}, "
                f"stay={self.stay})")


def _use_priorities(params: dict[str, Any]) -> bool:
    """The ``use_priorities`` parameter (default True): a bool, or true/false text (CLI)."""
    v = params.get("use_priorities", True)
    if isinstance(v, str) and v.strip().lower() in ("true", "false", "1", "0", "yes", "no"):
        return v.strip().lower() in ("true", "1", "yes")
    if not isinstance(v, bool | np.bool_):
        raise ValueError(f"expected true or false, got {v!r}")
    return bool(v)


class NoParams(BaseModel):
    """Parameters of a strategy that takes none."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class Strategy:
    """Base class. Subclasses set ``name`` and, if they take parameters, ``Params``.

    ``Params`` is a pydantic model: values from the CLI (strings) are coerced and checked
    once, and a bad value becomes one :class:`ConfigError` line.
    """

    name: ClassVar[str] = ""
    Params: ClassVar[type[BaseModel]] = NoParams
    #: messages this strategy sends or reads, for documentation and tests
    uses_messages: ClassVar[bool] = False
    #: True if the strategy only reads its messages at its own callbacks and never
    #: answers one: the simulator then appends ``(msg, delivery_time)`` to
    #: :attr:`inbox` instead of calling :meth:`on_message`, and the strategy calls
    #: :meth:`read_inbox` first thing in every callback. Same result, far fewer calls.
    lazy_messages: ClassVar[bool] = False

    def __init__(self, agent_id: int, graph: PatrolGraph, n_agents: int,
                 rng: np.random.Generator, **params: Any) -> None:
        self.agent_id = agent_id
        self.graph = graph
        self.n_agents = n_agents
        self.rng = rng
        self.params = self.parse_params(params)
        #: patrol by the run's priorities (the ``use_priorities`` parameter every strategy takes)
        self.use_priorities = _use_priorities(params)
        #: this robot's link to the simulator (see :class:`RobotContext` and :meth:`bind`)
        self.context = RobotContext(agent_id)
        #: delivered ``(msg, delivery_time)`` pairs of a ``lazy_messages`` strategy
        self.inbox: list[tuple[Message, float]] = []
        #: :meth:`idleness_scale` of the bound context (None: no priorities), set by :meth:`bind`
        self.weight_scale: list[float] | None = None

    def bind(self, context: RobotContext) -> None:
        """Attach the simulator's :class:`RobotContext` (the engine calls this before
        :meth:`on_start`; requests already made stay in the new context)."""
        context.wakeups.extend(self.context.wakeups)
        context.stay = context.stay or self.context.stay
        self.context = context
        self.weight_scale = self.idleness_scale()

    @property
    def speed(self) -> float:
        """The robot's nominal speed in m/s, from its context (the simulator's setting;
        strategies that keep a timetable, e.g. evenly spaced cyclic patrols, need it)."""
        return self.context.speed

    @speed.setter
    def speed(self, value: float) -> None:  # for drivers other than the engine (tests)
        self.context.speed = float(value)

    @property
    def priorities(self) -> np.ndarray | None:
        """The vertex weights to patrol by, from the context: a read-only (N,) array, or
        None when the run has no priorities (or all weights are equal, or
        ``use_priorities=False``). Set before :meth:`on_start`; see docs/priorities.md."""
        return self.context.priorities if self.use_priorities else None

    def idleness_scale(self) -> list[float] | None:
        """Per-vertex factors for "weighted idleness" (``w / mean w``, a list for cheap
        look-ups), or None when there are no priorities: ``I(v) · scale[v]`` is the one
        rule every priority-aware strategy uses (:func:`mrpatrol.graph.priorities.idleness_scale`).
        Computed once per robot, on first use."""
        w = self.priorities
        if w is None:
            return None
        cached = getattr(self, "_idleness_scale", None)
        if cached is None or cached[0] is not w:
            from mrpatrol.graph.priorities import idleness_scale

            cached = self._idleness_scale = (w, idleness_scale(w).tolist())
        return cached[1]

    def team_speed(self) -> float:
        """A reference speed of the team (mean nominal speed of the initial team; the robot's
        own speed when unknown). ``team_speed() / speed`` is how much longer this robot takes
        than a nominal teammate (exactly 1.0 in a homogeneous team)."""
        ts = self.context.team_speeds
        if not ts:
            return self.context.speed
        first = ts[0]
        return first if all(s == first for s in ts) else sum(ts) / len(ts)

    def time_factor(self) -> float:
        """``team_speed() / speed``: > 1 for a slow robot, exactly 1.0 in a homogeneous team."""
        own, ref = self.context.speed, self.team_speed()
        return 1.0 if own == ref else ref / own

    @classmethod
    def parse_params(cls, params: dict[str, Any]) -> BaseModel:
        """Validate ``params`` with :attr:`Params` (``use_priorities``, taken by every
        strategy, is checked here and left out of the model)."""
        if "use_priorities" in params:
            params = dict(params)
            try:
                _use_priorities(params)
            except ValueError as exc:
                raise ConfigError(f"strategy {cls.name}: parameter 'use_priorities': {exc}") from None
            del params["use_priorities"]
        try:
            return cls.Params(**params)
        except ValidationError as exc:
            err = exc.errors()[0]
            field = ".".join(str(x) for x in err["loc"]) or "params"
            if err["type"] == "extra_forbidden":
                known = ", ".join([*cls.Params.model_fields, "use_priorities"])
                raise ConfigError(f"strategy {cls.name}: unknown parameter {field!r} "
                                  f"(known: {known})") from None
            raise ConfigError(f"strategy {cls.name}: parameter {field!r}: {err['msg']}") from None

    # ------------------------------------------------------------------ callbacks
    def on_start(self, vertex: int, t: float) -> list[Message]:
        """Called once at t = 0 with the start vertex, before any decision."""
        return []

    def on_arrival(self, vertex: int, t: float) -> tuple[int, list[Message]]:
        """Return the next goal (any vertex) and the messages to broadcast."""
        raise NotImplementedError

    def on_pass(self, vertex: int, t: float) -> int | None:
        """Passing ``vertex`` on the way to a distant goal; return a new goal or None."""
        return None

    def on_message(self, msg: Message, t: float) -> list[Message] | None:
        """A message delivered by the comm model; may answer with messages.

        For ``lazy_messages`` strategies a direct call (tests, other drivers) queues the
        message and applies the inbox at once, the same as the simulator's lazy path.
        A strategy must ignore message kinds it does not know: in open-world runs a robot
        failing with ``announce`` broadcasts ``Message(kind="leaving", data={"t": t})``,
        and ``sender`` may be a joined robot's id ``>= n_agents``.
        """
        if self.lazy_messages:
            self.inbox.append((msg, t))
            self.read_inbox()
        return None

    def on_graph_change(self, t: float, changed: Sequence[tuple[int, int]]) -> list[Message] | None:
        """This robot's map changed (open-world runs): ``self.graph`` is already the new view.

        Called by the engine at time ``t`` when the robot learns that the edges ``changed``
        (``(u, v)`` with ``u < v``) closed, opened or changed length — at once under
        ``graph_knowledge="global"``, on reaching an endpoint under ``"local"``
        (docs/open-world.md). Plans computed from the old map (tours, partitions, cached
        distances) should be refreshed here. Returns messages to broadcast, or None.
        The default does nothing, so a strategy that reads ``self.graph`` afresh at every
        decision (e.g. CR) needs no change.
        """
        return None

    def on_timer(self, t: float) -> list[Message] | None:
        """A wake-up requested with :meth:`wake_at`."""
        return None

    # ------------------------------------------------------------------ helpers
    def read_inbox(self) -> None:
        """Apply the queued ``(msg, delivery_time)`` pairs in order and empty
        :attr:`inbox` in place (the simulator holds a reference to it). Every
        ``lazy_messages`` strategy implements this."""
        raise NotImplementedError(f"{type(self).__name__} sets lazy_messages but has no read_inbox")

    def wake_at(self, t: float) -> None:
        """Ask the simulator to call :meth:`on_timer` at time ``t``."""
        self.context.wakeups.append(t)

    def stay_until(self, t: float) -> None:
        """Wait at the current vertex until ``t``: applies when the callback that calls it
        returns the current vertex as the goal (the default wait is one second)."""
        self.context.stay = float(t)

    def pending_wakeups(self) -> list[float]:
        """Take the wake-up times requested so far (what the engine does after every
        callback; for tests and other drivers)."""
        return self.context.take_wakeups()

    def choose(self, options: Sequence[int], scores: Sequence[float]) -> int:
        """Argmax with uniform random tie-breaking (exact float equality)."""
        best = max(scores)
        ties = [o for o, s in zip(options, scores, strict=True) if s == best]
        if len(ties) == 1:
            return ties[0]
        return ties[int(self.rng.integers(len(ties)))]
