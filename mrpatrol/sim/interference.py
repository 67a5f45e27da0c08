"""Robot–robot interference as patrolling_sim's ``PatrolAgent`` handles it, with a spatial hash.

Rule (github jward0/patrolling_sim, ``src/PatrolAgent.cpp`` and ``src/PatrolAgent.h``)
-------------------------------------------------------------------------------------
* **When it is checked.** ``goalFeedbackCallback`` calls ``check_interference`` on every
  ``move_base`` feedback, i.e. only while the robot's own goal is active (moving or turning
  towards it; not while it waits at a vertex or sits out an interference stop), at the
  ``controller_frequency`` of ``base_local_planner_params.yaml`` (5 Hz).
* **Whom it checks.** ``check_interference(robot_id)`` loops ``for (i=0; i<robot_id; i++)``:
  a robot compares itself only with robots of *lower* id, wherever they are and whatever
  they do ("so that each interference is found only once"). So of two close robots only
  the higher id reacts, and robot 0 never does. ``lower_ids_only=False`` makes every robot
  check every other one (a modelling option, not patrolling_sim).
* **Distance.** ``dist_quad <= INTERFERENCE_DISTANCE*INTERFERENCE_DISTANCE`` with
  ``#define INTERFERENCE_DISTANCE 2`` (metres, in ``PatrolAgent.h``): within 2 m inclusive.
* **Rate.** ``if (now - last_interference < 10) return false``: at most one interference per
  robot in any 10 s, counted from that robot's previous one. (The source initialises
  ``last_interference = 0``, which in ROS time is long before patrolling starts; here the
  first interference can happen at any time.)
* **Reaction.** ``do_interference_behavior``: ``send_interference()`` (the monitor counts one:
  ``interference_cnt++`` in ``src/monitor.cpp``, and prints ``Interference rate`` =
  count / duration · 60 per minute), ``cancelGoal()`` (the robot stops), sleep 0.5 s, then
  ``ResendGoal = true`` and the main loop re-sends the *same* goal. The main loop re-sends a
  goal at most three times (``resend_goal_count < 3``); the fourth re-send request during one
  goal calls ``onGoalNotComplete()`` instead, which picks a new goal. ``resend_goal_count``
  is reset when a goal is reached. :class:`Interference` reports this as ``abandon_goal``.

Cost
----
Positions of one instant go into a k-d tree (``scipy.spatial.cKDTree``, a spatial index
like a uniform grid but built and queried in C): the pairs within the lookahead radius
come out in O(k log k + pairs), and every robot's nearest checked neighbour and lowest
close id follow by vectorised reductions — never an O(k²) scan.
:meth:`InterferenceMonitor.next_check_time` says how long a robot is safe — two robots
close in at most ``2·v_max`` — so an engine need not check every 0.2 s. Teams of up to
32 robots use one dense distance block instead (cheaper than building a tree at that size).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from scipy.spatial import cKDTree

from mrpatrol.errors import ConfigError

__all__ = ["Interference", "InterferenceMonitor", "InterferenceParams", "PairScheduler", "brute_force_other"]

Positions = np.ndarray | Callable[[float], np.ndarray]
#: up to this many robots a dense distance block beats building a k-d tree
_SMALL_TEAM = 32


class InterferenceParams(BaseModel):
    """The interference rule's constants (defaults: patrolling_sim's)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    distance: float = Field(2.0, gt=0, description="m; INTERFERENCE_DISTANCE (PatrolAgent.h)")
    cooldown: float = Field(10.0, ge=0, description="s; check_interference: now - last < 10")
    stop: float = Field(0.5, ge=0, description="s; do_interference_behavior: Duration delay(0.5)")
    max_resends: int = Field(3, ge=0, description="PatrolAgent::run: resend_goal_count < 3")
    lower_ids_only: bool = Field(True, description="check_interference: for (i=0; i<robot_id; i++)")
    check_period: float = Field(0.2, gt=0, description="s; 1 / controller_frequency (5 Hz feedback)")

    @classmethod
    def parse(cls, values: dict | None) -> InterferenceParams:
        try:
            return cls(**(values or {}))
        except ValidationError as exc:
            err = exc.errors()[0]
            loc = ".".join(str(x) for x in err["loc"]) or "interference"
            raise ConfigError(f"interference parameter {loc}: {err['msg']} "
                              f"(fields: {', '.join(cls.model_fields)})") from None


@dataclass(frozen=True)
class Interference:
    """One detected interference: ``agent`` stops at ``t`` and re-sends its goal at ``resume_at``.

    ``abandon_goal``: this was the fourth re-send request during the same goal, so
    patrolling_sim would choose a new goal (``onGoalNotComplete``) rather than re-send.
    """

    agent: int
    other: int
    t: float
    resume_at: float
    abandon_goal: bool = False


def brute_force_other(agent: int, xy: np.ndarray, distance: float, lower_ids_only: bool = True) -> int | None:
    """Reference O(k) check: the lowest id within ``distance`` of ``agent`` (for tests)."""
    x, y = xy[agent]
    r2 = distance * distance
    for i in range(agent if lower_ids_only else len(xy)):
        if i != agent and (xy[i][0] - x) ** 2 + (xy[i][1] - y) ** 2 <= r2:
            return i
    return None


class InterferenceMonitor:
    """Stateful interference rule for ``n_agents`` robots; counts interferences per robot.

    The engine calls :meth:`check_all` (or :meth:`check` for one robot) whenever it knows
    all positions at a time ``t`` (an array, or a function of ``t``), for the robots whose
    goal is active, and :meth:`goal_reached` when a robot reaches its goal. Check times:
    every ``check_period`` as patrolling_sim does, or at the next-check times returned,
    which are never later than the first instant the rule could fire (to within the check
    period).

    Parameters
    ----------
    n_agents : team size.
    params : the rule (defaults: patrolling_sim's).
    v_max : top robot speed (m/s), for the next-check bound.
    lookahead : radius (m, ≥ the distance) within which neighbours are looked at for that
        bound; default 5 × distance. Larger means fewer checks and more pairs per check.
    """

    def __init__(self, n_agents: int, params: InterferenceParams | None = None, v_max: float = 1.0,
                 lookahead: float | None = None) -> None:
        self.params = p = params or InterferenceParams()
        look = 5 * p.distance if lookahead is None else float(lookahead)
        if look < p.distance:
            raise ConfigError(f"interference lookahead {look} m must be >= the distance {p.distance} m")
        if not v_max > 0:
            raise ConfigError(f"v_max must be > 0, got {v_max}")
        self.n = int(n_agents)
        self.v_max = float(v_max)
        self.lookahead = look
        self.counts = np.zeros(self.n, dtype=np.int64)
        self.last = np.full(self.n, -math.inf)
        self.resends = np.zeros(self.n, dtype=np.int64)
        self._key: object = None
        self._other = np.zeros(self.n, dtype=np.int64)  # lowest id within distance, or n
        self._dmin = np.zeros(self.n)  # distance to the nearest checked robot (≤ lookahead)
        self._allowed: np.ndarray | None = None

    # -------------------------------------------------------------- positions
    def _index(self, t: float, positions: Positions) -> None:
        """Neighbour facts of every robot at ``t``, from one k-d tree (cached per instant)."""
        key = ("fn", t) if callable(positions) else ("arr", id(positions), t)
        if key == self._key:
            return
        xy = np.asarray(positions(t) if callable(positions) else positions, dtype=float)
        if xy.shape != (self.n, 2):
            raise ConfigError(f"interference check got positions of shape {xy.shape} for {self.n} robots")
        p = self.params
        n = self.n
        if n <= _SMALL_TEAM:  # a dense 32×32 block is cheaper than building a tree
            diff = xy[:, None, :] - xy[None, :, :]
            dist = np.sqrt((diff * diff).sum(axis=2))
            allowed = self._allowed if self._allowed is not None else self._make_allowed()
            dist = np.where(allowed, dist, np.inf)
            close = dist <= p.distance  # dist² <= D² in the source
            self._dmin = np.minimum(dist.min(axis=1), self.lookahead)
            self._other = np.where(close.any(axis=1), close.argmax(axis=1), n)
            self._key = key
            return
        pairs = cKDTree(xy).query_pairs(self.lookahead, output_type="ndarray")  # i < j
        lo, hi = pairs[:, 0], pairs[:, 1]
        d = np.hypot(xy[hi, 0] - xy[lo, 0], xy[hi, 1] - xy[lo, 1])
        if p.lower_ids_only:  # the higher id checks the lower one
            me, them = hi, lo
        else:
            me, them, d = np.concatenate([hi, lo]), np.concatenate([lo, hi]), np.concatenate([d, d])
        dmin = np.full(n, self.lookahead)
        np.minimum.at(dmin, me, d)
        other = np.full(n, n, dtype=np.int64)
        close = d <= p.distance  # dist² <= D² in the source
        np.minimum.at(other, me[close], them[close])
        self._dmin, self._other, self._key = dmin, other, key

    def _make_allowed(self) -> np.ndarray:
        """allowed[a, i]: robot a compares itself with robot i (i < a, or i ≠ a)."""
        i = np.arange(self.n)
        lower = self.params.lower_ids_only
        self._allowed = (i[None, :] < i[:, None]) if lower else (i[None, :] != i[:, None])
        return self._allowed

    # -------------------------------------------------------------- the rule
    def check(self, agent: int, t: float, positions: Positions) -> Interference | None:
        """Apply the rule for ``agent`` (whose goal is active) at ``t``; count and return a hit."""
        p = self.params
        if t - self.last[agent] < p.cooldown:
            return None
        self._index(t, positions)
        other = int(self._other[agent])
        if other >= self.n:
            return None
        return self.register(agent, other, t)

    def register(self, agent: int, other: int, t: float) -> Interference:
        """Count an interference of ``agent`` (with ``other``) at ``t``: cooldown, re-sends."""
        p = self.params
        self.last[agent] = t
        self.counts[agent] += 1
        if self.resends[agent] < p.max_resends:
            self.resends[agent] += 1
            abandon = False
        else:
            self.resends[agent] = 0
            abandon = True
        return Interference(agent, other, t, t + p.stop, abandon)

    def next_check_time(self, agent: int, t: float, positions: Positions) -> float:
        """The latest time the next check of ``agent`` may wait until without missing a hit.

        Inside the cooldown: its end. Otherwise the robots it checks are at least ``d`` away
        and close in at most ``2·v_max``, so nothing can fire before ``(d − distance)/2v_max``;
        never sooner than ``check_period`` (the feedback rate).
        """
        p = self.params
        if t - self.last[agent] < p.cooldown:
            return float(self.last[agent] + p.cooldown)
        self._index(t, positions)
        return t + max(p.check_period, (float(self._dmin[agent]) - p.distance) / (2 * self.v_max))

    def check_all(self, t: float, positions: Positions, active: list[int] | np.ndarray
                  ) -> tuple[list[Interference], float]:
        """One tick: the rule for every robot in ``active`` (goal active), in id order.

        Returns the hits and when the next tick is needed: the earliest next-check time over
        *all* robots not just hit, so that a robot that sets off before then is covered too
        (its bound depends only on distances and ``v_max``, not on its plans). The robots hit
        are stopped until ``resume_at``; the engine makes them active again then.
        """
        self._index(t, positions)
        p = self.params
        act = np.asarray(active, dtype=np.int64).reshape(-1)
        due = act[(self._other[act] < self.n) & (t - self.last[act] >= p.cooldown)]
        hits = [h for a in np.sort(due).tolist() if (h := self.check(a, t, positions)) is not None]
        cool = t - self.last < p.cooldown
        safe = np.where(cool, self.last + p.cooldown,
                        t + np.maximum(p.check_period, (self._dmin - p.distance) / (2 * self.v_max)))
        return hits, float(safe.min()) if self.n else math.inf

    def goal_reached(self, agent: int) -> None:
        """The robot reached its goal: patrolling_sim resets ``resend_goal_count``."""
        self.resends[agent] = 0

    @property
    def total(self) -> int:
        return int(self.counts.sum())

    def per_minute(self, duration: float) -> float:
        """Interferences per minute, as ``monitor.cpp`` prints ``Interference rate``."""
        return self.total / duration * 60.0 if duration > 0 else 0.0


#: (x, y, speed, goal active) of every robot at a time, as four lists
States = tuple[list[float], list[float], list[float], list[bool]]


class PairScheduler:
    """When to apply the rule to which pair: per-pair due times on a Verlet-style list.

    A *full pass* (every ``horizon`` seconds) takes every robot's position and speed, finds
    the pairs within ``distance + 2·v_max·horizon`` — a dense block for up to 32 robots, a
    k-d tree (``scipy.spatial.cKDTree.query_pairs``, O(k log k + pairs)) above — applies the
    rule to them and gives each pair the latest time it can be left alone: robots close in
    at most ``2·v_max``, and with an acceleration limit ``accel`` robot ``i`` moving at
    ``v_i`` covers at most ``v_i·Δ + accel·Δ²/2`` in Δ seconds, so a pair ``gap`` metres
    beyond the distance is safe for the larger of ``gap/(2·v_max)`` and the root of
    ``(v_i + v_j)·Δ + accel·Δ² = gap`` (never less than the check period). Pairs due
    before the next full pass go on a heap; a *near tick* re-checks just those, with the
    states of their two robots. Pairs farther apart cannot come within the distance before
    the next full pass. A checker in its cooldown is due when it ends; a close pair whose
    checker is idle (no active goal) is looked at again after one check period.

    The rule is the monitor's (its counts, cooldowns and re-sends). Among several close
    robots due at one instant, the lowest id is reported as ``other``.
    """

    def __init__(self, monitor: InterferenceMonitor, accel: float | None = None,
                 horizon: float = 6.0) -> None:
        if not horizon > 0:
            raise ConfigError(f"interference horizon must be > 0 s, got {horizon}")
        self.mon = monitor
        self.accel = float(accel) if accel else None
        self.horizon = float(horizon)
        self.reach = monitor.params.distance + 2.0 * monitor.v_max * self.horizon
        self.heap: list[tuple[float, int, int]] = []
        self.full_due = 0.0
        self.n_full = self.n_near = 0

    def next_time(self) -> float:
        """When the next tick is needed."""
        return min(self.full_due, self.heap[0][0]) if self.heap else self.full_due

    def tick(self, t: float, state: Callable[[int, float], tuple[float, float, float, bool]],
             states: Callable[[float], States]) -> list[Interference]:
        """Apply the rule to every pair due at ``t``; ``state(a, t)`` gives one robot's
        ``(x, y, speed, active)``, ``states(t)`` all of them (for a full pass)."""
        if t >= self.full_due:
            return self._full(t, states(t))
        heap = self.heap
        due: list[tuple[int, int]] = []
        while heap and heap[0][0] <= t:
            _, a, i = heapq.heappop(heap)
            due.append((a, i))
        due.sort()
        self.n_near += len(due)
        cache: dict[int, tuple[float, float, float, bool]] = {}
        hits: list[Interference] = []
        for a, i in due:
            sa = cache.get(a)
            if sa is None:
                sa = cache[a] = state(a, t)
            si = cache.get(i)
            if si is None:
                si = cache[i] = state(i, t)
            d = math.hypot(si[0] - sa[0], si[1] - sa[1])
            h = self._pair(t, a, i, d, sa[2], si[2], sa[3])
            if h is not None:
                hits.append(h)
        return hits

    def _pair(self, t: float, a: int, i: int, d: float, va: float, vi: float,
              active: bool) -> Interference | None:
        """The rule for checker ``a`` against ``i`` at distance ``d``; re-queue the pair."""
        mon, p = self.mon, self.mon.params
        hit = None
        if t - mon.last[a] >= p.cooldown and d <= p.distance and active:
            hit = mon.register(a, i, t)
        due = self._due(t, float(mon.last[a]), d, va, vi)
        if due < self.full_due:
            heapq.heappush(self.heap, (due, a, i))
        return hit

    def _due(self, t: float, last: float, d: float, va: float, vi: float) -> float:
        p = self.mon.params
        if t - last < p.cooldown:
            end = last + p.cooldown
            while end - last < p.cooldown:  # the first float at which the rule's test passes
                end = math.nextafter(end, math.inf)
            return end
        gap = d - p.distance
        if gap <= 0:
            return t + p.check_period
        dt = gap / (2.0 * self.mon.v_max)
        acc = self.accel
        if acc:
            w = va + vi
            q = (math.sqrt(w * w + 4.0 * acc * gap) - w) / (2.0 * acc)
            if q > dt:
                dt = q
        return t + (dt if dt > p.check_period else p.check_period)

    def _full(self, t: float, st: States) -> list[Interference]:
        mon, p = self.mon, self.mon.params
        n = mon.n
        self.n_full += 1
        self.full_due = t + self.horizon
        xs, ys, vs, act = st
        xy = np.column_stack([np.asarray(xs, dtype=float), np.asarray(ys, dtype=float)])
        if n <= _SMALL_TEAM:
            diff = xy[:, None, :] - xy[None, :, :]
            dist = np.sqrt((diff * diff).sum(axis=2))
            allowed = mon._allowed if mon._allowed is not None else mon._make_allowed()
            me, them = np.nonzero(allowed & (dist <= self.reach))
            d = dist[me, them]
        else:
            pairs = cKDTree(xy).query_pairs(self.reach, output_type="ndarray")  # lo < hi
            lo, hi = pairs[:, 0], pairs[:, 1]
            if p.lower_ids_only:
                me, them = hi, lo
            else:
                me, them = np.concatenate([hi, lo]), np.concatenate([lo, hi])
            d = np.hypot(xy[me, 0] - xy[them, 0], xy[me, 1] - xy[them, 1])
        order = np.lexsort((them, me))  # checker id, then the lowest other first
        self.heap = []
        hits: list[Interference] = []
        for a, i, di in zip(me[order].tolist(), them[order].tolist(), d[order].tolist(), strict=True):
            h = self._pair(t, a, i, di, vs[a], vs[i], act[a])
            if h is not None:
                hits.append(h)
        heapq.heapify(self.heap)
        return hits
