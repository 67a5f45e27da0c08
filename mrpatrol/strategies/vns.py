"""VNS, the Voronoi-cell network strategy (issue 14: beyond the paper's SUNS/MNS).

MNS (:mod:`mrpatrol.strategies.mns`) lets a robot of a team rank only its neighbours and
skip announced goals; it never knows where its teammates *are*. VNS uses what the team
already broadcasts — SUNS/MNS's ``intent(reached, next)`` messages, nothing new — to give
each robot the teammates' announced goals, and at each vertex c it

1. computes ``G(v)``, the shortest-path distance from every vertex v to the nearest
   teammate's announced goal (rows of the distance table; ``G = ∞`` while no goal is
   known, e.g. a lone robot or every message lost);
2. takes as candidates the robot's own (slack) Voronoi cell: ``D(c,v) ≤ (1 + m)·G(v)``,
   v ≠ c, with the learned margin m;
3. scores each candidate with a small network (:class:`mrpatrol.models.vns_weights.VNSNetwork`):
   ``Σ_k act(a_k·I(v)/I_max + b_k·D(c,v)/δ + g_k·max(1 − G(v)/δ, 0), alpha_k)`` (the
   MNS with a team-proximity input added: 1 at a teammate's goal, 0 from δ away or with
   no teammate known, so a lone robot is an MNS robot with the network's neurons — the
   package MNS's three plus the fourth neuron's idleness and distance terms), aims at the best one
   (lowest id on ties) and steps to the neighbour w minimising ``D(c,w) + D(w,T)``, as
   MNS's long-range step does;
4. falls back to MNS's neighbour rule (network utility of each neighbour minus
   ``intention_penalty`` per announcing robot) if its cell holds no vertex but c, while the
   teammates' positions are stale (a teammate unheard for longer than δ of travel is
   presumed gone and left out), and whenever a robot of a team knows no teammate's goal
   (at its first decision, or when its teammates' intentions expired: without this rule
   every robot's cell would be the whole graph and the team would chase one idlest vertex);
5. under a poor radio (:meth:`VNS.poor_radio`: nobody heard since its start for δ of
   travel, or under a third of the teammates' announcements heard) patrols by territory
   instead (:meth:`VNS._territory_step`): the network over its own part of a split every
   teammate computes alike (:mod:`mrpatrol.strategies.territories`) and over the parts it
   inherits from teammates no longer heard there (``territories=False``: the rules above);
6. broadcasts ``intent(reached=c, next=w)`` as SUNS/MNS do (a lone robot sends nothing).

Everything is decentralised: a robot's decision uses only its own idleness belief and the
messages it received. A decision costs O(N·(k + 1)) numpy work (one distance row per known
teammate goal and one for c), like MNS's own long-range step with one robot.
Inputs follow MNS (``neural.py``): priorities weight the idleness input, mixed-speed teams
scale the distances by ``v_team / v_own``. Idea: a Voronoi partition by the teammates'
current goals, as in the partition-based patrolling literature (e.g. Portugal & Rocha's
survey, "Multi-robot patrolling algorithms: examining performance and scalability",
Advanced Robotics 27(5), 2013), learned weights as in Ward, McConville, Hunt,
arXiv:2412.11916.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel

from mrpatrol.models.vns_weights import VNSNetwork, resolve_vns_weights
from mrpatrol.strategies.base import Message
from mrpatrol.strategies.intentions import INTENT
from mrpatrol.strategies.neural import NeuralParams, NeuralStrategy
from mrpatrol.strategies.territories import territories, territory_gaps

#: a robot that hears fewer than this share of its teammates' announcements (heard and
#: inferred lost) patrols its territory (:meth:`VNS.poor_radio`)
POOR_DELIVERY = 1.0 / 3.0
#: ... once it has counted at least this many
POOR_MIN_ANNOUNCEMENTS = 50
#: under a poor radio, a teammate unheard for this many mean intervals between its heard
#: messages is presumed gone and its territory inherited (:meth:`VNS._territory_step`)
SILENT_INTERVALS = 6.0


class VNSParams(NeuralParams):
    """MNS's parameters; ``weights`` is a VNS weights file (default: the packaged one);
    ``territories``: patrol by territory under a poor radio (False: the neighbour rule
    there, as VNS did before; a team that cannot hear at all then still covers the map
    if robots fail, at the cost of far higher idleness)."""

    territories: bool = True


class VNS(NeuralStrategy):
    name = "vns"
    model_name = None  # VNS loads its own weights format (mrpatrol.models.vns_weights)
    Params: ClassVar[type[BaseModel]] = VNSParams

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.net = VNSNetwork(resolve_vns_weights(self.params.weights))
        self._slack = 1.0 + self.net.margin
        self._territories = bool(self.params.territories)
        #: per teammate, its last heard intention (reached, next, delivery time)
        self._last_heard: dict[int, tuple[int, int, float]] = {}
        self._t_start = 0.0
        #: teammates' announcements heard, and those inferred lost (the gaps' edges)
        self.n_heard, self.n_missed = 0, 0

    def on_start(self, vertex: int, t: float) -> list[Message]:
        self._t_start = t
        return super().on_start(vertex, t)

    # ------------------------------------------------------------ messages
    def read_inbox(self) -> None:
        """Apply the intentions as MNS does, after filling the gaps left by lost messages.

        A teammate announces every edge it takes (``reached → next``). When its new
        message does not start where its previous one ended, the messages in between were
        lost; it then went from the old ``next`` g0 to the new ``reached`` r1, and the
        robot assumes a shortest path, each vertex visited at the earliest time consistent
        with the old message (its delivery + travel time at the robot's own speed; never
        later than the new delivery). This only moves last-visit times forward for vertices
        the teammate must (on that assumption) have crossed; with ideal communication there
        is never a gap and the belief is MNS's.
        """
        box, prev, me = self.inbox, self._last_heard, self.agent_id
        for msg, t in box:
            if msg.kind != INTENT or msg.sender == me:
                continue
            r1, g1 = msg.data
            old = prev.get(msg.sender)
            prev[msg.sender] = (r1, g1, t)
            self.n_heard += 1
            if old is None:
                continue
            self.n_missed += self._missed(old, t)
            if old[1] != r1:
                self._infer_path(old, r1, t)
        super().read_inbox()

    def _missed(self, old: tuple[int, int, float], t1: float) -> int:
        """Announcements a teammate made between its message ``old`` and one heard at ``t1``:
        the distance it went beyond its announced edge, at this robot's speed, in mean edge
        lengths (rounded; 0 with ideal communication)."""
        r0, g0, t0 = old
        edge = self.graph.adjacency_lengths[r0].get(g0, 0.0)
        walked = self.speed * (t1 - t0) - edge
        return int(walked / self.graph.mean_edge_length + 0.5) if walked > 0 else 0

    def _infer_path(self, old: tuple[int, int, float], r1: int, t1: float) -> None:
        r0, g0, t0 = old
        g = self.graph
        paths, speed, visit = g.paths, self.speed, self.belief.visit
        if self._changed_map and not np.isfinite(paths.distance(g0, r1)):
            return
        path = paths.path(g0, r1)
        at = t0 + g.adjacency_lengths[r0].get(g0, paths.distance(r0, g0)) / speed
        if not at < t1:
            return
        visit(g0, at)
        u = g0
        for v in path[:-1]:
            at += g.adjacency_lengths[u].get(v, 0.0) / speed
            if not at < t1:
                return
            visit(v, at)
            u = v

    # ------------------------------------------------------------ inputs
    def _team_distance(self, t: float, n: int) -> np.ndarray:
        """G: distance from every vertex to the nearest teammate (∞ while none is known).

        A teammate reaches its announced goal one announced edge after its message, and
        then announces again. An intention older than that (the next message was lost)
        only says that the teammate is somewhere within ``slack = speed · age − edge
        length`` of that goal: its distances grow by the slack, so the robot keeps
        claiming the vertices the teammate may have left (a gap in coverage costs more
        than a double visit), and a slack above one second's travel marks the team's
        positions as stale (:meth:`_cell_step` then uses MNS's neighbour rule). A teammate
        whose slack has reached δ (its team proximity is 0 by then) is presumed gone — a
        failed robot's last intention stays held until it expires, ``intent_ttl`` edges'
        time — and is left out of G and of the staleness test, so the survivors go back
        to their cells within δ of travel instead of ranking neighbours until the expiry;
        if every known teammate is presumed gone the positions count as stale. With ideal
        communication every intention is superseded on arrival: G is the plain distance
        to the goals.
        """
        me = self.agent_id
        held = self.expiry.held if self.expiry.ttl is not None else ()
        lens, speed = self.graph.adjacency_lengths, self.speed
        gone = 1.0 / self.inv_delta  # slack at which the team proximity is 0
        goals, slacks, late, dropped = [], [], 0.0, False
        for s, g in enumerate(self.intent):
            if g < 0 or s == me:
                continue
            item = held[s] if s < len(held) else None
            slack = 0.0
            if item is not None:
                msg, delivered = item
                slack = max(speed * (t - delivered) - lens[msg.data[0]].get(g, 0.0), 0.0)
            if slack >= gone:
                dropped = True
                continue
            goals.append(g)
            slacks.append(slack)
            late = max(late, slack)
        self._stale = late > speed or (dropped and not goals)
        if not goals:
            return np.full(n, np.inf)
        paths = self.graph.paths
        rows = paths.matrix[goals] if paths.dense else np.array([paths.row(g) for g in goals])
        if late > 0:
            rows += np.array(slacks)[:, None]
        return rows.min(axis=0)

    # ------------------------------------------------------------ decisions
    def _cell_step(self, c: int, t: float, inv_imax: float) -> int:
        row = self.graph.paths.row(c)
        team = self._team_distance(t, len(row))
        mine = row <= self._slack * team
        mine[c] = False
        if self._changed_map:
            mine &= np.isfinite(row)
        idle = self._idleness(t)
        k = self.inv_delta
        if self._stale or not mine.any():
            dist = row * k
            if self._changed_map:
                dist = np.where(np.isfinite(dist), dist, 0.0)
            util = self.net.utilities(idle * inv_imax, dist, np.maximum(1.0 - team * k, 0.0))
            return self._neighbour_step(c, util)
        return self._aim(c, row, idle, mine, team)

    def _idleness(self, t: float) -> np.ndarray:
        idle = t - np.asarray(self.belief.last)
        if self._scale_array is not None:
            idle *= self._scale_array
        return idle

    def _aim(self, c: int, row: np.ndarray, idle: np.ndarray, mine: np.ndarray,
             team: np.ndarray) -> int:
        """The network's best candidate (idleness normalised by the candidates' largest;
        lowest id on ties), and the neighbour w of c minimising ``D(c,w) + D(w,T)``."""
        k = self.inv_delta
        cand = np.flatnonzero(mine)  # ascending: argmax's first index is the lowest id
        x = idle[cand]
        top = float(x.max())
        if top > 0:
            x *= 1.0 / top
        util = self.net.utilities(x, row[cand] * k, np.maximum(1.0 - team[cand] * k, 0.0))
        target = int(cand[int(np.argmax(util))])
        to_target = self.graph.paths.row(target)
        nbrs = self.graph.adjacency[c]
        cost = [d + float(to_target[w])
                for w, d in zip(nbrs, self.views.neighbour_distances(c), strict=True)]
        return nbrs[int(np.argmin(cost))]

    def _neighbour_step(self, c: int, util: np.ndarray) -> int:
        pen, cnt = self._penalty, self.n_intent
        best, best_u = -1, 0.0
        for w in self.graph.adjacency[c]:
            u = float(util[w]) - pen * cnt[w]
            if best < 0 or u > best_u:
                best, best_u = w, u
        return best

    def _local_step(self, c: int, t: float, inv_imax: float) -> int:
        if self._territories and self.poor_radio(t):
            return self._territory_step(c, t, inv_imax)
        if self._heard_nobody():  # a team robot that knows no teammate's goal: neighbour rule
            return super()._local_step(c, t, inv_imax)
        return self._cell_step(c, t, inv_imax)

    def poor_radio(self, t: float) -> bool:
        """Whether the team's messages are too few to coordinate by (then the robot patrols
        by territory, :meth:`_territory_step`): it has heard no teammate since its start
        for δ of travel (the presumed-gone threshold), or it has heard fewer than
        :data:`POOR_DELIVERY` of the teammates' announcements (heard + inferred lost, from
        at least :data:`POOR_MIN_ANNOUNCEMENTS`)."""
        if not self._last_heard:
            return self.speed * (t - self._t_start) >= 1.0 / self.inv_delta
        total = self.n_heard + self.n_missed
        return total >= POOR_MIN_ANNOUNCEMENTS and self.n_heard < POOR_DELIVERY * total

    def _territory_step(self, c: int, t: float, inv_imax: float) -> int:
        """Patrol by territory: the robot's part, ``agent_id % parts`` of
        :func:`~mrpatrol.strategies.territories.territories` (the split every teammate
        computes alike from the map and the team size), and the parts it inherits from
        teammates presumed gone, with the network over them (no teammate's goal used: team
        proximity 0); the neighbour rule if they hold nothing but c.

        A robot that has heard teammates counts a teammate as holding its part while its
        last heard message is at most :data:`SILENT_INTERVALS` mean intervals between its
        heard messages old (a mean edge's travel ÷ the share of announcements heard) and
        announced an edge touching that part, or touching a part none of whose robots was
        heard within that time (one it may have inherited; :meth:`_holds`). A part nobody
        holds — its robot failed, or keeps its Voronoi cell elsewhere because its own
        estimate of the radio is better — passes to the part with the nearest centre that
        is held (lowest part on ties): the survivors share out a failed teammate's part
        instead of leaving it unpatrolled, and robots that disagree about the radio do not
        leave a part to each other. A robot that never heard a teammate presumes everyone
        in place (it cannot tell)."""
        owner = territories(self.graph, self.n_agents)
        gaps = territory_gaps(self.graph, self.n_agents)
        parts = len(gaps)
        me = self.agent_id
        mine = owner == me % parts
        if self._last_heard:
            heard = self._last_heard
            total = self.n_heard + self.n_missed
            window = SILENT_INTERVALS * self.graph.mean_edge_length * total / (self.n_heard * self.speed)
            recent = np.zeros(parts, dtype=bool)  # a robot of the part heard within the window
            recent[me % parts] = True
            for s in range(self.n_agents):
                if s in heard and t - heard[s][2] <= window:
                    recent[s % parts] = True
            alive = recent.copy()  # ... and heard where it holds its part
            for p in np.flatnonzero(recent):
                if p != me % parts:
                    alive[p] = any(self._holds(s, p, owner, recent, t, window)
                                   for s in range(p, self.n_agents, parts))
            if not alive.all():
                for p in np.flatnonzero(~alive):
                    d = np.where(alive, gaps[p], np.inf)
                    if int(np.argmin(d)) == me % parts:  # lowest part on ties
                        mine |= owner == p
        row = self.graph.paths.row(c)
        idle = self._idleness(t)
        mine[c] = False
        if self._changed_map:
            mine &= np.isfinite(row)
        if not mine.any():
            return super()._local_step(c, t, inv_imax)
        return self._aim(c, row, idle, mine, np.full(len(row), np.inf))

    def _holds(self, s: int, p: int, owner: np.ndarray, recent: np.ndarray, t: float,
               window: float) -> bool:
        """Teammate ``s`` holds its part ``p``: heard within ``window``, announcing an edge
        that touches ``p`` or a part no robot was heard from within it (an inherited part)."""
        if s == self.agent_id or s not in self._last_heard:
            return False
        reached, nxt, at = self._last_heard[s]
        if t - at > window:
            return False
        q, r = owner[reached], owner[nxt]
        return q == p or r == p or not recent[q] or not recent[r]

    def _long_range_step(self, c: int, t: float, inv_imax: float) -> int:
        return self._cell_step(c, t, inv_imax)

    def neighbour_utilities(self, c: int, t: float, inv_imax: float) -> list[float]:
        """The network's utilities of c's neighbours (MNS's inputs plus the team proximity)."""
        row, k = self.graph.paths.row(c), self.inv_delta
        team = self._team_distance(t, len(row))
        idle = (t - np.asarray(self.belief.last)) * inv_imax
        if self._scale_array is not None:
            idle *= self._scale_array
        nb = list(self.graph.adjacency[c])
        util = self.net.utilities(idle[nb], row[nb] * k, np.maximum(1.0 - team[nb] * k, 0.0))
        return [float(u) for u in util]

    def all_utilities(self, x: np.ndarray) -> np.ndarray:
        """Utilities from an (N, 2) MNS-style feature array, no teammate known (proximity 0)."""
        return self.net.utilities(x[:, 0], x[:, 1], np.zeros(len(x)))
