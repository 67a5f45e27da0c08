"""VNS (:mod:`mrpatrol.strategies.vns`) for the compiled kernel, operation for operation.

* :func:`hear` — ``VNS.read_inbox``: per receiver and sender the last heard intention
  ``(reached, next, delivery time)``, and the path gap inference (:func:`_infer_path`)
  along ``paths.path`` (the dense predecessor matrix, transposed: ``nh[u, target]`` is the
  vertex after ``u`` towards ``target``, the same ties). It runs when a message is
  delivered, before the intention is applied (:func:`.decide.apply_intent`): both only
  raise last-visit times, so the belief at the next decision is the one the Python
  robot builds when it reads its inbox.
* :func:`team_distance` — ``VNS._team_distance`` and ``_stale``: G(v), the distance to the
  nearest teammate's announced goal plus the slack of a held intention's age. **The one
  place the team/staleness rule lives in the kernel**: a change to the Python rule is
  ported here.
* :func:`decide` — ``_local_step`` / ``_long_range_step``: the slack Voronoi cell, the
  network over it and the step towards the best vertex (``_cell_step``), MNS's neighbour
  rule with the VNS utilities while the team is stale or the cell empty
  (``_neighbour_step``), the heard-nobody rule (``NeuralStrategy._local_step``), and
  under a poor radio (:func:`poor_radio`, ``VNS.poor_radio``) the robot's territory
  (:func:`territory_step`).
* :func:`unit` — :meth:`mrpatrol.models.vns_weights.VNSNetwork.utilities` for one vertex:
  ``(x1·a + x2·b) + x3·g`` per neuron as numpy's broadcast sums it, the leaky activation,
  and the neurons summed in ``ndarray.sum(axis=1)``'s order (sequential below 8 neurons,
  numpy's 8-way pairwise blocks from 8 on).

Dense graphs only (the distance and predecessor matrices); the kernel's belief keeps no
recency lists for VNS, whose inference sets last visits in the past.

The kernel's entry points (:func:`decide`, :func:`hear`, :func:`hear_all`),
:func:`_infer_path` and :func:`_unit_pairwise` are compiled without numba's reference
counting (``_nrt=False``: they allocate nothing): with it, every array argument of every
call and inlined helper cost an atomic increment and decrement, a third of a 6 h ·
12-robot DIAG_floor1 run.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mrpatrol.sim.compiled import decide as D


@njit(cache=True, nogil=True, inline="always")
def _y(neurons, i, x1, x2, x3):
    """Neuron ``i``: ``np.where(z > 0, z, alpha * z)`` of ``z = (x1·a + x2·b) + x3·g``."""
    z = x1 * neurons[i, 0] + x2 * neurons[i, 1] + x3 * neurons[i, 2]
    return z if z > 0 else neurons[i, 3] * z


@njit(cache=True, nogil=True, inline="always")
def unit(neurons, x1, x2, x3):
    """One vertex's utility, summed over the neurons as ``ndarray.sum(axis=1)`` does: a plain
    loop from 0.0 below 8 neurons, else numpy's pairwise sum (:func:`_unit_pairwise`, a
    call: inlining its body at every use tripled this module's compile time)."""
    k = neurons.shape[0]
    if k >= 8:
        return _unit_pairwise(neurons, x1, x2, x3)
    acc = 0.0
    for i in range(k):
        acc += _y(neurons, i, x1, x2, x3)
    return acc


@njit(cache=True, nogil=True, _nrt=False)
def _unit_pairwise(neurons, x1, x2, x3):
    """numpy's pairwise sum of 8 to 128 terms, from 0.0: eight running sums over blocks of
    8, combined as ((r0+r1)+(r2+r3))+((r4+r5)+(r6+r7)), then the rest one by one."""
    k = neurons.shape[0]
    r0 = _y(neurons, 0, x1, x2, x3)
    r1 = _y(neurons, 1, x1, x2, x3)
    r2 = _y(neurons, 2, x1, x2, x3)
    r3 = _y(neurons, 3, x1, x2, x3)
    r4 = _y(neurons, 4, x1, x2, x3)
    r5 = _y(neurons, 5, x1, x2, x3)
    r6 = _y(neurons, 6, x1, x2, x3)
    r7 = _y(neurons, 7, x1, x2, x3)
    i = 8
    end = k - k % 8
    while i < end:
        r0 += _y(neurons, i, x1, x2, x3)
        r1 += _y(neurons, i + 1, x1, x2, x3)
        r2 += _y(neurons, i + 2, x1, x2, x3)
        r3 += _y(neurons, i + 3, x1, x2, x3)
        r4 += _y(neurons, i + 4, x1, x2, x3)
        r5 += _y(neurons, i + 5, x1, x2, x3)
        r6 += _y(neurons, i + 6, x1, x2, x3)
        r7 += _y(neurons, i + 7, x1, x2, x3)
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < k:
        res += _y(neurons, i, x1, x2, x3)
        i += 1
    return 0.0 + res


@njit(cache=True, nogil=True, inline="always")
def _near(team_v, k):
    """``np.maximum(1.0 - G·k, 0.0)`` (NaN propagates, as numpy's maximum does)."""
    x = 1.0 - team_v * k
    return x if (x > 0.0 or x != x) else 0.0


@njit(cache=True, nogil=True, _nrt=False)
def _infer_path(last, amin, link, lru, nh, indptr, indices, lengths, dmat, speed, r, r0, g0, t0, r1, t1):
    """``VNS._infer_path``: robot ``r`` last heard ``intent(r0, g0)`` at ``t0`` from a sender
    whose new message, at ``t1``, starts at ``r1 != g0``; it assumes the sender went from g0
    to r1 along ``paths.path``, each vertex visited at the earliest time consistent with the
    old message, while that is before ``t1``."""
    arc = D.arc(r0, g0, indptr, indices)
    at = t0 + (lengths[arc] if arc >= 0 else dmat[r0, g0]) / speed
    if not at < t1:
        return
    D.visit(last, amin, link, lru, r, g0, at)
    u = g0
    while True:
        v = nh[u, r1]
        if v == r1:
            return
        arc = D.arc(u, v, indptr, indices)
        at += (lengths[arc] if arc >= 0 else 0.0) / speed
        if not at < t1:
            return
        D.visit(last, amin, link, lru, r, v, at)
        u = v


@njit(cache=True, nogil=True, inline="always")
def _missed(edge, t0, t1, speed, mean_edge):
    """``VNS._missed``: the announcements a sender made between a message heard at ``t0``
    announcing an edge of length ``edge`` and its next message heard at ``t1`` — the
    distance beyond that edge at the receiver's speed, in mean edge lengths, rounded."""
    walked = speed * (t1 - t0) - edge
    return int(walked / mean_edge + 0.5) if walked > 0 else 0


@njit(cache=True, nogil=True, inline="always")
def _edge(reached, nxt, indptr, indices, lengths):
    """The length of the announced edge ``reached → nxt`` (0 if it is none: a wait)."""
    arc = D.arc(reached, nxt, indptr, indices)
    return lengths[arc] if arc >= 0 else 0.0


@njit(cache=True, nogil=True, _nrt=False)
def hear(hr, hg, ht, hl, counts, last, amin, link, lru, nh, indptr, indices, lengths, dmat, speed, mean_edge,
         r, s, reached, nxt, t):
    """``VNS.read_inbox`` for robot ``r`` hearing ``intent(reached, nxt)`` from ``s`` at ``t``:
    record it as the sender's last heard intention (``hl``: its edge's length), count it
    (``counts[r] = (heard, missed)``, ``VNS.n_heard`` / ``n_missed``) and, when it does not
    start where the previous one ended (messages lost in between), infer the path in
    between."""
    r0, g0, t0, e0 = hr[r, s], hg[r, s], ht[r, s], hl[r, s]
    hr[r, s], hg[r, s], ht[r, s] = reached, nxt, t
    hl[r, s] = _edge(reached, nxt, indptr, indices, lengths)
    counts[r, 0] += 1
    if r0 >= 0:
        counts[r, 1] += _missed(e0, t0, t, speed, mean_edge)
        if g0 != reached:
            _infer_path(last, amin, link, lru, nh, indptr, indices, lengths, dmat, speed, r, r0, g0, t0,
                        reached, t)


@njit(cache=True, nogil=True, _nrt=False)
def hear_all(hr, hg, ht, hl, counts, last, amin, link, lru, nh, indptr, indices, lengths, dmat, speed,
             mean_edge, rbuf, nr, s, reached, nxt, t):
    """:func:`hear` for the receivers ``rbuf[:nr]`` of one message. The body repeats
    ``hear``'s on purpose: an (inlined) call per receiver costs a reference-count update
    per array argument, which made the 6 h · 12-robot DIAG_floor1 run twice as slow. The
    announced edge's length is looked up once per message."""
    elen = _edge(reached, nxt, indptr, indices, lengths)
    for i in range(nr):
        r = rbuf[i]
        r0, g0, t0, e0 = hr[r, s], hg[r, s], ht[r, s], hl[r, s]
        hr[r, s], hg[r, s], ht[r, s], hl[r, s] = reached, nxt, t, elen
        counts[r, 0] += 1
        if r0 >= 0:
            counts[r, 1] += _missed(e0, t0, t, speed, mean_edge)
            if g0 != reached:
                _infer_path(last, amin, link, lru, nh, indptr, indices, lengths, dmat, speed, r, r0, g0, t0,
                            reached, t)


@njit(cache=True, nogil=True, inline="always")
def team_distance(intent, deliv, sarc, has_ttl, lengths, dmat, speed, inv_delta, a, t, team):
    """``VNS._team_distance`` for robot ``a`` at ``t``: fills ``team`` with G(v), the distance
    from v to the nearest teammate's announced goal (∞ while none is known) plus that
    intention's slack ``max(speed·age − announced edge, 0)`` (only with intention expiry:
    ``deliv``/``sarc`` hold each slot's delivery time and announced arc), and returns
    ``_stale``: the largest slack above one second's travel. A teammate whose slack has
    reached δ (``1 / inv_delta``, ``VNS.inv_delta``) is presumed gone and left out of G and
    of the staleness test; if every known teammate is, the team counts as stale. The
    minimum over the goals is exact, so their order does not matter."""
    n = team.shape[0]
    for v in range(n):
        team[v] = np.inf
    late = 0.0
    gone = 1.0 / inv_delta  # slack at which the team proximity is 0
    dropped = False
    kept = 0
    for s in range(intent.shape[1]):
        g = intent[a, s]
        if g < 0 or s == a:
            continue
        slack = 0.0
        if has_ttl:
            d = deliv[a, s]
            if d != np.inf:
                q = sarc[a, s]
                x = speed * (t - d) - (lengths[q] if q >= 0 else 0.0)
                slack = 0.0 if x < 0.0 else x  # Python's max(x, 0.0)
        if slack >= gone:  # presumed gone: out of G and of the staleness test
            dropped = True
            continue
        kept += 1
        if slack > late:
            late = slack
        if slack > 0.0:
            for v in range(n):
                y = dmat[g, v] + slack
                if y < team[v]:
                    team[v] = y
        else:  # rows + 0.0: the same numbers
            for v in range(n):
                y = dmat[g, v]
                if y < team[v]:
                    team[v] = y
    return late > speed or (dropped and kept == 0)


@njit(cache=True, nogil=True, inline="always")
def _neighbour_rule(last, cnt, a, c, t, inv_imax, k, penalty, indptr, indices, dmat, neurons, team,
                    always_subtract):
    """MNS's neighbour rule with the VNS utilities: ``VNS._neighbour_step`` (the penalty
    always subtracted) or ``NeuralStrategy._local_step`` (only for announced neighbours)."""
    best = -1
    best_u = 0.0
    for p in range(indptr[c], indptr[c + 1]):
        w = indices[p]
        u = unit(neurons, (t - last[a, w]) * inv_imax, dmat[c, w] * k, _near(team[w], k))
        kk = cnt[a, w]
        if always_subtract:
            u = u - penalty * kk
        elif kk:
            u -= penalty * kk
        if best < 0 or u > best_u:
            best, best_u = w, u
    return best


@njit(cache=True, nogil=True, inline="always")
def cell_step(last, cnt, a, c, t, inv_imax, k, penalty, slack, stale, indptr, indices, nbdist, dmat,
              neurons, team):
    """``VNS._cell_step``: the best vertex of the robot's slack Voronoi cell
    ``D(c,v) ≤ slack·G(v)``, v ≠ c, by the network over the cell (idleness normalised by
    the cell's largest), then the neighbour minimising ``D(c,w) + D(w,T)``; the neighbour
    rule while the team is stale or the cell holds nothing but c."""
    n = team.shape[0]
    top = 0.0
    found = False
    if not stale:
        for v in range(n):
            if v != c and dmat[c, v] <= slack * team[v]:
                x = t - last[a, v]
                if not found or x > top:
                    top = x
                found = True
    if not found:
        return _neighbour_rule(last, cnt, a, c, t, inv_imax, k, penalty, indptr, indices, dmat, neurons,
                               team, True)
    scale = 1.0 / top if top > 0 else 1.0
    target = -1
    best_u = 0.0
    for v in range(n):
        if v != c and dmat[c, v] <= slack * team[v]:
            x = t - last[a, v]
            if top > 0:
                x *= scale
            u = unit(neurons, x, dmat[c, v] * k, _near(team[v], k))
            if target < 0 or u > best_u:
                target, best_u = v, u
    return D.toward(c, target, indptr, indices, nbdist, dmat)


@njit(cache=True, nogil=True, inline="always")
def poor_radio(counts, a, t, t_start, speed, inv_delta, poor_share, poor_min):
    """``VNS.poor_radio``: robot ``a`` has heard no teammate since its start (``t_start``)
    for δ of travel, or fewer than ``poor_share`` of the announcements it counted (at
    least ``poor_min``)."""
    if counts[a, 0] == 0:  # never heard a teammate (every heard message counts)
        return speed * (t - t_start) >= 1.0 / inv_delta
    total = counts[a, 0] + counts[a, 1]
    return total >= poor_min and counts[a, 0] < poor_share * total


#: rows of the poor-radio scratch array (``parts`` columns): parts with a robot heard
#: lately, parts held, parts the robot patrols
RECENT, HELD, TAKE = 0, 1, 2


@njit(cache=True, nogil=True, inline="always")
def inherit(hr, hg, ht, counts, a, t, k0, owner, gaps, parts_of, silent, mean_edge, speed):
    """``VNS._territory_step``'s parts, in the ``(3, parts)`` scratch array ``parts_of``:
    row :data:`RECENT`, a robot of the part heard at most the window ago (the robot's own
    part: always); row :data:`HELD`, one of them heard announcing an edge that touches the
    part or a part not recent (``VNS._holds``); row :data:`TAKE`, the robot's own part
    ``a % parts`` and each part not held whose nearest held centre is the robot's (as
    ``np.argmin``: the first on ties). A robot that never heard a teammate keeps its own."""
    parts = parts_of.shape[1]
    mine = a % parts
    for p in range(parts):
        parts_of[TAKE, p] = p == mine
    heard = counts[a, 0]
    if heard == 0:
        return
    total = counts[a, 0] + counts[a, 1]
    window = silent * mean_edge * total / (heard * speed)
    for p in range(parts):
        parts_of[RECENT, p] = p == mine
        parts_of[HELD, p] = p == mine
    for s in range(k0):
        if s != a and hr[a, s] >= 0 and t - ht[a, s] <= window:
            parts_of[RECENT, s % parts] = True
    for s in range(k0):
        p = s % parts
        if p != mine and s != a and hr[a, s] >= 0 and t - ht[a, s] <= window:
            q, r = owner[hr[a, s]], owner[hg[a, s]]
            if q == p or r == p or not parts_of[RECENT, q] or not parts_of[RECENT, r]:
                parts_of[HELD, p] = True
    for p in range(parts):
        if parts_of[HELD, p]:
            continue
        best, best_d = 0, (gaps[p, 0] if parts_of[HELD, 0] else np.inf)
        for q in range(1, parts):
            d = gaps[p, q] if parts_of[HELD, q] else np.inf
            if d < best_d:
                best, best_d = q, d
        if best == mine:
            parts_of[TAKE, p] = True


@njit(cache=True, nogil=True, inline="always")
def territory_step(last, cnt, a, c, t, inv_imax, k, penalty, parts_of, owner, indptr, indices, nbdist, dmat,
                   neurons, team):
    """``VNS._territory_step``: the network's best vertex of the robot's parts (the vertices
    v ≠ c with ``parts_of[TAKE, owner[v]]``, :func:`inherit`; team proximity 0), then the
    neighbour minimising ``D(c,w) + D(w,T)``; the neighbour rule if they hold only c."""
    n = owner.shape[0]
    top = 0.0
    found = False
    for v in range(n):
        if v != c and parts_of[TAKE, owner[v]]:
            x = t - last[a, v]
            if not found or x > top:
                top = x
            found = True
    if not found:  # NeuralStrategy._local_step with VNS.neighbour_utilities
        return _neighbour_rule(last, cnt, a, c, t, inv_imax, k, penalty, indptr, indices, dmat, neurons,
                               team, False)
    scale = 1.0 / top if top > 0 else 1.0
    target = -1
    best_u = 0.0
    for v in range(n):
        if v != c and parts_of[TAKE, owner[v]]:
            x = t - last[a, v]
            if top > 0:
                x *= scale
            u = unit(neurons, x, dmat[c, v] * k, 0.0)
            if target < 0 or u > best_u:
                target, best_u = v, u
    return D.toward(c, target, indptr, indices, nbdist, dmat)


@njit(cache=True, nogil=True, _nrt=False)
def territory_decide(last, intent, cnt, deliv, sarc, has_ttl, hr, hg, ht, counts, k0, owner, gaps, parts_of,
                     silent, mean_edge, a, c, t, inv_imax, inv_delta, penalty, speed, indptr, indices,
                     lengths, nbdist, dmat, neurons, team):
    """``VNS._local_step`` under a poor radio (the kernel asks :func:`poor_radio` first):
    :func:`inherit`, then :func:`territory_step` (``team`` filled by :func:`team_distance`
    for its neighbour-rule fallback, as ``VNS.neighbour_utilities`` does). A call of its
    own, apart from :func:`decide`: every array argument of a call is copied field by
    field, and these made every VNS decision 20 % slower."""
    team_distance(intent, deliv, sarc, has_ttl, lengths, dmat, speed, inv_delta, a, t, team)
    inherit(hr, hg, ht, counts, a, t, k0, owner, gaps, parts_of, silent, mean_edge, speed)
    return territory_step(last, cnt, a, c, t, inv_imax, inv_delta, penalty, parts_of, owner, indptr, indices,
                          nbdist, dmat, neurons, team)


@njit(cache=True, nogil=True, _nrt=False)
def decide(go_long, last, intent, cnt, deliv, sarc, has_ttl, a, c, t, inv_imax, inv_delta, penalty, slack,
           speed, indptr, indices, lengths, nbdist, dmat, neurons, team):
    """Robot ``a``'s next vertex at ``c``: ``_long_range_step`` when ``go_long`` (a lone robot,
    or ``long_range="no_intentions"`` with nobody heard), else ``VNS._local_step`` with a
    radio that is not poor (else :func:`territory_decide`): the neighbour rule while it
    knows no teammate's goal, else its cell."""
    stale = team_distance(intent, deliv, sarc, has_ttl, lengths, dmat, speed, inv_delta, a, t, team)
    if not go_long:
        nobody = True
        for i in range(intent.shape[1]):
            if i != a and intent[a, i] >= 0:
                nobody = False
                break
        if nobody:  # NeuralStrategy._local_step with VNS.neighbour_utilities
            return _neighbour_rule(last, cnt, a, c, t, inv_imax, inv_delta, penalty, indptr, indices, dmat,
                                   neurons, team, False)
    return cell_step(last, cnt, a, c, t, inv_imax, inv_delta, penalty, slack, stale, indptr, indices,
                     nbdist, dmat, neurons, team)
