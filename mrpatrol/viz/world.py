"""What an open-world run's pictures show at any instant: which robots exist or failed,
which edges are closed or slowed, and the labelled change times (docs/open-world.md).

Read from the Trace only (its concrete ``events``, the team's alive intervals and the
edge timeline), and shared by the GIF/MP4 frames, the HTML page and the idleness plots,
so all three show the same state. A run without events is a world where every robot is
alive throughout and no edge ever changes.

* A robot is ``ABSENT`` before it joins (not drawn), ``ALIVE`` on ``[join, fail)`` and
  ``FAILED`` from its fail time on (drawn grey where it stopped).
* An edge is closed on ``[close, open)`` (drawn dashed) and slowed by ``factor`` on a slow
  segment (drawn in :func:`slow_colour`); an edge that never changes is drawn as always.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass
from typing import Any

import numpy as np

from mrpatrol.sim.events import EdgeTimeline, TeamTimeline, parse_events
from mrpatrol.sim.trace import Trace

#: robot states (int8 codes of :meth:`World.robot_states`)
ABSENT, ALIVE, FAILED = 0, 1, 2
ROBOT_STATE_NAMES = ("absent", "alive", "failed")
#: a failed robot's disc, a closed edge's dashes, a faster-than-mapped edge
FAILED_RGB = (140, 140, 140)
CLOSED_RGB = (120, 120, 120)
FASTER_RGB = (22, 163, 74)
#: slowed edges run from SLOW_LOW_RGB (factor just above 1) to SLOW_HIGH_RGB (the run's largest)
SLOW_LOW_RGB = (245, 158, 11)
SLOW_HIGH_RGB = (127, 29, 29)
#: the colour levels a slowed edge can take in a palette frame
N_SLOW_LEVELS = 8


def slow_colour(factor: float, max_factor: float) -> tuple[int, int, int]:
    """RGB of an edge slowed by ``factor``: orange just above 1 to dark red at ``max_factor``
    (on a log scale); green for a factor below 1 (a route that got faster), the plain edge
    colour is not returned here (factor 1 is not a slowed edge)."""
    if factor < 1.0:
        return FASTER_RGB
    u = slow_level(factor, max_factor) / (N_SLOW_LEVELS - 1)
    return tuple(round(a + u * (b - a)) for a, b in zip(SLOW_LOW_RGB, SLOW_HIGH_RGB, strict=True))


def slow_level(factor: float, max_factor: float) -> int:
    """The colour level 0 … N_SLOW_LEVELS − 1 of a factor > 1 (log scale up to ``max_factor``)."""
    top = math.log(max(max_factor, 1.0 + 1e-9))
    u = min(max(math.log(max(factor, 1.0)) / top, 0.0), 1.0) if top > 0 else 1.0
    return round(u * (N_SLOW_LEVELS - 1))


def interfering_robots(trace: Trace, t0: float, t1: float) -> np.ndarray:
    """Which robots gave way to another (an interference stop, docs/realism.md) in the
    interval ``(t0, t1]``: a bool per robot of the trace, all False for runs without
    ``interference``. The replay rings them, since a 0.5 s stop is shorter than a frame.

    Examples
    --------
    >>> import mrpatrol
    >>> tr = mrpatrol.simulate("grid:3x3:5", "cr", n_agents=2, duration=60).trace
    >>> interfering_robots(tr, 0.0, 60.0).tolist()
    [False, False]
    """
    out = np.zeros(trace.n_agents, bool)
    for row in (getattr(trace, "realism", None) or {}).get("interference_log", ()):
        if t0 < float(row[0]) <= t1 and 0 <= int(row[1]) < len(out):
            out[int(row[1])] = True
    return out


def _label(kind: str, ev: dict[str, Any], join_id: int | None) -> str:
    if kind == "fail":
        return f"robot {ev['robot']} fails"
    if kind == "join":
        return f"robot {join_id} joins at {ev['vertex']}"
    u, v = ev["edge"]
    if kind == "slow":
        return f"slow {u}–{v} ×{ev['factor']:g}"
    return f"{kind} {u}–{v}"


@dataclass(frozen=True, eq=False)
class World:
    """The team and map timelines of one Trace, indexed like the trace's robots and edges."""

    team: TeamTimeline
    edges: EdgeTimeline
    #: per graph edge (rows of ``graph.edges``): does it ever close or slow down
    changed: np.ndarray
    #: the concrete events, as the trace stores them
    events: tuple[dict[str, Any], ...]

    @classmethod
    def of(cls, trace: Trace) -> World:
        events = tuple(trace.events)
        edges = EdgeTimeline.from_events(parse_events(events)) if events else EdgeTimeline({}, {})
        keys = {(int(u), int(v)) for u, v in edges.changed_edges}
        ge = trace.graph.edges
        changed = np.array([(min(int(a), int(b)), max(int(a), int(b))) in keys for a, b in ge], bool)
        return cls(trace.team_timeline(), edges, changed.reshape(len(ge)), events)

    @property
    def has_events(self) -> bool:
        return bool(self.events)

    @property
    def max_factor(self) -> float:
        """The largest slow-down factor of the run (1 when nothing is slowed)."""
        return max([f for segs in self.edges.factors.values() for _, _, f in segs] + [1.0])

    # ---------------------------------------------------------------- robots
    def robot_states(self, times: np.ndarray) -> np.ndarray:
        """``(len(times), n_possible)`` int8: :data:`ABSENT`, :data:`ALIVE` or :data:`FAILED`."""
        t = np.asarray(times, dtype=float).reshape(-1, 1)
        out = np.full((t.shape[0], self.team.n_possible), ABSENT, np.int8)
        out[t >= self.team.join_time[None, :]] = ALIVE
        out[t >= self.team.fail_time[None, :]] = FAILED
        return out

    # ---------------------------------------------------------------- edges
    def edge_states(self, graph_edges: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(closed, factor)``, each ``(len(times), E)`` over the rows of ``graph_edges``."""
        ts = np.asarray(times, dtype=float).reshape(-1)
        closed = np.zeros((len(ts), len(graph_edges)), bool)
        factor = np.ones((len(ts), len(graph_edges)))
        for j in np.flatnonzero(self.changed):
            a, b = (int(x) for x in graph_edges[j])
            key = (min(a, b), max(a, b))
            for t0, t1 in self.edges.closed.get(key, ()):
                closed[(ts >= t0) & (ts < t1), j] = True
            for t0, t1, f in self.edges.factors.get(key, ()):
                factor[(ts >= t0) & (ts < t1), j] = f
        return closed, factor

    # ---------------------------------------------------------------- markers
    def markers(self) -> list[tuple[float, str]]:
        """One ``(time, label)`` per change instant, the labels of its events joined by "; "
        (e.g. ``(1800.0, "robot 3 fails; close 4–9")``, ``"slow 4–9 ×3"``,
        ``"robot 4 joins at 5"``), in time order."""
        by_time: dict[float, list[str]] = defaultdict(list)
        next_id = self.team.n_initial
        for ev in self.events:  # the trace lists them in application order
            kind = ev["kind"]
            join_id = None
            if kind == "join":
                join_id, next_id = next_id, next_id + 1
            by_time[float(ev["at"])].append(_label(kind, ev, join_id))
        return [(t, "; ".join(labels)) for t, labels in sorted(by_time.items())]

    def summary_line(self) -> str:
        """``"events: 2 fail, 1 join, 1 close"`` for the scenario lines beside a replay."""
        counts: dict[str, int] = {}
        for ev in self.events:
            counts[ev["kind"]] = counts.get(ev["kind"], 0) + 1
        return "events: " + ", ".join(f"{n} {k}" for k, n in counts.items())
