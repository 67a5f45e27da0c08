"""A2C's whole SUN work in numba: actor and critic in one sweep, sampling, loss and gradients.

The kernels of ``A2CConfig.sun_kernel="fused"`` (:mod:`mrpatrol.learn.fused`). The networks are
:class:`~mrpatrol.models.torch_modules.TorchSUN`'s function (Ward, McConville, Hunt,
arXiv:2412.11916: ``u_i = φ(c0·f1(v_i) + c1·Σ_j f2([v_j | e_ij]))``, f1 2→H1→1, f2 3→H2→1,
bias-free, leaky ReLU φ) on states of episodes on many graphs, packed as in
:class:`~mrpatrol.learn.compiled_sun.PackedGraphs` (CSR rows per receiver; ``rows`` gives each
edge's receiver, ``cols`` its sender, local to the graph).

Layout for speed: a state's work is edge-major — the senders' inputs are gathered once per
state into contiguous arrays (shared by the actor and the critic), then each hidden unit of
f2 is one loop over the state's edges, which the compiler vectorises (float32, ``fastmath``).
The backward recomputes the per-edge values from the gathered inputs (they stay in cache)
instead of storing them. Per-state gradient sums are float32, added to float64 totals.

* :func:`policy_step` — one decision in every episode: the actor's utilities and the
  critic's value (max-pool over the graph's vertices) in one sweep, then a softmax over the
  action set (all the graph's vertices, or the current vertex's neighbours) sampled by
  inverse CDF with the given uniform numbers;
* :func:`values` — the critic's values (bootstraps);
* :func:`update_grads` — for a rollout's states (with the actor's forward kept by
  :func:`policy_step`): the actor's masked log-softmax, the A2C loss's
  gradient with respect to the actor's utilities (policy term with the given advantages,
  entropy bonus) and the actor's parameter gradients, and the critic's gradients from the
  value-loss gradient at each state's max-pooled vertex; returns the loss statistics.

Work is split into ``threads`` contiguous chunks of episodes/states (``prange`` over the
chunks: set numba's thread count to match; per-chunk gradient accumulators summed in chunk
order), so a result depends on the thread count only through float rounding and is the same
for the same count.
Leaky ReLU and its derivative follow torch: ``x if x > 0 else slope·x``; 1 if x > 0 else slope.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

_F = np.float32


@njit(cache=True, nogil=True, inline="always")
def _lk(z, s):
    return z if z > 0 else s * z


@njit(cache=True, nogil=True, inline="always")
def _dk(z, s):
    return _F(1.0) if z > 0 else s


@njit(cache=True, nogil=True, fastmath=True)
def _gather(x, b, n, lo, ne, cols, x0, x1, xs0, xs1):
    """State b's inputs as contiguous columns ``x0, x1`` (n vertices), and its edges'
    (``lo .. lo + ne``) senders' inputs ``xs0, xs1``."""
    for i in range(n):
        x0[i] = x[b, i, 0]
        x1[i] = x[b, i, 1]
    for q in range(ne):
        j = cols[lo + q]
        xs0[q] = x0[j]
        xs1[q] = x1[j]


@njit(cache=True, nogil=True, fastmath=True)
def _messages(lo, ne, efeat, xs0, xs1, w2h, w2o, s, m):
    """Per edge the message pre-activation ``m`` of one network (senders gathered)."""
    for q in range(ne):
        m[q] = 0
    for k in range(w2h.shape[0]):
        a0, a1, a2, o = w2h[k, 0], w2h[k, 1], w2h[k, 2], w2o[k]
        for q in range(ne):
            z = a0 * xs0[q] + a1 * xs1[q] + a2 * efeat[lo + q]
            m[q] += o * _lk(z, s)


@njit(cache=True, nogil=True, fastmath=True)
def _vertices(x0, x1, n, w1h, w1o, c, s, s1, agg, pu, u):
    """Per vertex f1's output pre-activation ``s1``, then (with the message sums ``agg``) the
    output pre-activation ``pu`` and the utility ``u`` of one network."""
    for i in range(n):
        s1[i] = 0
    for k in range(w1h.shape[0]):
        a0, a1, o = w1h[k, 0], w1h[k, 1], w1o[k]
        for i in range(n):
            s1[i] += o * _lk(a0 * x0[i] + a1 * x1[i], s)
    c0, c1 = c[0], c[1]
    for i in range(n):
        p = c0 * _lk(s1[i], s) + c1 * agg[i]
        pu[i] = p
        u[i] = _lk(p, s)


@njit(cache=True, nogil=True, fastmath=True)
def _forward(x0, x1, n, lo, ne, indptr_g, efeat, xs0, xs1, w1h, w1o, w2h, w2o, c, s, m, s1, agg, pu, u):
    """One network on state b (senders gathered): per edge the message pre-activation ``m``
    (:func:`_messages`), per vertex the message sum ``agg``, then f1's output pre-activation
    ``s1``, the output pre-activation ``pu`` and the utility ``u`` (:func:`_vertices`)."""
    _messages(lo, ne, efeat, xs0, xs1, w2h, w2o, s, m)
    for i in range(n):
        t = _F(0.0)
        for q in range(indptr_g[i] - lo, indptr_g[i + 1] - lo):
            t += _lk(m[q], s)
        agg[i] = t
    _vertices(x0, x1, n, w1h, w1o, c, s, s1, agg, pu, u)


@njit(cache=True, nogil=True, fastmath=True)
def _forward2(x0, x1, n, lo, ne, indptr_g, efeat, xs0, xs1, a1h, a1o, a2h, a2o, ac, c1h, c1o, c2h, c2o, cc,
              s, m, s1, agg, pu, u, mc, s1c, aggc, puc, uc):
    """:func:`_forward` of the actor (into ``m .. u``) and the critic (into ``mc .. uc``) in one
    sweep: the gathered inputs and the per-vertex message sums' loop are shared."""
    _messages(lo, ne, efeat, xs0, xs1, a2h, a2o, s, m)
    _messages(lo, ne, efeat, xs0, xs1, c2h, c2o, s, mc)
    for i in range(n):
        t = _F(0.0)
        tc = _F(0.0)
        for q in range(indptr_g[i] - lo, indptr_g[i + 1] - lo):
            t += _lk(m[q], s)
            tc += _lk(mc[q], s)
        agg[i] = t
        aggc[i] = tc
    _vertices(x0, x1, n, a1h, a1o, ac, s, s1, agg, pu, u)
    _vertices(x0, x1, n, c1h, c1o, cc, s, s1c, aggc, puc, uc)


@njit(cache=True, nogil=True, fastmath=True)
def _backward(x0, x1, n, lo, ne, indptr_g, rows, efeat, xs0, xs1, w1h, w1o, w2h, w2o, c, s,
              m, s1, agg, pu, gu, gp, gm, acc, off):
    """Add the parameter gradients of ``Σ_i gu_i · u_i`` on state b (after :func:`_forward`
    of the same network) to ``acc[off:]`` (layout w1h, w1o, w2h, w2o, c, row-major)."""
    h1n, h2n = w1h.shape[0], w2h.shape[0]
    c0, c1 = c[0], c[1]
    dc0 = _F(0.0)
    dc1 = _F(0.0)
    for i in range(n):
        g = gu[i] * _dk(pu[i], s)
        dc0 += g * _lk(s1[i], s)
        dc1 += g * agg[i]
        gp[i] = g * c0 * _dk(s1[i], s)  # gradient of f1's output pre-activation
        gu[i] = g * c1  # gradient of the message sum (gu is scratch from here)
    o1 = off + 3 * h1n
    for k in range(h1n):
        a0, a1, o = w1h[k, 0], w1h[k, 1], w1o[k]
        t_o = _F(0.0)
        t0 = _F(0.0)
        t1 = _F(0.0)
        for i in range(n):
            z = a0 * x0[i] + a1 * x1[i]
            t_o += gp[i] * _lk(z, s)
            gk = gp[i] * o * _dk(z, s)
            t0 += gk * x0[i]
            t1 += gk * x1[i]
        acc[off + 2 * k] += t0
        acc[off + 2 * k + 1] += t1
        acc[off + 2 * h1n + k] += t_o
    for q in range(ne):
        gm[q] = gu[rows[lo + q]] * _dk(m[q], s)
    o2 = o1 + 3 * h2n
    for k in range(h2n):
        a0, a1, a2, o = w2h[k, 0], w2h[k, 1], w2h[k, 2], w2o[k]
        t_o = _F(0.0)
        t0 = _F(0.0)
        t1 = _F(0.0)
        t2 = _F(0.0)
        for q in range(ne):
            e = efeat[lo + q]
            z = a0 * xs0[q] + a1 * xs1[q] + a2 * e
            t_o += gm[q] * _lk(z, s)
            gk = gm[q] * o * _dk(z, s)
            t0 += gk * xs0[q]
            t1 += gk * xs1[q]
            t2 += gk * e
        acc[o1 + 3 * k] += t0
        acc[o1 + 3 * k + 1] += t1
        acc[o1 + 3 * k + 2] += t2
        acc[o2 + k] += t_o
    acc[o2 + h2n] += dc0
    acc[o2 + h2n + 1] += dc1


@njit(cache=True, nogil=True, fastmath=True)
def _backward_one(x, b, i, vo, indptr, cols, efeat, w1h, w1o, w2h, w2o, c, s, g_u, acc, off):
    """Add the parameter gradients of ``g_u · u_i`` on state b (one vertex: the critic's
    max-pool) to ``acc[off:]``; recomputes that vertex's forward."""
    h1n, h2n = w1h.shape[0], w2h.shape[0]
    c0, c1 = c[0], c[1]
    x0, x1 = x[b, i, 0], x[b, i, 1]
    s1 = _F(0.0)
    for k in range(h1n):
        s1 += w1o[k] * _lk(w1h[k, 0] * x0 + w1h[k, 1] * x1, s)
    lo, hi = indptr[vo + i], indptr[vo + i + 1]
    agg = _F(0.0)
    for p in range(lo, hi):
        j = cols[p]
        mm = _F(0.0)
        for k in range(h2n):
            mm += w2o[k] * _lk(w2h[k, 0] * x[b, j, 0] + w2h[k, 1] * x[b, j, 1] + w2h[k, 2] * efeat[p], s)
        agg += _lk(mm, s)
    g = g_u * _dk(c0 * _lk(s1, s) + c1 * agg, s)
    o1 = off + 3 * h1n
    o2 = o1 + 3 * h2n
    acc[o2 + h2n] += g * _lk(s1, s)
    acc[o2 + h2n + 1] += g * agg
    gs = g * c0 * _dk(s1, s)
    for k in range(h1n):
        z = w1h[k, 0] * x0 + w1h[k, 1] * x1
        acc[off + 2 * h1n + k] += gs * _lk(z, s)
        gk = gs * w1o[k] * _dk(z, s)
        acc[off + 2 * k] += gk * x0
        acc[off + 2 * k + 1] += gk * x1
    ga = g * c1
    for p in range(lo, hi):
        j = cols[p]
        xj0, xj1, e = x[b, j, 0], x[b, j, 1], efeat[p]
        mm = _F(0.0)
        for k in range(h2n):
            mm += w2o[k] * _lk(w2h[k, 0] * xj0 + w2h[k, 1] * xj1 + w2h[k, 2] * e, s)
        gm = ga * _dk(mm, s)
        for k in range(h2n):
            z = w2h[k, 0] * xj0 + w2h[k, 1] * xj1 + w2h[k, 2] * e
            acc[o2 + k] += gm * _lk(z, s)
            gk = gm * w2o[k] * _dk(z, s)
            acc[o1 + 3 * k] += gk * xj0
            acc[o1 + 3 * k + 1] += gk * xj1
            acc[o1 + 3 * k + 2] += gk * e


@njit(cache=True, nogil=True)
def _chunk(t, nt, total):
    return t * total // nt, (t + 1) * total // nt


@njit(cache=True, nogil=True)
def _max_edges(g_n, g_vo, indptr):
    out = 1
    for g in range(len(g_n)):
        out = max(out, indptr[g_vo[g] + g_n[g]] - indptr[g_vo[g]])
    return out


@njit(cache=True, nogil=True, fastmath=True)
def _policy_chunk(e_lo, e_hi, obs, env_graph, cur, all_actions, uniform, g_n, g_vo, indptr, rows, cols, efeat,
                  a1h, a1o, a2h, a2o, ac, c1h, c1o, c2h, c2o, cc, s, act, value, arg, keep_m, keep_v,
                  keep_p, keep_lse):
    """:func:`policy_step` of episodes ``e_lo .. e_hi``."""
    n_max = obs.shape[1]
    me = _max_edges(g_n, g_vo, indptr)
    xs0, xs1, m = np.empty(me, _F), np.empty(me, _F), np.empty(me, _F)
    s1, agg, pu = np.empty(n_max, _F), np.empty(n_max, _F), np.empty(n_max, _F)
    x0, x1 = np.empty(n_max, _F), np.empty(n_max, _F)
    uc = np.empty(n_max, _F)
    cdf = np.empty(n_max)
    w32 = np.empty(n_max, _F)
    for e in range(e_lo, e_hi):
        g = env_graph[e]
        n, vo = g_n[g], g_vo[g]
        lo = indptr[vo]
        ne = indptr[vo + n] - lo
        ip = indptr[vo:vo + n + 1]
        _gather(obs, e, n, lo, ne, cols, x0, x1, xs0, xs1)
        u = keep_v[e, 3]
        _forward2(x0, x1, n, lo, ne, ip, efeat, xs0, xs1, a1h, a1o, a2h, a2o, ac, c1h, c1o, c2h, c2o,
                  cc, s, keep_m[e], keep_v[e, 0], keep_v[e, 1], keep_v[e, 2], u, m, s1, agg, pu, uc)
        best = 0
        for i in range(1, n):
            if uc[i] > uc[best]:
                best = i
        value[e] = uc[best]
        arg[e] = best
        c = cur[e]
        every = all_actions[e]
        if every:
            k_lo, k_hi = 0, n
        else:
            k_lo, k_hi = indptr[vo + c], indptr[vo + c + 1]
        mx = u[k_lo if every else cols[k_lo]]
        for k in range(k_lo, k_hi):
            mx = max(mx, u[k if every else cols[k]])
        for k in range(k_lo, k_hi):  # float32 exp (vectorisable), cumulated in float64
            w32[k - k_lo] = np.exp(u[k if every else cols[k]] - mx)
        tot = 0.0
        for k in range(k_hi - k_lo):
            tot += np.float64(w32[k])
            cdf[k] = tot
        inv_tot = 1.0 / tot
        for k in range(k_hi - k_lo):
            keep_p[e, k] = (cdf[k] - (cdf[k - 1] if k > 0 else 0.0)) * inv_tot
        keep_lse[e] = mx + np.log(tot)
        thr = uniform[e] * tot
        pick = k_hi - 1
        for k in range(k_lo, k_hi):
            if cdf[k - k_lo] > thr:
                pick = k
                break
        act[e] = pick if every else cols[pick]


@njit(cache=True, parallel=True)
def policy_step(obs, env_graph, cur, all_actions, uniform, g_n, g_vo, indptr, rows, cols, efeat,
                a1h, a1o, a2h, a2o, ac, c1h, c1o, c2h, c2o, cc, s, threads, act, value, arg, keep_m, keep_v,
                keep_p, keep_lse):
    """Every episode's action (sampled), its state's value and the value's vertex (see the
    module notes). ``all_actions[e]``: the softmax ranges over all the graph's vertices
    (else over the current vertex ``cur[e]``'s neighbours); ``uniform[e]`` in [0, 1).
    The actor's forward is kept for :func:`update_grads`: per edge ``keep_m[e]``, per vertex
    ``keep_v[e]`` = (f1's output pre-activation, message sum, output pre-activation, utility),
    and its policy: the action set's probabilities ``keep_p[e]`` (in the action set's order) and
    the log-sum-exp ``keep_lse[e]`` of their utilities."""
    n_e = obs.shape[0]
    nt = max(1, min(threads, n_e))
    for t in prange(nt):
        e_lo, e_hi = _chunk(t, nt, n_e)
        _policy_chunk(e_lo, e_hi, obs, env_graph, cur, all_actions, uniform, g_n, g_vo, indptr, rows, cols,
                      efeat, a1h, a1o, a2h, a2o, ac, c1h, c1o, c2h, c2o, cc, s, act, value, arg, keep_m,
                      keep_v, keep_p, keep_lse)


@njit(cache=True, nogil=True, fastmath=True)
def _values_chunk(b_lo, b_hi, obs, state_graph, g_n, g_vo, indptr, cols, efeat, c1h, c1o, c2h, c2o, cc, s,
                  value):
    """:func:`values` of states ``b_lo .. b_hi``."""
    n_max = obs.shape[1]
    me = _max_edges(g_n, g_vo, indptr)
    xs0, xs1, m = np.empty(me, _F), np.empty(me, _F), np.empty(me, _F)
    s1, agg, pu, u = np.empty(n_max, _F), np.empty(n_max, _F), np.empty(n_max, _F), np.empty(n_max, _F)
    x0, x1 = np.empty(n_max, _F), np.empty(n_max, _F)
    for b in range(b_lo, b_hi):
        g = state_graph[b]
        n, vo = g_n[g], g_vo[g]
        lo = indptr[vo]
        ne = indptr[vo + n] - lo
        _gather(obs, b, n, lo, ne, cols, x0, x1, xs0, xs1)
        _forward(x0, x1, n, lo, ne, indptr[vo:vo + n + 1], efeat, xs0, xs1, c1h, c1o, c2h, c2o, cc, s,
                 m, s1, agg, pu, u)
        best = u[0]
        for i in range(1, n):
            best = max(best, u[i])
        value[b] = best


@njit(cache=True, parallel=True)
def values(obs, state_graph, g_n, g_vo, indptr, cols, efeat, c1h, c1o, c2h, c2o, cc, s, threads, value):
    """The critic's value (max over the graph's vertices) of each state."""
    n_b = obs.shape[0]
    nt = max(1, min(threads, n_b))
    for t in prange(nt):
        b_lo, b_hi = _chunk(t, nt, n_b)
        _values_chunk(b_lo, b_hi, obs, state_graph, g_n, g_vo, indptr, cols, efeat, c1h, c1o, c2h, c2o, cc, s,
                      value)


@njit(cache=True, nogil=True, fastmath=True)
def _grads_chunk(b_lo, b_hi, x, keep_m, keep_v, keep_p, keep_lse, state_graph, state_env, cur, acts,
                 all_actions, adv, dvalue, arg, entropy_coef, inv_b, g_n, g_vo, indptr, rows, cols, efeat,
                 a1h, a1o, a2h, a2o, ac, c1h, c1o, c2h, c2o, cc, s, acc, stats):
    """:func:`update_grads` of states ``b_lo .. b_hi``, added to ``acc`` (actor then critic
    parameters) and ``stats``."""
    n_max = x.shape[1]
    pa = a1h.size + a1o.size + a2h.size + a2o.size + 2
    pc = c1h.size + c1o.size + c2h.size + c2o.size + 2
    me = _max_edges(g_n, g_vo, indptr)
    xs0, xs1, gm = np.empty(me, _F), np.empty(me, _F), np.empty(me, _F)
    x0, x1 = np.empty(n_max, _F), np.empty(n_max, _F)
    gu, gp = np.empty(n_max, _F), np.empty(n_max, _F)
    part = np.zeros(pa + pc, _F)
    for b in range(b_lo, b_hi):
        g = state_graph[b]
        e_ = state_env[b]
        n, vo = g_n[g], g_vo[g]
        lo = indptr[vo]
        ne = indptr[vo + n] - lo
        ip = indptr[vo:vo + n + 1]
        _gather(x, b, n, lo, ne, cols, x0, x1, xs0, xs1)
        m, s1, agg, pu, u = keep_m[b], keep_v[b, 0], keep_v[b, 1], keep_v[b, 2], keep_v[b, 3]
        every = all_actions[e_]
        c = cur[b]
        if every:
            k_lo, k_hi = 0, n
        else:
            k_lo, k_hi = indptr[vo + c], indptr[vo + c + 1]
        pr = keep_p[b]
        lse = keep_lse[b]
        ent = 0.0
        for k in range(k_lo, k_hi):
            ent -= pr[k - k_lo] * (np.float64(u[k if every else cols[k]]) - lse)
        for i in range(n):
            gu[i] = 0
        a = acts[b]
        ad = adv[b]
        for k in range(k_lo, k_hi):
            p = pr[k - k_lo]
            lp = np.float64(u[k if every else cols[k]]) - lse
            gu[k if every else cols[k]] = _F(inv_b * (ad * p + entropy_coef * p * (lp + ent)))
        gu[a] -= _F(inv_b * ad)
        stats[0] += (np.float64(u[a]) - lse) * ad
        stats[1] += ent
        for q in range(pa + pc):
            part[q] = 0
        _backward(x0, x1, n, lo, ne, ip, rows, efeat, xs0, xs1, a1h, a1o, a2h, a2o, ac, s,
                  m, s1, agg, pu, gu, gp, gm, part, 0)
        _backward_one(x, b, arg[b], vo, indptr, cols, efeat, c1h, c1o, c2h, c2o, cc, s,
                      _F(dvalue[b]), part, pa)
        for q in range(pa + pc):
            acc[q] += part[q]


@njit(cache=True, parallel=True)
def update_grads(x, keep_m, keep_v, keep_p, keep_lse, state_graph, state_env, cur, acts, all_actions,
                 adv, dvalue, arg, entropy_coef, g_n, g_vo, indptr, rows, cols, efeat,
                 a1h, a1o, a2h, a2o, ac, c1h, c1o, c2h, c2o, cc, s, threads):
    """Gradients of the A2C loss over states ``x`` (B, N_max, 2), whose actor forward
    and policy :func:`policy_step` kept in ``keep_*``: the actor's (policy term
    ``-mean(logp(a)·adv)``, entropy bonus ``-entropy_coef · mean entropy``) and the critic's
    (``dvalue[b]``: the loss's gradient with respect to state b's value, at vertex ``arg[b]``).

    Returns (actor gradients, critic gradients) flat float64 in the layout w1h, w1o, w2h, w2o, c,
    and (Σ logp(a)·adv, Σ entropy) over the states."""
    n_b = x.shape[0]
    pa = a1h.size + a1o.size + a2h.size + a2o.size + 2
    pc = c1h.size + c1o.size + c2h.size + c2o.size + 2
    nt = max(1, min(threads, n_b))
    acc = np.zeros((nt, pa + pc))
    stats = np.zeros((nt, 2))
    inv_b = 1.0 / n_b
    for t in prange(nt):
        b_lo, b_hi = _chunk(t, nt, n_b)
        _grads_chunk(b_lo, b_hi, x, keep_m, keep_v, keep_p, keep_lse, state_graph, state_env, cur, acts,
                     all_actions, adv, dvalue, arg, entropy_coef, inv_b, g_n, g_vo, indptr, rows, cols, efeat,
                     a1h, a1o, a2h, a2o, ac, c1h, c1o, c2h, c2o, cc, s, acc[t], stats[t])
    tot_acc = np.zeros(pa + pc)
    tot_stats = np.zeros(2)
    for t in range(nt):
        tot_acc += acc[t]
        tot_stats += stats[t]
    return tot_acc[:pa], tot_acc[pa:], tot_stats
