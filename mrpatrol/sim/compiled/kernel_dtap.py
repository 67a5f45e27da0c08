"""The compiled event loop for DTAP: :class:`mrpatrol.sim.engine.Engine` running
:class:`~mrpatrol.strategies.dtap.DTAP` (decisions in :mod:`.decide_dtap`).

The same events in the same order as the Python engine: the t = 0 start (every robot's
visit and ``on_start``, then each first decision in id order), then heap entries
``(time, class, agent, seq)`` — deliveries, arrivals, then timers (``Strategy.wake_at``) —
and after every callback the same three steps as ``Engine._apply``: the robot's messages
go through the bus (:meth:`~mrpatrol.sim.engine.CommBus.send`: a FIFO outbox, so the
``BID`` answers to a task request are sent after the robot's own later messages; range at
send time, then loss per receiver or per message from the comm stream, then immediate
delivery or a delivery event per receiver), then its timers are scheduled, then it
departs (arrivals only: towards its goal by ``nhop``, the engine's next vertex —
the goal itself when the direct edge is a shortest path, else ``paths.next_hop`` —, or a
wait at its vertex until ``stay_until``, else :data:`~mrpatrol.sim.engine.STAY_SECONDS`).
Idleness vectors are snapshots in a pool of rows, freed when their last delivery is done.
Robot fails (no sign-off) as in :func:`mrpatrol.sim.compiled.kernel._fail`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mrpatrol.sim.compiled import decide_dtap as D
from mrpatrol.sim.compiled.heap import ARRIVE, DELIVER, grow, make_key, pop, push
from mrpatrol.sim.compiled.kernel import STAY_SECONDS, _arc, _fail, _grow_f, _position
from mrpatrol.sim.compiled.rng import mt_random

TIMER = 2  # mrpatrol.sim.engine.TIMER (checked by the tests)
# indices into fpar / ipar
F_SPEED, F_DURATION, F_LOSS, F_RANGE2, F_DELAY, F_TIMEOUT, F_THETA, F_GAIN, F_INIT, F_SILENCE = range(10)
N_F = 10
I_PER_MESSAGE, I_HAS_RANGE, I_REPLACE, I_QUANTISE, I_LEARN_PASSES, I_HAS_SILENCE = range(6)
N_I = 6
#: the steps of a callback (see the loop)
OP_DONE, OP_FIRST, OP_DUE, OP_AFTER = range(4)


@njit(cache=True, nogil=True)
def run_dtap(indptr, indices, lengths, positions, nhop, costs, hops, hop_term,
             starts, mt, fpar, ipar, fail_t, fail_r, cap):
    """Run one DTAP scenario; returns the visit, leg and message-count arrays of its Trace."""
    n = len(indptr) - 1
    k = len(starts)
    speed, duration = fpar[F_SPEED], fpar[F_DURATION]
    loss, range2, delay = fpar[F_LOSS], fpar[F_RANGE2], fpar[F_DELAY]
    timeout, theta, gain, silence = fpar[F_TIMEOUT], fpar[F_THETA], fpar[F_GAIN], fpar[F_SILENCE]
    per_message, has_range = ipar[I_PER_MESSAGE] != 0, ipar[I_HAS_RANGE] != 0
    replace, quantise = ipar[I_REPLACE] != 0, ipar[I_QUANTISE] != 0
    learn_passes, has_silence = ipar[I_LEARN_PASSES] != 0, ipar[I_HAS_SILENCE] != 0
    solo = k == 1

    # ---- per-robot strategy state (decide_dtap)
    last = np.full((k, n), -fpar[F_INIT])
    bval = np.full((k, n), D.NO_BID)
    bhold = np.full((k, n), D.NOBODY, dtype=np.int64)
    tasks = np.zeros((k, n), dtype=np.bool_)
    marked = np.zeros((k, n), dtype=np.bool_)
    dflag = np.zeros((k, n), dtype=np.bool_)
    dlist = np.zeros((k, n), dtype=np.int64)
    ri = np.zeros((k, D.N_R), dtype=np.int64)
    rf = np.zeros((k, D.N_RF))
    wake = np.zeros(4)  # the timers robot a asked for in its callback (at most 2)
    heard = np.zeros((k, k))
    hhas = np.zeros((k, k), dtype=np.bool_)
    g = np.empty(n)
    held = np.empty(n, dtype=np.int64)
    cand = np.empty(n + 1, dtype=np.int64)
    buf = np.empty(n)
    # the outbox of one send (the callback's messages, then the BID answers)
    qcap = 4 * k + 16
    qi = np.empty((qcap, 4), dtype=np.int64)
    qf = np.empty(qcap)
    # idleness vectors: rows of ``pool``, refcounted by pending deliveries
    pcap = 4
    pool = np.empty(pcap * n)
    pref = np.zeros(pcap, dtype=np.int64)
    pfree = np.empty(pcap, dtype=np.int64)  # the free rows, a stack
    for j in range(pcap):
        pfree[j] = pcap - 1 - j
    npfree = pcap
    # ---- the engine's state
    goal = starts.copy()
    leg = np.zeros((k, 6))
    for a in range(k):
        leg[a, 2], leg[a, 3] = positions[starts[a], 0], positions[starts[a], 1]
        leg[a, 4], leg[a, 5] = positions[starts[a], 0], positions[starts[a], 1]
    rbuf = np.empty(k, dtype=np.int64)
    alive = np.ones(k, dtype=np.bool_)
    ndead = 0
    nfail, nf = len(fail_t), 0
    lastleg = np.full(k, -1, dtype=np.int64)
    sent = np.zeros(k, dtype=np.int64)
    delivered = np.zeros(k, dtype=np.int64)
    lost = np.zeros(k, dtype=np.int64)
    # ---- outputs (grown by doubling)
    vt = np.empty(cap)
    va = np.empty(cap, dtype=np.int32)
    vv = np.empty(cap, dtype=np.int32)
    vg = np.empty(cap, dtype=np.bool_)
    nv = 0
    la = np.empty(cap, dtype=np.int32)
    ls = np.empty(cap)
    le = np.empty(cap)
    lf = np.empty(cap, dtype=np.int32)
    lt = np.empty(cap, dtype=np.int32)
    nl = 0
    # delayed messages: sender (column 0, as kernel._fail reads it), kind, vertex, slot; value
    mcap = 16
    msg = np.empty((mcap, 4), dtype=np.int64)
    mval = np.empty(mcap)
    nm = 0
    # ---- the heap
    hcap = 2 * k + 16
    ht = np.empty(hcap)
    hk = np.empty(hcap, dtype=np.int64)
    hp = np.empty(hcap, dtype=np.int64)
    hsize = 0
    seq = 1  # the start event took 1

    # ---- world events at t = 0 come before the start
    while nf < nfail and fail_t[nf] <= 0.0:
        alive[fail_r[nf]] = False
        ndead += 1
        nf += 1
    # ---- t = 0: visits, on_start (current vertex and centre)
    for a in range(k):
        if not alive[a]:
            continue
        if nv == len(vt):
            vt, va, vv, vg = _grow_f(vt, nv), _grow_f(va, nv), _grow_f(vv, nv), _grow_f(vg, nv)
        vt[nv], va[nv], vv[nv], vg[nv] = 0.0, a, starts[a], True
        nv += 1
    for a in range(k):
        if alive[a]:
            ri[a, D.R_CUR] = starts[a]
            ri[a, D.R_CENTER] = starts[a]
            ri[a, D.R_NEXT] = -1
            ri[a, D.R_NN] = -1
    t = 0.0
    start_i = 0
    a, v, at_goal = 0, -1, False
    s, kind, mv, slot, value, nr = 0, 0, 0, 0, 0.0, 0
    while True:
        # ------------------------------------------------ the next event
        arrival = False
        deliver = False
        op = OP_DONE
        qt = 0
        stay = 0.0
        if start_i < k:  # the first decisions, in id order
            a = start_i
            v = starts[a]
            start_i += 1
            if not alive[a]:
                continue
            arrival = True
            at_goal = True
        else:
            if nf < nfail and fail_t[nf] <= duration and (hsize == 0 or fail_t[nf] <= ht[0]):
                r = fail_r[nf]  # a world event: before everything else of its instant
                hsize = _fail(r, fail_t[nf], ht, hk, hp, hsize, msg, lost, le, lf, lt, lastleg)
                alive[r] = False
                ndead += 1
                nf += 1
                continue
            if hsize == 0:
                break
            t, key, payload = pop(ht, hk, hp, hsize)
            if t > duration:
                break
            hsize -= 1
            a = (key >> 40) & ((1 << 21) - 1)
            cls = key >> 61
            if cls == DELIVER:  # one copy of a delayed message, delivered below
                s, kind, mv, slot = msg[payload, 0], msg[payload, 1], msg[payload, 2], msg[payload, 3]
                value = mval[payload]
                delivered[s] += 1
                rbuf[0] = a
                nr = 1
                deliver = True
            elif cls == TIMER:
                op = OP_DUE
            else:
                arrival = True
                v = payload
                at_goal = v == goal[a]
                if nv == len(vt):
                    vt, va, vv, vg = _grow_f(vt, nv), _grow_f(va, nv), _grow_f(vv, nv), _grow_f(vg, nv)
                vt[nv], va[nv], vv[nv], vg[nv] = t, a, v, at_goal
                nv += 1
        # ------------------------------------------------ DTAP.on_pass / on_arrival / on_timer
        if arrival:
            if not at_goal:
                if learn_passes:
                    last[a, v] = t
            else:
                op = OP_FIRST
        while op != OP_DONE:  # the callback's steps; each may start an auction or offer again
            org = -1  # >= 0: DTAP.start_auction(org) below
            offer_org = -1  # >= 0: DTAP._offer(offer_org) below
            if op == OP_FIRST:  # the first decision: an auction at the start vertex
                op = OP_DUE
                if not ri[a, D.R_STARTED] and not ri[a, D.R_AUC] and ri[a, D.R_NEXT] < 0:
                    org = v
            elif op == OP_DUE:  # DTAP._due, then DTAP.settle
                op = OP_AFTER if arrival else OP_DONE
                if ri[a, D.R_AUC] and t >= rf[a, D.F_DEADLINE]:
                    w, o = ri[a, D.R_VERTEX], ri[a, D.R_ORIGIN]
                    if bhold[a, w] == a:
                        changed = False  # DTAP.refresh_tasks
                        for j in range(ri[a, D.R_DCOUNT]):
                            x_v = dlist[a, j]
                            dflag[a, x_v] = False
                            mine_w = bhold[a, x_v] == a
                            if tasks[a, x_v] != mine_w:
                                tasks[a, x_v] = mine_w
                                ri[a, D.R_NTASKS] += 1 if mine_w else -1
                                changed = True
                        ri[a, D.R_DCOUNT] = 0
                        if changed:
                            D.recompute_center(ri, tasks, costs, held, cand, buf, a)
                        won = True
                    else:  # DTAP.greedy: adjacent, claimed by nobody at 0, idler than usual
                        won = hops[o, w] <= 1 and bval[a, w] != 0 and D.idler_than_usual(last, g, a, w, t)
                    if won:  # DTAP._won
                        ri[a, D.R_AUC] = 0
                        ri[a, D.R_NN if ri[a, D.R_STARTED] else D.R_NEXT] = w
                    else:
                        offer_org = o
            else:  # OP_AFTER: wait for the auction, or set off to the next goal
                op = OP_DONE
                if ri[a, D.R_AUC]:
                    stay = rf[a, D.F_DEADLINE]  # wait here until the auction ends
                    goal[a] = v
                else:
                    if ri[a, D.R_STARTED]:
                        last[a, ri[a, D.R_CUR]] = t  # quirk: zeroes the vertex just left
                        ri[a, D.R_CUR] = v
                        ri[a, D.R_NEXT] = ri[a, D.R_NN]
                        last[a, ri[a, D.R_NEXT]] = t  # claim it
                    ri[a, D.R_STARTED] = 1
                    if not solo:  # broadcast the idleness vector
                        if npfree == 0:  # every row in flight: twice the rows, the new ones free
                            pool = _grow_f(pool, pcap * n)
                            pref = _grow_f(pref, pcap)
                            pfree = _grow_f(pfree, pcap)
                            for j in range(pcap):
                                pref[pcap + j] = 0
                                pfree[j] = 2 * pcap - 1 - j
                            npfree = pcap
                            pcap *= 2
                        npfree -= 1
                        slot = pfree[npfree]
                        D.encode(last, a, t, quantise, pool, slot)
                        qi[qt, 0], qi[qt, 1], qi[qt, 2], qi[qt, 3] = a, D.K_IDL, -1, slot
                        qf[qt] = 0.0
                        qt += 1
                    org = ri[a, D.R_NEXT]
                    goal[a] = org
            if org >= 0:  # DTAP.start_auction: release the silent, zero g(current), marks
                if has_silence:
                    D.release_silent(bval, bhold, heard, hhas, a, t, silence)
                cur = ri[a, D.R_CUR]
                last[a, cur] = t
                for w in range(n):
                    marked[a, w] = False
                marked[a, cur] = True
                ri[a, D.R_NMARKED] = 1
                if not marked[a, org]:
                    marked[a, org] = True
                    ri[a, D.R_NMARKED] += 1
                offer_org = org
            if offer_org >= 0:  # DTAP._offer: select (the first best utility), bid, timer, TR
                if ri[a, D.R_NMARKED] == n:
                    for w in range(n):
                        marked[a, w] = False
                    marked[a, ri[a, D.R_CUR]] = True
                    ri[a, D.R_NMARKED] = 1
                best, bestx = 0, 0.0
                for w in range(n):
                    x = t - last[a, w]
                    if theta != 1.0:
                        x *= theta
                    x += hop_term[offer_org, w]
                    if marked[a, w]:
                        x += -np.inf
                    if w == 0 or x > bestx:
                        best, bestx = w, x
                if not bestx > -np.inf:
                    best = offer_org  # nothing left to offer: repeat the goal
                if not marked[a, best]:
                    marked[a, best] = True
                    ri[a, D.R_NMARKED] += 1
                if best == ri[a, D.R_NEXT] or best == ri[a, D.R_NN]:  # DTAP.bid
                    b = 0.0
                else:
                    b = costs[ri[a, D.R_CENTER], best] * (1 + ri[a, D.R_NTASKS])
                bval[a, best] = b  # DTAP.force_bid
                bhold[a, best] = a
                if not dflag[a, best]:
                    dflag[a, best] = True
                    dlist[a, ri[a, D.R_DCOUNT]] = best
                    ri[a, D.R_DCOUNT] += 1
                x = 1.0 + 0.1 * ri[a, D.R_NTASKS]
                wait = x if x < timeout else timeout
                ri[a, D.R_AUC] = 1
                ri[a, D.R_ORIGIN] = offer_org
                ri[a, D.R_VERTEX] = best
                rf[a, D.F_DEADLINE] = t + wait
                wake[ri[a, D.R_WAKE]] = t + wait
                ri[a, D.R_WAKE] += 1
                if not solo:
                    if quantise:
                        b = float(D.INT16_OVERFLOW) if not b < D.INT16_MAX + 1 else float(int(b))
                    qi[qt, 0], qi[qt, 1], qi[qt, 2], qi[qt, 3] = a, D.K_TR, best, -1
                    qf[qt] = b
                    qt += 1
        # ------------------------------------------------ deliveries, then CommBus.send of the outbox, FIFO
        qh = 0
        while True:
            if deliver:  # message (s, kind, mv, value, slot) to rbuf[:nr]: DTAP.on_message
                for i in range(nr):
                    r = rbuf[i]
                    heard[r, s] = t
                    hhas[r, s] = True
                    if kind == D.K_IDL:  # SharedIdleness.receive: last = max(last, t - seconds)
                        for w in range(n):
                            x, y = last[r, w], t - pool[slot * n + w]
                            last[r, w] = x if x >= y else y
                        continue
                    # DTAP.update_bid (BID) / answer_request (TR), written out: the hot path
                    stored, needed = bval[r, mv], gain * value
                    if stored > needed or (stored == needed and (replace or s < bhold[r, mv])):
                        bval[r, mv] = value
                        bhold[r, mv] = s
                        if not dflag[r, mv]:
                            dflag[r, mv] = True
                            dlist[r, ri[r, D.R_DCOUNT]] = mv
                            ri[r, D.R_DCOUNT] += 1
                    if ri[r, D.R_DCOUNT] > 0:  # DTAP.refresh_tasks
                        changed = False
                        for j in range(ri[r, D.R_DCOUNT]):
                            w = dlist[r, j]
                            dflag[r, w] = False
                            mine_w = bhold[r, w] == r
                            if tasks[r, w] != mine_w:
                                tasks[r, w] = mine_w
                                ri[r, D.R_NTASKS] += 1 if mine_w else -1
                                changed = True
                        ri[r, D.R_DCOUNT] = 0
                        if changed:
                            D.recompute_center(ri, tasks, costs, held, cand, buf, r)
                    if kind == D.K_BID:
                        continue
                    if mv == ri[r, D.R_NEXT] or mv == ri[r, D.R_NN]:
                        mine = 0.0
                    else:
                        mine = costs[ri[r, D.R_CENTER], mv] * (1 + ri[r, D.R_NTASKS])
                    stored, needed = bval[r, mv], gain * mine
                    if stored > needed or (stored == needed and (replace or r < bhold[r, mv])):
                        bval[r, mv] = mine
                        bhold[r, mv] = r
                        # refresh_tasks of the dirty set {mv} (the one above emptied it)
                        if not tasks[r, mv]:
                            tasks[r, mv] = True
                            ri[r, D.R_NTASKS] += 1
                            D.recompute_center(ri, tasks, costs, held, cand, buf, r)
                    if bhold[r, mv] == r:  # the holder announces its bid
                        x = bval[r, mv]
                        if quantise:
                            x = float(D.INT16_OVERFLOW) if not x < D.INT16_MAX + 1 else float(int(x))
                        qi[qt, 0], qi[qt, 1], qi[qt, 2], qi[qt, 3] = r, D.K_BID, mv, -1
                        qf[qt] = x
                        qt += 1
                if kind == D.K_IDL:
                    pref[slot] -= nr
                    if pref[slot] == 0:  # its last copy: the row is free again
                        pfree[npfree] = slot
                        npfree += 1
                deliver = False
            if qh == qt:
                break
            s, kind, mv, slot = qi[qh, 0], qi[qh, 1], qi[qh, 2], qi[qh, 3]
            value = qf[qh]
            qh += 1
            sent[s] += 1
            nr = 0
            for r in range(k):
                if r != s and alive[r]:
                    rbuf[nr] = r
                    nr += 1
            lost[s] += ndead  # failed robots: never receivers, counted as lost
            if has_range:
                sx, sy = _position(leg, s, t)
                kept = 0
                for i in range(nr):
                    x, y = _position(leg, rbuf[i], t)
                    dx, dy = x - sx, y - sy
                    if dx * dx + dy * dy <= range2:
                        rbuf[kept] = rbuf[i]
                        kept += 1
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
            if kind == D.K_IDL:
                pref[slot] += nr  # copies pending (delivered now, or delivery events)
                if nr == 0:
                    pfree[npfree] = slot
                    npfree += 1
            if delay == 0.0:
                delivered[s] += nr
                deliver = nr > 0
            elif nr > 0:
                if nm == mcap:
                    msg2 = np.empty((2 * mcap, 4), dtype=np.int64)
                    msg2[:mcap] = msg
                    msg = msg2
                    mval = _grow_f(mval, mcap)
                    mcap *= 2
                msg[nm, 0], msg[nm, 1], msg[nm, 2], msg[nm, 3] = s, kind, mv, slot
                mval[nm] = value
                when = t + delay
                for i in range(nr):
                    seq += 1
                    if hsize == len(ht):
                        ht, hk, hp = grow(ht, hk, hp, hsize)
                    push(ht, hk, hp, hsize, when, make_key(DELIVER, rbuf[i], seq), nm)
                    hsize += 1
                nm += 1
        # ------------------------------------------------ Engine._take_wakeups
        for j in range(ri[a, D.R_WAKE]):
            seq += 1
            if hsize == len(ht):
                ht, hk, hp = grow(ht, hk, hp, hsize)
            push(ht, hk, hp, hsize, wake[j], make_key(TIMER, a, seq), 0)
            hsize += 1
        ri[a, D.R_WAKE] = 0
        if not arrival:
            continue
        # ------------------------------------------------ depart (Engine._motion)
        gl = goal[a]
        seq += 1
        if gl == v:
            if hsize == len(ht):
                ht, hk, hp = grow(ht, hk, hp, hsize)
            push(ht, hk, hp, hsize, stay if stay > t else t + STAY_SECONDS, make_key(ARRIVE, a, seq), v)
            hsize += 1
            continue
        nxt = nhop[v, gl]
        arc = _arc(v, nxt, indptr, indices)
        t1 = t + lengths[arc] / speed
        if hsize == len(ht):
            ht, hk, hp = grow(ht, hk, hp, hsize)
        push(ht, hk, hp, hsize, t1, make_key(ARRIVE, a, seq), nxt)
        hsize += 1
        if nl == len(la):
            la, ls, le, lf, lt = (_grow_f(la, nl), _grow_f(ls, nl), _grow_f(le, nl), _grow_f(lf, nl),
                                  _grow_f(lt, nl))
        la[nl], ls[nl], le[nl], lf[nl], lt[nl] = a, t, t1, v, nxt
        lastleg[a] = nl
        nl += 1
        if has_range:
            leg[a, 0], leg[a, 1] = t, t1
            leg[a, 2], leg[a, 3] = positions[v, 0], positions[v, 1]
            leg[a, 4], leg[a, 5] = positions[nxt, 0], positions[nxt, 1]
    return (vt[:nv].copy(), va[:nv].copy(), vv[:nv].copy(), vg[:nv].copy(), la[:nl].copy(),
            ls[:nl].copy(), le[:nl].copy(), lf[:nl].copy(), lt[:nl].copy(), sent, delivered, lost)
