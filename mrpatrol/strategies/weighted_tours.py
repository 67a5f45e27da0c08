"""Priority-weighted patrol tours: heavy vertices appear proportionally more often per cycle.

For the cyclic strategies (CGG, MSP) a plain TSP tour visits every vertex once per cycle of
length ``L``, so every vertex has the same revisit period and the *weighted* worst idleness
``max_v w_v · gap_v`` is set by the heaviest vertex. If vertex ``v`` instead appears
``m_v ∝ w_v`` times per cycle, evenly spaced, its gap is about ``L' / m_v`` and
``w_v · gap_v ≈ w_ref · L'`` is equalised across vertices (``L'`` the longer cycle).

Method (:func:`weighted_order`):

1. multiplicities ``m_v = clip(round(w_v / w_ref), 1, max_repeats)`` with ``w_ref`` the
   smallest weight (so uniform weights give back the base tour unchanged, whatever their value);
2. copies are placed one at a time, heaviest vertex first (then by id), ``k = 1 … m_v − 1``.
   A copy goes into one base leg ``o_j → o_{j+1}`` (not one that starts or ends at ``v`` or
   already carries a copy of ``v``) as the shortest-path detour ``o_j → v → o_{j+1}`` of
   cost ``c_j = d(o_j, v) + d(v, o_{j+1}) − d(o_j, o_{j+1})``. With ``L'`` the cycle length
   after the detour and ``p_j`` the walking distance from ``v``'s own visit to the copy
   (earlier detours included), the leg minimising ``|p_j − k·L'/m_v| + c_j / m_v`` wins
   (ties: the smaller first term, then the lowest leg index). The score is the weighted-max
   objective's growth divided by ``w_v``: the first term keeps the copies evenly spaced (it is how much
   ``v``'s gap grows beyond ``L'/m_v``), the second charges the detour, which lengthens every
   vertex's period, shared over ``v``'s ``m_v`` gaps;
3. copies inserted into the same leg are ordered by their distance from the leg's start.

Deterministic (no random draws), so every robot computes the same tour. This is a simple
heuristic in the spirit of the weighted-latency literature — Alamdari, Fata & Smith,
"Persistent monitoring in discrete environments: minimizing the maximum weighted latency
between observations", IJRR 33(1), 2014 (they group vertices by weight in powers of two and
interleave their tours, with an O(log ρ) guarantee); Pasqualetti, Franchi & Bullo, "On
cooperative patrolling: optimal trajectories, complexity analysis, and approximation
algorithms", IEEE T-RO 28(3), 2012 (weighted refresh time). No guarantee is claimed here.

The result is a :class:`~mrpatrol.strategies.tours.Tour` whose ``order`` may repeat
vertices; ``Tour.index(v)`` returns a vertex's first copy.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mrpatrol.errors import ConfigError
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.strategies.tours import Tour

#: Default cap on the copies of one vertex per cycle.
MAX_REPEATS = 8


@dataclass(frozen=True)
class WeightedTour:
    """A weighted tour: the walk, each vertex's copies per cycle, and the base tour's length."""

    tour: Tour
    multiplicity: np.ndarray
    base_length: float

    @property
    def stretch(self) -> float:
        """How much longer the cycle is than the base tour (≥ 1)."""
        return self.tour.length / self.base_length if self.base_length > 0 else 1.0


def multiplicities(weights: Sequence[float] | np.ndarray, max_repeats: int = MAX_REPEATS) -> np.ndarray:
    """``m_v = clip(round(w_v / min w), 1, max_repeats)`` (int64).

    Raises
    ------
    ConfigError
        A weight that is not positive and finite, or ``max_repeats < 1``.

    Examples
    --------
    >>> multiplicities([1, 1, 3, 2.4, 100]).tolist()
    [1, 1, 3, 2, 8]
    >>> multiplicities([5, 5, 5]).tolist()
    [1, 1, 1]
    """
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 1 or len(w) == 0:
        raise ConfigError(f"weighted tour: expected a non-empty list of weights, got shape {w.shape}")
    bad = np.flatnonzero(~(np.isfinite(w) & (w > 0)))
    if len(bad):
        raise ConfigError(f"weighted tour: vertex {int(bad[0])} has weight {w[bad[0]]!r}; weights must be "
                          "positive and finite")
    if not (isinstance(max_repeats, int) and max_repeats >= 1):
        raise ConfigError(f"weighted tour: max_repeats must be an integer ≥ 1, got {max_repeats!r}")
    return np.clip(np.rint(w / w.min()), 1, max_repeats).astype(np.int64)


def weighted_order(graph: PatrolGraph, base: Sequence[int], weights: Sequence[float] | np.ndarray,
                   max_repeats: int = MAX_REPEATS) -> list[int]:
    """The base cyclic order with spaced copies of heavy vertices inserted (module notes).

    Parameters
    ----------
    graph : PatrolGraph
    base : sequence of int
        A closed tour order, each vertex once (e.g. ``tours.full_tour(graph).order`` or a
        robot's MSP partition tour).
    weights : array-like
        One weight per *graph* vertex (only the base tour's vertices matter; ``w_ref`` is
        the smallest weight among them).
    max_repeats : int
        Cap on the copies of one vertex.

    Examples
    --------
    >>> import mrpatrol
    >>> g = mrpatrol.generators.cycle(8, 1.0)
    >>> w = [1.0] * 8
    >>> w[0] = 2.0
    >>> weighted_order(g, range(8), w)     # vertex 0 again half a cycle later
    [0, 1, 2, 3, 0, 4, 5, 6, 7]
    """
    order = [int(v) for v in base]
    n_b = len(order)
    if len(set(order)) != n_b:
        raise ConfigError("weighted tour: the base tour must list each vertex once")
    w_all = np.asarray(weights, dtype=np.float64)
    if w_all.shape != (graph.n_vertices,):
        raise ConfigError(f"weighted tour: expected one weight per vertex ({graph.n_vertices}), "
                          f"got shape {w_all.shape}")
    if n_b < 2:
        return order
    m = multiplicities(w_all[order], max_repeats)
    if np.all(m == 1):
        return order
    base_tour = Tour.from_order(graph, order)
    offs = np.asarray(base_tour.offsets)
    legs = np.asarray(base_tour.legs)
    idx = np.asarray(order, np.int64)
    nxt = np.roll(idx, -1)
    extra = np.zeros(n_b)  # detour length inserted after each base vertex so far
    inserted: list[list[tuple[float, int]]] = [[] for _ in range(n_b)]
    rank = sorted(range(n_b), key=lambda j: (-w_all[order[j]], order[j]))
    for j_v in rank:
        v, mv = order[j_v], int(m[j_v])
        if mv == 1:
            continue
        row = graph.paths.row(v)
        cost = row[idx] + row[nxt] - legs  # detour o_j → v → o_{j+1}
        ok = (idx != v) & (nxt != v)
        for k in range(1, mv):
            allowed = ok & np.array([all(u != v for _, u in ins) for ins in inserted])
            if not allowed.any():
                break  # tiny tours: no leg can take another copy
            start_pos = offs + np.concatenate([[0.0], np.cumsum(extra)[:-1]])
            new_len = base_tour.length + extra.sum() + cost
            arrive = (start_pos + row[idx] - start_pos[j_v]) % new_len
            dev = np.abs(arrive - k * new_len / mv)
            dev = np.minimum(dev, new_len - dev)
            score = np.where(allowed, dev + cost / mv, np.inf)
            near = np.flatnonzero(score <= score.min() + 1e-9 * max(1.0, float(score.min())))
            j = int(near[np.argmin(dev[near])])  # ties: the more even spacing, then lowest index
            extra[j] += cost[j]
            inserted[j].append((float(row[idx[j]]), v))
    out: list[int] = []
    for j in range(n_b):
        out.append(order[j])
        out.extend(v for _, v in sorted(inserted[j]))
    return out


def weighted_tour(graph: PatrolGraph, base: Tour | Sequence[int], weights: Sequence[float] | np.ndarray,
                  max_repeats: int = MAX_REPEATS) -> WeightedTour:
    """:func:`weighted_order` as a :class:`WeightedTour` (legs and offsets along shortest paths)."""
    order = list(base.order if isinstance(base, Tour) else base)
    new = weighted_order(graph, order, weights, max_repeats)
    mult = np.zeros(graph.n_vertices, np.int64)
    np.add.at(mult, np.asarray(new, np.int64), 1)
    base_len = base.length if isinstance(base, Tour) else Tour.from_order(graph, order).length
    return WeightedTour(Tour.from_order(graph, new), mult, float(base_len))


def visits_per_cycle(graph: PatrolGraph, order: Sequence[int]) -> np.ndarray:
    """How often each vertex is *reached* walking the cyclic ``order`` once along shortest paths.

    Counts the vertices passed on the way as well as the tour's own vertices (what the
    simulator counts as visits); consecutive repeats of one vertex count once.
    """
    counts = np.zeros(graph.n_vertices, np.int64)
    seq = [int(v) for v in order]
    if len(seq) == 1:
        counts[seq[0]] = 1
        return counts
    for a, b in zip(seq, seq[1:] + seq[:1], strict=True):
        for u in graph.paths.path(a, b):  # the vertices after a, up to b
            counts[u] += 1
    return counts


def max_weighted_gap(graph: PatrolGraph, order: Sequence[int], weights: Sequence[float] | np.ndarray
                     ) -> float:
    """``max_v w_v · (largest gap between successive reaches of v)`` walking ``order`` cyclically
    at unit speed (metres); ``inf`` if a vertex with a weight is never reached."""
    seq = [int(v) for v in order]
    w = np.asarray(weights, np.float64)
    times: list[list[float]] = [[] for _ in range(graph.n_vertices)]
    t = 0.0
    for a, b in zip(seq, seq[1:] + seq[:1], strict=True):
        path = [a, *graph.paths.path(a, b)]
        for u0, u1 in itertools.pairwise(path):
            t += graph.edge_length(u0, u1)
            times[u1].append(t)
    total = t
    worst = 0.0
    for v in range(graph.n_vertices):
        if not times[v]:
            return math.inf
        ts = np.asarray(times[v])
        gaps = np.diff(np.concatenate([ts, [ts[0] + total]]))
        worst = max(worst, float(w[v] * gaps.max()))
    return worst


def _walk(graph: PatrolGraph, seq: list[int]) -> tuple[dict[int, list[float]], list[float], float]:
    """Walking the cyclic ``seq`` along shortest paths: when each vertex is reached, when
    each stop is left, and the lap length."""
    reach: dict[int, list[float]] = {}
    stops: list[float] = []
    t = 0.0
    for a, b in zip(seq, seq[1:] + seq[:1], strict=True):
        stops.append(t)
        path = [a, *graph.paths.path(a, b)]
        for u0, u1 in itertools.pairwise(path):
            t += graph.edge_length(u0, u1)
            reach.setdefault(u1, []).append(t)
    return reach, stops, t


def _vertex_gaps(reach: dict[int, list[float]], lap: float, k: int):
    """Per reached vertex ``v``: ``(v, starts, ends)`` of its gaps between visits when ``k``
    robots walk the lap evenly spaced (``lap / k`` apart), in time order around the lap."""
    shifts = np.arange(k) * (lap / k)
    for v, ts in reach.items():
        pts = np.unique(np.mod(np.add.outer(np.asarray(ts), shifts).ravel(), lap))
        yield v, pts, np.concatenate([pts[1:], [pts[0] + lap]])


def _worst_gap(reach: dict[int, list[float]], lap: float, w: np.ndarray, k: int
               ) -> tuple[float, int, float, float]:
    """(max_v w_v·gap_v, that vertex, the start and end of its largest gap) for k robots."""
    worst, arg, lo, hi = 0.0, -1, 0.0, 0.0
    for v, pts, ends in _vertex_gaps(reach, lap, k):
        gaps = ends - pts
        j = int(np.argmax(gaps))
        val = float(w[v] * gaps[j])
        if val > worst:
            worst, arg, lo, hi = val, v, float(pts[j]), float(ends[j])
    return worst, arg, lo, hi


def _cyclic_walk(graph: PatrolGraph, order: Sequence[int]) -> tuple[dict[int, list[float]], float] | None:
    """The visit times of each vertex along the cyclic walk ``order`` and its length, or None
    for a walk of fewer than two vertices or of length 0 (nothing to space robots on)."""
    seq = [int(v) for v in order]
    if len(seq) < 2:
        return None
    reach, _, lap = _walk(graph, seq)
    return (reach, lap) if lap > 0 else None


def team_weighted_means(graph: PatrolGraph, order: Sequence[int],
                        weights: Sequence[float] | np.ndarray, k: int = 1) -> float:
    """The steady-state weighted mean idleness (metres at unit speed) of ``k`` robots evenly
    spaced on the cyclic walk ``order``: ``Σ_v w_v · Σ gap² / (2L) / Σ_v w_v`` over the
    vertices it reaches (a vertex's time-average idleness is ``Σ gap² / 2L``)."""
    walk = _cyclic_walk(graph, order)
    if walk is None:
        return 0.0
    reach, lap = walk
    w = np.asarray(weights, np.float64)
    num = den = 0.0
    for v, pts, ends in _vertex_gaps(reach, lap, k):
        gaps = ends - pts
        num += w[v] * float(np.dot(gaps, gaps)) / (2.0 * lap)
        den += w[v]
    return num / den if den else 0.0


def team_weighted_gap(graph: PatrolGraph, order: Sequence[int], weights: Sequence[float] | np.ndarray,
                      k: int = 1) -> float:
    """``max_v w_v · gap_v`` (metres) over the vertices the cyclic walk ``order`` reaches, when
    ``k`` robots walk it evenly spaced (``L/k`` apart) — CGG's steady state; ``k = 1`` is one
    robot on its own tour (MSP). Vertices passed on the way count as reached.

    Examples
    --------
    >>> import mrpatrol
    >>> g = mrpatrol.generators.cycle(4, 1.0)
    >>> team_weighted_gap(g, [0, 1, 2, 3], [1, 1, 1, 1]), team_weighted_gap(g, [0, 1, 2, 3], [1] * 4, k=2)
    (4.0, 2.0)
    """
    if not (isinstance(k, int) and k >= 1):
        raise ConfigError(f"weighted tour: k must be an integer ≥ 1, got {k!r}")
    walk = _cyclic_walk(graph, order)
    if walk is None:
        return 0.0
    return _worst_gap(*walk, np.asarray(weights, np.float64), k)[0]


def split_gaps(graph: PatrolGraph, base: Sequence[int], weights: Sequence[float] | np.ndarray,
               k: int = 1, max_insertions: int | None = None) -> list[int]:
    """Greedy gap splitting: while it lowers :func:`team_weighted_gap`, insert a copy of the
    vertex with the worst weighted gap into the middle of that gap (a detour after the stop
    nearest before the gap's midpoint, or the stop after it). Complements
    :func:`weighted_order`, which spaces copies by tour stops only and can miss the gap a
    vertex passed on the way leaves (e.g. on a back-and-forth tour).
    """
    w = np.asarray(weights, np.float64)
    order = [int(v) for v in base]
    if len(order) < 2:
        return order
    limit = 2 * len(order) if max_insertions is None else max_insertions
    reach, stops, lap = _walk(graph, order)
    worst, v, lo, hi = _worst_gap(reach, lap, w, k)
    for _ in range(limit):
        if v < 0 or lap <= 0:
            break
        mid = ((lo + hi) / 2.0) % lap
        j = int(np.searchsorted(np.asarray(stops), mid, side="right")) - 1
        improved = False
        for jj in (j % len(order), (j + 1) % len(order), (j - 1) % len(order)):
            if order[jj] == v or order[(jj + 1) % len(order)] == v:
                continue
            trial = [*order[:jj + 1], v, *order[jj + 1:]]
            r2, s2, lap2 = _walk(graph, trial)
            res = _worst_gap(r2, lap2, w, k)
            if res[0] < worst * (1 - 1e-9):
                order, reach, stops, lap = trial, r2, s2, lap2
                worst, v, lo, hi = res
                improved = True
                break
        if not improved:
            break
    return order


#: caps on the copies per vertex tried by :func:`best_weighted_tour` (1 = the base tour)
CAPS = (1, 2, 3, 4, 6, MAX_REPEATS)


def best_weighted_tour(graph: PatrolGraph, base: Tour, weights: Sequence[float] | np.ndarray,
                       k: int = 1, caps: Sequence[int] = CAPS) -> Tour:
    """The candidate tour with the lowest :func:`team_weighted_gap` for ``k`` evenly spaced
    robots (equal gaps: the lowest :func:`team_weighted_means`): the base tour,
    :func:`weighted_tour` for each cap on the copies, and :func:`split_gaps`.

    Plan, then check: repeating a vertex costs detours that lengthen every vertex's period,
    and with several robots on one tour the copies interleave with the robots' spacing, so
    the heuristic's tour is kept only where the predicted worst weighted gap improves (ties:
    the lower cap). Deterministic, so every robot of a team picks the same tour.
    """
    w = np.asarray(weights, np.float64)

    def score(t: Tour) -> tuple[float, float]:
        return team_weighted_gap(graph, t.order, w, k), team_weighted_means(graph, t.order, w, k)

    best, (best_gap, best_mean) = base, score(base)
    top = int(multiplicities(w[list(set(base.order))]).max()) if len(base) else 1
    cands = [weighted_tour(graph, base, w, cap).tour for cap in sorted(set(caps))
             if 1 < cap <= max(top, 1)]
    cands.append(Tour.from_order(graph, split_gaps(graph, base.order, w, k)))
    for cand in cands:
        gap, mean = score(cand)
        tie = abs(gap - best_gap) <= 1e-9 * max(1.0, best_gap)
        if (gap < best_gap and not tie) or (tie and mean < best_mean * (1 - 1e-9)):
            best, best_gap, best_mean = cand, gap, mean
    return best
