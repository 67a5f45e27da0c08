"""The Bayesian move rule shared by GBS and SEBS (Portugal & Rocha 2013; baselines.md §8–9).

For a neighbour w of the current vertex c the *gain* is ``I(w) / max(c(c,w), edge_min)``
and the posterior of moving there is

    P(w) = G1 · exp(ln(1/G1) · gain / G2)   if gain < G2,   else 1,

i.e. ``G1^(1 − gain/G2)`` rising from G1 (the paper's L) at gain 0 to 1 at gain G2 (M).
With priorities (docs/priorities.md) the gain's idleness is weighted, ``I(w) · w_w / mean w``.

**Units** (simulator-notes.md §4.11): patrolling_sim divides idleness in seconds by the
edge cost in *pixels* (``gain_units="ps"``, the default; pixel cost = length /
resolution, the resolution being the map file's or ``resolution``), MAGESim by metres
(``gain_units="ms"``). G2 = 100 means very different things under the two: with pixels
the gain rarely reaches it (grid would need 7,600 s of idleness).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from mrpatrol.graph.core import PatrolGraph
from mrpatrol.strategies.costs import arc_costs, resolution_of

#: GBS_Agent.cpp's per-map tuning of G2 (in s/px) by team size, and edge_min (px)
G2_TABLE: dict[str, tuple[dict[int, float], float]] = {
    "grid": ({1: 20.54, 2: 17.70, 4: 11.15, 6: 10.71, 8: 10.29, 12: 9.13}, 1.0),
    "example": ({1: 220.0, 2: 180.5, 4: 159.3, 6: 137.15, 8: 126.1, 12: 126.1}, 20.0),
    "cumberland": ({1: 152.0, 2: 100.4, 4: 80.74, 6: 77.0, 8: 63.5, 12: 63.5}, 50.0),
}
DEFAULT_G2 = 100.0
DEFAULT_EDGE_MIN = 1.0


class BayesParams(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    #: the posterior at zero gain (the paper's L)
    G1: float = Field(0.1, gt=0.0, lt=1.0)
    #: the gain at which the posterior reaches 1 (the paper's M); None = map table or 100
    G2: float | None = Field(None, gt=0.0)
    #: lower bound on the edge cost in the gain's denominator; None = map table or 1
    edge_min: float | None = Field(None, ge=0.0)
    #: use GBS_Agent.cpp's G2/edge_min table on the grid, example and cumberland maps
    map_table: bool = True
    gain_units: Literal["ps", "ms"] = "ps"
    #: m/px for ``gain_units="ps"`` (default: the map file's, else 0.05)
    resolution: float | None = Field(None, gt=0.0)


def table_entry(graph: PatrolGraph, n_agents: int) -> tuple[float | None, float | None]:
    """(G2, edge_min) from the map table, or (None, None) for maps it does not cover.

    patrolling_sim keys the table by the map's file path; a team size missing from the
    table keeps G2 = 100 but still gets the map's edge_min.
    """
    if graph.meta.get("format") != "patrolling_sim" or graph.name not in G2_TABLE:
        return None, None
    g2s, edge_min = G2_TABLE[graph.name]
    return g2s.get(n_agents), edge_min


class BayesRule:
    """The resolved constants of one robot and its per-arc gain denominators."""

    __slots__ = ("G1", "G2", "denominators", "edge_min", "log_scale")

    def __init__(self, params: BayesParams, graph: PatrolGraph, n_agents: int) -> None:
        g2, emin = table_entry(graph, n_agents) if params.map_table else (None, None)
        self.G1 = float(params.G1)
        self.G2 = float(params.G2 if params.G2 is not None else g2 or DEFAULT_G2)
        self.edge_min = float(params.edge_min if params.edge_min is not None
                              else emin if emin is not None else DEFAULT_EDGE_MIN)
        #: the C++ evaluates (ln(1/G1) / G2) · gain; same order here for equal rounding
        self.log_scale = math.log(1.0 / self.G1) / self.G2
        res = resolution_of(graph, params.resolution)
        costs = arc_costs(graph, params.gain_units, res)
        emin_f = self.edge_min
        self.denominators = graph.cache(
            f"bayes_denominators:{params.gain_units}:{res!r}:{emin_f!r}",
            lambda: [tuple(c if c >= emin_f else emin_f for c in row) for row in costs])

    def posteriors(self, last: list[float], nbrs: tuple[int, ...], denominators: tuple[float, ...],
                   t: float, scale: list[float] | None = None) -> list[float]:
        """P(w) for each neighbour, from the last-visit times ``last`` at time ``t``; with
        ``scale`` (priorities, ``w / mean w``) the gain uses the weighted idleness."""
        g1, g2, k, exp = self.G1, self.G2, self.log_scale, math.exp
        out = []
        if scale is not None:
            for w, d in zip(nbrs, denominators, strict=True):
                gain = (t - last[w]) * scale[w] / d
                out.append(g1 * exp(k * gain) if gain < g2 else 1.0)
            return out
        for w, d in zip(nbrs, denominators, strict=True):
            gain = (t - last[w]) / d
            out.append(g1 * exp(k * gain) if gain < g2 else 1.0)
        return out
