"""Territories every robot of a team computes alike, without messages: k-medoid parts.

A robot that has never heard a teammate cannot coordinate by messages, but it can agree
with its teammates on a split of the map computed from what they all know — the map and
the team size — with no randomness. :func:`territories` gives that split: k centres by
farthest-point traversal from vertex 0 (Gonzalez, "Clustering to minimize the maximum
intercluster distance", Theor. Comput. Sci. 38, 1985), then Lloyd-style k-medoid rounds
(each vertex to its nearest centre, each centre to the member with the smallest summed
distance to its part; Kaufman & Rousseeuw's PAM alternation) until the centres stop
moving. Robot i takes part ``i % len(parts)``. Pure numpy on the shortest-path table: no
METIS or TSP solver (MSP's balanced tours, :mod:`mrpatrol.strategies.partition`, need the
``planning`` extra), so it is available wherever VNS is.
"""

from __future__ import annotations

import numpy as np

from mrpatrol.graph.core import PatrolGraph

#: the most k-medoid rounds (they usually settle in a handful)
MAX_ROUNDS = 30


def territories(graph: PatrolGraph, k: int) -> np.ndarray:
    """``owner[v]``: the part (0 … min(k, N) − 1) of vertex v in a k-medoid split of the map.

    Cached on the graph (:meth:`PatrolGraph.cache`): a team computes it once.

    Parameters
    ----------
    graph : PatrolGraph
        The map (its shortest-path distances).
    k : int
        The number of parts (the team size); at most ``N`` parts are made.

    Returns
    -------
    numpy.ndarray
        ``int64`` array of length ``N``. Ties go to the lower part (the earlier centre),
        vertices unreachable from every centre to part 0.

    Examples
    --------
    >>> from mrpatrol.graph.generators import grid
    >>> owner = territories(grid(4, 4), 2)
    >>> sorted(np.bincount(owner).tolist())
    [8, 8]
    """
    return _plan(graph, k)[0]


def territory_gaps(graph: PatrolGraph, k: int) -> np.ndarray:
    """``gap[p, q]``: the shortest-path distance between the centres of parts p and q of
    :func:`territories` (an ``(m, m)`` float array, m = min(k, N); cached on the graph).

    Examples
    --------
    >>> from mrpatrol.graph.generators import cycle
    >>> territory_gaps(cycle(8), 2).tolist()
    [[0.0, 4.0], [4.0, 0.0]]
    """
    return _plan(graph, k)[1]


def _plan(graph: PatrolGraph, k: int) -> tuple[np.ndarray, np.ndarray]:
    if k < 1:
        raise ValueError(f"territories: need k >= 1, got {k}")
    return graph.cache(f"territories:{k}", lambda: _territories(graph, k))


def _territories(graph: PatrolGraph, k: int) -> tuple[np.ndarray, np.ndarray]:
    centres = _centres(graph, min(k, graph.n_vertices))
    best, best_centres, best_load = None, centres, np.inf
    seen: set[tuple[int, ...]] = set()
    for _ in range(MAX_ROUNDS):  # regrow from the grown parts' medoids while that helps
        owner, top = _grow(graph, centres)
        if top < best_load:
            best, best_centres, best_load = owner, centres, top
        seen.add(tuple(centres))
        centres = _medoids(graph, owner, centres)
        if tuple(centres) in seen:
            break
    gaps = np.array([[graph.paths.distance(p, q) for q in best_centres] for p in best_centres], dtype=float)
    return best, gaps


def _centres(graph: PatrolGraph, m: int) -> list[int]:
    """Farthest-point centres from vertex 0, then k-medoid rounds until they stop moving."""
    n, paths = graph.n_vertices, graph.paths
    centres = [0]
    near = np.array(paths.row(0), dtype=float)
    for _ in range(1, m):
        far = np.where(np.isfinite(near), near, -1.0)  # unreachable vertices are not centres
        nxt = int(np.argmax(far))
        if far[nxt] <= 0.0:  # every reachable vertex is a centre already
            nxt = next(v for v in range(n) if v not in centres)
        centres.append(nxt)
        near = np.minimum(near, paths.row(nxt))
    for _ in range(MAX_ROUNDS):
        owner = np.argmin(np.array([paths.row(c) for c in centres]), axis=0)  # lowest on ties
        moved = _medoids(graph, owner, centres)
        if moved == centres:
            break
        centres = moved
    return centres


def _medoids(graph: PatrolGraph, owner: np.ndarray, centres: list[int]) -> list[int]:
    """Each part's member with the smallest summed distance to the part (lowest id on ties)."""
    moved = []
    for j, c in enumerate(centres):
        members = np.flatnonzero(owner == j)
        if len(members) == 0:  # a centre at zero distance from an earlier one
            moved.append(c)
            continue
        within = np.array([graph.paths.row(int(v))[members] for v in members]).sum(axis=1)
        moved.append(int(members[int(np.argmin(within))]))
    return moved


def _grow(graph: PatrolGraph, centres: list[int]) -> tuple[np.ndarray, float]:
    """Balanced region growing: the part with the least work so far (its vertices' half
    edge lengths, as MSP's METIS weights) claims its unclaimed neighbour vertex nearest its
    centre (lowest id on ties), until every vertex reachable from a centre is claimed.
    Returns the owners and the largest part's work."""
    n, m = graph.n_vertices, len(centres)
    adjacency = graph.adjacency
    work = np.add.reduceat(graph.lengths, graph.indptr[:-1]) / 2 if len(graph.lengths) else np.zeros(n)
    rows = np.array([graph.paths.row(c) for c in centres], dtype=float)
    owner = np.full(n, -1, dtype=np.int64)
    load = np.zeros(m)
    frontier = np.zeros((m, n), dtype=bool)
    for j, c in enumerate(centres):
        owner[c] = j
        load[j] = work[c]
        frontier[j, list(adjacency[c])] = True
    left = n - m
    while left:
        for j in sorted(range(m), key=lambda i: (load[i], i)):
            cand = frontier[j] & (owner < 0)
            if cand.any():
                break
        else:  # the rest is unreachable from every centre
            owner[owner < 0] = 0
            break
        v = int(np.argmin(np.where(cand, rows[j], np.inf)))
        owner[v] = j
        load[j] += work[v]
        frontier[j, list(adjacency[v])] = True
        left -= 1
    return owner, float(load.max())
