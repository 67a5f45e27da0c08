"""Bounded Dijkstra balls for graphs too large for the dense distance matrix.

The same search as :meth:`mrpatrol.graph.paths.ShortestPaths.within` (which the neural
strategies' :class:`~mrpatrol.strategies.local_view.LocalViews` run once per vertex):
relax ``d(u) + length`` while it stays within the limit — the 1-hop limit is the longest
edge at the source, the 2-hop one adds the longest edge at each neighbour, both times
``1 + 1e-12``. Shortest distances are the same floating-point numbers whatever the order
of the search (each is the smallest rounded ``d(u) + length`` over its neighbours), so
these equal the Python engine's.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _ball(src, limit, indptr, indices, lengths, dist, done, touched, hd, hv):
    """Distances from ``src`` up to ``limit`` into ``dist`` (touched vertices listed)."""
    nt = 0
    dist[src] = 0.0
    touched[nt] = src
    nt += 1
    hd[0], hv[0] = 0.0, src
    size = 1
    while size > 0:
        d, u = hd[0], hv[0]
        size -= 1
        if size > 0:  # sift the last entry down from the root
            ld, lv = hd[size], hv[size]
            i = 0
            while True:
                c = 2 * i + 1
                if c >= size:
                    break
                if c + 1 < size and (hd[c + 1] < hd[c] or (hd[c + 1] == hd[c] and hv[c + 1] < hv[c])):
                    c += 1
                if hd[c] < ld or (hd[c] == ld and hv[c] < lv):
                    hd[i], hv[i] = hd[c], hv[c]
                    i = c
                else:
                    break
            hd[i], hv[i] = ld, lv
        if done[u]:
            continue
        done[u] = True
        for k in range(indptr[u], indptr[u + 1]):
            w = indices[k]
            nd = d + lengths[k]
            if nd <= limit and nd < dist[w]:
                if dist[w] == np.inf:
                    touched[nt] = w
                    nt += 1
                dist[w] = nd
                i = size  # sift up
                size += 1
                while i > 0:
                    p = (i - 1) // 2
                    if nd < hd[p] or (nd == hd[p] and w < hv[p]):
                        hd[i], hv[i] = hd[p], hv[p]
                        i = p
                    else:
                        break
                hd[i], hv[i] = nd, w
    return nt


@njit(cache=True, nogil=True)
def _scratch(n, n_arcs):
    """The work arrays of :func:`_ball` for an ``n``-vertex graph with ``n_arcs`` arcs:
    distances (all inf), done flags, touched vertices, and the heap's keys and values."""
    cap = n_arcs + 1
    return (np.full(n, np.inf), np.zeros(n, dtype=np.bool_), np.empty(n, dtype=np.int64),
            np.empty(cap), np.empty(cap, dtype=np.int64))


@njit(cache=True, nogil=True)
def _limit(c, indptr, lengths):
    """The longest edge at ``c``."""
    first = 0.0
    for k in range(indptr[c], indptr[c + 1]):
        if lengths[k] > first:
            first = lengths[k]
    return first


@njit(cache=True, nogil=True)
def ball_distances(indptr, indices, lengths):
    """Per arc c→w, the shortest distance from c to w (``LocalViews.neighbour_distances``)."""
    n = len(indptr) - 1
    out = np.empty(len(indices))
    dist, done, touched, hd, hv = _scratch(n, len(indices))
    for c in range(n):
        limit = _limit(c, indptr, lengths) * (1 + 1e-12)
        nt = _ball(c, limit, indptr, indices, lengths, dist, done, touched, hd, hv)
        for k in range(indptr[c], indptr[c + 1]):
            out[k] = dist[indices[k]]
        for i in range(nt):
            dist[touched[i]] = np.inf
            done[touched[i]] = False
    return out


@njit(cache=True, nogil=True)
def two_hop_distances(indptr, indices, lengths, two_off):
    """For arc c→i (index p) and each arc i→j: D(c, j), at ``two_off[p] + position of j``
    (``LocalViews.two_hop``'s ball: longest edge at c plus the longest at any neighbour)."""
    n = len(indptr) - 1
    out = np.empty(two_off[-1])
    dist, done, touched, hd, hv = _scratch(n, len(indices))
    for c in range(n):
        first = _limit(c, indptr, lengths)
        second = 0.0
        for k in range(indptr[c], indptr[c + 1]):
            m = _limit(indices[k], indptr, lengths)
            if m > second:
                second = m
        nt = _ball(c, (first + second) * (1 + 1e-12), indptr, indices, lengths, dist, done,
                   touched, hd, hv)
        for p in range(indptr[c], indptr[c + 1]):
            i = indices[p]
            base = two_off[p]
            for q in range(indptr[i], indptr[i + 1]):
                out[base + q - indptr[i]] = dist[indices[q]]
        for t in range(nt):
            dist[touched[t]] = np.inf
            done[touched[t]] = False
    return out


@njit(cache=True, nogil=True)
def eccentricities(indptr, indices, lengths, sources):
    """Largest shortest-path distance from each source (full Dijkstra searches)."""
    n = len(indptr) - 1
    out = np.empty(len(sources))
    dist, done, touched, hd, hv = _scratch(n, len(indices))
    for i in range(len(sources)):
        nt = _ball(sources[i], np.inf, indptr, indices, lengths, dist, done, touched, hd, hv)
        m = 0.0
        for j in range(nt):
            if dist[touched[j]] > m:
                m = dist[touched[j]]
            dist[touched[j]] = np.inf
            done[touched[j]] = False
        out[i] = m if nt == n else np.inf
    return out
