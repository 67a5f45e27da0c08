"""Coordination shared by SUNS and MNS (Ward, McConville, Hunt; baselines.md §14–15).

Each robot keeps an idleness belief (own visits + received ``intent`` messages) and the
latest announced goal of every other robot. At a vertex c it

1. builds per-vertex inputs ``[I(v)/max_v I(v), D(c, v)/δ]`` (max idleness taken as 1
   when all are 0; δ = the largest shortest-path distance from the robot's *start*
   vertex, as in the authors' C++ code, or from the current vertex, as in their Julia
   code: ``distance_norm``);
2. with one robot (``long_range="single_agent"``): takes the argmax over the whole graph
   as a long-range target T and steps to the neighbour w minimising D(c,w) + D(w,T);
3. otherwise scores only the neighbours, subtracts ``intention_penalty`` (999) once per
   other robot that announced the neighbour as its goal, and goes to the argmax
   (lowest id on ties) — if every neighbour is announced, the least-announced best one;
4. broadcasts ``intent(reached=c, next=w)``; receivers set their last visit of c to
   the delivery time and record the sender's goal.

Priorities and mixed teams (docs/priorities.md), without retraining: the idleness input is
the weighted ``I(v)·w_v/mean w / max_v I(v)``, and the distance input is in travel time
relative to the team, ``D(c,v)/δ · v_team/v_own`` (exactly the old input in a homogeneous team).
   the delivery time and record the sender's goal. With ``share_idleness_log=True`` it
   also broadcasts its whole log, as MAGESim's SPNS/MNS agent does
   (:mod:`mrpatrol.strategies.idleness_log`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from mrpatrol.errors import ConfigError
from mrpatrol.models.weights import ModelName, load_weights, parse_weights
from mrpatrol.strategies import idleness_log
from mrpatrol.strategies.base import IdlenessBelief, Message, Strategy
from mrpatrol.strategies.intentions import (
    DEFAULT_INTENT_TTL,
    INTENT,
    IntentExpiry,
    apply_intent_messages,
)
from mrpatrol.strategies.local_view import local_views
from mrpatrol.strategies.open_world import finite_eccentricity, is_cut


class NeuralParams(idleness_log.IdlenessLogParams):
    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)
    #: path to a weights JSON file (or an already parsed dict / weights object)
    weights: Any = None
    distance_norm: Literal["start", "current"] = "start"
    #: when to aim at the best vertex of the whole graph: a lone robot (single_agent), also
    #: while no other robot's goal is known (no_intentions: gnn_test's ``make_decisions!``),
    #: or never (dynamic_environment's ``make_decisions_SPNS!`` always scores neighbours)
    long_range: Literal["single_agent", "no_intentions", "never"] = "single_agent"
    intention_penalty: float = 999.0
    #: intentions expire after this many travel times of the announced edge (None: never;
    #: see :mod:`mrpatrol.strategies.intentions`)
    intent_ttl: float | None = Field(DEFAULT_INTENT_TTL, gt=0)


def resolve_weights(value: Any, model: ModelName, strategy: str):
    """Weights from a file path, a dict, a weights object, or the package default."""
    if value is None:
        from mrpatrol.models.defaults import default_weights_path

        path = default_weights_path(model)
        if path is None:
            raise ConfigError(f"strategy {strategy} needs weights: pass weights=FILE "
                              "(CLI: --weights FILE), e.g. the published_weights.json")
        value = path
    if isinstance(value, str | Path):
        return load_weights(value, model)
    return parse_weights(value, model, source=f"{strategy} weights")


class NeuralStrategy(Strategy):
    """Base of SUNS and MNS; subclasses supply the network."""

    Params: ClassVar[type[BaseModel]] = NeuralParams
    uses_messages = True
    lazy_messages = True
    model_name: ClassVar[ModelName | None]

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.belief = IdlenessBelief(self.graph.n_vertices)
        self.intent = [-1] * self.n_agents
        self.n_intent = [0] * self.graph.n_vertices
        self.views = local_views(self.graph)
        self.expiry = IntentExpiry(self.graph, self.params.intent_ttl, self.n_agents)
        #: True once the map view changed (distances may then be infinite)
        self._changed_map = is_cut(self.graph)  # built on a cut view (a joiner)
        self.inv_delta = 1.0
        self._time_factor = 1.0
        self._scale_array: np.ndarray | None = None
        # plain attributes: read at every decision
        self._norm_current = self.params.distance_norm == "current"
        self._penalty = float(self.params.intention_penalty)
        # a lone robot goes long-range and sends nothing, until it hears another robot
        # (open world: a robot joined); a joiner of a one-robot team is never alone
        self._always_long = (self.n_agents == 1 and self.agent_id == 0
                             and self.params.long_range != "never")
        self._long_if_unheard = self.params.long_range == "no_intentions"
        if self.model_name is not None:  # None: decisions come from outside (mrpatrol.learn)
            self.build_network(resolve_weights(self.params.weights, self.model_name, self.name))
        if self.params.share_idleness_log:
            idleness_log.enable(self, (INTENT,))

    # ------------------------------------------------------------ for subclasses
    def build_network(self, weights: Any) -> None:
        raise NotImplementedError

    def neighbour_utilities(self, c: int, t: float, inv_imax: float) -> list[float]:
        """Utilities of ``graph.adjacency[c]`` (same order)."""
        raise NotImplementedError

    def all_utilities(self, x: np.ndarray) -> np.ndarray:
        """Utilities of every vertex from the (N, 2) feature array."""
        raise NotImplementedError

    # ------------------------------------------------------------ callbacks
    def on_start(self, vertex: int, t: float) -> list[Message]:
        self.inv_delta = self._time_factor / self._eccentricity(vertex)
        self.expiry.set_graph(self.graph, self.speed)
        return []

    def bind(self, context: Any) -> None:
        """Priorities and speed (docs/priorities.md): the idleness input becomes
        ``I · w/mean w`` and the distance input is in travel time, ``D/δ · v_team/v_own``."""
        super().bind(context)
        self._time_factor = self.time_factor()
        self._scale_array = None if self.weight_scale is None else np.asarray(self.weight_scale)

    def _eccentricity(self, v: int) -> float:
        if self._changed_map:
            return finite_eccentricity(self.graph, v)
        return self.graph.paths.eccentricity(v)

    def on_graph_change(self, t: float, changed: Sequence[tuple[int, int]]) -> list[Message] | None:
        """The map view changed: new neighbourhood tables and edge features; δ is kept
        (the start vertex's eccentricity), unreachable vertices are never long-range targets."""
        self._changed_map = True
        self.views = local_views(self.graph)
        self.expiry.set_graph(self.graph)
        self.rebuild_network_tables()
        return None

    def rebuild_network_tables(self) -> None:
        """Recompute graph-derived tables of the network (SUNS's edge features)."""

    def read_inbox(self) -> None:
        apply_intent_messages(self.inbox, self.belief, self.intent, self.n_intent,
                              self.agent_id, self.expiry)

    def on_pass(self, vertex: int, t: float) -> None:
        if self.inbox:
            self.read_inbox()
        self.belief.visit(vertex, t)

    def on_arrival(self, vertex: int, t: float) -> tuple[int, list[Message]]:
        if self.inbox:
            self._always_long = False
            self.read_inbox()
        belief = self.belief
        belief.visit(vertex, t)
        if self._norm_current:
            self.inv_delta = self._time_factor / self._eccentricity(vertex)
        expiry = self.expiry
        if t > expiry.next_check:
            expiry.expire(self.intent, self.n_intent, t)
        if self._changed_map and not self.graph.adjacency[vertex]:  # a closed vertex: wait
            return vertex, []
        imax = t - belief.oldest_visit()
        inv_imax = 1.0 / imax if imax > 0 else 1.0
        if self._always_long or (self._long_if_unheard and self._heard_nobody()):
            nxt = self._long_range_step(vertex, t, inv_imax)
            if self._always_long:
                return nxt, []
        else:
            nxt = self._local_step(vertex, t, inv_imax)
        return nxt, [Message(self.agent_id, INTENT, (vertex, nxt))]

    # ------------------------------------------------------------ decisions
    def _heard_nobody(self) -> bool:
        me = self.agent_id
        return all(k < 0 for i, k in enumerate(self.intent) if i != me)

    def _local_step(self, c: int, t: float, inv_imax: float) -> int:
        nbrs = self.graph.adjacency[c]
        util = self.neighbour_utilities(c, t, inv_imax)
        pen, cnt = self._penalty, self.n_intent
        best, best_u = -1, 0.0
        for w, u in zip(nbrs, util, strict=True):
            k = cnt[w]
            if k:
                u -= pen * k
            if best < 0 or u > best_u:
                best, best_u = w, u
        return best

    def features(self, c: int, t: float, inv_imax: float) -> np.ndarray:
        """(N, 2) inputs ``[I/max I, D(c,·)/δ]`` for every vertex."""
        idle = self.belief.as_array(t) * inv_imax
        if self._scale_array is not None:
            idle *= self._scale_array
        dist = self.graph.paths.row(c) * self.inv_delta
        if self._changed_map:
            dist = np.where(np.isfinite(dist), dist, 0.0)
        return np.column_stack([idle, dist])

    def _long_range_step(self, c: int, t: float, inv_imax: float) -> int:
        util = self.all_utilities(self.features(c, t, inv_imax))
        if self._changed_map:  # never aim at a vertex that cannot be reached
            util = np.where(np.isfinite(self.graph.paths.row(c)), util, -np.inf)
        target = int(np.argmax(util))  # first index on ties
        paths = self.graph.paths
        to_target = paths.row(target)
        nbrs = self.graph.adjacency[c]
        cost = [d + float(to_target[w])
                for w, d in zip(nbrs, self.views.neighbour_distances(c), strict=True)]
        return nbrs[int(np.argmin(cost))]
