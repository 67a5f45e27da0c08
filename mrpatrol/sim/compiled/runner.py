"""Scenario → packed arrays → kernel → :class:`~mrpatrol.sim.trace.Trace`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mrpatrol.graph.core import PatrolGraph
from mrpatrol.sim.compiled.kernel import kernel_variant, run
from mrpatrol.sim.compiled.mapstates import map_events, no_states, pack_states, solve, solve_local
from mrpatrol.sim.compiled.pack import pack
from mrpatrol.sim.compiled.radio import radio_arrays, radio_stats
from mrpatrol.sim.compiled.world import trace_fields, world_arrays
from mrpatrol.sim.trace import Trace

#: the largest initial output capacity (rows); the kernel grows its arrays beyond it
MAX_INITIAL_ROWS = 1 << 24


def _capacity(graph: PatrolGraph, n_agents: int, duration: float, speed: float) -> int:
    est = duration * n_agents * speed / graph.mean_edge_length
    return int(min(MAX_INITIAL_ROWS, est * 1.15 + n_agents + 64))


def run_compiled(scenario: Any, graph: PatrolGraph, starts: list[int], strategy_cls: type,
                 events: Sequence[Any] = ()) -> Trace:
    """Run a supported scenario (see :func:`~mrpatrol.sim.compiled.unsupported_reason`)
    and return the Trace the Python engine would have returned. ``events``: the concrete
    events (``prepare_events``): robot fails (with or without a sign-off) and joins."""
    params = strategy_cls.parse_params(dict(scenario.params))
    if scenario.strategy == "dtap":  # its own event loop (timers, auctions): kernel_dtap
        from mrpatrol.sim.compiled.run_dtap import run_dtap

        fail_t = np.array([float(e.at) for e in events], dtype=np.float64)  # fails only (support)
        fail_r = np.array([int(e.robot) for e in events], dtype=np.int64)
        return _trace(scenario, graph, starts, events, run_dtap(
            scenario, graph, list(starts), params, fail_t, fail_r,
            _capacity(graph, scenario.n_agents, scenario.duration, scenario.speed)))
    ev_t, ev_kind, ev_arg, joins = world_arrays(events)
    p = pack(graph, scenario.strategy, params, scenario.n_agents, list(starts),
             duration=float(scenario.duration), seed=int(scenario.seed), speed=float(scenario.speed),
             loss=float(scenario.loss), loss_mode=scenario.loss_mode, comm_range=scenario.comm_range,
             delay=float(scenario.delay), join_vertices=joins)
    radio = radio_arrays(scenario.comm, scenario.comm_params, scenario.n_agents + len(joins),
                         int(scenario.seed), graph)
    g, net = p.graph, p.net
    maps = no_states()
    if "nh" in net:  # VNS's path inference reads the map's next hops (state 0: the map itself),
        # its territories and their centres' distances ride in ms_off and ms_par, which
        # only map events use (VNS has none here)
        maps = (*maps[:2], net["territory"], *maps[3:6], net["nh"], maps[7], net["territory_gaps"],
                *maps[9:])
    has_map = bool(map_events(events))
    if has_map:  # the kernel overwrites these with each map state's: copies
        if scenario.graph_knowledge in ("local", "shared"):
            states, edges = solve_local(graph, events, scenario.graph_knowledge == "shared")
        else:
            states, edges = solve(graph, events), None
        maps = pack_states(states, scenario.strategy, params, scenario.n_agents, float(scenario.speed), edges)
        g = {**g, **{key: g[key].copy() for key in ("indptr", "indices", "lengths", "nbdist", "two_off",
                                                    "two_d", "efeat")}}
        net = {**net, **{key: net[key].copy() for key in ("den", "ecc") if key in net}}
    zeros2 = np.zeros((0, 0))
    out = run(p.code, g["indptr"], g["indices"], g["lengths"], g["positions"], g["nbdist"], g["direct"],
              g["hop_keys"], g["hop_vals"], g["dmat"], g["two_off"], g["two_d"], g["efeat"],
              p.team["starts"], p.team["mt"], p.team["pcg"], p.fpar, p.ipar,
              net.get("neurons", zeros2), net.get("f1", zeros2), net.get("f2", zeros2),
              net.get("ecc", np.zeros(0)), net.get("den", np.zeros(0)), net.get("factors", np.zeros(0)),
              ev_t, ev_arg, ev_kind, *radio, *maps,
              _capacity(graph, scenario.n_agents + len(joins), scenario.duration, scenario.speed),
              variant=kernel_variant(p.code, has_map))
    return _trace(scenario, graph, starts, events, out, joins, radio[4])


def _trace(scenario: Any, graph: PatrolGraph, starts: list[int], events: Sequence[Any],
           out: tuple[np.ndarray, ...], joins: Sequence[int] = (), radio_counts: Any = None) -> Trace:
    """The Trace of a kernel's output arrays (``joins``: the joiners' vertices; ``radio_counts``:
    the radio model's drop counts, for a comm model other than ``ideal``)."""
    vt, va, vv, vg, la, ls, le, lf, lt, sent, delivered, lost = out
    extra: dict[str, Any] = {}
    if events:
        extra.update(trace_fields(events, scenario.n_agents, scenario.graph_knowledge))
    if scenario.comm != "ideal":
        extra["realism"] = {"comm": radio_stats(scenario.comm, radio_counts)}
    return Trace(graph=graph, n_agents=scenario.n_agents + len(joins), duration=float(scenario.duration),
                 starts=np.asarray([*starts, *joins], np.int32), visit_time=vt, visit_agent=va,
                 visit_vertex=vv, visit_goal=vg, leg_agent=la, leg_start=ls, leg_end=le, leg_from=lf,
                 leg_to=lt, messages_sent=sent, messages_delivered=delivered, messages_lost=lost, **extra)
