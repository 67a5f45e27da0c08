"""The compiled event loop: :class:`mrpatrol.sim.engine.Engine` for the supported runs.

The same events in the same order — the t = 0 start (every robot's visit, ``on_start``,
then each first decision in id order), then heap entries ``(time, class, agent, seq)``
with deliveries before arrivals — and the same bus (:class:`~mrpatrol.sim.engine.CommBus`:
the ideal broadcast, else range at send time, then loss drawn per receiver or once per
message from the comm stream, then immediate or delayed delivery). Robots move as in
``Engine._motion``: a goal that is a neighbour is reached along the direct edge when that
edge is a shortest path, else by the engine's next hops (:func:`next_step`); a goal equal
to the current vertex waits :data:`~mrpatrol.sim.engine.STAY_SECONDS`.
"""

from __future__ import annotations

import numpy as np
from numba import literally, njit

from mrpatrol.sim.compiled import decide as D
from mrpatrol.sim.compiled import decide_cbls as DC
from mrpatrol.sim.compiled import decide_vns as V
from mrpatrol.sim.compiled import mapkernel as M
from mrpatrol.sim.compiled.bus import _position, grow_msg, sign_off
from mrpatrol.sim.compiled.decide import arc as _arc
from mrpatrol.sim.compiled.heap import ARRIVE, DELIVER, grow, heapify, make_key, pop, push
from mrpatrol.sim.compiled.pack import (
    CBLS,
    CR,
    F_BOUND,
    F_C0,
    F_C1,
    F_CB_H0,
    F_CB_HMAX,
    F_CB_HMIN,
    F_CB_W1,
    F_DELAY,
    F_DURATION,
    F_G1,
    F_G2,
    F_LOGK,
    F_LOSS,
    F_OB1,
    F_OB2,
    F_PENALTY,
    F_RANGE2,
    F_SLOPE,
    F_SPEED,
    F_TTL,
    F_VNS_MEAN_EDGE,
    F_VNS_POOR,
    F_VNS_POOR_MIN,
    F_VNS_SILENT,
    F_VNS_SLACK,
    I_ACT,
    I_CB_COUNTS,
    I_CB_FORK,
    I_HAS_RANGE,
    I_HAS_TTL,
    I_LONG,
    I_NORM_CURRENT,
    I_PER_MESSAGE,
    I_UNHEARD,
    I_VNS_TERRITORIES,
    LONG_ALWAYS,
    LONG_UNHEARD,
    MNS,
    RANDOM,
    SEBS,
    SUNS,
    VNS,
)
from mrpatrol.sim.compiled.radio import RADIO_PL, radio_filter
from mrpatrol.sim.compiled.rng import mt_random
from mrpatrol.sim.compiled.world import EV_FAIL_ANNOUNCE, EV_JOIN, EV_MAP

STAY_SECONDS = 1.0  # mrpatrol.sim.engine.STAY_SECONDS (checked by the tests)
START_BIAS = 0.1  # mrpatrol.strategies.shared_idleness.START_BIAS (checked by the tests)
#: above this many vertices the neural strategies' idlest vertex comes from recency lists
LRU_MIN_VERTICES = 256


@njit(cache=True, nogil=True, inline="always")
def next_step(v, gl, indptr, indices, direct, hop_keys, hop_vals, n):
    """``Engine._motion``'s next vertex from ``v`` towards goal ``gl`` and the arc to it."""
    k = _arc(v, gl, indptr, indices)
    if k >= 0 and direct[k]:
        return gl, k
    j = np.searchsorted(hop_keys, v * n + gl)
    nxt = hop_vals[j]
    return nxt, _arc(v, nxt, indptr, indices)


@njit(cache=True, nogil=True)
def _grow_f(a, n):
    b = np.empty(2 * n, a.dtype)
    b[:n] = a[:n]
    return b


@njit(cache=True, nogil=True)
def _fail(r, t, ht, hk, hp, hsize, msg, lost, le, lf, lt, lastleg):
    """``OpenWorld._fail`` without a sign-off: robot ``r``'s pending arrival and deliveries
    leave the heap (the deliveries count as lost), its current leg ends at ``t`` as a leg
    from its last vertex to itself. Returns the new heap size."""
    j = 0
    for i in range(hsize):
        if ((hk[i] >> 40) & ((1 << 21) - 1)) == r:
            if (hk[i] >> 61) == DELIVER:
                lost[msg[hp[i], 0]] += 1
            continue
        ht[j], hk[j], hp[j] = ht[i], hk[i], hp[i]
        j += 1
    heapify(ht, hk, hp, j)
    i = lastleg[r]
    if i >= 0 and le[i] > t:
        le[i] = t
        lt[i] = lf[i]
    return j


def kernel_variant(code: int, map_events: bool) -> int:
    """The :func:`run` variant a scenario needs: 1 for VNS or map events, else 0.

    Examples
    --------
    >>> kernel_variant(VNS, False), kernel_variant(VNS - 1, False), kernel_variant(VNS - 1, True)
    (1, 0, 1)
    """
    return 1 if code == VNS or map_events else 0


@njit(cache=True, nogil=True)
def _run(code, indptr, indices, lengths, positions, nbdist, direct, hop_keys, hop_vals, dmat,
        two_off, two_d, efeat, starts, mt, pcg, fpar, ipar, neurons, f1, f2, ecc, den, factors,
        fail_t, fail_r, ev_kind, radio_i, radio_f, radio_mt, radio_gs, radio_n, map_i, ms_indptr, ms_off,
        ms_indices, ms_lengths, ms_den, ms_nh, ms_dist, ms_par, ms_edges, cap, variant):
    """Run one scenario; returns the visit, leg and message-count arrays of its Trace.

    ``variant`` (:func:`kernel_variant`; a literal: :func:`run_static` / :func:`run_full` call
    this with a constant, so numba compiles one body per value and prunes the branches on
    it, and their callers' dispatch stays numba's fast path): 0 leaves out VNS and map
    events — their code is pruned, so
    static runs of the other strategies do not pay for it in machine-code size (loading the
    cached code) or in the loop —, 1 has everything. Each compiles, and is cached, on its
    first use.

    World events (:mod:`.world`): ``fail_t``, ``ev_kind``, ``fail_r`` (time, kind, robot or
    join vertex) in application order; the robots that join get ids from ``len(starts)``
    and rows of ``pcg`` after the initial team's. Radio model: :mod:`.radio`. Map events:
    the ``ms_*`` arrays of :mod:`.mapstates` (then ``indptr``, ``indices``, ``lengths``,
    ``den`` and the neural tables are working copies the kernel overwrites with each
    state's); ``ms_edges`` not empty: ``graph_knowledge="local"`` (each robot knows its own
    map state, learnt at departures, and its state is loaded before its callbacks)."""
    n = len(indptr) - 1
    k0 = len(starts)  # the initial team
    k = k0  # every robot of the run: the initial team and those that join
    for i in range(len(ev_kind)):
        if ev_kind[i] == EV_JOIN:
            k += 1
    kcur = k0  # robots that exist so far
    speed, duration = fpar[F_SPEED], fpar[F_DURATION]
    loss, range2, delay = fpar[F_LOSS], fpar[F_RANGE2], fpar[F_DELAY]
    per_message, has_range = ipar[I_PER_MESSAGE] != 0, ipar[I_HAS_RANGE] != 0
    has_ttl, norm_current = ipar[I_HAS_TTL] != 0, ipar[I_NORM_CURRENT] != 0
    long_mode, act = ipar[I_LONG], ipar[I_ACT]
    ttl, bound, penalty = fpar[F_TTL], fpar[F_BOUND], fpar[F_PENALTY]
    g1, g2, logk = fpar[F_G1], fpar[F_G2], fpar[F_LOGK]
    c0, c1, slope, ob1, ob2 = fpar[F_C0], fpar[F_C1], fpar[F_SLOPE], fpar[F_OB1], fpar[F_OB2]
    literally(variant)  # compiled per value, each called with a constant by its wrapper
    vns = False
    if variant == 1:  # pruned in variant 0 (numba's dead-branch pruning on literal arguments)
        vns = code == VNS
    neural = MNS <= code <= SUNS or vns  # MNS, SUNS or VNS
    cbls = code == CBLS
    messaging = neural or code == SEBS or cbls
    is_suns = code == SUNS
    has_radio = radio_i[0] != 0
    ideal = loss == 0.0 and not has_range and delay == 0.0 and not has_radio
    track_legs = has_range or radio_i[0] >= RADIO_PL  # positions at send time (path loss, LOS)
    # a lone neural robot goes long-range and sends nothing until it hears someone (a
    # robot joined): NeuralStrategy._always_long, cleared by a non-empty inbox at an arrival
    lone = neural and long_mode == LONG_ALWAYS
    always = np.zeros(k, dtype=np.bool_)
    always[0] = lone
    heard = np.zeros(k, dtype=np.bool_)
    unheard = ipar[I_UNHEARD] != 0  # long_range="no_intentions" (robots other than a lone one)

    # ---- per-robot state
    beliefs = code != RANDOM
    last = np.zeros((k if beliefs else 0, n))
    amin = np.full(k, -1, dtype=np.int64)
    # recency lists for the idlest vertex on large graphs (see decide.oldest_visit)
    lru = neural and not vns and n > LRU_MIN_VERTICES  # VNS's inference sets past visits
    link = np.zeros((k if lru else 0, n + 1, 2), dtype=np.int32)
    if lru:
        for a in range(k):
            for v in range(n + 1):
                link[a, v, 0] = v - 1 if v > 0 else n
                link[a, v, 1] = v + 1 if v < n else 0
    kk = k if messaging else 0
    intent = np.full((kk, k), -1, dtype=np.int64)
    cnt = np.zeros((kk, n), dtype=np.int32)
    deliv = np.full((kk, k), np.inf)
    sarc = np.full((kk, k), -1, dtype=np.int64)
    next_check = np.full(k, -np.inf if has_ttl else np.inf)
    inv_delta = np.ones(k)
    goal = np.empty(k, dtype=np.int64)
    for a in range(k0):
        goal[a] = starts[a]
    leg = np.zeros((k, 6))
    for a in range(k0):
        leg[a, 2], leg[a, 3] = positions[starts[a], 0], positions[starts[a], 1]
        leg[a, 4], leg[a, 5] = positions[starts[a], 0], positions[starts[a], 1]
    maxdeg = 1
    for v in range(n):
        if indptr[v + 1] - indptr[v] > maxdeg:
            maxdeg = indptr[v + 1] - indptr[v]
    scores = np.empty(maxdeg)
    # CBLS's statistics, weights and last decision (decide_cbls.make_state)
    fork, counts_reward = ipar[I_CB_FORK] != 0, ipar[I_CB_COUNTS] != 0
    w1, h_min, h_max = fpar[F_CB_W1], fpar[F_CB_HMIN], fpar[F_CB_HMAX]
    ccount, cavg, ch, cdec, cfs, cbuf = DC.make_state(k if cbls else 0, n, len(indices), maxdeg,
                                                      fpar[F_CB_H0])
    rbuf = np.empty(k, dtype=np.int64)
    # VNS (decide_vns): per receiver and sender the last heard (reached, next, time); G(v)
    kv = k if vns else 0
    heard_r = np.full((kv, kv), -1, dtype=np.int64)
    heard_g = np.full((kv, kv), -1, dtype=np.int64)
    heard_t = np.zeros((kv, kv))
    heard_l = np.zeros((kv, kv))  # the announced edge's length (VNS._missed)
    team = np.empty(n if vns else 0)
    vslack = fpar[F_VNS_SLACK]
    # VNS.poor_radio: per robot (heard, missed) announcements and its start time; the
    # territories (VNS._territory_step) ride in ms_off and the distances between their
    # centres in ms_par, both unused without map events
    vcounts = np.zeros((kv, 2), dtype=np.int64)
    t_start = np.zeros(k)
    vmean, vpoor, vpoor_min = fpar[F_VNS_MEAN_EDGE], fpar[F_VNS_POOR], fpar[F_VNS_POOR_MIN]
    vsilent, vterr = fpar[F_VNS_SILENT], ipar[I_VNS_TERRITORIES] != 0
    vparts = np.zeros((3, ms_par.shape[0] if vns else 0), dtype=np.bool_)  # decide_vns.inherit's scratch
    alive = np.ones(k, dtype=np.bool_)
    ndead = np.int64(0)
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
    # delayed messages: sender, reached, next, arc
    mcap = np.int64(16)
    msg = np.empty((mcap, 4), dtype=np.int64)
    nm = np.int64(0)
    # ---- the heap
    hcap = 2 * k + 16
    ht = np.empty(hcap)
    hk = np.empty(hcap, dtype=np.int64)
    hp = np.empty(hcap, dtype=np.int64)
    hsize = np.int64(0)  # typed, not a literal: each callee compiles once
    seq = np.int64(1)  # the start event took 1

    changed = False  # has the map changed (OpenWorld._motion, the closed-vertex guard)
    cur = 0  # the true map state
    local = False  # each robot's own map state (graph_knowledge="local" or "shared")
    if variant == 1:
        local = len(ms_edges) > 0
    share = local and ms_edges[0, 4] != 0  # graph_knowledge="shared": map messages
    reset_expiry = has_ttl and (code == SEBS or neural)  # a new map: IntentExpiry.set_graph
    hop_len = 0.0  # a changed map: the length of the edge a robot departs along
    known = np.zeros(k if local else 0, dtype=np.int64)
    seen = np.full((k if share else 0, len(ms_edges)), -1.0)  # when each edge's known state was seen
    loaded = 0  # the map state in the working arrays
    if cbls:  # CBLS.on_start first: messages of a join at t = 0 reach its inbox, read after it
        for a in range(k0):
            last[a, starts[a]] = START_BIAS
            ccount[a, starts[a]] = 1
    n_events = -1  # the start counts as a pass through the loop below with a = -1
    t = 0.0
    a = -1
    v = -1
    start_i = 0
    while True:
        # ------------------------------------------------ pick the next robot to move
        if nf < nfail and fail_t[nf] <= duration and (
                fail_t[nf] <= 0.0 if n_events < 0 else (hsize == 0 or fail_t[nf] <= ht[0])):
            # a world event: before everything else of its instant (at 0: before the start)
            te, r, kind = fail_t[nf], fail_r[nf], ev_kind[nf]
            nf += 1
            if kind == EV_MAP:  # noqa: SIM102  (OpenWorld._map_change under global knowledge)
                if variant == 1:  # a test of the literal alone: pruned in variant 0
                    if not changed and has_ttl:
                        M.slots_to_vertices(sarc, indptr)
                    changed = True
                    cur = map_i[r, 0]
                    if not local:  # global: every robot's map is the true one, told at once
                        loaded = cur
                        bound, g1, g2, logk = M.use_state(
                            cur, code == SEBS, g1, g2, logk, indptr, indices, lengths, den, nbdist, two_off,
                            two_d, efeat, ecc, ms_indptr, ms_off, ms_indices, ms_lengths, ms_den, ms_dist,
                            ms_par)
                        if reset_expiry:
                            for b in range(k):  # IntentExpiry.set_graph (on_graph_change)
                                next_check[b] = -np.inf
                    if map_i[r, 1]:  # a close: robots on the edge turn back
                        ht, hk, hp, hsize, seq = M.turn_back(
                            te, map_i[r, 2], map_i[r, 3], kcur, alive, lastleg, ls, le, lf, lt, track_legs,
                            leg, positions, ht, hk, hp, hsize, seq)
                    continue
            if kind != EV_JOIN:
                if kind == EV_FAIL_ANNOUNCE:  # the sign-off: a "leaving" broadcast
                    ht, hk, hp, hsize, msg, nm, seq = sign_off(
                        r, te, kcur, alive, ndead, rbuf, sent, delivered, lost, ideal, has_range, range2,
                        leg, loss, per_message, mt, radio_i, radio_f, radio_mt, radio_gs, radio_n, delay,
                        lone, heard, ht, hk, hp, hsize, msg, nm, seq)
                    mcap = len(msg)
                hsize = _fail(r, te, ht, hk, hp, hsize, msg, lost, le, lf, lt, lastleg)
                alive[r] = False
                ndead += 1
                continue
            # a robot joins (OpenWorld._join): its visit, on_start, then its first decision
            a, v, t = kcur, r, te
            kcur += 1
            t_start[a] = t
            if local and loaded != 0:  # a joiner knows the map itself
                loaded = 0
                bound, g1, g2, logk = M.use_state(
                    0, code == SEBS, g1, g2, logk, indptr, indices, lengths, den, nbdist, two_off,
                    two_d, efeat, ecc, ms_indptr, ms_off, ms_indices, ms_lengths, ms_den, ms_dist, ms_par)
            goal[a] = v
            leg[a, 0], leg[a, 1] = t, t
            leg[a, 2], leg[a, 3] = positions[v, 0], positions[v, 1]
            leg[a, 4], leg[a, 5] = positions[v, 0], positions[v, 1]
            if neural:
                inv_delta[a] = 1.0 / ecc[v]
            elif code == SEBS:
                last[a, v] = last[a, v] if last[a, v] >= START_BIAS else START_BIAS
                amin[a] = -1
            elif cbls:  # CBLS.on_start at the join's time
                last[a, v] = t + START_BIAS
                ccount[a, v] = 1
            if nv == len(vt):
                vt, va, vv, vg = _grow_f(vt, nv), _grow_f(va, nv), _grow_f(vv, nv), _grow_f(vg, nv)
            vt[nv], va[nv], vv[nv], vg[nv] = t, a, v, True
            nv += 1
            arriving_goal = True
        elif n_events < 0:
            if start_i == 0:  # t = 0: every robot's visit, then each first decision
                for a in range(k0):
                    if not alive[a]:
                        continue
                    if nv == len(vt):
                        vt, va, vv, vg = _grow_f(vt, nv), _grow_f(va, nv), _grow_f(vv, nv), _grow_f(vg, nv)
                    vt[nv], va[nv], vv[nv], vg[nv] = 0.0, a, starts[a], True
                    nv += 1
                if local and loaded != 0:  # the team knows the map itself (a joiner at 0 may have learnt)
                    loaded = 0
                    bound, g1, g2, logk = M.use_state(
                        0, code == SEBS, g1, g2, logk, indptr, indices, lengths, den, nbdist, two_off,
                        two_d, efeat, ecc, ms_indptr, ms_off, ms_indices, ms_lengths, ms_den, ms_dist, ms_par)
                for a in range(k0):  # on_start (after the world events at 0: δ on the map then)
                    if not alive[a]:
                        continue
                    if neural:
                        inv_delta[a] = 1.0 / ecc[starts[a]]
                    elif code == SEBS:
                        v0 = starts[a]
                        last[a, v0] = last[a, v0] if last[a, v0] >= START_BIAS else START_BIAS
                        amin[a] = -1
            if start_i >= k0:
                n_events = 0
                continue
            a = start_i
            v = starts[a]
            start_i += 1
            if not alive[a]:
                continue
            t = 0.0
            arriving_goal = True
        else:
            if hsize == 0:
                break
            t, key, payload = pop(ht, hk, hp, hsize)
            if t > duration:
                break
            hsize -= 1
            a = (key >> 40) & ((1 << 21) - 1)
            if (key >> 61) == DELIVER:
                s = msg[payload, 0]
                delivered[s] += 1
                if msg[payload, 1] == -2:  # a map message (shared knowledge): never in the inbox
                    if M.hear_row(a, msg, payload, known, seen, ms_edges) and reset_expiry:
                        next_check[a] = -np.inf
                    continue
                if lone:
                    heard[a] = True
                if msg[payload, 1] < 0:  # a sign-off: nothing to apply
                    continue
                if cbls:  # rbuf is free here (a send fills and empties it)
                    rbuf[0] = a
                    DC.deliver_all(last, ccount, cavg, cfs, fork, intent, cnt, deliv, sarc, has_ttl, rbuf, 1,
                                   s, msg[payload, 1], msg[payload, 2], msg[payload, 3], t)
                else:
                    if vns:
                        V.hear(heard_r, heard_g, heard_t, heard_l, vcounts, last, amin, link, lru, ms_nh[cur],
                               indptr, indices, lengths, dmat, speed, vmean, a, s, msg[payload, 1],
                               msg[payload, 2], t)
                    D.apply_intent(last, amin, link, lru, intent, cnt, deliv, sarc, has_ttl, a, s,
                                   msg[payload, 1], msg[payload, 2], msg[payload, 1 if changed else 3], t)
                continue
            v = payload
            arriving_goal = v == goal[a]
            if nv == len(vt):
                vt, va, vv, vg = _grow_f(vt, nv), _grow_f(va, nv), _grow_f(vv, nv), _grow_f(vg, nv)
            vt[nv], va[nv], vv[nv], vg[nv] = t, a, v, arriving_goal
            nv += 1
        # ------------------------------------------------ the robot's callback
        if not arriving_goal:  # on_pass
            if lone:
                heard[a] = False  # the inbox is read
            if cbls:
                DC.visit(last, ccount, cavg, cfs, fork, a, v, t)
            elif beliefs:
                D.visit(last, amin, link, lru, a, v, t)
        else:  # on_arrival
            send = False
            if local and loaded != known[a]:  # decisions on its own map (routes: mapkernel.hop)
                loaded = known[a]
                bound, g1, g2, logk = M.use_state(
                    loaded, code == SEBS, g1, g2, logk, indptr, indices, lengths, den, nbdist, two_off,
                    two_d, efeat, ecc, ms_indptr, ms_off, ms_indices, ms_lengths, ms_den, ms_dist, ms_par)
            if changed and indptr[v + 1] == indptr[v]:  # a closed vertex: wait (OpenWorld._guard)
                nxt = v
            elif code == RANDOM:
                nxt = D.random_decide(pcg, a, v, indptr, indices)
            elif code == CR:
                D.visit(last, amin, link, lru, a, v, t)
                nxt = D.cr_decide(last, pcg, a, v, indptr, indices, scores)
            elif code == SEBS or cbls:
                if cbls:  # CBLS.on_arrival: its visit and lesson (after the first decision)
                    DC.learn(last, ccount, cavg, ch, cdec, cfs, cbuf, fork, counts_reward, h_min, h_max, a, v,
                             t, indptr, indices)
                else:
                    D.visit(last, amin, link, lru, a, v, t)
                if has_ttl:
                    if changed:
                        M.expire(intent, cnt, deliv, sarc, next_check, indptr, indices, lengths,
                                 ms_dist[loaded], ttl, bound, speed, a, t)
                    else:
                        D.expire(intent, cnt, deliv, sarc, next_check, lengths, ttl, bound, speed, a, t)
                if cbls:
                    nxt = DC.decide(last, ccount, cavg, ch, cdec, cfs, cbuf, cnt, fork, w1, a, v, indptr,
                                    indices, den)
                    send = nxt != v
                else:
                    nxt = D.sebs_decide(last, cnt, pcg, a, v, t, indptr, indices, den, g1, g2, logk,
                                        factors, scores)
                    send = True
            else:
                D.visit(last, amin, link, lru, a, v, t)
                if norm_current:
                    inv_delta[a] = 1.0 / ecc[v]
                if has_ttl and t > next_check[a]:
                    if changed:
                        M.expire(intent, cnt, deliv, sarc, next_check, indptr, indices, lengths,
                                 ms_dist[loaded], ttl, bound, speed, a, t)
                    else:
                        D.expire(intent, cnt, deliv, sarc, next_check, lengths, ttl, bound, speed, a, t)
                imax = t - D.oldest_visit(last, amin, link, lru, a)
                inv_imax = 1.0 / imax if imax > 0 else 1.0
                if lone and heard[a]:
                    always[a] = False
                    heard[a] = False
                go_long = always[a]
                if not go_long and (long_mode == LONG_UNHEARD or (lone and unheard)):
                    go_long = True
                    for i in range(k):
                        if i != a and intent[a, i] >= 0:
                            go_long = False
                            break
                if go_long:  # the distances of the map the robot knows
                    dist_now = ms_dist[loaded] if changed else dmat
                if vns and not go_long and vterr and vparts.shape[1] > 0 and V.poor_radio(
                        vcounts, a, t, t_start[a], speed, inv_delta[a], vpoor, vpoor_min):
                    nxt = V.territory_decide(last, intent, cnt, deliv, sarc, has_ttl, heard_r, heard_g,
                                             heard_t, vcounts, k0, ms_off, ms_par, vparts, vsilent, vmean, a,
                                             v, t, inv_imax, inv_delta[a], penalty, speed, indptr, indices,
                                             lengths, nbdist, dmat, neurons, team)
                elif vns:  # (VNS with map events runs on the Python engine: the static map)
                    nxt = V.decide(go_long, last, intent, cnt, deliv, sarc, has_ttl, a, v, t, inv_imax,
                                   inv_delta[a], penalty, vslack, speed, indptr, indices, lengths, nbdist,
                                   dmat, neurons, team)
                elif go_long and is_suns:
                    nxt = D.suns_long_range(last, a, v, t, inv_imax, inv_delta[a], dist_now, changed, indptr,
                                            indices, nbdist, f1, f2, c0, c1, slope, ob1, ob2, efeat)
                elif go_long:
                    nxt = D.mns_long_range(last, a, v, t, inv_imax, inv_delta[a], dist_now, changed, neurons,
                                           act, indptr, indices, nbdist)
                else:
                    nxt = D.neural_local(is_suns, last, cnt, a, v, t, inv_imax, inv_delta[a], penalty,
                                         indptr, indices, nbdist, neurons, act, f1, f2, c0, c1, slope,
                                         ob1, ob2, two_off, two_d, efeat)
                send = not always[a]
            goal[a] = nxt
            if send:  # CommBus.send of intent(v, nxt)
                arc = v if changed else _arc(v, nxt, indptr, indices)  # expiry: the announced edge
                sent[a] += 1
                nr = np.int64(0)
                for r in range(kcur):
                    if r != a and alive[r]:
                        rbuf[nr] = r
                        nr += 1
                lost[a] += ndead  # failed robots: never receivers, counted as lost
                if ideal:
                    delivered[a] += nr
                    if cbls:
                        DC.deliver_all(last, ccount, cavg, cfs, fork, intent, cnt, deliv, sarc, has_ttl, rbuf,
                                       nr, a, v, nxt, arc, t)
                    else:
                        if vns:
                            V.hear_all(heard_r, heard_g, heard_t, heard_l, vcounts, last, amin, link, lru,
                                       ms_nh[cur], indptr, indices, lengths, dmat, speed, vmean, rbuf, nr, a,
                                       v, nxt, t)
                        D.deliver_all(last, amin, link, lru, intent, cnt, deliv, sarc, has_ttl, rbuf, nr, a,
                                      v, nxt, arc, t)
                    if lone:
                        for i in range(nr):
                            heard[rbuf[i]] = True
                else:
                    if has_range:
                        sx, sy = _position(leg, a, t)
                        kept = np.int64(0)
                        for i in range(nr):
                            x, y = _position(leg, rbuf[i], t)
                            dx, dy = x - sx, y - sy
                            if dx * dx + dy * dy <= range2:
                                rbuf[kept] = rbuf[i]
                                kept += 1
                        lost[a] += nr - kept
                        nr = kept
                    if has_radio and nr > 0:
                        kept = radio_filter(a, t, rbuf, nr, leg, radio_i, radio_f, radio_mt, radio_gs,
                                            radio_n)
                        lost[a] += nr - kept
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
                        lost[a] += n0 - nr
                    if delay == 0.0:
                        delivered[a] += nr
                        if cbls:
                            DC.deliver_all(last, ccount, cavg, cfs, fork, intent, cnt, deliv, sarc, has_ttl,
                                           rbuf, nr, a, v, nxt, arc, t)
                        else:
                            if vns:
                                V.hear_all(heard_r, heard_g, heard_t, heard_l, vcounts, last, amin, link, lru,
                                           ms_nh[cur], indptr, indices, lengths, dmat, speed, vmean, rbuf, nr,
                                           a, v, nxt, t)
                            D.deliver_all(last, amin, link, lru, intent, cnt, deliv, sarc, has_ttl, rbuf, nr,
                                          a, v, nxt, arc, t)
                        if lone:
                            for i in range(nr):
                                heard[rbuf[i]] = True
                    elif nr > 0:
                        if nm == mcap:
                            msg = grow_msg(msg, mcap)
                            mcap *= 2
                        msg[nm, 0], msg[nm, 1], msg[nm, 2], msg[nm, 3] = a, v, nxt, arc
                        when = t + delay
                        for i in range(nr):
                            seq += 1
                            if hsize == len(ht):
                                ht, hk, hp = grow(ht, hk, hp, hsize)
                            push(ht, hk, hp, hsize, when,
                                              make_key(DELIVER, rbuf[i], seq), nm)
                            hsize += 1
                        nm += 1
        # ------------------------------------------------ depart (Engine._motion)
        if local and changed:  # OpenWorld._learn: the edges at v as they are, then on_graph_change
            s_new, mask = M.learn(known[a], cur, v, ms_edges)
            if s_new != known[a]:
                if share:  # it tells the others what it saw
                    for e in range(len(ms_edges)):
                        if (mask >> e) & 1:
                            seen[a, e] = t
                    ht, hk, hp, hsize, msg, nm, seq = M.share(
                        a, t, s_new, mask, kcur, alive, ndead, rbuf, sent, delivered, lost, ideal, has_range,
                        range2, leg, loss, per_message, mt, radio_i, radio_f, radio_mt, radio_gs, radio_n,
                        delay, ht, hk, hp, hsize, msg, nm, seq, known, seen, ms_edges, next_check,
                        reset_expiry)
                    mcap = len(msg)
                known[a] = s_new  # loaded before its next callback
                if reset_expiry:
                    next_check[a] = -np.inf  # IntentExpiry.set_graph
        gl = goal[a]
        seq += 1
        arc = -1
        if gl != v:
            if changed:  # OpenWorld._motion: the view's next hop, or wait when unreachable
                nxt, hop_len = M.hop(known[a] if local else cur, v, gl, ms_nh, ms_indptr, ms_off, ms_indices,
                                     ms_lengths)
                if hop_len < 0.0:
                    goal[a] = v
                else:
                    arc = 0  # not an arc of the working arrays: the length is hop_len
            else:
                nxt, arc = next_step(v, gl, indptr, indices, direct, hop_keys, hop_vals, n)
        if arc < 0:  # wait STAY_SECONDS
            if hsize == len(ht):
                ht, hk, hp = grow(ht, hk, hp, hsize)
            push(ht, hk, hp, hsize, t + STAY_SECONDS, make_key(ARRIVE, a, seq), v)
            hsize += 1
            continue
        t1 = t + (hop_len if changed else lengths[arc]) / speed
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
        if track_legs:
            leg[a, 0], leg[a, 1] = t, t1
            leg[a, 2], leg[a, 3] = positions[v, 0], positions[v, 1]
            leg[a, 4], leg[a, 5] = positions[nxt, 0], positions[nxt, 1]
    return (vt[:nv].copy(), va[:nv].copy(), vv[:nv].copy(), vg[:nv].copy(), la[:nl].copy(),
            ls[:nl].copy(), le[:nl].copy(), lf[:nl].copy(), lt[:nl].copy(), sent, delivered, lost)


@njit(cache=True, nogil=True)
def run_static(code, indptr, indices, lengths, positions, nbdist, direct, hop_keys, hop_vals, dmat,
        two_off, two_d, efeat, starts, mt, pcg, fpar, ipar, neurons, f1, f2, ecc, den, factors, fail_t,
        fail_r, ev_kind, radio_i, radio_f, radio_mt, radio_gs, radio_n, map_i, ms_indptr, ms_off,
        ms_indices, ms_lengths, ms_den, ms_nh, ms_dist, ms_par, ms_edges, cap):
    """:func:`_run` without VNS and map events (``variant`` 0)."""
    return _run(code, indptr, indices, lengths, positions, nbdist, direct, hop_keys, hop_vals, dmat,
                two_off, two_d, efeat, starts, mt, pcg, fpar, ipar, neurons, f1, f2, ecc, den, factors,
                fail_t, fail_r, ev_kind, radio_i, radio_f, radio_mt, radio_gs, radio_n, map_i,
                ms_indptr, ms_off, ms_indices, ms_lengths, ms_den, ms_nh, ms_dist, ms_par, ms_edges,
                cap, 0)


@njit(cache=True, nogil=True)
def run_full(code, indptr, indices, lengths, positions, nbdist, direct, hop_keys, hop_vals, dmat,
        two_off, two_d, efeat, starts, mt, pcg, fpar, ipar, neurons, f1, f2, ecc, den, factors, fail_t,
        fail_r, ev_kind, radio_i, radio_f, radio_mt, radio_gs, radio_n, map_i, ms_indptr, ms_off,
        ms_indices, ms_lengths, ms_den, ms_nh, ms_dist, ms_par, ms_edges, cap):
    """:func:`_run` with everything (``variant`` 1)."""
    return _run(code, indptr, indices, lengths, positions, nbdist, direct, hop_keys, hop_vals, dmat,
                two_off, two_d, efeat, starts, mt, pcg, fpar, ipar, neurons, f1, f2, ecc, den, factors,
                fail_t, fail_r, ev_kind, radio_i, radio_f, radio_mt, radio_gs, radio_n, map_i,
                ms_indptr, ms_off, ms_indices, ms_lengths, ms_den, ms_nh, ms_dist, ms_par, ms_edges,
                cap, 1)


def run(*args, variant: int):
    """:func:`run_full` if ``variant`` (:func:`kernel_variant`) is 1, else :func:`run_static`."""
    return (run_full if variant == 1 else run_static)(*args)
