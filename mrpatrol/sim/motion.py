"""Kinematic robot motion after patrolling_sim's ROS navigation settings.

The paper's runs used ROS patrolling_sim (github jward0/patrolling_sim): Stage robots driven
by ``move_base`` with the ``TrajectoryPlannerROS`` local planner. Its settings live in
``params/move_base/base_local_planner_params.yaml`` (keys quoted below as
``TrajectoryPlannerROS/<key>``; ``controller_frequency`` sits at the top level of that file).
This module turns them into analytic travel times; nothing here is tuned to a result.

Model (each choice and its source; see also docs/realism.md)
------------------------------------------------------------
* **Goals.** ``PatrolAgent::onGoalComplete`` (``src/PatrolAgent.cpp``) sends *one* vertex as
  the ``move_base`` goal and waits for ``goalDoneCallback`` with ``SUCCEEDED`` before
  choosing the next one, so the robot comes to rest at every goal. Straight motion is a
  trapezoid (accelerate at ``acc_lim_x`` to ``max_vel_x``, cruise, brake at ``acc_lim_x``)
  or, when the distance is too short to reach ``max_vel_x``, a triangle
  (:func:`straight_time`).
* **Turning.** ``holonomic_robot: false`` (a differential drive, ``drive "diff"`` in
  ``maps/crobot.inc``): before moving off, the robot turns in place from its heading to the
  direction of its first segment, with the same trapezoid/triangle profile in angle
  (``max_rot_vel``, ``acc_lim_th``; :func:`turn_time`). The headings come from the vertex
  positions. ``yaw_goal_tolerance: 6.28`` accepts any final heading, so there is no
  rotation on arrival; a tolerance below π would add the rotation towards the goal yaw,
  which ``PatrolAgent::sendGoal`` sets to 0 rad.
* **Goal tolerance.** ``move_base`` reports success once the robot is within
  ``xy_goal_tolerance`` (0.40 m) of the goal, so the robot brakes to rest on the tolerance
  circle: the last segment of a leg is shortened by the tolerance (never below 0), the
  stop point lies that far before the vertex on the last edge, and the next leg starts
  from there. Its first segment runs from the stop point to the next vertex,
  ``|L·u − o|`` with ``L`` the graph length of the edge, ``u`` its unit direction and ``o``
  the stop point's offset from the vertex. The net saving per goal is 2·tol on a U-turn,
  ≈ tol at a right angle and 0 straight on.
* **Headings** are the directions of the graph edges (from the vertex positions), so the
  turn before a leg is the angle between the edge the robot came along and the edge it
  leaves on, and a leg depends only on (previous vertex, route): :meth:`KinematicModel.leg`
  memoises it.
* **Passes vs goals.** A goal far away is one ``move_base`` goal: ``DTAGreedy_Agent::
  compute_next_vertex`` sends the best vertex of the whole graph, and the global planner
  drives there in one go; the robot does not stop at the graph vertices it passes (and the
  monitor counts no visit there: only ``TARGET_REACHED_MSG_TYPE`` goals are counted). So a
  leg through intermediate vertices is *one* trapezoid over the whole path length. Two
  exceptions, both modelling choices: with ``stop_at_passes=True`` every vertex is a stop
  (an upper bound), and a corner sharper than ``pass_turn_limit`` (default π/2) is taken
  as stop, turn in place, go on — a diff-drive robot cannot swing round a sharp
  corner: at ``max_vel_x`` 1 m/s and ``max_rot_vel`` 1 rad/s the tightest arc has radius
  v/ω = 1 m, which takes a right-angle corner of a 2 m corridor at full speed, but not a
  hairpin. Corners up to the limit cost nothing extra.
* **Changed goal at a pass.** A strategy may change its goal as it passes a vertex; the new
  leg starts from the current speed (:meth:`KinematicModel.plan` with ``v0``), as
  ``move_base`` follows a new goal without stopping.
* **Interruptions.** An interference (``PatrolAgent::do_interference_behavior``) cancels the
  goal: the robot stops (modelled as instantaneous: ``move_base`` then commands zero
  velocity and the Stage robots of ``maps/crobot.inc`` set no acceleration bound), waits,
  and the re-sent goal starts a new trapezoid from rest along the rest of the path
  (:meth:`LegPlan.interrupted`).
* **Not modelled.** ``min_vel_x`` 0.1 and ``min_in_place_rotational_vel`` 0.1 (the planner's
  speed floors change the profile ends by a few milliseconds), the DWA's sampling
  (``vx_samples``, ``vtheta_samples``, ``sim_time``), costmap inflation (``inflation_radius``
  0.33 in ``costmap_common_params.yaml``, which bends paths around corners), AMCL error.
  ``controller_frequency`` (5 Hz) is kept as :attr:`KinematicParams.control_period`: it is
  the rate of ``move_base`` feedback, at which ``PatrolAgent::goalFeedbackCallback`` checks
  for interference.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mrpatrol.errors import ConfigError

__all__ = [
    "KinematicModel", "KinematicParams", "LegPlan", "Profile", "heading", "leg_time",
    "position_at", "straight_time", "turn_angle", "turn_time",
]

_EPS = 1e-12

#: (point, model length of the segment ending here, index into the route or None,
#:  heading of the graph edge that segment follows or None for the first point)
_Waypoint = tuple[tuple[float, float], float, "int | None", "float | None"]


class KinematicParams(BaseModel):
    """patrolling_sim's navigation settings, one field each (defaults = the source's values).

    Source: ``params/move_base/base_local_planner_params.yaml`` in jward0/patrolling_sim.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    max_vel_x: float = Field(1.0, gt=0, description="m/s; TrajectoryPlannerROS/max_vel_x")
    acc_lim_x: float = Field(0.5, gt=0, description="m/s²; TrajectoryPlannerROS/acc_lim_x")
    max_rot_vel: float = Field(1.0, gt=0, description="rad/s; TrajectoryPlannerROS/max_rot_vel")
    acc_lim_th: float = Field(0.75, gt=0, description="rad/s²; TrajectoryPlannerROS/acc_lim_th")
    xy_goal_tolerance: float = Field(0.4, ge=0, description="m; TrajectoryPlannerROS/xy_goal_tolerance")
    yaw_goal_tolerance: float = Field(
        6.28, ge=0, description="rad; TrajectoryPlannerROS/yaw_goal_tolerance (≥ π: any heading)")
    controller_frequency: float = Field(5.0, gt=0, description="Hz; controller_frequency (top level)")
    stop_at_passes: bool = Field(False, description="modelling choice: stop and turn at every vertex")
    pass_turn_limit: float = Field(
        math.pi / 2, ge=0, le=math.pi, description="rad; sharper corners at a pass are a stop + turn")

    @property
    def control_period(self) -> float:
        """Seconds between ``move_base`` control cycles (and feedback messages)."""
        return 1.0 / self.controller_frequency

    @classmethod
    def parse(cls, values: dict | None) -> KinematicParams:
        """Validate user values; a bad key or value raises :class:`ConfigError` in one line."""
        try:
            return cls(**(values or {}))
        except ValidationError as exc:
            err = exc.errors()[0]
            loc = ".".join(str(x) for x in err["loc"]) or "kinematic"
            raise ConfigError(f"kinematic parameter {loc}: {err['msg']} "
                              f"(fields: {', '.join(cls.model_fields)})") from None


# --------------------------------------------------------------------------- 1-D profile
@dataclass(frozen=True)
class Profile:
    """Motion from speed ``v0`` to rest over ``distance`` with speed and acceleration limits.

    Phases: accelerate at ``accel`` to ``v_peak`` (``t_acc``), cruise (``t_cruise``), brake at
    ``decel`` to rest (``t_dec``). Without room to brake from ``v0`` at the limit, the robot
    brakes harder (``decel`` = v0²/2D), the only case where a limit is exceeded.
    """

    distance: float
    v0: float
    v_peak: float
    accel: float
    decel: float
    t_acc: float
    t_cruise: float
    t_dec: float
    duration: float = field(init=False)  # t_acc + t_cruise + t_dec, computed once

    def __post_init__(self) -> None:
        object.__setattr__(self, "duration", self.t_acc + self.t_cruise + self.t_dec)

    @classmethod
    def plan(cls, distance: float, v_max: float, a_max: float, v0: float = 0.0) -> Profile:
        """The time-optimal profile (analytic) for ``distance`` ≥ 0 from speed ``v0`` ≥ 0."""
        if not (math.isfinite(distance) and distance >= 0):
            raise ConfigError(f"distance must be finite and >= 0, got {distance}")
        if not (v_max > 0 and a_max > 0):
            raise ConfigError(f"speed and acceleration limits must be > 0, got {v_max}, {a_max}")
        v0 = min(max(float(v0), 0.0), v_max)
        d = float(distance)
        if d <= _EPS:
            return cls(0.0, 0.0, 0.0, a_max, a_max, 0.0, 0.0, 0.0)
        if v0 > 0 and v0 * v0 / (2 * a_max) >= d:  # cannot brake in time at the limit
            dec = v0 * v0 / (2 * d)
            return cls(d, v0, v0, a_max, dec, 0.0, 0.0, v0 / dec)
        vp = math.sqrt((2 * a_max * d + v0 * v0) / 2)  # triangle peak
        if vp <= v_max:
            return cls(d, v0, vp, a_max, a_max, (vp - v0) / a_max, 0.0, vp / a_max)
        s_ramps = (v_max * v_max - v0 * v0) / (2 * a_max) + v_max * v_max / (2 * a_max)
        return cls(d, v0, v_max, a_max, a_max, (v_max - v0) / a_max, (d - s_ramps) / v_max, v_max / a_max)

    @property
    def _s_acc(self) -> float:
        return self.v0 * self.t_acc + 0.5 * self.accel * self.t_acc * self.t_acc

    def distance_at(self, tau: float) -> float:
        """Distance covered ``tau`` seconds after the start (clamped to [0, distance])."""
        if tau <= 0:
            return 0.0
        if tau >= self.duration:
            return self.distance
        if tau < self.t_acc:
            return self.v0 * tau + 0.5 * self.accel * tau * tau
        s_acc = self._s_acc
        if tau < self.t_acc + self.t_cruise:
            return s_acc + self.v_peak * (tau - self.t_acc)
        left = self.duration - tau  # time to rest
        return max(0.0, self.distance - 0.5 * self.decel * left * left)

    def speed_at(self, tau: float) -> float:
        if tau <= 0:
            return self.v0
        if tau >= self.duration:
            return 0.0
        if tau < self.t_acc:
            return self.v0 + self.accel * tau
        if tau < self.t_acc + self.t_cruise:
            return self.v_peak
        return self.decel * (self.duration - tau)

    def time_at(self, s: float) -> float:
        """Seconds after the start at which distance ``s`` is reached (inverse of distance_at)."""
        if s <= 0:
            return 0.0
        if s >= self.distance:
            return self.duration
        s_acc = self._s_acc
        if s <= s_acc and self.t_acc > 0:
            return (-self.v0 + math.sqrt(self.v0 * self.v0 + 2 * self.accel * s)) / self.accel
        s_cruise = self.v_peak * self.t_cruise
        if s <= s_acc + s_cruise:
            return self.t_acc + (s - s_acc) / self.v_peak
        rest = self.distance - s
        return self.duration - math.sqrt(2 * rest / self.decel)


def straight_time(distance: float, v_max: float, a_max: float) -> float:
    """Seconds to drive ``distance`` from rest to rest: trapezoid, or triangle if short.

    Trapezoid when ``distance ≥ v_max²/a_max``: ``distance/v_max + v_max/a_max``;
    triangle otherwise: ``2·sqrt(distance/a_max)``.
    """
    return Profile.plan(distance, v_max, a_max).duration


def turn_time(angle: float, w_max: float, alpha_max: float) -> float:
    """Seconds to turn in place by ``|angle|`` rad from rest to rest (same profile in angle)."""
    return Profile.plan(abs(float(angle)), w_max, alpha_max).duration


def heading(p: Sequence[float], q: Sequence[float]) -> float:
    """Direction (rad, counter-clockwise from +x) from point ``p`` to point ``q``."""
    return math.atan2(q[1] - p[1], q[0] - p[0])


def turn_angle(h_from: float, h_to: float) -> float:
    """The smaller rotation (rad, in [0, π]) taking heading ``h_from`` to ``h_to``."""
    d = (h_to - h_from) % (2 * math.pi)
    return min(d, 2 * math.pi - d)


def leg_time(distance: float, angle: float, params: KinematicParams | None = None) -> float:
    """Turn in place by ``angle``, then drive ``distance`` less the goal tolerance, rest to rest.

    This is one goal leg along a straight edge: the analytic time the engine would give a
    robot starting at rest, heading ``angle`` rad away from the edge.
    """
    p = params or KinematicParams()
    d = max(0.0, distance - p.xy_goal_tolerance)
    turn = turn_time(angle, p.max_rot_vel, p.acc_lim_th) if d > 0 else 0.0
    return turn + straight_time(d, p.max_vel_x, p.acc_lim_x)


def position_at(tau: float, start: Sequence[float], end: Sequence[float],
                profile: Profile) -> tuple[float, float]:
    """Position ``tau`` seconds into a straight run from ``start`` to ``end`` along ``profile``."""
    f = profile.distance_at(tau) / profile.distance if profile.distance > 0 else 1.0
    return (start[0] + f * (end[0] - start[0]), start[1] + f * (end[1] - start[1]))


# --------------------------------------------------------------------------- plans
@dataclass(frozen=True)
class _Run:
    """One stop-to-stop movement: turn in place, then one profile along a polyline."""

    t_start: float
    turn: float
    profile: Profile
    points: tuple[tuple[float, float], ...]  # polyline, points[0] = where the run starts
    cum: tuple[float, ...]  # model distance from the start at each point
    dirs: tuple[float | None, ...]  # heading of the graph edge ending at each point (None: first)
    heading_out: float
    t_move: float = field(init=False)  # turning done, moving off
    t_end: float = field(init=False)  # at rest at the end of the run

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_move", self.t_start + self.turn)
        object.__setattr__(self, "t_end", self.t_move + self.profile.duration)

    def time_at_point(self, j: int) -> float:
        return self.t_move + self.profile.time_at(self.cum[j])

    def locate(self, t: float) -> tuple[tuple[float, float], int, float]:
        """(position, segment index, fraction along it) at time ``t``."""
        s = self.profile.distance_at(t - self.t_move)
        k = min(max(bisect_right(self.cum, s) - 1, 0), len(self.points) - 2)
        if k < 0:
            return self.points[0], 0, 0.0
        seg = self.cum[k + 1] - self.cum[k]
        f = 1.0 if seg <= 0 else min(1.0, (s - self.cum[k]) / seg)
        (x0, y0), (x1, y1) = self.points[k], self.points[k + 1]
        return (x0 + f * (x1 - x0), y0 + f * (y1 - y0)), k, f


@dataclass(frozen=True)
class LegPlan:
    """The timed motion of one robot from rest (or from a pass) to rest at its goal.

    ``route`` are the graph vertices (``route[0]`` where the leg starts); ``hop_times[i]`` is
    when the robot reaches ``route[i + 1]`` — passes at the vertex, the goal at its stop point
    on the tolerance circle. ``end_xy``/``end_heading`` start the next leg.
    """

    route: tuple[int, ...]
    hop_times: tuple[float, ...]
    runs: tuple[_Run, ...]
    #: per polyline point of every run: index into ``route`` (None for a stop/start point)
    point_vertex: tuple[tuple[int | None, ...], ...]
    end_xy: tuple[float, float]
    end_heading: float | None
    final_turn: float = 0.0

    @property
    def start_time(self) -> float:
        return self.runs[0].t_start

    @property
    def end_time(self) -> float:
        return self.hop_times[-1] if self.hop_times else self.runs[-1].t_end

    def _run_at(self, t: float) -> _Run:
        for r in self.runs:
            if t < r.t_end:
                return r
        return self.runs[-1]

    def position_at(self, t: float) -> tuple[float, float]:
        """Exact position at time ``t`` (at the start before, at the stop point after)."""
        runs = self.runs
        if t <= runs[0].t_move:
            return runs[0].points[0]
        if t >= runs[-1].t_end:
            return self.end_xy
        return (runs[0] if len(runs) == 1 else self._run_at(t)).locate(t)[0]

    def state_at(self, t: float) -> tuple[float, float, float]:
        """``(x, y, speed)`` at time ``t``: :meth:`position_at` and :meth:`speed_at` in one
        inlined pass (the engine calls it for every robot at every interference tick)."""
        runs = self.runs
        r = runs[0]
        if len(runs) > 1:
            r = self._run_at(t)
        elif t >= r.t_end:
            x, y = self.end_xy
            return x, y, 0.0
        u = t - r.t_move
        if u <= 0.0:
            x, y = r.points[0]
            return x, y, 0.0
        pr = r.profile
        if u >= pr.duration:
            x, y = self.end_xy if r is runs[-1] else r.points[-1]
            return x, y, 0.0
        if u < pr.t_acc:
            s = pr.v0 * u + 0.5 * pr.accel * u * u
            v = pr.v0 + pr.accel * u
        elif u < pr.t_acc + pr.t_cruise:
            s = pr.v0 * pr.t_acc + 0.5 * pr.accel * pr.t_acc * pr.t_acc + pr.v_peak * (u - pr.t_acc)
            v = pr.v_peak
        else:
            left = pr.duration - u
            s = pr.distance - 0.5 * pr.decel * left * left
            v = pr.decel * left
        pts, cum = r.points, r.cum
        k = 0
        if len(pts) > 2:
            k = min(max(bisect_right(cum, s) - 1, 0), len(pts) - 2)
        seg = cum[k + 1] - cum[k]
        f = 1.0 if seg <= 0 else min(1.0, max(0.0, (s - cum[k]) / seg))
        (x0, y0), (x1, y1) = pts[k], pts[k + 1]
        return x0 + f * (x1 - x0), y0 + f * (y1 - y0), v

    def speed_at(self, t: float) -> float:
        r = self._run_at(t)
        return r.profile.speed_at(t - r.t_move) if t >= r.t_move else 0.0

    def heading_at(self, t: float) -> float | None:
        """Heading at time ``t`` (direction of the current segment); None before the first move."""
        ri = next((i for i, r in enumerate(self.runs) if t < r.t_end), len(self.runs) - 1)
        r = self.runs[ri]
        if t < r.t_move or len(r.points) < 2:
            return self.runs[ri - 1].heading_out if ri else None
        if t >= r.t_end:
            return self.end_heading
        _, k, _ = r.locate(t)
        return r.dirs[k + 1]

    def interrupted(self, model: KinematicModel, t_stop: float, pause: float) -> LegPlan:
        """This leg stopped dead at ``t_stop``, resting ``pause`` s, then resumed from rest.

        The re-sent goal is the same, so the rest of the path is driven as a new trapezoid
        from the stop position (``PatrolAgent::do_interference_behavior``: cancel, sleep 0.5 s,
        re-send). Stopped during the initial turn, the robot starts that turn over.
        """
        if t_stop >= self.runs[-1].t_end:
            return self
        ri = next(i for i, r in enumerate(self.runs) if t_stop < r.t_end)
        run = self.runs[ri]
        if t_stop < run.t_move:  # still turning: redo this run from its start point
            wps: list[_Waypoint] = [(run.points[0], 0.0, None, None)]
            k = 0
            head = self.heading_at(run.t_start) if ri else None
            start_turn = run.turn
        else:
            pos, k, f = run.locate(t_stop)
            seg = run.cum[k + 1] - run.cum[k]
            wps = [(pos, 0.0, None, None),
                   (run.points[k + 1], (1.0 - f) * seg, self.point_vertex[ri][k + 1], run.dirs[k + 1])]
            k += 1
            head = run.dirs[k]
            start_turn = 0.0
        for j in range(k + 1, len(run.points)):
            wps.append((run.points[j], run.cum[j] - run.cum[j - 1], self.point_vertex[ri][j], run.dirs[j]))
        for rj in range(ri + 1, len(self.runs)):
            nxt = self.runs[rj]
            for j in range(1, len(nxt.points)):
                wps.append((nxt.points[j], nxt.cum[j] - nxt.cum[j - 1], self.point_vertex[rj][j],
                            nxt.dirs[j]))
        t0 = t_stop + pause
        new = model._build(t0, self.route, wps, head, 0.0, forced_first_turn=start_turn or None)
        # keep the hop times already passed
        passed = [ht for ht in self.hop_times if ht <= t_stop]
        return LegPlan(self.route, tuple(passed) + new.hop_times[len(passed):], new.runs,
                       new.point_vertex, new.end_xy, new.end_heading, new.final_turn)


class KinematicModel:
    """Plans legs on a graph's vertex positions with :class:`KinematicParams`.

    Parameters
    ----------
    positions : (n, 2) array of vertex positions in metres.
    params : the navigation settings (defaults: patrolling_sim's).
    """

    def __init__(self, positions: np.ndarray, params: KinematicParams | None = None,
                 cache_size: int = 65536) -> None:
        self.xy = [(float(x), float(y)) for x, y in np.asarray(positions, dtype=float)]
        self.params = params or KinematicParams()
        self._legs: dict[tuple, LegPlan] = {}
        self._cache_size = int(cache_size)

    def leg(self, route: tuple[int, ...], lengths: tuple[float, ...],
            start_xy: tuple[float, float] | None = None, heading_in: float | None = None,
            v0: float = 0.0) -> LegPlan:
        """:meth:`plan` at ``t0 = 0``, memoised on its (hashable) arguments.

        The engine adds the departure time itself (``t0 + plan.hop_times[i]``,
        ``plan.position_at(t − t0)``). A robot's stop point and heading are a deterministic
        function of the vertex it came from, so on a graph only a few (previous vertex,
        route) combinations occur and nearly every call is a dictionary hit.
        """
        key = (route, lengths, start_xy, heading_in, v0)
        hit = self._legs.get(key)
        if hit is None:
            hit = self.plan(0.0, route, lengths, start_xy, heading_in, v0)
            if len(self._legs) >= self._cache_size:
                self._legs.clear()
            self._legs[key] = hit
        return hit

    def plan(self, t0: float, route: Sequence[int], lengths: Sequence[float],
             start_xy: Sequence[float] | None = None, heading_in: float | None = None,
             v0: float = 0.0) -> LegPlan:
        """Plan a leg along ``route`` (vertex ids, ``route[0]`` the current vertex).

        Parameters
        ----------
        t0 : when the goal is sent.
        route : the vertices to drive through, the last one the goal.
        lengths : travel length of each edge of ``route`` (the graph's edge lengths).
        start_xy : where the robot stands (its previous stop point); default the vertex.
        heading_in : its heading; None = unknown (no initial turn, e.g. at t = 0).
        v0 : its speed (> 0 when a goal changes as it passes a vertex: no stop, no turn).
        """
        route = tuple(int(v) for v in route)
        if len(lengths) != len(route) - 1:
            raise ConfigError(f"route of {len(route)} vertices needs {len(route) - 1} edge lengths, "
                              f"got {len(lengths)}")
        xy = self.xy
        start = xy[route[0]] if start_xy is None else (float(start_xy[0]), float(start_xy[1]))
        wps: list[_Waypoint] = [(start, 0.0, 0, None)]
        for i in range(1, len(route)):
            a, b = xy[route[i - 1]], xy[route[i]]
            length = float(lengths[i - 1])
            ang = heading(a, b) if a != b else (wps[-1][3] if wps[-1][3] is not None else 0.0)
            if i == 1 and start != a:  # from the stop point: |L·u − o|
                vx = length * math.cos(ang) - (start[0] - a[0])
                vy = length * math.sin(ang) - (start[1] - a[1])
                length = math.hypot(vx, vy)
            wps.append((b, length, i, ang))
        if len(route) > 1:  # brake to rest on the xy_goal_tolerance circle, on the last edge
            (pa, _, _, _), (pb, lb, ib, ang) = wps[-2], wps[-1]
            tol = self.params.xy_goal_tolerance
            keep = max(0.0, lb - tol)
            end = pa if keep <= 0 else (pb[0] - tol * math.cos(ang), pb[1] - tol * math.sin(ang))
            wps[-1] = (end, keep, ib, ang)
        return self._build(float(t0), route, wps, heading_in, float(v0))

    def _build(self, t0: float, route: tuple[int, ...], wps: list[_Waypoint],
               head: float | None, v0: float, forced_first_turn: float | None = None) -> LegPlan:
        p = self.params
        # split into runs at stops: every vertex with stop_at_passes, else sharp corners
        groups: list[list[int]] = [[0]]
        for j in range(1, len(wps)):
            groups[-1].append(j)
            if 0 < j < len(wps) - 1:
                h1, h2 = wps[j][3], wps[j + 1][3]
                if p.stop_at_passes or turn_angle(h1, h2) > p.pass_turn_limit + 1e-9:
                    groups.append([j])
        runs: list[_Run] = []
        pv: list[tuple[int | None, ...]] = []
        hop_times: dict[int, float] = {}
        t = t0
        cur_head, speed = head, v0
        for gi, idx in enumerate(groups):
            pts = tuple(wps[j][0] for j in idx)
            cum = [0.0]
            for j in idx[1:]:
                cum.append(cum[-1] + wps[j][1])
            moving = cum[-1] > _EPS
            dirs = (None, *(wps[j][3] for j in idx[1:]))
            h_first = dirs[1] if len(dirs) > 1 else cur_head
            if gi == 0 and forced_first_turn is not None:
                turn = forced_first_turn
            elif gi == 0 and speed > 0 and cur_head is not None and h_first is not None \
                    and turn_angle(cur_head, h_first) > p.pass_turn_limit + 1e-9:
                speed = 0.0  # a sharp corner right at a goal change: stop dead, then turn
                turn = turn_time(turn_angle(cur_head, h_first), p.max_rot_vel, p.acc_lim_th)
            elif speed > 0 or cur_head is None or h_first is None or not moving:
                turn = 0.0
            else:
                turn = turn_time(turn_angle(cur_head, h_first), p.max_rot_vel, p.acc_lim_th)
            prof = Profile.plan(cum[-1], p.max_vel_x, p.acc_lim_x, speed)
            h_last = dirs[-1] if len(dirs) > 1 else h_first
            run = _Run(t, turn, prof, pts, tuple(cum), dirs, h_last if h_last is not None else 0.0)
            runs.append(run)
            pv.append(tuple(wps[j][2] for j in idx))
            for k, j in enumerate(idx):
                ri = wps[j][2]
                if ri is not None and ri > 0 and ri not in hop_times:
                    hop_times[ri] = run.time_at_point(k)
            t = run.t_end
            cur_head, speed = h_last, 0.0
        final_turn = 0.0
        end_head = cur_head
        if p.yaw_goal_tolerance < math.pi and cur_head is not None and len(route) > 1:
            miss = turn_angle(cur_head, 0.0) - p.yaw_goal_tolerance  # goal yaw 0 (PatrolAgent::sendGoal)
            if miss > 0:
                final_turn = turn_time(miss, p.max_rot_vel, p.acc_lim_th)
                d = (0.0 - cur_head + math.pi) % (2 * math.pi) - math.pi
                end_head = cur_head + math.copysign(miss, d)
        times = [hop_times.get(i, t) for i in range(1, len(route))]
        if times:
            times[-1] = runs[-1].t_end + final_turn
        return LegPlan(route, tuple(times), tuple(runs), tuple(pv), runs[-1].points[-1], end_head, final_turn)
