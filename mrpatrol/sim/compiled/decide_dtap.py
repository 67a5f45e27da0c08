"""DTAP's less frequent steps for the compiled engine (:mod:`mrpatrol.strategies.dtap`,
baselines.md §12); the hot ones (select, bids, messages) are written out in
:mod:`.kernel_dtap`, where numba does not pay reference counts on array arguments.

Each function is one method of :class:`~mrpatrol.strategies.dtap.DTAP` on robot ``a``'s
rows of the team's state arrays, with the same float operations in the same order: the
centre of :meth:`DTAP.recompute_center` and the mean and standard deviation of
:meth:`DTAP.greedy` are numpy's pairwise sums (:func:`pairwise_sum`), so that a
non-integral cost or an idleness estimate sums to the very same float.

Per-robot integers live in ``ri[a, R_*]``, floats in ``rf[a, F_*]``; per-vertex state in
``(k, n)`` arrays: ``last`` (the :class:`~mrpatrol.strategies.dta_common.SharedIdleness`
last-reset times), ``bval``/``bhold`` (the bid table), ``tasks``, ``marked`` and the dirty
set (``dflag`` and the list ``dlist``: :meth:`DTAP.refresh_tasks` depends only on which
vertices are dirty, so a vertex is listed once).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: DTAP's "no bid" value and holder (mrpatrol.strategies.dtap.NO_BID / NOBODY; checked by the tests)
NO_BID = 999999.0
NOBODY = -1
#: patrolling_sim's Int16 fields (mrpatrol.strategies.dta_common; checked by the tests)
INT16_MAX = 32767
INT16_OVERFLOW = 32000
#: numpy's pairwise-summation block (PW_BLOCKSIZE in numpy's loops_utils)
PW_BLOCK = 128

# per-robot integers
R_CUR, R_NEXT, R_NN, R_CENTER, R_NTASKS, R_NMARKED, R_DCOUNT, R_AUC, R_ORIGIN, R_VERTEX, \
    R_STARTED, R_WAKE = range(12)
N_R = 12
# per-robot floats
F_DEADLINE, = range(1)
N_RF = 1
#: message kinds: task request, bid, idleness vector
K_TR, K_BID, K_IDL = 0, 1, 2


@njit(cache=True, nogil=True)
def _pw_block(x, lo, n):
    """numpy's pairwise sum of ``x[lo:lo+n]`` for n ≤ 128: one pass, 8 accumulators."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += x[i]
        return res
    r0, r1, r2, r3 = x[lo], x[lo + 1], x[lo + 2], x[lo + 3]
    r4, r5, r6, r7 = x[lo + 4], x[lo + 5], x[lo + 6], x[lo + 7]
    i = 8
    m = n - n % 8
    while i < m:
        j = lo + i
        r0 += x[j]
        r1 += x[j + 1]
        r2 += x[j + 2]
        r3 += x[j + 3]
        r4 += x[j + 4]
        r5 += x[j + 5]
        r6 += x[j + 6]
        r7 += x[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += x[lo + i]
        i += 1
    return res


#: the longest run :func:`pairwise_sum` adds (far above the dense-matrix limit of 2,048)
PW_MAX = 1 << 20


@njit(cache=True, nogil=True)
def pairwise_sum(x, lo, n):
    """``x[lo:lo+n].sum()`` as numpy adds float64: runs of at most 128 in one pass of 8
    accumulators, longer ones split into a first part of a multiple of 8 (about half) and
    the rest, the two sums added. Iterative (numba's cache does not load recursive
    functions reliably): a post-order walk with a stack of parts and one of sums."""
    if n <= PW_BLOCK:
        return _pw_block(x, lo, n)
    if n > PW_MAX:
        raise ValueError("pairwise_sum: run longer than PW_MAX")
    plo = np.empty(64, dtype=np.int64)
    pn = np.empty(64, dtype=np.int64)
    pdone = np.zeros(64, dtype=np.bool_)
    sums = np.empty(64)
    top, ns = 0, 0
    plo[0], pn[0], pdone[0] = lo, n, False
    top = 1
    while top > 0:
        top -= 1
        a, m, done = plo[top], pn[top], pdone[top]
        if m <= PW_BLOCK:
            sums[ns] = _pw_block(x, a, m)
            ns += 1
        elif done:  # both halves summed: add them
            ns -= 1
            sums[ns - 1] = sums[ns - 1] + sums[ns]
        else:
            m2 = m // 2
            m2 -= m2 % 8
            pdone[top] = True
            plo[top + 1], pn[top + 1], pdone[top + 1] = a + m2, m - m2, False  # the rest, second
            plo[top + 2], pn[top + 2], pdone[top + 2] = a, m2, False  # the first part, first
            top += 3
    return sums[0]


@njit(cache=True, nogil=True)
def recompute_center(ri, tasks, costs, held, cand, buf, a):
    """``DTAP.recompute_center``: the candidate (current vertex, then held vertices other
    than the old centre, by id) with the smallest pairwise sum of costs to the held ones."""
    n = tasks.shape[1]
    nh = 0
    for v in range(n):
        if tasks[a, v]:
            held[nh] = v
            nh += 1
    cur = ri[a, R_CUR]
    if nh == 0:
        ri[a, R_CENTER] = cur
        return
    center = ri[a, R_CENTER]
    nc = 1
    cand[0] = cur
    for i in range(nh):
        if held[i] != center:
            cand[nc] = held[i]
            nc += 1
    best, best_sum = cand[0], 0.0
    for c in range(nc):
        u = cand[c]
        for i in range(nh):
            buf[i] = costs[u, held[i]]
        s = pairwise_sum(buf, 0, nh)
        if c == 0 or s < best_sum:  # np.argmin: the first smallest
            best, best_sum = u, s
    ri[a, R_CENTER] = best


@njit(cache=True, nogil=True)
def encode(last, a, t, quantise, pool, slot):
    """``SharedIdleness.encode(t)`` into row ``slot`` of the flat ``pool``: seconds, as
    Int16 tenths or exact."""
    n = last.shape[1]
    for w in range(n):
        g = t - last[a, w]
        if quantise:
            q = np.floor(10.0 * g)
            if q > INT16_MAX:
                q = float(INT16_OVERFLOW)
            g = 0.1 * q
        pool[slot * n + w] = g


@njit(cache=True, nogil=True)
def idler_than_usual(last, g, a, v, t):
    """The idleness test of ``DTAP.greedy``: ``g(v) > mean g + 2·std g`` (numpy's sums)."""
    n = last.shape[1]
    for w in range(n):
        g[w] = t - last[a, w]
    mean = pairwise_sum(g, 0, n) / n
    gv = g[v]
    for w in range(n):
        d = g[w] - mean
        g[w] = d * d
    std = math.sqrt(pairwise_sum(g, 0, n) / n)
    return gv > mean + 2.0 * std


@njit(cache=True, nogil=True)
def release_silent(bval, bhold, heard, hhas, a, t, silence):
    """``DTAP.release_silent``: forget the bids of every robot not heard for ``silence`` s."""
    k, n = heard.shape[0], bval.shape[1]
    for r in range(k):
        if hhas[a, r] and t - heard[a, r] > silence:
            for w in range(n):
                if bhold[a, w] == r:
                    bhold[a, w] = NOBODY
                    bval[a, w] = NO_BID
            hhas[a, r] = False
