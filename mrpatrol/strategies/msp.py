"""MSP, Multilevel Subgraph Patrolling: one part of the graph per robot (baselines.md §7).

Portugal & Rocha (2010) partition the graph into k balanced parts and let each robot
cycle its own part; patrolling_sim reads those routes from precomputed files that exist
only for three maps and some team sizes. This port computes them for any graph and k:
a METIS partition balanced by tour length, each part's tour a TSP tour on the metric
closure (:mod:`mrpatrol.strategies.partition`). Every robot computes the same plan from
the graph alone (cached per graph and k); robot i takes part i (parts ordered by their
smallest vertex id; with more robots than vertices, parts are shared round-robin).

Priorities (docs/priorities.md): each part's tour repeats its heavy vertices, evenly
spaced, where that lowers the part's worst weighted gap
(:func:`~mrpatrol.strategies.weighted_tours.best_weighted_tour`). Mixed teams (the initial
team, robot ids 0..k−1): part i is sized for robot i's speed, balancing cycle *time*
(``balanced_tours(..., capacities=speeds)``).

Where patrolling_sim expects a robot to start on its route's first vertex (and sends it
straight to the next one otherwise, §7 quirk), here a robot first walks to the vertex of
its tour nearest to its start (lowest tour position on ties) and cycles from there. No
messages; deterministic.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from mrpatrol.strategies.partition import balanced_tours
from mrpatrol.strategies.tour_patrol import TourPatrol
from mrpatrol.strategies.tours import Tour, reachable_tour


class MSPParams(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    #: refine METIS's partition by moving boundary vertices between tours
    refine: bool = True
    #: upper bound on refinement moves
    max_moves: int = Field(500, ge=0)
    tsp_runs: int = Field(1, ge=1)
    #: heartbeat period, seconds (None: no heartbeats, no messages; open world)
    heartbeat: float | None = Field(None, gt=0)
    #: a teammate not heard for this long is taken as gone (None: 3 heartbeat periods)
    silence_timeout: float | None = Field(None, gt=0)


class MSP(TourPatrol):
    name = "msp"
    Params = MSPParams

    def plan(self, start: int, t: float) -> tuple[Tour, int, float | None]:
        p = self.params
        row = self.graph.paths.row(start)
        if np.isfinite(row).all():
            rank, k = self.team_position()
            team = self.context.team_speeds
            mixed = (bool(team) and len(team) == k and self.roster.team() == list(range(k))
                     and any(s != team[0] for s in team))
            tours = balanced_tours(self.graph, k, tsp_runs=p.tsp_runs, refine=p.refine,
                                   max_moves=p.max_moves, capacities=list(team) if mixed else None)
            tour = tours[rank % len(tours)]
        else:  # a closure cut the map: cycle the whole reachable component
            tour = reachable_tour(self.graph, start, p.tsp_runs)
        tour = self.weighted(tour)
        dists = [float(row[v]) for v in tour.order]
        return tour, dists.index(min(dists)), None

