"""Per-vertex adversary features at 1 s, computed from a Trace only (adversary.md §1).

For every sample t = 0, 1, …, T and vertex v (arrays of shape (T+1, N)):

* ``idleness`` I — :func:`mrpatrol.metrics.idleness_matrix` (the sample at t reads the
  state as second t begins, so a visit at exactly t shows from t + 1 on);
* ``vulnerability`` U — time until the first visit at or after t, from the exact event
  times; +inf when no visit follows in the log (right-censored, see :meth:`labels`);
* ``distance`` DM — ``Σ_a 1 / max(d_a,v, d_min)`` with d the shortest distance along the
  graph (Ward & Hunt's "distance metric", Intelligent-Intruder README);
* ``velocity`` VM — ``Σ_a c_a,v / max(d_a,v, d_min)`` with the closing speed
  ``c = (d(t−1) − d(t)) / 1 s`` (positive when approaching, 0 at t = 0);
* ``nearest`` — ``min_a d_a,v`` in metres (used by the farthest-agent baseline).

The work is O(T·K·N), done in blocks of samples so memory stays bounded.

Open-world runs (docs/open-world.md) — the adversary sees the same features, of the world
as it is at each sample:

* idleness and vulnerability come from the visits, so a robot that failed simply stops
  visiting and a vertex cut off by a closure keeps accumulating idleness;
* DM, VM and ``nearest`` count only the robots present at the sample (joined, not failed:
  :class:`~mrpatrol.adversary.location.AgentLocations`), and measure distances on the map as
  it is then — closed edges removed, slowed edges lengthened by their factor (the
  travel-time metres robots plan by, :class:`~mrpatrol.sim.world.WorldMap`). A vertex no
  present robot can reach gets DM = VM = 0 and ``nearest`` = +inf; a closing speed across a
  map change is the difference of the distances on the two maps (0 where either is
  infinite).
* ``velocity="projection"`` projects on the map's own shortest-path directions (it ignores
  map changes).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from mrpatrol.adversary.location import AgentLocations, locate_agents
from mrpatrol.errors import ConfigError, MrpatrolError
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.metrics import idleness_matrix
from mrpatrol.sim.speeds import nominal_speed
from mrpatrol.sim.trace import Trace

FEATURE_NAMES = ("idleness", "distance", "velocity")


@dataclass(eq=False)
class Features:
    """The four per-vertex series of one run, plus the sample where analysis may start."""

    idleness: np.ndarray
    distance: np.ndarray
    velocity: np.ndarray
    vulnerability: np.ndarray
    nearest: np.ndarray | None
    duration: float
    #: first sample used for training/testing (after the warm-up)
    start: int = 0
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        return int(self.idleness.shape[0])

    @property
    def n_vertices(self) -> int:
        return int(self.idleness.shape[1])

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.n_samples, dtype=float)

    def stacked(self) -> np.ndarray:
        """(T+1, N, 3) float32 array of (I, DM, VM), the learned adversaries' input."""
        return np.stack([self.idleness, self.distance, self.velocity], axis=-1).astype(np.float32)

    def labels(self, duration: float) -> tuple[np.ndarray, np.ndarray]:
        """``(y, known)`` for attack duration D (adversary.md §1.3–1.4).

        ``y[t, v]`` is True when an attack starting at v at t and lasting D is not
        interrupted (``U ≥ D``: a visit at exactly t + D does not interrupt). The label is
        known when a visit follows in the log or when T − t ≥ D (then it is a success);
        otherwise it is right-censored and ``known`` is False (``y`` is then False).
        """
        if not duration > 0:
            raise ConfigError(f"attack duration must be positive, got {duration}")
        u = self.vulnerability
        known = np.isfinite(u) | ((self.duration - self.times) >= duration)[:, None]
        return (u >= duration) & known, known


def vertex_features(
    trace: Trace,
    *,
    d_min: float = 0.5,
    distance_unit: Literal["m", "px"] = "m",
    velocity: Literal["difference", "projection"] = "difference",
    warmup: str | float = "first_cover",
    location: Literal["auto", "legs", "positions"] = "auto",
    block: int = 2048,
) -> Features:
    """Compute I, U, DM, VM (and the nearest-agent distance) for every second of ``trace``.

    ``d_min`` (m) floors agent–vertex distances so an agent on a vertex gives a finite
    metric [PROPOSAL, adversary.md §1.5]. ``distance_unit="px"`` expresses DM per map
    pixel (divides distances by the map's ``resolution``; VM is unit-free). ``velocity``:
    ``difference`` = backward difference of the path distance [PROPOSAL default];
    ``projection`` = the agent's velocity projected on the first segment of its shortest
    path to v. ``warmup``: ``"first_cover"`` (until every vertex has been visited after
    t = 0), ``"none"``, or seconds.
    """
    if not d_min > 0:
        raise ConfigError(f"d_min must be positive, got {d_min}")
    if velocity not in ("difference", "projection"):
        raise ConfigError(f"velocity must be 'difference' or 'projection', got {velocity!r}")
    scale = 1.0
    if distance_unit == "px":
        res = trace.graph.meta.get("resolution")
        if not res:
            raise ConfigError("distance_unit='px' needs a map with a 'resolution' (patrolling_sim yaml)")
        scale = 1.0 / float(res)
    elif distance_unit != "m":
        raise ConfigError(f"distance_unit must be 'm' or 'px', got {distance_unit!r}")

    loc = locate_agents(trace, location)
    dm, vm, nearest = _distance_velocity(trace, loc, d_min, velocity, block)
    if scale != 1.0:
        dm = dm / scale  # Σ 1/(d/res) = res · Σ 1/d
    idle = idleness_matrix(trace)
    return Features(
        idleness=idle, distance=dm.astype(np.float32), velocity=vm.astype(np.float32),
        vulnerability=vulnerability(trace), nearest=nearest.astype(np.float32),
        duration=float(trace.duration), start=warmup_start(trace, warmup),
        meta={"map": trace.graph.name, "n_agents": trace.n_agents, "d_min": d_min,
              "distance_unit": distance_unit, "velocity": velocity,
              "speed": nominal_speed(trace.scenario.get("speed"))},  # a mixed team: its mean
    )


def vulnerability(trace: Trace) -> np.ndarray:
    """U[t, v] = (first visit to v at or after t) − t, float64, +inf if none follows."""
    n_t, n = trace.n_samples, trace.n_vertices
    keep = trace.visit_time <= trace.duration
    t, v = trace.visit_time[keep], trace.visit_vertex[keep].astype(np.int64)
    span = float(np.floor(trace.duration)) + 4.0
    order = np.lexsort((t, v))
    t, v = t[order], v[order]
    keys = v * span + t
    ts = np.arange(n_t, dtype=float)
    q = np.arange(n)[None, :] * span + ts[:, None]
    idx = np.searchsorted(keys, q.ravel(), side="left").reshape(n_t, n)
    ok = idx < len(keys)
    idc = np.minimum(idx, max(len(keys) - 1, 0))
    if len(keys):
        ok &= v[idc] == np.arange(n)[None, :]
        return np.where(ok, t[idc] - ts[:, None], np.inf)
    return np.full((n_t, n), np.inf)


def warmup_start(trace: Trace, warmup: str | float) -> int:
    """First sample after the warm-up (adversary.md §1.2, [PROPOSAL] ``first_cover``)."""
    if warmup in ("none", None, 0):
        return 0
    if warmup == "first_cover":
        first = np.full(trace.n_vertices, np.inf)
        pos = trace.visit_time > 0
        np.minimum.at(first, trace.visit_vertex[pos], trace.visit_time[pos])
        never = ~np.isfinite(first)
        if never.all():
            raise MrpatrolError("no vertex is visited after t = 0, so the first-cover warm-up "
                                "never ends; give the warm-up in seconds instead")
        if never.any():
            # a patrol that neglects a vertex is still data: the warm-up ends once every
            # vertex that is ever revisited has been, and the neglected ones are named
            v = np.flatnonzero(never)
            warnings.warn(f"{len(v)} vertices (first {int(v[0])}) are never visited after t = 0; "
                          "the first-cover warm-up ignores them", stacklevel=3)
        return int(np.floor(first[~never].max())) + 1
    try:
        sec = float(warmup)
    except (TypeError, ValueError):
        raise ConfigError(f"warmup must be 'first_cover', 'none' or seconds, got {warmup!r}") from None
    if sec < 0:
        raise ConfigError(f"warmup must be non-negative, got {sec}")
    return int(np.ceil(sec))


def detect_stalls(trace: Trace, stall_s: float = 300.0) -> list[tuple[float, float]]:
    """Stretches longer than ``stall_s`` with no visit anywhere (adversary.md §1.7).

    The group cut stalled runs by hand; we report them instead of cutting silently.
    """
    t = np.sort(trace.visit_time[trace.visit_time <= trace.duration])
    edges = np.concatenate([[0.0], t, [trace.duration]])
    gaps = np.diff(edges)
    idx = np.flatnonzero(gaps > stall_s)
    return [(float(edges[i]), float(edges[i + 1])) for i in idx]


# --------------------------------------------------------------------------- internals
def map_views(trace: Trace) -> tuple[np.ndarray, list[PatrolGraph]]:
    """The map over the run: ``(times, views)`` with ``views[k]`` the map from ``times[k − 1]``
    on (``views[0]`` from the start); one view per instant of a close, open or slow event."""
    from mrpatrol.sim.world import WorldMap

    world = WorldMap(trace.graph)
    times: list[float] = []
    views = [trace.graph]
    for ev in trace.events:  # concrete events, in application order
        if ev["kind"] not in ("close", "open", "slow"):
            continue
        edge = (min(ev["edge"]), max(ev["edge"]))
        world.apply(ev["kind"], edge, float(ev.get("factor", 1.0)))
        if times and times[-1] == float(ev["at"]):
            views[-1] = world.view()
        else:
            times.append(float(ev["at"]))
            views.append(world.view())
    return np.asarray(times), views


def _distances(loc: AgentLocations, view: PatrolGraph, rows: np.ndarray,
               base: PatrolGraph) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Path distances (len(rows), K, N) from each agent to every vertex on ``view``, and the
    two via-endpoint terms (for the projection velocity)."""
    dist = view.paths.matrix
    u, w = loc.u[rows], loc.w[rows]
    x, ln = loc.x[rows], loc.length[rows]
    if view is not base:  # slowed edges: the agent's own edge is longer too
        ln_view = np.asarray(view.csr[u.ravel(), w.ravel()]).reshape(u.shape)
        scale = np.where((ln > 0) & (ln_view > 0), ln_view / np.where(ln > 0, ln, 1.0), 1.0)
        x, ln = x * scale, ln * scale
    via_u = x[..., None] + dist[u]
    via_w = (ln - x)[..., None] + dist[w]
    d = np.minimum(via_u, via_w)
    if loc.present is not None:
        d[~loc.present[rows]] = np.inf
    return d, via_u, via_w


def _distance_velocity(trace: Trace, loc: AgentLocations, d_min: float, velocity: str,
                       block: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    graph = trace.graph
    n_t, n = trace.n_samples, graph.n_vertices
    times, views = map_views(trace) if trace.events else (np.zeros(0), [graph])
    state = np.searchsorted(times, np.arange(n_t, dtype=float), side="right")
    dm = np.empty((n_t, n))
    vm = np.empty((n_t, n))
    nearest = np.empty((n_t, n))
    proj = _Projection(trace, loc) if velocity == "projection" else None
    prev: np.ndarray | None = None
    for r0 in range(0, n_t, block):
        r1 = min(n_t, r0 + block)
        k0, k1 = state[r0], state[r1 - 1]
        if k0 == k1:  # the common case: one map over the whole block
            d, via_u, via_w = _distances(loc, views[k0], np.arange(r0, r1), graph)
        else:
            d = np.empty((r1 - r0, trace.n_agents, n))
            via_u, via_w = np.empty_like(d), np.empty_like(d)
            for k in range(k0, k1 + 1):
                rows = np.flatnonzero(state[r0:r1] == k)
                if len(rows):
                    d[rows], via_u[rows], via_w[rows] = _distances(loc, views[k], r0 + rows, graph)
        inv = 1.0 / np.maximum(d, d_min)
        if proj is not None:
            closing = proj.closing(r0, r1, via_w < via_u)
        else:
            back = np.empty_like(d)
            back[1:] = d[:-1]
            back[0] = d[0] if prev is None else prev
            with np.errstate(invalid="ignore"):
                closing = back - d  # Δ = 1 s
            prev = d[-1].copy()
        if trace.events:  # absent robots and unreachable vertices: no closing speed
            closing = np.where(np.isfinite(closing) & np.isfinite(d), closing, 0.0)
        dm[r0:r1] = inv.sum(axis=1)
        vm[r0:r1] = (closing * inv).sum(axis=1)
        nearest[r0:r1] = d.min(axis=1)
    return dm, vm, nearest


class _Projection:
    """Closing speed as the agent's velocity projected on its path's first segment.

    Velocity is the backward difference of the sampled positions (the forward one when the
    agent stands on a vertex, i.e. its departure); the segment runs from
    the agent to the first vertex of its shortest path to v (the edge end it heads for,
    or the next hop when it stands on a vertex), scaled by travel length / straight
    length so the speed is in path metres per second. Zero at v itself and at t = 0.
    """

    def __init__(self, trace: Trace, loc: AgentLocations) -> None:
        from scipy.sparse import csgraph

        g = trace.graph
        _, pred = csgraph.dijkstra(g.csr, directed=False, return_predecessors=True)
        self.next_hop = pred.T.astype(np.int64)  # next_hop[u, v]: first vertex after u towards v
        np.fill_diagonal(self.next_hop, np.arange(g.n_vertices))
        self.xy = g.positions
        self.csr = g.csr
        self.loc = loc
        pos = trace.positions
        back = np.zeros_like(pos)
        back[1:] = pos[1:] - pos[:-1]
        ahead = np.zeros_like(pos)
        ahead[:-1] = pos[1:] - pos[:-1]
        # on a vertex the motion that matters is the departure, elsewhere the last second's
        self.vel = np.where(loc.at_vertex[..., None], ahead, back)
        self.vel[0] = 0.0
        self.pos = pos

    def closing(self, r0: int, r1: int, heads_w: np.ndarray) -> np.ndarray:
        loc = self.loc
        u, w = loc.u[r0:r1, :, None], loc.w[r0:r1, :, None]
        on_vertex = loc.at_vertex[r0:r1, :, None]
        n = self.next_hop.shape[0]
        target = np.arange(n)[None, None, :]
        first = np.where(on_vertex, self.next_hop[u[..., 0]], np.where(heads_w, w, u))
        origin = np.where(on_vertex, u, np.where(heads_w, u, w))
        p = self.pos[r0:r1, :, None, :]
        seg = self.xy[first] - p
        norm = np.linalg.norm(seg, axis=-1)
        straight = np.linalg.norm(self.xy[first] - self.xy[origin], axis=-1)
        travel = np.asarray(self.csr[origin.ravel(), first.ravel()]).reshape(first.shape)
        ratio = np.where(straight > 0, travel / np.maximum(straight, 1e-12), 1.0)
        unit = seg / np.maximum(norm, 1e-12)[..., None]
        c = (self.vel[r0:r1, :, None, :] * unit).sum(axis=-1) * ratio
        at_target = on_vertex & (u == target)
        return np.where(at_target | (norm == 0), 0.0, c)
