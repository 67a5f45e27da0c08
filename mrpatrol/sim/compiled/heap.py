"""The event heap of the compiled engine: parallel arrays ordered like the Python heap.

An entry is (time, key, payload) with ``key = class·2⁶¹ + agent·2⁴⁰ + seq``, so comparing
(time, key) is comparing the Python engine's ``(time, class, agent, seq)``: classes 0
(delivery) and 1 (arrival), agents below 2²¹, sequence numbers below 2⁴⁰.
"""

from __future__ import annotations

import numpy as np
from numba import njit

DELIVER, ARRIVE = 0, 1
CLASS_SHIFT, AGENT_SHIFT = 61, 40
SEQ_MASK = (1 << 40) - 1


@njit(cache=True, nogil=True)
def make_key(cls, agent, seq):
    return (cls << 61) | (agent << 40) | seq


@njit(cache=True, nogil=True)
def grow(ht, hk, hp, size):
    """The heap's arrays with twice the room (the caller calls this when ``size`` is
    their length, before :func:`push`)."""
    nt = np.empty(2 * size)
    nk = np.empty(2 * size, dtype=np.int64)
    npl = np.empty(2 * size, dtype=np.int64)
    nt[:size], nk[:size], npl[:size] = ht[:size], hk[:size], hp[:size]
    return nt, nk, npl


@njit(cache=True, nogil=True, inline="always")
def push(ht, hk, hp, size, t, key, payload):
    """Insert (room for it checked by the caller); the caller adds one to ``size``."""
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if t < ht[p] or (t == ht[p] and key < hk[p]):
            ht[i], hk[i], hp[i] = ht[p], hk[p], hp[p]
            i = p
        else:
            break
    ht[i], hk[i], hp[i] = t, key, payload


@njit(cache=True, nogil=True, inline="always")
def pop(ht, hk, hp, size):
    """Remove the smallest entry (the caller subtracts one from ``size``); returns it."""
    t, key, payload = ht[0], hk[0], hp[0]
    size -= 1
    if size > 0:
        lt, lk, lp = ht[size], hk[size], hp[size]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and (ht[c + 1] < ht[c] or (ht[c + 1] == ht[c] and hk[c + 1] < hk[c])):
                c += 1
            if ht[c] < lt or (ht[c] == lt and hk[c] < lk):
                ht[i], hk[i], hp[i] = ht[c], hk[c], hp[c]
                i = c
            else:
                break
        ht[i], hk[i], hp[i] = lt, lk, lp
    return t, key, payload


@njit(cache=True, nogil=True)
def heapify(ht, hk, hp, size):
    """Restore the heap order of the first ``size`` entries (after entries were filtered out
    in place): Floyd's bottom-up sift-down, the same comparisons as :func:`push` and :func:`pop`."""
    for i in range(size // 2 - 1, -1, -1):
        x_t, x_k, x_p = ht[i], hk[i], hp[i]
        c = i
        while True:
            ch = 2 * c + 1
            if ch >= size:
                break
            if ch + 1 < size and (ht[ch + 1] < ht[ch] or (ht[ch + 1] == ht[ch] and hk[ch + 1] < hk[ch])):
                ch += 1
            if ht[ch] < x_t or (ht[ch] == x_t and hk[ch] < x_k):
                ht[c], hk[c], hp[c] = ht[ch], hk[ch], hp[ch]
                c = ch
            else:
                break
        ht[c], hk[c], hp[c] = x_t, x_k, x_p
