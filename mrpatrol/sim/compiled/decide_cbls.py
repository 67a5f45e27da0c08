"""CBLS (:mod:`mrpatrol.strategies.cbls`) as compiled functions, for the kernel.

Operation for operation the Python strategy (same float expressions in the same order,
no fast-math): the visit statistics ``L, n, A`` and the current average ``C`` of
``CBLS.visit`` / ``current_average`` (both ``averages`` forms), ``read_inbox``'s
update per delivered ``intent(reached, next)`` (:func:`deliver_all`), ``decide`` (free
candidates, look-ahead prior, posterior, cheapest-edge tie-break, normalised entropy) and
``learn`` (both ``reward`` rules). Python's builtin ``sum`` of a list of floats is
:func:`builtin_sum`: a plain left-to-right sum up to Python 3.11, Neumaier's compensated sum
from 3.12 (CPython's ``builtin_sum_impl``); numba caches per Python version, so the
compiled choice follows the interpreter. ``math.log2`` is the same libm ``log2`` in both.

Per-robot state (rows = robots; :func:`make_state`): ``count``, ``avg`` (n per robot),
``h`` (one weight per arc, CSR order = ``graph.adjacency`` order), ``dec`` (the last
decision: ``[c, |K| or -1 before the first, K...]``, candidate indices into c's
adjacency) and ``fs`` (``[t_event, Σh, H_norm]``; ``t_event`` NaN stands for None, before
the first visit event). The last-visit times ``L`` are the kernel's ``last`` rows.
Vertex priorities never reach the compiled engine (``simulate`` runs them on Python),
so ``weight_scale`` is None here.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

#: columns of the per-robot float state ``fs``
TE, HSUM, HNORM = 0, 1, 2
#: Python's builtin ``sum`` of floats is compensated from 3.12 on (frozen at compile time)
COMPENSATED_SUM = sys.version_info >= (3, 12)
#: ``count_signs``' tolerance on degree-normalised visit counts
COUNT_TOL = 0.001


@njit(cache=True, nogil=True)
def make_state(k, n, narcs, maxdeg, h_init):
    """Fresh state for ``k`` robots (``CBLS.__init__``)."""
    count = np.zeros((k, n), dtype=np.int64)
    avg = np.zeros((k, n))
    h = np.full((k, narcs), h_init)
    dec = np.full((k, maxdeg + 2), -1, dtype=np.int64)
    fs = np.empty((k, 3))
    for a in range(k):
        fs[a, TE] = np.nan
        fs[a, HSUM] = h_init * narcs
        fs[a, HNORM] = 1.0  # the "previous H" of a first decision with one candidate
    buf = np.empty((3, maxdeg))
    return count, avg, h, dec, fs, buf


@njit(cache=True, nogil=True)
def builtin_sum(x, m, compensated):
    """``sum(x[:m])`` of Python floats (start 0) as CPython computes it: left to right up to
    3.11; from 3.12 (``compensated``) ``builtin_sum_impl``'s Neumaier compensated sum.
    Callers pass :data:`COMPENSATED_SUM`."""
    acc = 0.0
    if not compensated:
        for i in range(m):
            acc += x[i]
        return acc
    c = 0.0
    for i in range(m):
        v = x[i]
        t = acc + v
        if abs(acc) >= abs(v):
            c += (acc - t) + v
        else:
            c += (v - t) + acc
        acc = t
    if c != 0.0 and math.isfinite(c):
        acc += c
    return acc


@njit(cache=True, nogil=True)
def current_average(last, count, avg, fs, fork, a, u):
    """``CBLS.current_average``: C(u) as of robot ``a``'s latest event."""
    te = fs[a, TE]
    if math.isnan(te):
        return 0.0
    idle = te - last[a, u]
    if fork:
        an = avg[a, u] * count[a, u]
        den = 2.0 * an + idle
        return (an + 0.5 * idle * idle) / den if den != 0.0 else 0.0
    return (avg[a, u] * count[a, u] + idle) / (count[a, u] + 1)


@njit(cache=True, nogil=True)
def visit(last, count, avg, fs, fork, a, v, t):
    """``CBLS.visit``: a visit of ``v`` at ``t`` (own arrival or pass) in robot ``a``'s statistics."""
    te = fs[a, TE]
    stale = 0.0 if math.isnan(te) else te - last[a, v]
    k = count[a, v]
    count[a, v] = k + 1
    if fork:
        ak = avg[a, v] * k
        den = 2.0 * ak + stale
        avg[a, v] = (ak + 0.5 * stale * stale) / den if den != 0.0 else 0.0
    else:
        avg[a, v] = (avg[a, v] * k + stale) / (k + 1)
    last[a, v] = t
    fs[a, TE] = t


@njit(cache=True, nogil=True)
def deliver_all(last, count, avg, fs, fork, intent, cnt, deliv, sarc, has_ttl, rbuf, nr, s, reached, nxt,
                arc, t):
    """``CBLS.read_inbox`` for one ``intent(reached, nxt)`` from ``s`` delivered at ``t`` to
    each of the receivers ``rbuf[:nr]`` in order: :func:`visit`'s statistics (written out
    here: a call per receiver made this loop 1.5× slower), then the intention slot and its
    expiry time as :func:`.decide.apply_intent`. Keep the two copies in step."""
    for i in range(nr):
        r = rbuf[i]
        te = fs[r, TE]
        stale = 0.0 if math.isnan(te) else te - last[r, reached]
        k = count[r, reached]
        count[r, reached] = k + 1
        if fork:
            ak = avg[r, reached] * k
            den = 2.0 * ak + stale
            avg[r, reached] = (ak + 0.5 * stale * stale) / den if den != 0.0 else 0.0
        else:
            avg[r, reached] = (avg[r, reached] * k + stale) / (k + 1)
        last[r, reached] = t
        fs[r, TE] = t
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
def learn(last, count, avg, h, dec, fs, buf, fork, counts_reward, h_min, h_max, a, v, t, indptr, indices):
    """``CBLS.on_arrival``'s visit and ``learn`` at ``v``, after the first decision: reward or
    punish the arcs of robot ``a``'s previous decision (signs: ``idleness_signs``, or
    ``count_signs`` with ``counts_reward``)."""
    if dec[a, 1] < 0:  # the first decision comes next
        return
    visit(last, count, avg, fs, fork, a, v, t)
    nc = dec[a, 1]
    if nc <= 1:
        return
    lo = indptr[dec[a, 0]]
    idle, sg = buf[1], buf[2]
    for j in range(nc):
        idle[j] = t - last[a, indices[lo + dec[a, 2 + j]]]
    if not counts_reward:  # idleness_signs
        mx, imin = idle[0], idle[0]
        for j in range(1, nc):
            if idle[j] > mx:
                mx = idle[j]
            if idle[j] < imin:
                imin = idle[j]
        imax = mx if mx > 0.0 else 0.0
        for j in range(nc):
            sg[j] = -1.0 if idle[j] == imin else 1.0 if idle[j] == imax else 0.0
    else:  # count_signs
        norm = buf[0]
        for j in range(nc):
            sg[j] = 0.0
            w = indices[lo + dec[a, 2 + j]]
            norm[j] = count[a, w] / (indptr[w + 1] - indptr[w])
        nmin, nmax = norm[0], norm[0]
        for j in range(1, nc):
            if norm[j] < nmin:
                nmin = norm[j]
            if norm[j] > nmax:
                nmax = norm[j]
        idx_min, idx_max, n_min, n_max = -1, -1, 0, 0
        for j in range(nc):
            if norm[j] <= nmin:
                idx_min = j
            if norm[j] >= nmax:
                idx_max = j
            if abs(norm[j] - nmin) <= COUNT_TOL:
                n_min += 1
            if abs(norm[j] - nmax) <= COUNT_TOL:
                n_max += 1
        if n_min == 1:
            sg[idx_min] = 1.0
        if n_max == 1:
            sg[idx_max] = -1.0
        if n_min > 1:
            top = 0.0
            first = True
            for j in range(nc):
                if abs(norm[j] - nmin) <= COUNT_TOL:
                    if first or idle[j] > top:
                        top = idle[j]
                    first = False
            top = top if top > 0.0 else 0.0
            for j in range(nc):
                if abs(norm[j] - nmin) <= COUNT_TOL and idle[j] == top:
                    sg[j] = 1.0
        if n_max > 1:
            bottom = 0.0
            first = True
            for j in range(nc):
                if abs(norm[j] - nmax) <= COUNT_TOL:
                    if first or idle[j] < bottom:
                        bottom = idle[j]
                    first = False
            for j in range(nc):
                if abs(norm[j] - nmax) <= COUNT_TOL and idle[j] == bottom:
                    sg[j] = -1.0
    step = 1.0 - fs[a, HNORM]
    for j in range(nc):
        p = lo + dec[a, 2 + j]
        old = h[a, p]
        x = old + sg[j] * step
        y = x if x > h_min else h_min
        new = y if y < h_max else h_max
        if new != old:
            h[a, p] = new
            fs[a, HSUM] += new - old


@njit(cache=True, nogil=True)
def decide(last, count, avg, h, dec, fs, buf, cnt, fork, w1, a, c, indptr, indices, costs):
    """``CBLS.decide`` at ``c``: records the decision and returns the next vertex (``c``
    itself at a vertex without arcs: a wait, which sends nothing)."""
    lo, hi = indptr[c], indptr[c + 1]
    if hi == lo:
        if dec[a, 1] >= 0:
            dec[a, 0] = c
            dec[a, 1] = 0
        return c
    nc = 0
    for i in range(hi - lo):
        if cnt[a, indices[lo + i]] == 0:
            dec[a, 2 + nc] = i
            nc += 1
    all_occupied = nc == 0
    if all_occupied:
        for i in range(hi - lo):
            dec[a, 2 + i] = i
        nc = hi - lo
    dec[a, 0] = c
    dec[a, 1] = nc
    if nc == 1:  # H_norm stays the previous decision's
        return indices[lo + dec[a, 2]]
    pr = buf[0]
    for j in range(nc):
        w = indices[lo + dec[a, 2 + j]]
        second = 0.0
        if not all_occupied and indptr[w + 1] - indptr[w] > 1:
            for q in range(indptr[w], indptr[w + 1]):
                u = indices[q]
                if cnt[a, u] == 0:
                    cu = current_average(last, count, avg, fs, fork, a, u)
                    if cu > second:
                        second = cu
        cw = current_average(last, count, avg, fs, fork, a, w)
        pr[j] = cw if second <= 0.001 else w1 * cw + (1.0 - w1) * second
    total = builtin_sum(pr, nc, COMPENSATED_SUM)
    if total <= 0.001:
        for j in range(nc):
            pr[j] = 1.0 / nc
    else:
        for j in range(nc):
            pr[j] = pr[j] / total
    hs = fs[a, HSUM]
    for j in range(nc):
        pr[j] = pr[j] * (h[a, lo + dec[a, 2 + j]] / hs)
    best = pr[0]
    for j in range(1, nc):
        if pr[j] > best:
            best = pr[j]
    chosen = -1
    for j in range(nc):
        if pr[j] == best:
            i = dec[a, 2 + j]
            if chosen < 0 or costs[lo + i] <= costs[lo + chosen]:
                chosen = i
    fs[a, HNORM] = normalised_entropy(pr, nc)
    return indices[lo + chosen]


@njit(cache=True, nogil=True)
def normalised_entropy(post, k):
    """``cbls.normalised_entropy`` of ``post[:k]``."""
    total = builtin_sum(post, k, COMPENSATED_SUM)
    if not total > 0.0:
        return 1.0
    hh = 0.0
    for j in range(k):
        p = post[j] / total
        if p > 0.0:
            hh -= p * math.log2(p)
    eq = 1.0 / k
    h_max = -(k * (eq * math.log2(eq)))
    x = hh / h_max
    return x if x < 1.0 else 1.0
