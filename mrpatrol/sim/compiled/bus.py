"""``CommBus._route``'s filters for one broadcast of the rare kinds (a sign-off).

The receivers are in a buffer (alive robots other than the sender, in id order); the
filters run in the engine's order — range at send time from the current legs, the radio
model (:mod:`.radio`), then the bus's loss drawn per receiver or once per message — and
each copy they drop is counted as lost. The kernel's intention broadcast, one per
decision, repeats :func:`filter_copies`'s body inline on purpose: calling it, even with
``inline="always"``, made a lossy 6 h DIAG_floor1 MNS run 10 % slower. Keep the two in step.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mrpatrol.sim.compiled.heap import DELIVER, grow, make_key, push
from mrpatrol.sim.compiled.radio import radio_filter
from mrpatrol.sim.compiled.rng import mt_random


@njit(cache=True, nogil=True, inline="always")
def _position(leg, a, t):
    t0, t1 = leg[a, 0], leg[a, 1]
    if t >= t1:
        return leg[a, 4], leg[a, 5]
    f = (t - t0) / (t1 - t0)
    return leg[a, 2] + f * (leg[a, 4] - leg[a, 2]), leg[a, 3] + f * (leg[a, 5] - leg[a, 3])


@njit(cache=True, nogil=True)
def grow_msg(msg, rows):
    """The delayed-message table (``rows`` of them, all full) with twice the rows."""
    msg2 = np.empty((2 * rows, 4), dtype=np.int64)
    msg2[:rows] = msg
    return msg2


@njit(cache=True, nogil=True)
def recipients(s, kcur, alive, rbuf):
    """The broadcast's receivers: robots below ``kcur`` (those that exist yet), alive, not ``s``."""
    nr = 0
    for r in range(kcur):
        if r != s and alive[r]:
            rbuf[nr] = r
            nr += 1
    return nr


@njit(cache=True, nogil=True)
def filter_copies(s, t, rbuf, nr, lost, has_range, range2, leg, loss, per_message, mt,
                  radio_i, radio_f, radio_mt, radio_gs, radio_n):
    """Range, radio model and loss on the receivers ``rbuf[:nr]`` of sender ``s``'s message
    at ``t``; the survivors stay in order at the front of ``rbuf``. Returns how many."""
    if has_range:
        sx, sy = _position(leg, s, t)
        kept = np.int64(0)
        for i in range(nr):
            x, y = _position(leg, rbuf[i], t)
            dx, dy = x - sx, y - sy
            if dx * dx + dy * dy <= range2:
                rbuf[kept] = rbuf[i]
                kept += 1
        lost[s] += nr - kept
        nr = kept
    if radio_i[0] != 0 and nr > 0:
        kept = radio_filter(s, t, rbuf, nr, leg, radio_i, radio_f, radio_mt, radio_gs, radio_n)
        lost[s] += nr - kept
        nr = kept
    if loss > 0.0 and nr > 0:
        n0 = nr
        if per_message:
            if mt_random(mt) < loss:
                nr = 0
        else:
            kept = 0
            for i in range(n0):
                if mt_random(mt) >= loss:
                    rbuf[kept] = rbuf[i]
                    kept += 1
            nr = kept
        lost[s] += n0 - nr
    return nr


@njit(cache=True, nogil=True)
def broadcast(s, t, kcur, alive, ndead, rbuf, sent, lost, ideal, has_range, range2, leg, loss, per_message,
              mt, radio_i, radio_f, radio_mt, radio_gs, radio_n):
    """A broadcast of robot ``s`` at ``t`` counted as sent, its receivers in ``rbuf`` (the
    failed robots counted as lost) filtered by the comm model; returns how many are left."""
    sent[s] += 1
    nr = recipients(s, kcur, alive, rbuf)
    lost[s] += ndead
    if not ideal:
        nr = filter_copies(s, t, rbuf, nr, lost, has_range, range2, leg, loss, per_message, mt,
                           radio_i, radio_f, radio_mt, radio_gs, radio_n)
    return nr


@njit(cache=True, nogil=True)
def schedule(t, delay, rbuf, nr, ht, hk, hp, hsize, msg, nm, seq, c0, c1, c2, c3):
    """A delayed broadcast: the row ``(c0, c1, c2, c3)`` of the message table and one
    delivery event at ``t + delay`` per receiver in ``rbuf[:nr]`` (nothing without receivers).
    Returns the heap, its size, the message table, its rows and ``seq``."""
    if nr == 0:
        return ht, hk, hp, hsize, msg, nm, seq
    if nm == len(msg):
        msg = grow_msg(msg, nm)
    msg[nm, 0], msg[nm, 1], msg[nm, 2], msg[nm, 3] = c0, c1, c2, c3
    for i in range(nr):
        seq += 1
        if hsize == len(ht):
            ht, hk, hp = grow(ht, hk, hp, hsize)
        push(ht, hk, hp, hsize, t + delay, make_key(DELIVER, rbuf[i], seq), nm)
        hsize += 1
    return ht, hk, hp, hsize, msg, nm + 1, seq


@njit(cache=True, nogil=True)
def sign_off(r, t, kcur, alive, ndead, rbuf, sent, delivered, lost, ideal, has_range, range2, leg, loss,
             per_message, mt, radio_i, radio_f, radio_mt, radio_gs, radio_n, delay, lone, heard,
             ht, hk, hp, hsize, msg, nm, seq):
    """Robot ``r``'s ``leaving`` broadcast at ``t`` (``OpenWorld._fail`` with ``announce``):
    counted, filtered and delivered (or scheduled: a row ``(r, -1, -1, -1)`` of the delayed
    messages) like an intention, with nothing for the receivers to apply but a non-empty
    inbox (``heard``). Returns the heap, its size, the message table, its rows and ``seq``."""
    nr = broadcast(r, t, kcur, alive, ndead, rbuf, sent, lost, ideal, has_range, range2, leg, loss,
                   per_message, mt, radio_i, radio_f, radio_mt, radio_gs, radio_n)
    if delay == 0.0:
        delivered[r] += nr
        if lone:
            for i in range(nr):
                heard[rbuf[i]] = True
        return ht, hk, hp, hsize, msg, nm, seq
    return schedule(t, delay, rbuf, nr, ht, hk, hp, hsize, msg, nm, seq, r, -1, -1, -1)
