"""Where each agent is on the graph at every 1 s sample: an edge (u, w) and an arc length.

The adversary's distance and velocity metrics (adversary.md §1.5–1.6) need the
shortest distance *along the graph* from an agent to every vertex. An agent on edge
(u, w) at arc length x from u is ``min(x + dist(u, v), (len_uw − x) + dist(w, v))``
from v; an agent standing on vertex u is the special case u = w, x = len = 0.

Two sources, same answer on mrpatrol traces:

* the Trace's legs (exact: every edge traversal with its start and end time);
* the sampled positions alone, snapped to the nearest edge segment — for traces from
  other simulators (a ROS run, a MAGESim log) that only log positions.

Open-world runs (docs/open-world.md): ``present`` says which robots are part of the patrol
at each sample — joined and not failed (``join ≤ t < fail``, the Trace's team timeline).
A robot before its join or after its fail is no patroller: the features leave it out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrpatrol.graph.core import PatrolGraph
from mrpatrol.sim.trace import Trace

_SNAP = 1e-6  # fraction of an edge within which a point counts as standing on its end


@dataclass(frozen=True)
class AgentLocations:
    """Arrays of shape (T+1, n_agents): edge endpoints, arc length from ``u``, edge length."""

    u: np.ndarray
    w: np.ndarray
    x: np.ndarray
    length: np.ndarray
    #: (T+1, n_agents) bool: the robot has joined and not failed (all True without events)
    present: np.ndarray | None = None

    @property
    def at_vertex(self) -> np.ndarray:
        """True where the agent stands on a vertex (then ``u`` is that vertex)."""
        return self.length == 0


def locate_agents(trace: Trace, source: str = "auto") -> AgentLocations:
    """Locate every agent at t = 0, 1, …, T. ``source``: ``auto`` | ``legs`` | ``positions``."""
    if source == "auto":
        source = "legs" if len(trace.leg_start) else "positions"
    if source == "legs":
        loc = _from_legs(trace)
    elif source == "positions":
        loc = _from_positions(trace.graph, trace.positions)
    else:
        raise ValueError(f"unknown location source {source!r}")
    if not trace.events:
        return loc
    team = trace.team_timeline()
    ts = np.arange(trace.n_samples, dtype=float)[:, None]
    present = (team.join_time[None, :] <= ts) & (ts < team.fail_time[None, :])
    return AgentLocations(loc.u, loc.w, loc.x, loc.length, present)


def _normalise(u: np.ndarray, w: np.ndarray, x: np.ndarray, ln: np.ndarray) -> AgentLocations:
    """Collapse points at an edge's end onto the vertex (u = w, x = len = 0)."""
    at_u = x <= _SNAP * np.maximum(ln, 1.0)
    at_w = ~at_u & (ln - x <= _SNAP * np.maximum(ln, 1.0))
    u = np.where(at_w, w, u)
    w = np.where(at_u | at_w, u, w)
    x = np.where(at_u | at_w, 0.0, x)
    ln = np.where(at_u | at_w, 0.0, ln)
    return AgentLocations(u.astype(np.int64), w.astype(np.int64), x, ln)


def _from_legs(trace: Trace) -> AgentLocations:
    n_t, k = trace.n_samples, trace.n_agents
    ts = np.arange(n_t, dtype=float)
    u = np.empty((n_t, k), np.int64)
    w = np.empty((n_t, k), np.int64)
    x = np.zeros((n_t, k))
    ln = np.zeros((n_t, k))
    csr = trace.graph.csr
    for a in range(k):
        sel = np.flatnonzero(trace.leg_agent == a)
        sel = sel[np.argsort(trace.leg_start[sel], kind="stable")]
        start, end = trace.leg_start[sel], trace.leg_end[sel]
        frm, to = trace.leg_from[sel].astype(np.int64), trace.leg_to[sel].astype(np.int64)
        if len(sel) == 0:
            u[:, a] = w[:, a] = trace.starts[a]
            continue
        i = np.searchsorted(start, ts, side="right") - 1
        before = i < 0
        ic = np.clip(i, 0, len(sel) - 1)
        moving = ~before & (ts < end[ic])
        edge_len = np.asarray(csr[frm, to]).ravel()
        span = np.maximum(end[ic] - start[ic], 1e-12)
        frac = np.clip((ts - start[ic]) / span, 0.0, 1.0)
        u[:, a] = np.where(before, trace.starts[a], np.where(moving, frm[ic], to[ic]))
        w[:, a] = np.where(moving, to[ic], u[:, a])
        ln[:, a] = np.where(moving, edge_len[ic], 0.0)
        x[:, a] = np.where(moving, frac * edge_len[ic], 0.0)
    return _normalise(u, w, x, ln)


def _from_positions(graph: PatrolGraph, positions: np.ndarray,
                    chunk_points: int = 20_000) -> AgentLocations:
    """Snap each sampled position to the nearest edge segment (ties: lowest edge index).

    The arc length is the fraction along the straight segment times the edge's travel
    length, which is how mrpatrol (and linear interpolation in general) places agents.
    """
    n_t, k, _ = positions.shape
    pts = positions.reshape(-1, 2).astype(float)
    e = graph.edges
    lens = graph.edge_lengths
    a = graph.positions[e[:, 0]]
    ab = graph.positions[e[:, 1]] - a
    ab2 = np.maximum((ab * ab).sum(axis=1), 1e-24)
    best = np.empty(len(pts), np.int64)
    frac = np.empty(len(pts))
    for c0 in range(0, len(pts), chunk_points):
        p = pts[c0:c0 + chunk_points, None, :]
        f = np.clip(((p - a) * ab).sum(axis=2) / ab2, 0.0, 1.0)
        d2 = ((a + f[..., None] * ab - p) ** 2).sum(axis=2)
        j = d2.argmin(axis=1)
        best[c0:c0 + chunk_points] = j
        frac[c0:c0 + chunk_points] = f[np.arange(len(j)), j]
    u = e[best, 0].reshape(n_t, k)
    w = e[best, 1].reshape(n_t, k)
    ln = lens[best].reshape(n_t, k)
    return _normalise(u, w, frac.reshape(n_t, k) * ln, ln.copy())
