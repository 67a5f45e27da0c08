"""CGG, cyclic patrol: every robot walks one shared TSP tour of the graph (baselines.md §6).

Chevaleyre (2004) showed that robots equally spaced along one shortest closed walk are
near optimal for worst idleness; patrolling_sim's ``Cyclic_Agent`` builds the walk with
its own Hamiltonian-cycle search and leaves the spacing to wherever the robots start.

This port:

* **Tour**: a TSP tour of the metric closure (LKH-3 via ``elkai``, see
  :mod:`mrpatrol.strategies.tours`) — the substitute the spec's porting advice names.
  It visits every vertex once per lap and walks shortest paths between consecutive tour
  vertices (vertices passed on the way are visits too). Computed once per graph.
* **Spacing** (``spacing="even"``, default): k robots share the tour as k slots that
  move round it at the nominal speed, ``Λ/k`` metres apart (Λ = tour length), slot i
  starting at offset ``i·Λ/k`` from the tour's first vertex at t = 0. No messages are
  needed: robot i goes to the tour vertex where it can meet its slot earliest, waits
  there, then rides with it. After this transient (at most about one lap) every vertex
  is visited every ``Λ/(k·v)`` seconds — on a ring of length L, exactly the lower bound
  ``L/(2kv)`` for the time-average idleness. Robots that arrive early (speed noise) wait
  for their slot; late ones cannot catch up. With one robot there is nothing to space:
  it starts the tour at its start vertex.
* **Priorities** (docs/priorities.md): the tour repeats heavy vertices, evenly spaced
  (:mod:`mrpatrol.strategies.weighted_tours`), so they are visited proportionally more often.
* **Mixed teams**: the slots move at the team's slowest speed, so every robot keeps up and
  the spacing holds; a faster robot waits for its slot at each vertex.
* ``spacing="start"`` is patrolling_sim's behaviour: each robot rotates the tour to its
  own start vertex and walks it at once, so the spacing is wherever the robots started.
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from mrpatrol.strategies.tour_patrol import TourPatrol, slot_position
from mrpatrol.strategies.tours import Tour, reachable_tour


class CGGParams(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    spacing: Literal["even", "start"] = "even"
    #: LKH runs for the tour (more runs: a shorter tour on big graphs, slower start)
    tsp_runs: int = Field(1, ge=1)
    #: heartbeat period, seconds (None: no heartbeats, no messages; open world)
    heartbeat: float | None = Field(None, gt=0)
    #: a teammate not heard for this long is taken as gone (None: 3 heartbeat periods)
    silence_timeout: float | None = Field(None, gt=0)


def join_slot(tour: Tour, slot_offset: float, distances: list[float]) -> tuple[int, float]:
    """Where and when (in metres walked at the common speed) a robot meets its slot.

    The slot is at tour offset ``slot_offset`` at time 0 and moves forward; the robot
    needs ``distances[j]`` metres to reach tour vertex j. Returns the index with the
    earliest meeting (lowest index on ties) and the meeting "time" in metres.
    """
    lap = tour.length
    best_j, best_x = 0, math.inf
    for j, (p, d) in enumerate(zip(tour.offsets, distances, strict=True)):
        x = (p - slot_offset) % lap
        if x < d - 1e-9 * lap:
            x += math.ceil((d - x) / lap - 1e-12) * lap
        if x < best_x:
            best_j, best_x = j, x
    return best_j, best_x


class CyclicTour(TourPatrol):
    name = "cgg"
    Params = CGGParams

    def bind(self, context: Any) -> None:
        """Slots move at the slowest speed of the team (mixed teams): every robot can keep
        up, so the spacing holds; faster robots wait for their slot at vertices."""
        super().bind(context)
        team = context.team_speeds or ()
        self.pace = min((self.speed, *team))

    def plan(self, start: int, t: float) -> tuple[Tour, int, float | None]:
        rank, k = self.team_position()
        shared = 1 if self.params.spacing == "start" else k
        tour = self.weighted(reachable_tour(self.graph, start, self.params.tsp_runs), shared)
        if self.params.spacing == "start" or k == 1 or len(tour) == 1 or tour.length <= 0:
            return tour, tour.index(start), None
        row = self.graph.paths.row(start)
        dists = [float(row[v]) for v in tour.order]
        j, metres = join_slot(tour, slot_position(rank, k, tour.length, self.pace, t), dists)
        return tour, j, t + metres / self.pace
