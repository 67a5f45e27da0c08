"""Open-world events for the compiled kernel: robots that fail (with or without a sign-off)
and robots that join, as :class:`~mrpatrol.sim.open_world.OpenWorld` applies them.

The concrete events (``prepare_events``: attrition expanded, in application order) become
three arrays the kernel reads in order — time, kind (:data:`EV_FAIL`, :data:`EV_FAIL_ANNOUNCE`,
:data:`EV_JOIN`) and argument (the robot that fails, the vertex a robot joins at). The kernel
applies each before every delivery, arrival and timer of its instant (the engine's class
``WORLD``), the t = 0 start included:

* **fail** — ``OpenWorld._fail``: with ``announce`` the robot first broadcasts its
  ``leaving`` message through the comm model (counted, lost, delayed like any other; the
  supported strategies ignore its content, but it fills their inbox: a lone MNS robot that
  hears anything stops going long-range), then its heap entries go (deliveries to it count
  as lost) and its current leg ends where it is.
* **join** — ``OpenWorld._join``: robot ``len(team)`` with the random stream
  ``SeedSequence([seed, JOIN_TAG, id])``, a visit of its vertex, ``on_start`` and its first
  decision, as the t = 0 start does for the initial team.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

#: kinds of the kernel's world events (:data:`EV_MAP`: a map event, :mod:`.mapstates`)
EV_FAIL, EV_FAIL_ANNOUNCE, EV_JOIN, EV_MAP = 0, 1, 2, 3


def world_arrays(events: Sequence[Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[int]]:
    """``(times, kinds, arguments, join vertices)`` of the concrete ``events``: the argument
    is the robot that fails, the vertex a robot joins at, or the map event's rank."""
    times = np.array([float(e.at) for e in events], dtype=np.float64)
    kinds, args = [], []
    n_map = 0
    for e in events:
        if e.kind == "join":
            kinds.append(EV_JOIN)
            args.append(int(e.vertex))
        elif e.kind == "fail":
            kinds.append(EV_FAIL_ANNOUNCE if e.announce else EV_FAIL)
            args.append(int(e.robot))
        else:
            kinds.append(EV_MAP)
            args.append(n_map)
            n_map += 1
    kinds = np.array(kinds, dtype=np.int64)
    args = np.array(args, dtype=np.int64)
    joins = [int(e.vertex) for e in events if e.kind == "join"]
    return times, kinds, args, joins


def join_streams(seed: int, n_agents: int, n_joins: int) -> list[np.random.Generator]:
    """The Generators of the robots that join (``OpenWorld._join``: ids from ``n_agents``)."""
    from mrpatrol.sim.open_world import JOIN_TAG

    return [np.random.default_rng(np.random.SeedSequence([seed, JOIN_TAG, r]))
            for r in range(n_agents, n_agents + n_joins)]


def trace_fields(events: Sequence[Any], n_agents: int, graph_knowledge: str) -> dict[str, Any]:
    """``OpenWorld.trace_fields``: the events, the team's alive intervals, the edge timeline."""
    from mrpatrol.sim.events import EdgeTimeline, TeamTimeline, event_to_dict

    team = TeamTimeline.from_events(tuple(events), n_agents)
    return {"events": [event_to_dict(e) for e in events], "team": team.to_columns(),
            "edge_timeline": EdgeTimeline.from_events(tuple(events)).to_rows(),
            "graph_knowledge": graph_knowledge}
