"""The engine side of issue 12: kinematic and stepped motion, interference, radio models.

Built by :class:`~mrpatrol.sim.engine.Engine` only when a run asks for one of them, so the
point model runs exactly the code it ran before (docs/realism.md, "Engine integration").

* :func:`kinematic_depart` and :func:`stepped_depart` build the engine's ``depart``
  closure for ``motion="kinematic"`` / ``"stepped"``, chosen once at build time.
* :class:`Realism` holds the per-robot motion state (the current
  :class:`~mrpatrol.sim.motion.LegPlan` and when it started, or where the robot rests),
  answers :meth:`Realism.position` for range, radio models and interference, and runs the
  interference ticks (one event class, not one per robot).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from mrpatrol.errors import ConfigError
from mrpatrol.sim.interference import InterferenceMonitor, InterferenceParams, PairScheduler
from mrpatrol.sim.motion import KinematicModel, KinematicParams, LegPlan
from mrpatrol.sim.stepped import stepped_leg_steps

if TYPE_CHECKING:
    from mrpatrol.sim.engine import Engine

#: the event class of interference ticks: after timers at the same instant
INTERFERE = 3
#: a goal-arrival pseudo-index: the robot rests at the end of its last leg
_REL = 1e-9


def _ignore_pass(vertex: int, t: float) -> None:
    """``on_pass`` under ``visits="goals"``: strategies hear of goals only."""
    return None


class Realism:
    """Motion state, positions and interference of one run (see the module notes)."""

    def __init__(self, engine: Engine, motion: str, dt: float, kinematic: dict[str, Any],
                 visits: str, interference: bool, interference_params: dict[str, Any]) -> None:
        eng = self.engine = engine
        n = eng.n_agents
        if motion not in ("point", "kinematic", "stepped"):
            raise ConfigError(f"motion: {motion!r} is not one of point, kinematic, stepped")
        if visits not in ("all", "goals"):
            raise ConfigError(f"visits: {visits!r} is not one of all, goals")
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            raise ConfigError(f"dt: {dt!r} must be a number of seconds > 0")
        self.motion, self.dt, self.visits = motion, float(dt), visits
        if motion != "kinematic" and kinematic:
            raise ConfigError(f"kinematic parameters ({', '.join(kinematic)}) need motion=kinematic")
        if motion != "point" and eng.speed_noise:
            raise ConfigError(f"speed_noise is not modelled with motion={motion}; leave it at 0")
        if motion == "stepped" and interference:
            raise ConfigError("interference is not modelled with motion=stepped (MAGESim has none); "
                              "use motion=kinematic or point")
        if not interference and interference_params:
            raise ConfigError("interference parameters need interference=True")
        kin = {"max_vel_x": eng.speed, **(kinematic or {})}  # --speed is the cruise speed
        self.params = KinematicParams.parse(kin) if motion == "kinematic" else None
        self.model = KinematicModel(eng.graph.positions, self.params) if self.params else None
        #: per robot: [t0, LegPlan, k] (k: index in the route of the pending arrival) or None
        self.plan: list[list[Any] | None] = [None] * n
        xy = eng.graph.positions.tolist()
        self.rest_xy: list[tuple[float, float]] = [(xy[v][0], xy[v][1]) for v in eng.starts]
        self.rest_head: list[float | None] = [None] * n
        self.stopped_until = [-math.inf] * n
        self.monitor: InterferenceMonitor | None = None
        self.scheduler: PairScheduler | None = None
        #: every interference: (time, robot that stopped, the robot it gave way to)
        self.log: list[tuple[float, int, int]] = []
        if interference:
            ip = InterferenceParams.parse(interference_params)
            v_max = self.params.max_vel_x if self.params else eng.speed
            self.monitor = InterferenceMonitor(n, ip, v_max=v_max)
            self.scheduler = PairScheduler(self.monitor, self.params.acc_lim_x if self.params else None)
        self._hit_goal = [-1] * n
        self._routes: dict[tuple[int, int], tuple[tuple[int, ...], tuple[float, ...]]] = {}

    # ---------------------------------------------------------------- building
    def install(self) -> None:
        """Hook into the engine: goal-only visits, positions, the interference tick."""
        eng = self.engine
        if self.visits == "goals":
            for st in eng.strategies:
                st.on_pass = _ignore_pass  # an instance attribute: the loop is unchanged
        if self.motion == "kinematic":
            eng.position = self.position  # type: ignore[method-assign]
        elif self.motion == "stepped" or self.monitor is not None:
            eng.position = self.point_position  # type: ignore[method-assign]
        if self.monitor is not None:
            eng.on_event(INTERFERE, self._tick)
            eng.schedule(0.0, INTERFERE, -1)

    def depart(self) -> Callable[[int, int, float], None]:
        """The ``depart`` closure of the chosen motion model."""
        if self.motion == "kinematic":
            return kinematic_depart(self.engine, self)
        return stepped_depart(self.engine, self.dt)

    def route(self, v: int, gl: int) -> tuple[tuple[int, ...], tuple[float, ...]]:
        """The vertices from ``v`` to ``gl`` and their edge lengths: the hops the point model
        takes (the direct edge when it is a shortest path, else the next hop), memoised."""
        key = (v, gl)
        hit = self._routes.get(key)
        if hit is None:
            eng = self.engine
            adj_len, paths = eng.graph.adjacency_lengths, eng.graph.paths
            route, lengths, u = [v], [], v
            while u != gl:
                ok = eng._direct.get(u)
                if ok is None:
                    ok = eng._direct_ok(u)
                w = gl if ok.get(gl, False) else paths.next_hop(u, gl)
                lengths.append(adj_len[u][w])
                route.append(w)
                u = w
            hit = self._routes[key] = (tuple(route), tuple(lengths))
        return hit

    # ---------------------------------------------------------------- positions
    def position(self, a: int, t: float) -> tuple[float, float]:
        """Where kinematic robot ``a`` is at ``t`` (exact: profile and polyline)."""
        p = self.plan[a]
        if p is None:
            return self.rest_xy[a]
        return p[1].position_at(t - p[0])

    def point_position(self, a: int, t: float) -> tuple[float, float]:
        """:meth:`Engine.position` for point motion with interference: a leg may start in the
        future (a robot sitting out an interference stop stands at the leg's start)."""
        t0, t1, x0, y0, x1, y1 = self.engine.leg[a]
        if t >= t1:
            return x1, y1
        if t <= t0:
            return x0, y0
        f = (t - t0) / (t1 - t0)
        return x0 + f * (x1 - x0), y0 + f * (y1 - y0)

    def positions(self, t: float) -> np.ndarray:
        pos = self.engine.position
        return np.array([pos(a, t) for a in range(self.engine.n_agents)], dtype=float)

    def moving(self, a: int, t: float) -> bool:
        """Robot ``a``'s goal is under way at ``t`` (moving or turning; not waiting at a vertex,
        not sitting out an interference stop)."""
        if self.stopped_until[a] > t or not self.engine.alive[a]:
            return False
        if self.motion == "kinematic":
            return self.plan[a] is not None
        return self.engine.leg[a][1] > t

    # ---------------------------------------------------------------- interference
    def _tick(self, _agent: int, t: float, _payload: Any) -> None:
        """One interference tick: the rule for the pairs due now, the next tick when needed."""
        sched = self.scheduler
        assert sched is not None
        eng = self.engine
        if self.motion == "point":  # resend_goal_count restarts with every goal
            goal, hit_goal, resends = eng.goal, self._hit_goal, sched.mon.resends
            for a in range(eng.n_agents):
                if goal[a] != hit_goal[a]:
                    resends[a] = 0
                    hit_goal[a] = goal[a]
        for h in sched.tick(t, self._state, self._states):
            self.log.append((h.t, h.agent, h.other))
            self._interrupt(h.agent, t, h.resume_at, h.abandon_goal)
        t_next = sched.next_time()
        if t_next <= eng.duration:
            eng.schedule(t_next, INTERFERE, -1)

    def _state(self, a: int, t: float) -> tuple[float, float, float, bool]:
        """Robot ``a``'s x, y, speed and whether its goal is active, at ``t``."""
        eng = self.engine
        if self.motion == "kinematic":
            p = self.plan[a]
            if p is None:
                x, y = self.rest_xy[a]
                return x, y, 0.0, False
            x, y, v = p[1].state_at(t - p[0])
            return x, y, v, self.stopped_until[a] <= t and eng.alive[a]
        x, y = self.point_position(a, t)
        moving = eng.leg[a][1] > t and self.stopped_until[a] <= t and eng.alive[a]
        return x, y, eng.speed if moving else 0.0, moving

    def _states(self, t: float) -> tuple[list[float], list[float], list[float], list[bool]]:
        """:meth:`_state` of every robot, as four lists."""
        n = self.engine.n_agents
        xs, ys, vs, act = [0.0] * n, [0.0] * n, [0.0] * n, [False] * n
        state = self._state
        for a in range(n):
            xs[a], ys[a], vs[a], act[a] = state(a, t)
        return xs, ys, vs, act

    def goal_reached(self, a: int) -> None:
        if self.monitor is not None:
            self.monitor.goal_reached(a)

    def _interrupt(self, a: int, t: float, resume: float, abandon: bool) -> None:
        """Robot ``a`` stops dead at ``t`` and goes on at ``resume``; its pending arrival moves."""
        eng = self.engine
        pause = resume - t
        self.stopped_until[a] = resume
        entry = _pending_arrival(eng._heap, a)
        if entry is None:
            return
        li = _last_leg(eng._legs, a)
        if self.motion == "kinematic":
            p = self.plan[a]
            assert p is not None
            t0, leg, k = p
            new = leg.interrupted(self.model, t - t0, pause)
            p[1] = new
            t1 = t0 + new.hop_times[k - 1]
        else:  # point: the rest of the edge, ``pause`` later
            _, t_end, *_rest = eng.leg[a]
            x, y = self.point_position(a, t)
            _, _, _, _, x1, y1 = eng.leg[a]
            t1 = t_end + pause
            eng.leg[a] = (resume, t1, x, y, x1, y1)
        if abandon:  # patrolling_sim picks a new goal (onGoalNotComplete): here at the next vertex
            eng.goal[a] = entry[4]
        _replace_arrival(eng, entry, t1)
        if li >= 0:
            ag, ts, _, u, w = eng._legs[li]
            eng._legs[li] = (ag, ts, t1, u, w)


def _pending_arrival(heap: list[tuple], a: int) -> tuple | None:
    from mrpatrol.sim.engine import ARRIVE

    for e in heap:
        if e[2] == a and e[1] == ARRIVE:
            return e
    return None


def _replace_arrival(eng: Engine, entry: tuple, t1: float) -> None:
    heap = eng._heap
    heap.remove(entry)
    heapq.heapify(heap)
    eng._seq += 1
    heapq.heappush(heap, (t1, entry[1], entry[2], eng._seq, entry[4]))


def _last_leg(legs: list[tuple], a: int) -> int:
    for i in range(len(legs) - 1, -1, -1):
        if legs[i][0] == a:
            return i
    return -1


# ---------------------------------------------------------------- depart closures
def kinematic_depart(eng: Engine, rz: Realism) -> Callable[[int, int, float], None]:
    """``depart`` for ``motion="kinematic"``: one :class:`LegPlan` per goal (memoised by
    (stop point, heading, route)); a pass with an unchanged goal only schedules the next
    hop of that plan; a goal changed at a pass replans from the current speed and heading."""
    from mrpatrol.sim.engine import ARRIVE, STAY_SECONDS

    goal, contexts, heap, legs, xy = eng.goal, eng.contexts, eng._heap, eng._legs, eng._xy
    plan, rest_xy, rest_head = rz.plan, rz.rest_xy, rz.rest_head
    leg_of, route_of = rz.model.leg, rz.route  # type: ignore[union-attr]
    push = heapq.heappush
    goal_reached = rz.goal_reached if rz.monitor is not None else None

    def depart(a: int, v: int, t: float) -> None:
        gl = goal[a]
        v0 = 0.0
        p = plan[a]
        if p is not None:
            t0, leg, k = p
            route = leg.route
            if k < len(route) - 1:  # passing route[k] == v
                if gl == route[-1]:
                    t1 = t0 + leg.hop_times[k]
                    k += 1
                    p[2] = k
                    eng._seq += 1
                    push(heap, (t1, ARRIVE, a, eng._seq, route[k]))
                    legs.append((a, t, t1, v, route[k]))
                    return
                tau = t - t0  # the goal changed here: go on from the current speed
                v0 = leg.speed_at(tau)
                rest_xy[a], rest_head[a] = tuple(xy[v]), leg.heading_at(tau)
            else:  # at rest at the end of the leg
                rest_xy[a], rest_head[a] = leg.end_xy, leg.end_heading
                if goal_reached is not None:
                    goal_reached(a)
            plan[a] = None
        if gl == v:
            until = contexts[a].take_stay()
            eng._seq += 1
            push(heap, (until if until > t else t + STAY_SECONDS, ARRIVE, a, eng._seq, v))
            return
        route, lengths = route_of(v, gl)
        leg: LegPlan = leg_of(route, lengths, rest_xy[a], rest_head[a], v0)
        plan[a] = [t, leg, 1]
        t1 = t + leg.hop_times[0]
        eng._seq += 1
        push(heap, (t1, ARRIVE, a, eng._seq, route[1]))
        turn = leg.runs[0].t_move  # the turn in place before moving off (the plan starts at 0)
        if turn > 0.0:  # a Trace leg standing at v, so that replays show the robot turning
            legs.append((a, t, t + turn, v, v))
            t += turn
        legs.append((a, t, t1, v, route[1]))
    return depart


def stepped_depart(eng: Engine, dt: float) -> Callable[[int, int, float], None]:
    """``depart`` for ``motion="stepped"`` (MAGESim): a robot moves off at the next step
    boundary, an edge of length L takes ``ceil(L / (speed·dt))`` steps (the movement left in
    the last step is lost), and waits end on a step boundary. Positions move at ``speed``
    and then stand at the vertex until the step ends."""
    from mrpatrol.sim.engine import ARRIVE, STAY_SECONDS

    goal, contexts, heap, legs, xy = eng.goal, eng.contexts, eng._heap, eng._legs, eng._xy
    adj_len, paths = eng.graph.adjacency_lengths, eng.graph.paths
    direct_cache, direct_ok = eng._direct, eng._direct_ok
    speed = eng.speed
    push = heapq.heappush
    ceil = math.ceil

    def step_of(t: float) -> int:
        x = t / dt
        return ceil(x - _REL * abs(x))

    def depart(a: int, v: int, t: float) -> None:
        gl = goal[a]
        if gl == v:
            until = contexts[a].take_stay()
            eng._seq += 1
            push(heap, (step_of(until if until > t else t + STAY_SECONDS) * dt, ARRIVE, a, eng._seq, v))
            return
        ok = direct_cache.get(v)
        if ok is None:
            ok = direct_ok(v)
        nxt = gl if ok.get(gl, False) else paths.next_hop(v, gl)
        length = adj_len[v][nxt]
        k0 = step_of(t)
        t0 = k0 * dt
        t1 = (k0 + stepped_leg_steps(length, speed, dt)) * dt
        eng._seq += 1
        push(heap, (t1, ARRIVE, a, eng._seq, nxt))
        legs.append((a, t0, t1, v, nxt))
        eng.leg[a] = (t0, min(t1, t0 + length / speed), *xy[v], *xy[nxt])
    return depart
