"""The kernel's side of map events (:mod:`.mapstates` packs the states): loading a map
state into the working arrays, ``OpenWorld._turn_back_if_on``, and ``IntentExpiry`` on a
changed map. After the first change an intention slot's ``sarc`` holds the announced
edge's start vertex instead of its arc (the arcs of the views differ), and a lifetime is
that edge's length in the current view, or the view's distance when the edge is closed,
as ``IntentExpiry.lifetime`` computes it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mrpatrol.sim.compiled.bus import broadcast, schedule
from mrpatrol.sim.compiled.heap import ARRIVE, grow, heapify, make_key, push


@njit(cache=True, nogil=True)
def load_state(s, indptr, indices, lengths, den, ms_indptr, ms_off, ms_indices, ms_lengths, ms_den):
    """Copy state ``s``'s CSR (and SEBS's denominators) into the working arrays."""
    for v in range(len(indptr)):  # plain loops: cheaper to compile than slice assignments
        indptr[v] = ms_indptr[s, v]
    lo = ms_off[s]
    for p in range(ms_off[s + 1] - lo):
        indices[p] = ms_indices[lo + p]
        lengths[p] = ms_lengths[lo + p]
        if len(den):
            den[p] = ms_den[lo + p]


@njit(cache=True, nogil=True)
def slots_to_vertices(sarc, indptr):
    """The first change: each held slot's arc (of the map) → the arc's start vertex."""
    for r in range(sarc.shape[0]):
        for s in range(sarc.shape[1]):
            arc = sarc[r, s]
            if arc >= 0:
                v = 0
                while indptr[v + 1] <= arc:
                    v += 1
                sarc[r, s] = v


@njit(cache=True, nogil=True)
def turn_back(t, eu, ev, kcur, alive, lastleg, ls, le, lf, lt, track_legs, leg, positions, ht, hk, hp,
              hsize, seq):
    """``OpenWorld._turn_back_if_on`` for every alive robot, in id order, when edge
    ``(eu, ev)`` closes at ``t``: a robot on it goes back to the vertex it came from,
    ``t − t_departure`` later (its arrival replaced; its Trace leg becomes one from that
    vertex to itself; its comm leg runs from where it is). Returns the heap and ``seq``."""
    for b in range(kcur):
        i = lastleg[b]
        if not alive[b] or i < 0 or not le[i] > t:
            continue
        u, w = lf[i], lt[i]
        if not (min(u, w) == eu and max(u, w) == ev):
            continue
        t0 = ls[i]
        if track_legs:
            f = (t - t0) / (le[i] - t0)
            x0, y0, x1, y1 = positions[u, 0], positions[u, 1], positions[w, 0], positions[w, 1]
            leg[b, 0], leg[b, 1] = t, t + (t - t0)
            leg[b, 2], leg[b, 3] = x0 + f * (x1 - x0), y0 + f * (y1 - y0)
            leg[b, 4], leg[b, 5] = x0, y0
        le[i] = t + (t - t0)
        lt[i] = u
        hsize = drop_arrivals(b, ht, hk, hp, hsize)
        seq += 1
        if hsize == len(ht):
            ht, hk, hp = grow(ht, hk, hp, hsize)
        push(ht, hk, hp, hsize, t + (t - t0), make_key(ARRIVE, b, seq), u)
        hsize += 1
    return ht, hk, hp, hsize, seq


@njit(cache=True, nogil=True)
def drop_arrivals(b, ht, hk, hp, hsize):
    """Remove robot ``b``'s arrival entries and restore the heap order; the new size."""
    j = 0
    for i in range(hsize):
        if ((hk[i] >> 40) & ((1 << 21) - 1)) == b and (hk[i] >> 61) == ARRIVE:
            continue
        ht[j], hk[j], hp[j] = ht[i], hk[i], hp[i]
        j += 1
    heapify(ht, hk, hp, j)
    return j


@njit(cache=True, nogil=True)
def expire(intent, cnt, deliv, sarc, next_check, indptr, indices, lengths, dist, ttl, bound, speed, a, t):
    """``IntentExpiry.expire`` for robot ``a`` on a changed map (see the module notes)."""
    if t <= next_check[a]:
        return
    k = deliv.shape[1]
    oldest = np.inf
    for s in range(k):
        if deliv[a, s] < oldest:
            oldest = deliv[a, s]
    if oldest == np.inf:
        return
    if t - oldest <= bound:
        next_check[a] = oldest + bound
        return
    for s in range(k):
        d = deliv[a, s]
        if d == np.inf:
            continue
        nxt = intent[a, s]
        if nxt < 0:
            deliv[a, s] = np.inf
            continue
        age = t - d
        if age > bound:
            reached = sarc[a, s]
            length = np.inf
            found = False
            for p in range(indptr[reached], indptr[reached + 1]):
                if indices[p] == nxt:
                    length = lengths[p]
                    found = True
                    break
            if not found:
                length = dist[reached, nxt]
            tau = length / speed if math.isfinite(length) else 1.0
            life = ttl * (tau if tau > 1.0 else 1.0)
            if age > life:
                cnt[a, nxt] -= 1
                intent[a, s] = -1
                deliv[a, s] = np.inf
    next_check[a] = -np.inf


@njit(cache=True, nogil=True)
def load_neural(dist, par, indptr, indices, lengths, nbdist, two_off, two_d, efeat, ecc):
    """MNS's and SUNS's tables of the map state just loaded (its CSR is in ``indptr``,
    ``indices``, ``lengths``; ``dist`` its distances, ``par`` its row of ``ms_par``), as the
    strategies rebuild them in ``on_graph_change`` (dense maps: every distance is a row
    entry of the view's matrix):

    * ``nbdist``: ``LocalViews.neighbour_distances``, D(c, w) per arc c→w;
    * SUNS (``efeat`` not empty): ``LocalViews.two_hop``'s ``two_off``/``two_d`` (D(c, j)
      for each arc i→j of each arc c→i, laid out as :func:`.pack.graph_arrays` does) and
      the edge features ``lengths / mean edge length``;
    * ``ecc``: :func:`~mrpatrol.strategies.open_world.finite_eccentricity` of every vertex
      (δ of a robot that joins, and of ``distance_norm="current"``; on a connected view it
      is ``paths.eccentricity``, what a robot that never saw a change uses).
    """
    n = len(indptr) - 1
    for c in range(n):
        for p in range(indptr[c], indptr[c + 1]):
            nbdist[p] = dist[c, indices[p]]
    if len(efeat):
        two_off[0] = 0
        for p in range(indptr[n]):
            w = indices[p]
            two_off[p + 1] = two_off[p] + indptr[w + 1] - indptr[w]
        for c in range(n):
            for p in range(indptr[c], indptr[c + 1]):
                w = indices[p]
                base = two_off[p] - indptr[w]
                for q in range(indptr[w], indptr[w + 1]):
                    two_d[base + q] = dist[c, indices[q]]
        mean_edge = par[4]
        for p in range(indptr[n]):
            efeat[p] = lengths[p] / mean_edge
    for v in range(len(ecc)):
        ecc[v] = par[5 + v]


@njit(cache=True, nogil=True)
def use_state(s, sebs, g1, g2, logk, indptr, indices, lengths, den, nbdist, two_off, two_d, efeat, ecc,
              ms_indptr, ms_off, ms_indices, ms_lengths, ms_den, ms_dist, ms_par):
    """Load map state ``s`` (its CSR, SEBS's denominators, the neural tables when there are
    any); returns its expiry bound and SEBS's ``G1, G2, log scale`` (the arguments' for other
    strategies)."""
    load_state(s, indptr, indices, lengths, den, ms_indptr, ms_off, ms_indices, ms_lengths, ms_den)
    if len(nbdist) and len(ecc):  # MNS or SUNS (only they have eccentricities)
        load_neural(ms_dist[s], ms_par[s], indptr, indices, lengths, nbdist, two_off, two_d, efeat, ecc)
    if sebs:
        return ms_par[s, 0], ms_par[s, 1], ms_par[s, 2], ms_par[s, 3]
    return ms_par[s, 0], g1, g2, logk


@njit(cache=True, nogil=True)
def learn(known, true, v, ms_edges):
    """``OpenWorld._learn`` under local knowledge: the map state a robot that knows state
    ``known`` knows once it saw the true state (``true``) of the changed edges at ``v``
    (``ms_edges``: ``(u, v, radix, count, shared)`` per changed edge,
    :func:`.mapstates.solve_local`), and the bit mask of the edges it learnt."""
    s = known
    mask = 0
    for e in range(ms_edges.shape[0]):
        if ms_edges[e, 0] == v or ms_edges[e, 1] == v:
            radix, count = ms_edges[e, 2], ms_edges[e, 3]
            mine, seen = (s // radix) % count, (true // radix) % count
            if mine != seen:
                s += (seen - mine) * radix
                mask |= 1 << e
    return s, mask


@njit(cache=True, nogil=True)
def hear(b, state, mask, t_obs, known, seen, ms_edges):
    """``OpenWorld._hear``: robot ``b`` adopts the edge states of a ``map`` message (the
    edges in ``mask``, as they are in map state ``state``, observed at ``t_obs``) that are
    newer than what it knows of them. True if its map changed (``on_graph_change``)."""
    s = known[b]
    for e in range(ms_edges.shape[0]):
        if (mask >> e) & 1 and t_obs > seen[b, e]:
            seen[b, e] = t_obs
            radix, count = ms_edges[e, 2], ms_edges[e, 3]
            s += ((state // radix) % count - (s // radix) % count) * radix
    changed = s != known[b]
    known[b] = s
    return changed


@njit(cache=True, nogil=True)
def hear_row(b, msg, row, known, seen, ms_edges):
    """:func:`hear` of the delayed ``map`` message in row ``row`` of the message table
    (``(sender, -2, state | mask << 32, bits of the send time)``, :func:`share`)."""
    t_obs = np.array([msg[row, 3]]).view(np.float64)[0]
    return hear(b, msg[row, 2] & 0xFFFFFFFF, msg[row, 2] >> 32, t_obs, known, seen, ms_edges)


@njit(cache=True, nogil=True)
def share(a, t, state, mask, kcur, alive, ndead, rbuf, sent, delivered, lost, ideal, has_range, range2, leg,
          loss, per_message, mt, radio_i, radio_f, radio_mt, radio_gs, radio_n, delay, ht, hk, hp, hsize, msg,
          nm, seq, known, seen, ms_edges, next_check, reset):
    """Robot ``a``'s ``map`` broadcast at ``t`` under ``graph_knowledge="shared"`` (what it
    just saw: the edges in ``mask`` as they are in ``state``), through the comm model like
    any message; delivered at once (:func:`hear`, and ``next_check`` of a receiver whose map
    changed is reset when ``reset``) or scheduled as a row ``(a, -2, state | mask << 32,
    bits of t)`` of the delayed messages (:func:`hear_row`). Returns the heap, its size, the
    message table, its rows and ``seq``."""
    nr = broadcast(a, t, kcur, alive, ndead, rbuf, sent, lost, ideal, has_range, range2, leg, loss,
                   per_message, mt, radio_i, radio_f, radio_mt, radio_gs, radio_n)
    if delay == 0.0:
        delivered[a] += nr
        for i in range(nr):
            if hear(rbuf[i], state, mask, t, known, seen, ms_edges) and reset:
                next_check[rbuf[i]] = -np.inf
        return ht, hk, hp, hsize, msg, nm, seq
    return schedule(t, delay, rbuf, nr, ht, hk, hp, hsize, msg, nm, seq, a, -2, state | (mask << 32),
                    np.array([t]).view(np.int64)[0])


@njit(cache=True, nogil=True)
def hop(s, v, gl, ms_nh, ms_indptr, ms_off, ms_indices, ms_lengths):
    """``OpenWorld._motion`` on map state ``s``: the next vertex from ``v`` towards ``gl``
    and the length of the edge to it, or a negative length when ``gl`` is unreachable (the
    robot waits). The robot knows the edges at ``v`` as they are, so its map's length is
    the true one."""
    nxt = ms_nh[s, v, gl]
    if nxt >= 0:
        lo = ms_off[s]
        for p in range(lo + ms_indptr[s, v], lo + ms_indptr[s, v + 1]):
            if ms_indices[p] == nxt:
                return nxt, ms_lengths[p]
    return nxt, -1.0
