"""Which scenarios the compiled engine runs, and why not the others (one line each).

Covered: point motion at a constant speed; the built-in MNS, SUNS, CR, SEBS, CBLS, DTAP (its
own loop, :mod:`.kernel_dtap`; maps up to the dense-matrix limit; robot fails without
``announce`` and the ideal radio only), VNS (:mod:`.decide_vns`; maps up to the
dense-matrix limit) and random walk with any of their parameters (except MNS's and SUNS's
long-range step — one robot, or ``long_range="no_intentions"`` — on graphs above the
dense-matrix limit, and ``long_range="never"`` of MNS, SUNS and VNS); loss per recipient
or per message, range and delay; the radio models ``gilbert_elliott``, ``path_loss`` (on
Python 3.11) and ``line_of_sight`` (``sample_cells`` ≤ 250) (``comm=``, with robots joining
too); robots failing (``fail`` and ``attrition`` events, with or without ``announce``) and
joining; map events (close / open / slow) under every ``graph_knowledge`` (``"global"``,
``"local"``, ``"shared"``) for MNS, SUNS, CR, SEBS and the random walk on maps up to 1,024
vertices with the ideal radio (local and shared: at most
:data:`~.mapstates.MAX_LOCAL_STATES` combinations of the changed edges' states;
:func:`_map_reason`). Everything else — a strategy registered by a third party or replaced
under a built-in name, speed noise, map events with CBLS, DTAP or VNS or with a radio
model, any Scenario field this module does not know set away from its default (options
added after it) — runs on the Python engine.
"""

from __future__ import annotations

import importlib.util
import sys
from typing import Any

from mrpatrol.graph.core import PatrolGraph

#: the built-in classes the kernel replays, by registry name
SUPPORTED = {
    "random": "mrpatrol.strategies.random_walk.RandomWalk",
    "cr": "mrpatrol.strategies.cr.ConscientiousReactive",
    "sebs": "mrpatrol.strategies.sebs.SEBS",
    "mns": "mrpatrol.strategies.mns.MNS",
    "suns": "mrpatrol.strategies.suns.SUNS",
    "dtap": "mrpatrol.strategies.dtap.DTAP",
    "cbls": "mrpatrol.strategies.cbls.CBLS",
    "vns": "mrpatrol.strategies.vns.VNS",
}
#: Scenario fields the compiled engine implements (any other must be at its default)
HANDLED_FIELDS = frozenset({
    "map", "strategy", "params", "n_agents", "starts", "poses_file", "loss", "loss_mode",
    "comm_range", "delay", "speed", "duration", "seed", "engine", "graph_knowledge",
    "speed_noise", "events", "comm", "comm_params",
})
#: world events the kernel applies (:mod:`mrpatrol.sim.compiled.world`)
COMPILED_EVENTS = ("fail", "attrition", "join", "close", "open", "slow")
#: strategies that run map events compiled (each map state's tables: :mod:`.mapstates`)
MAP_EVENT_STRATEGIES = ("random", "cr", "sebs", "mns", "suns")
#: radio models the kernel replays (:mod:`mrpatrol.sim.compiled.radio`)
COMPILED_COMM = ("ideal", "gilbert_elliott", "path_loss", "line_of_sight")
#: strategy parameters the kernel implements, per strategy (any other must be at its default:
#: options added after it, e.g. ``share_idleness_log``, run on the Python engine)
COMPILED_PARAMS = {
    "random": frozenset(), "cr": frozenset(),
    "sebs": frozenset({"G1", "G2", "edge_min", "map_table", "gain_units", "resolution", "intent_ttl"}),
    "suns": frozenset({"weights", "distance_norm", "long_range", "intention_penalty", "intent_ttl"}),
    "mns": frozenset({"weights", "distance_norm", "long_range", "intention_penalty", "intent_ttl",
                      "activation"}),
    "dtap": frozenset({"timeout", "theta_idleness", "theta_hop", "hist", "ties", "initial_idleness",
                       "cost_unit", "quantise", "learn_passes", "silence_timeout"}),
    "cbls": frozenset({"lookahead_weight", "h_init", "h_min", "h_max", "averages", "reward", "intent_ttl"}),
    "vns": frozenset({"weights", "distance_norm", "long_range", "intention_penalty", "intent_ttl",
                      "territories"}),
}
#: parameter values the kernel does not implement
UNCOMPILED_VALUES = {("suns", "long_range"): ("never",), ("mns", "long_range"): ("never",),
                     ("vns", "long_range"): ("never",)}
#: agents must fit the heap key (mrpatrol.sim.compiled.heap)
MAX_AGENTS = 1 << 20
#: MNS neurons summed in numpy's order for the long-range step (a plain loop below 8)
MAX_LONG_RANGE_NEURONS = 7


def available() -> bool:
    """Whether numba is installed."""
    return importlib.util.find_spec("numba") is not None


def unsupported_reason(scenario: Any, graph: PatrolGraph, strategy_cls: type) -> str | None:
    """None if the compiled engine runs ``scenario`` exactly, else why not (one line)."""
    if not available():
        return "numba is not installed (pip install numba)"
    name = scenario.strategy
    qual = f"{strategy_cls.__module__}.{strategy_cls.__qualname__}"
    if SUPPORTED.get(name) != qual:
        return (f"strategy {name!r} ({qual}) is not compiled; compiled: "
                f"{', '.join(sorted(SUPPORTED))}")
    if scenario.speed_noise != 0.0:
        return "speed_noise is not compiled"
    if isinstance(scenario.speed, list | tuple):
        return "per-robot speeds are not compiled"
    params = strategy_cls.parse_params(dict(scenario.params))
    why = _params_reason(name, params)
    if why is not None:
        return why
    for i, ev in enumerate(scenario.events):
        if ev.kind not in COMPILED_EVENTS:
            return (f"world event events[{i}] ({ev.kind}) is not compiled (compiled: "
                    f"{', '.join(COMPILED_EVENTS)})")
    why = _comm_reason(scenario) or _map_reason(scenario, graph)
    if why is not None:
        return why
    fields = type(scenario).model_fields
    for f, info in fields.items():
        if f not in HANDLED_FIELDS and getattr(scenario, f) != info.get_default(call_default_factory=True):
            return f"scenario field {f!r} is not compiled"
    if scenario.n_agents + sum(ev.kind == "join" for ev in scenario.events) > MAX_AGENTS:
        return f"more than {MAX_AGENTS} robots"
    if name in ("mns", "suns"):
        return _neural_reason(scenario, graph, params)
    if name == "vns":
        return _vns_reason(graph)
    if name == "dtap":
        return _dtap_reason(scenario, graph)
    return None


def _map_reason(scenario: Any, graph: PatrolGraph) -> str | None:
    from mrpatrol.sim.compiled import mapstates

    if not any(ev.kind in mapstates.MAP_KINDS for ev in scenario.events):
        return None
    what = "map events (close/open/slow)"
    if scenario.strategy not in MAP_EVENT_STRATEGIES:
        return (f"{what} with {scenario.strategy!r} are not compiled "
                f"(compiled: {', '.join(MAP_EVENT_STRATEGIES)})")
    local = scenario.graph_knowledge in ("local", "shared")
    if scenario.comm != "ideal":
        return f"{what} with the comm model {scenario.comm!r} are not compiled"
    n = graph.n_vertices
    if not graph.paths.dense or n > mapstates.MAX_MAP_VERTICES:
        return f"{what} on a map above {mapstates.MAX_MAP_VERTICES} vertices are not compiled"
    from mrpatrol.sim.events import prepare_events

    events = prepare_events(scenario.events, graph, scenario.n_agents, scenario.duration, scenario.seed)
    count = mapstates.local_state_count(events) if local else 1 + len(mapstates.map_events(events))
    if count * n * n > mapstates.MAX_TABLE_ENTRIES or (local and count > mapstates.MAX_LOCAL_STATES):
        return f"{what}: too many map states for the compiled tables"
    solved = mapstates.solve_local(graph, events)[0] if local else mapstates.solve(graph, events)
    if solved.ambiguous >= 0:
        return (f"{what}: a map state's shortest-path ties depend on when the engine solves it "
                "(ShortestPaths.derive), not compiled")
    return None


def _comm_reason(scenario: Any) -> str | None:
    comm = scenario.comm
    if comm not in COMPILED_COMM:
        return f"comm model {comm!r} is not compiled (compiled: {', '.join(COMPILED_COMM)})"
    if comm == "ideal":
        return None if not scenario.comm_params else "comm_params without a comm model is not compiled"
    if comm == "line_of_sight":
        return _los_reason(scenario.comm_params)
    if comm == "path_loss" and sys.version_info[:2] != (3, 11):
        return (f"comm model 'path_loss' on Python {sys.version_info[0]}.{sys.version_info[1]} is not "
                "compiled (its distances replay CPython 3.11's math.hypot)")
    return None


def _los_reason(comm_params: dict | None) -> str | None:
    """``line_of_sight``'s grid travels as int8 clearances capped at ⌈sample_cells/2⌉ + 2."""
    from mrpatrol.errors import ConfigError
    from mrpatrol.sim.channels import LineOfSightParams
    from mrpatrol.sim.compiled.los import MAX_NEED, los_need

    try:
        p = LineOfSightParams(**(comm_params or {}))
    except (ValueError, TypeError, ConfigError):
        return None  # the run reports the bad parameter, as the Python engine would
    if los_need(p.sample_cells) > MAX_NEED:
        return (f"comm model 'line_of_sight' with sample_cells={p.sample_cells} is not compiled "
                f"(at most {2 * (MAX_NEED - 2)})")
    return None


def _params_reason(name: str, p: Any) -> str | None:
    known = COMPILED_PARAMS.get(name, frozenset())
    for f, info in type(p).model_fields.items():
        value = getattr(p, f)
        if f not in known and value != info.get_default(call_default_factory=True):
            return f"strategy parameter {f}={value!r} is not compiled"
        if value in UNCOMPILED_VALUES.get((name, f), ()):
            return f"strategy parameter {f}={value!r} is not compiled"
    return None


def _dtap_reason(scenario: Any, graph: PatrolGraph) -> str | None:
    """DTAP (:mod:`.kernel_dtap`) reads dense cost and hop tables of a connected map; its
    loop knows robot fails without a sign-off and the ideal radio only."""
    from mrpatrol.strategies.open_world import is_cut

    for i, ev in enumerate(scenario.events):
        if ev.kind not in ("fail", "attrition") or getattr(ev, "announce", False):
            what = f"{ev.kind} with announce" if ev.kind in ("fail", "attrition") else ev.kind
            return (f"DTAP with world event events[{i}] ({what}) is not compiled "
                    "(only fails without announce are)")
    if scenario.comm != "ideal":
        return f"DTAP with the comm model {scenario.comm!r} is not compiled"

    if not graph.paths.dense:
        return "DTAP on a graph above the dense-matrix limit is not compiled"
    if is_cut(graph):
        return "DTAP on a disconnected graph is not compiled"
    return None


def _vns_reason(graph: PatrolGraph) -> str | None:
    """VNS (:mod:`.decide_vns`) reads rows of the dense distance and predecessor matrices."""
    if not graph.paths.dense:
        return "VNS on a graph above the dense-matrix limit is not compiled"
    return None


def _neural_reason(scenario: Any, graph: PatrolGraph, p: Any) -> str | None:
    long_range = scenario.n_agents == 1 or p.long_range == "no_intentions"
    dense = graph.paths.dense
    if long_range and not dense:
        name = "SUNS" if scenario.strategy == "suns" else "MNS"
        return f"{name}'s long-range step on a graph above the dense-matrix limit is not compiled"
    if p.distance_norm == "current" and not dense:
        return "distance_norm='current' on a graph above the dense-matrix limit is not compiled"
    if long_range and scenario.strategy == "mns":
        from mrpatrol.strategies.neural import resolve_weights

        w = resolve_weights(p.weights, "mns", "mns")
        if len(w.neurons) > MAX_LONG_RANGE_NEURONS:
            return f"MNS's long-range step with more than {MAX_LONG_RANGE_NEURONS} neurons is not compiled"
    return None
