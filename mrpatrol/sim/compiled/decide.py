"""The supported strategies' decisions and belief updates, as compiled functions.

Each function mirrors one piece of Python, operation for operation (the same float
expressions in the same order, so the same roundings; numba compiles without fast-math,
so nothing is reassociated or fused):

* beliefs: :class:`~mrpatrol.strategies.base.IdlenessBelief` (``visit``, the cached
  idlest vertex of ``oldest_visit``);
* intentions: :func:`~mrpatrol.strategies.intentions.apply_arrival_messages` and
  :meth:`~mrpatrol.strategies.intentions.IntentExpiry.expire`;
* MNS / SUNS: :mod:`mrpatrol.strategies.neural`, :mod:`mrpatrol.models.networks`;
* SEBS: :mod:`mrpatrol.strategies.sebs` with :class:`~mrpatrol.strategies.bayes.BayesRule`;
* CR and the random walk; :meth:`Strategy.choose`'s tie-break with the robot's PCG64.

Messages are applied when they are delivered rather than at the receiver's next callback:
the strategies read their belief only in callbacks, so this gives the same state at every
decision (the lazy-inbox contract, docs/design.md).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mrpatrol.sim.compiled.pack import ACT_CPP, ACT_CPP3, ACT_JULIA
from mrpatrol.sim.compiled.rng import pcg_integers


@njit(cache=True, nogil=True, inline="always")
def arc(v, w, indptr, indices):
    """The arc v→w (its CSR index), or -1; a linear scan (degrees are small)."""
    for k in range(indptr[v], indptr[v + 1]):
        if indices[k] == w:
            return k
    return -1


@njit(cache=True, nogil=True, inline="always")
def to_back(link, r, v):
    """Move vertex ``v`` to the back of robot ``r``'s recency list (a circular doubly
    linked list with its sentinel at index ``n``; ``link[r, x] = (previous, next)``)."""
    n = link.shape[1] - 1
    p, q = link[r, v, 0], link[r, v, 1]
    link[r, p, 1] = q
    link[r, q, 0] = p
    tail = link[r, n, 0]
    link[r, tail, 1] = v
    link[r, v, 0] = tail
    link[r, v, 1] = n
    link[r, n, 0] = v


@njit(cache=True, nogil=True, inline="always")
def visit(last, amin, link, lru, a, v, t):
    if t > last[a, v]:
        last[a, v] = t
        if v == amin[a]:
            amin[a] = -1
        if lru:
            to_back(link, a, v)


@njit(cache=True, nogil=True, inline="always")
def oldest_visit(last, amin, link, lru, a):
    """``IdlenessBelief.oldest_visit``: the earliest last-visit time. Large graphs read it
    from the front of the recency list (every update sets a last visit to the current
    time, which no other entry exceeds, so the least recently updated vertex holds the
    minimum); small ones scan, caching the argmin as the Python belief does."""
    if lru:
        return last[a, link[a, link.shape[1] - 1, 1]]
    if amin[a] < 0:
        m = last[a, 0]
        idx = 0
        for v in range(1, last.shape[1]):
            if last[a, v] < m:
                m = last[a, v]
                idx = v
        amin[a] = idx
        return m
    return last[a, amin[a]]


@njit(cache=True, nogil=True, inline="always")
def apply_intent(last, amin, link, lru, intent, cnt, deliv, sarc, has_ttl, r, s, reached, nxt, arc, t):
    """Receiver ``r`` applies ``intent(reached, nxt)`` from ``s`` delivered at ``t``."""
    if t > last[r, reached]:
        last[r, reached] = t
        if reached == amin[r]:
            amin[r] = -1
        if lru:
            to_back(link, r, reached)
    old = intent[r, s]
    if old != nxt:
        if old >= 0:
            cnt[r, old] -= 1
        intent[r, s] = nxt
        cnt[r, nxt] += 1
    if has_ttl:
        deliv[r, s] = t
        sarc[r, s] = arc


@njit(cache=True, nogil=True)
def deliver_all(last, amin, link, lru, intent, cnt, deliv, sarc, has_ttl, rbuf, nr, s, reached, nxt, arc,
                t):
    """:func:`apply_intent` for the receivers ``rbuf[:nr]`` in order (one call per message:
    the arrays are passed once, not once per receiver). The body repeats ``apply_intent``'s
    on purpose: calling it here, even with ``inline="always"``, made a 1,000-vertex,
    100-robot hour 2× slower (0.7 → 1.6 s, bench/sim_speed.py); keep the two in step."""
    for i in range(nr):
        r = rbuf[i]
        if t > last[r, reached]:
            last[r, reached] = t
            if reached == amin[r]:
                amin[r] = -1
            if lru:
                to_back(link, r, reached)
        old = intent[r, s]
        if old != nxt:
            if old >= 0:
                cnt[r, old] -= 1
            intent[r, s] = nxt
            cnt[r, nxt] += 1
        if has_ttl:
            deliv[r, s] = t
            sarc[r, s] = arc


@njit(cache=True, nogil=True, inline="always")
def expire(intent, cnt, deliv, sarc, next_check, lengths, ttl, bound, speed, a, t):
    """``IntentExpiry.expire`` for robot ``a``."""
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
            tau = lengths[sarc[a, s]] / speed
            life = ttl * (tau if tau > 1.0 else 1.0)
            if age > life:
                cnt[a, nxt] -= 1
                intent[a, s] = -1
                deliv[a, s] = np.inf
    next_check[a] = -np.inf


@njit(cache=True, nogil=True, inline="always")
def choose(indices, lo, hi, scores, pcg, a):
    """``Strategy.choose``: argmax with uniform tie-breaking (one draw when tied)."""
    best = scores[0]
    for i in range(1, hi - lo):
        if scores[i] > best:
            best = scores[i]
    nt = 0
    first = -1
    for i in range(hi - lo):
        if scores[i] == best:
            if nt == 0:
                first = i
            nt += 1
    if nt == 1:
        return indices[lo + first]
    pick = pcg_integers(pcg, a, nt)
    for i in range(hi - lo):
        if scores[i] == best:
            if pick == 0:
                return indices[lo + i]
            pick -= 1
    return -1  # unreachable


@njit(cache=True, nogil=True, inline="always")
def mns_unit(neurons, act, x1, x2):
    """``MNS.unit``: the unrolled C++ form for three neurons, else the loops."""
    if act == ACT_CPP3:
        z0 = neurons[0, 0] * x1 + neurons[0, 1] * x2
        z1 = neurons[1, 0] * x1 + neurons[1, 1] * x2
        z2 = neurons[2, 0] * x1 + neurons[2, 1] * x2
        return ((z0 if z0 > 0 else neurons[0, 2] * z0) + (z1 if z1 > 0 else neurons[1, 2] * z1)
                + (z2 if z2 > 0 else neurons[2, 2] * z2))
    acc = 0.0
    for n in range(neurons.shape[0]):
        z = neurons[n, 0] * x1 + neurons[n, 1] * x2
        if act == ACT_CPP:
            acc += z if z > 0 else neurons[n, 2] * z
        else:
            az = neurons[n, 2] * z
            acc += az if az > z else z
    return acc


@njit(cache=True, nogil=True, inline="always")
def mlp2(rows, ob, s, a, b):
    acc = ob
    for h in range(rows.shape[0]):
        z = rows[h, 0] * a + rows[h, 1] * b + rows[h, 2]
        acc += rows[h, 3] * (z if z > 0 else s * z)
    return acc if acc > 0 else s * acc


@njit(cache=True, nogil=True, inline="always")
def mlp3(rows, ob, s, a, b, e):
    acc = ob
    for h in range(rows.shape[0]):
        z = rows[h, 0] * a + rows[h, 1] * b + rows[h, 2] * e + rows[h, 3]
        acc += rows[h, 4] * (z if z > 0 else s * z)
    return acc if acc > 0 else s * acc


@njit(cache=True, nogil=True, inline="always")
def toward(c, target, indptr, indices, nbdist, dmat):
    """The neighbour w of ``c`` minimising ``D(c,w) + D(w,target)``, the first on ties: the
    long-range step's move towards its target (``NeuralStrategy._long_range_step``; VNS's
    cell step)."""
    lo, hi = indptr[c], indptr[c + 1]
    best = lo
    best_c = 0.0
    for p in range(lo, hi):
        cost = nbdist[p] + dmat[target, indices[p]]
        if p == lo or cost < best_c:
            best, best_c = p, cost
    return indices[best]


@njit(cache=True, nogil=True)
def mns_long_range(last, a, c, t, inv_imax, inv_delta, dmat, masked, neurons, act, indptr, indices, nbdist):
    """``NeuralStrategy._long_range_step`` with MNS's vectorised utilities (dense graphs).
    ``masked`` (a changed map): a non-finite distance input is 0 and an unreachable vertex
    (``dmat[c, v]`` infinite) has utility −∞."""
    n = last.shape[1]
    best_v = 0
    best_u = 0.0
    for v in range(n):
        x1 = (t - last[a, v]) * inv_imax
        x2 = dmat[c, v] * inv_delta
        if masked and not math.isfinite(x2):
            x2 = 0.0
        u = 0.0
        for k in range(neurons.shape[0]):
            z = x1 * neurons[k, 0] + x2 * neurons[k, 1]
            if act != ACT_JULIA:
                y = z if z > 0 else neurons[k, 2] * z
            else:
                az = neurons[k, 2] * z
                y = az if az >= z else z
            u = y if k == 0 else u + y
        if masked and not math.isfinite(dmat[c, v]):
            u = -np.inf
        if v == 0 or u > best_u:
            best_v, best_u = v, u
    return toward(c, best_v, indptr, indices, nbdist, dmat)


@njit(cache=True, nogil=True)
def suns_long_range(last, a, c, t, inv_imax, inv_delta, dmat, masked, indptr, indices, nbdist, f1, f2, fp_c0,
                    fp_c1, slope, ob1, ob2, efeat):
    """``NeuralStrategy._long_range_step`` with SUNS's vectorised utilities (dense graphs).

    :meth:`mrpatrol.models.networks.SUN.utilities` operation for operation: features
    ``[(t - last)·inv_imax, D(c, ·)·inv_delta]``, f2 on every arc ``[x_j | e_ij]`` summed
    per vertex from 0.0 in arc order (``np.bincount``), ``φ(c0·f1(x_i) + c1·agg_i)``; its
    BLAS-free dense layers compute what ``mlp2``/``mlp3`` compute. Then the first-index
    argmax and the neighbour minimising ``d + D(·, target)``, as :func:`mns_long_range`
    (``masked`` as there).
    """
    n = last.shape[1]
    best_v = 0
    best_u = 0.0
    for v in range(n):
        m = 0.0
        for q in range(indptr[v], indptr[v + 1]):
            j = indices[q]
            x2 = dmat[c, j] * inv_delta
            if masked and not math.isfinite(x2):
                x2 = 0.0
            m += mlp3(f2, ob2, slope, (t - last[a, j]) * inv_imax, x2, efeat[q])
        x2 = dmat[c, v] * inv_delta
        if masked and not math.isfinite(x2):
            x2 = 0.0
        s1 = mlp2(f1, ob1, slope, (t - last[a, v]) * inv_imax, x2)
        z = fp_c0 * s1 + fp_c1 * m
        u = z if z > 0 else slope * z
        if masked and not math.isfinite(dmat[c, v]):
            u = -np.inf
        if v == 0 or u > best_u:
            best_v, best_u = v, u
    return toward(c, best_v, indptr, indices, nbdist, dmat)


@njit(cache=True, nogil=True, inline="always")
def neural_local(code_suns, last, cnt, a, c, t, inv_imax, inv_delta, penalty, indptr, indices,
                 nbdist, neurons, act, f1, f2, fp_c0, fp_c1, slope, ob1, ob2, two_off, two_d, efeat):
    """``NeuralStrategy._local_step`` with MNS's or SUNS's neighbour utilities."""
    best = -1
    best_u = 0.0
    k = inv_delta
    for p in range(indptr[c], indptr[c + 1]):
        w = indices[p]
        if code_suns:
            m = 0.0
            base = two_off[p] - indptr[w]
            for q in range(indptr[w], indptr[w + 1]):
                j = indices[q]
                m += mlp3(f2, ob2, slope, (t - last[a, j]) * inv_imax, two_d[base + q] * k, efeat[q])
            s1 = mlp2(f1, ob1, slope, (t - last[a, w]) * inv_imax, nbdist[p] * k)
            z = fp_c0 * s1 + fp_c1 * m
            u = z if z > 0 else slope * z
        else:
            u = mns_unit(neurons, act, (t - last[a, w]) * inv_imax, nbdist[p] * k)
        kk = cnt[a, w]
        if kk:
            u -= penalty * kk
        if best < 0 or u > best_u:
            best, best_u = w, u
    return best


@njit(cache=True, nogil=True)
def sebs_decide(last, cnt, pcg, a, c, t, indptr, indices, den, g1, g2, logk, factors, scores):
    lo, hi = indptr[c], indptr[c + 1]
    if hi - lo == 1:
        return indices[lo]
    nf = len(factors)
    for p in range(lo, hi):
        w = indices[p]
        gain = (t - last[a, w]) / den[p]
        post = g1 * math.exp(logk * gain) if gain < g2 else 1.0
        kk = cnt[a, w]
        if kk:
            post *= factors[kk] if kk < nf else factors[nf - 1] * 0.5 ** (kk + 1 - nf)
        scores[p - lo] = post
    return choose(indices, lo, hi, scores, pcg, a)


@njit(cache=True, nogil=True)
def cr_decide(last, pcg, a, c, indptr, indices, scores):
    lo, hi = indptr[c], indptr[c + 1]
    if hi - lo == 1:
        return indices[lo]
    for p in range(lo, hi):
        scores[p - lo] = -last[a, indices[p]]
    return choose(indices, lo, hi, scores, pcg, a)


@njit(cache=True, nogil=True)
def random_decide(pcg, a, c, indptr, indices):
    lo, hi = indptr[c], indptr[c + 1]
    return indices[lo + pcg_integers(pcg, a, hi - lo)]
