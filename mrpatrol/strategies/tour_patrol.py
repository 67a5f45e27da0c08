"""Walking a precomputed closed tour, optionally on a timetable (base of CGG and MSP).

A subclass supplies :meth:`TourPatrol.plan`: the tour, the index at which the robot
joins it and, for timetabled patrols, the time at which it must be at that vertex.
The robot then goes to the join vertex, waits there if it is early, and walks the tour
for ever. On a timetable every later tour vertex has a due time (the join time plus the
walking distance over the timetable's speed :attr:`TourPatrol.pace`, the robot's nominal
speed unless a subclass says otherwise); a robot that arrives early — with speed noise, or
a fast robot of a mixed team on a shared timetable — waits until its vertex is due, so
robots sharing one tour keep their spacing. A late robot cannot catch up and simply walks on.

With priorities (docs/priorities.md) a subclass walks :meth:`TourPatrol.weighted` tours:
heavy vertices appear proportionally more often per cycle, evenly spaced, and the tour's
order repeats them (``Tour.index`` gives the first copy).

**Open world** (docs/strategies-planning.md, "Open world"). An offline plan is only as good
as the robot's picture of the team and the map, and a robot learns about the team only
from messages. With ``heartbeat`` (a period in seconds; off by default, so static runs send
no message) every robot broadcasts a ``heartbeat`` message every period; a sender id
never heard before is a newcomer, a teammate not heard for ``silence_timeout`` seconds
(default 3 periods) is taken as gone, and an announced failure (a ``fail`` message)
removes the sender at once. Each such change, and every map change
(:meth:`on_graph_change`), makes the robot replan at its next vertex for the team it
believes alive (its rank in that team picks its slot or part) and the vertices it can
reach. Without heartbeats a robot never learns of a change in the team: the plan stays
the one for the initial team (a joiner assumes the initial team plus itself).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from mrpatrol.strategies.base import Message, Strategy
from mrpatrol.strategies.open_world import HEARTBEAT, Roster
from mrpatrol.strategies.tours import Tour

#: arrivals this close to their due time are on time (float sums of edge times drift)
EARLY_TOLERANCE = 1e-6
#: the kind of the last message of a robot that announces its failure (open world)
FAIL = "fail"
#: the default silence timeout, in heartbeat periods
SILENCE_PERIODS = 3.0


class TourPatrol(Strategy):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.tour: Tour | None = None
        self.index = 0
        self.due: float | None = None
        self.roster = Roster(self.agent_id, self.n_agents)
        self.heartbeat: float | None = getattr(self.params, "heartbeat", None)
        timeout = getattr(self.params, "silence_timeout", None)
        self.silence_timeout = (timeout if timeout is not None or self.heartbeat is None
                                else SILENCE_PERIODS * self.heartbeat)
        #: the team or the map changed since the plan was made: replan at the next vertex
        self.stale = False
        #: number of plans made (1 in a static run)
        self.n_plans = 0
        #: the timetable's speed (m/s): the robot's own, or (CGG) the team's slowest
        self.pace = self.speed

    def bind(self, context: Any) -> None:
        super().bind(context)
        self.pace = self.speed

    def weighted(self, tour: Tour, k: int = 1) -> Tour:
        """``tour`` with heavy vertices repeated, evenly spaced, for ``k`` robots sharing it
        (priorities, docs/priorities.md,
        :func:`~mrpatrol.strategies.weighted_tours.best_weighted_tour`: kept only where it
        lowers the predicted worst weighted gap); unchanged without priorities."""
        w = self.priorities
        if w is None or len(tour) < 2:
            return tour
        from mrpatrol.strategies.weighted_tours import best_weighted_tour

        key = f"weighted_tour:{hash(w.tobytes())}:{k}:{tour.order}"
        return self.graph.cache(key, lambda: best_weighted_tour(self.graph, tour, w, k))

    def plan(self, start: int, t: float) -> tuple[Tour, int, float | None]:
        """(tour, join index, due time at the join vertex or None for no timetable), for a
        robot at ``start`` at time ``t`` (0 for the first plan of the initial team)."""
        raise NotImplementedError

    def team_position(self) -> tuple[int, int]:
        """(this robot's rank in the team it believes alive, that team's size)."""
        team = self.roster.team()
        return team.index(self.agent_id), len(team)

    # ------------------------------------------------------------------ callbacks
    def on_start(self, vertex: int, t: float) -> list[Message]:
        for r in self.roster.heard:
            if r != self.agent_id:
                self.roster.heard[r] = t  # silence is counted from the robot's own start
        if self.heartbeat is not None:
            self.wake_at(t + self.heartbeat)
        return []

    def on_arrival(self, vertex: int, t: float) -> tuple[int, list[Message]]:
        if self.tour is None or self.stale:
            self.stale = False
            self.n_plans += 1
            self.tour, self.index, self.due = self.plan(vertex, t)
            target = self.tour.order[self.index]
            if target != vertex:
                return target, []
        tour = self.tour
        if self.due is not None and t < self.due - EARLY_TOLERANCE:
            self.stay_until(self.due)
            return vertex, []
        j = self.index
        self.index = (j + 1) % len(tour)
        if self.due is not None:
            self.due += tour.legs[j] / self.pace
        return tour.order[self.index], []

    def on_message(self, msg: Message, t: float) -> list[Message] | None:
        if msg.sender == self.agent_id:
            return None
        if msg.kind == FAIL:
            if msg.sender in self.roster.heard:
                self.roster.forget(msg.sender)
                self.stale = True
        elif self.roster.hear(msg.sender, t):
            self.stale = True  # a newcomer
        return None

    def on_timer(self, t: float) -> list[Message] | None:
        if self.heartbeat is None:
            return None
        if self.silence_timeout is not None and self.roster.silent(t, self.silence_timeout):
            self.stale = True
        self.wake_at(t + self.heartbeat)
        return [Message(self.agent_id, HEARTBEAT)]

    def on_graph_change(self, t: float, changed: Sequence[tuple[int, int]]) -> list[Message] | None:
        """The map view changed: replan at the next vertex (tour over reachable vertices)."""
        self.stale = True
        return None


def slot_position(rank: int, k: int, lap: float, speed: float, t: float) -> float:
    """Where slot ``rank`` of ``k`` evenly spaced slots is on a tour of length ``lap`` at
    time ``t``: slots start ``rank·lap/k`` from the tour's first vertex at t = 0 and move
    at ``speed``. At t = 0 this is exactly ``rank·lap/k``."""
    offset = rank * lap / k
    if t == 0.0:
        return offset
    return math.fmod(offset + speed * t, lap)
