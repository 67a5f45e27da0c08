"""The SUN's forward pass and its parameter gradients over a batch of states, in numba.

The same function as :class:`mrpatrol.models.torch_modules.TorchSUN` (Ward, McConville,
Hunt, arXiv:2412.11916: ``u_i = φ(c0·f1(v_i) + c1·Σ_j f2([v_j | e_ij]))``, f1 2→H1→1,
f2 3→H2→1, bias-free, leaky ReLU φ), for states of episodes on many graphs: state b is a
(N_max, 2) input on graph ``state_graph[b]`` whose CSR rows (receiver i, sender j, edge
feature e_ij = length / mean edge length) start at ``g_vo``. Vertices past a graph's
size have no edges. The forward keeps two numbers per vertex (the pre-activation of f1's
output and the message sum) for the backward, which recomputes the per-edge values: the
memory the torch version spends on per-edge intermediate tensors is not needed.

Leaky ReLU and its derivative follow torch: ``x if x > 0 else slope·x``, derivative 1 if
x > 0 else slope. Arithmetic is float64 (results rounded to float32), so it equals the
torch float32 version to rounding, not bit for bit (tests/test_learn_fast_sun.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, inline="always")
def _leaky(z, s):
    return z if z > 0 else s * z


@njit(cache=True, nogil=True)
def sun_forward(x, state_graph, g_n, g_vo, indptr, cols, efeat, w1h, w1o, w2h, w2o, c, slope):
    """Utilities (B, N_max) float32 of the states ``x`` (B, N_max, 2), and per vertex the
    pre-activation of f1's output and the message sum (float64, for :func:`sun_backward`)."""
    b_n, n_max = x.shape[0], x.shape[1]
    h1n, h2n = w1h.shape[0], w2h.shape[0]
    out = np.zeros((b_n, n_max), np.float32)
    keep_s1 = np.zeros((b_n, n_max))
    keep_agg = np.zeros((b_n, n_max))
    ax = np.empty((n_max, h2n))
    c0, c1 = c[0], c[1]
    for b in range(b_n):
        g = state_graph[b]
        n, vo = g_n[g], g_vo[g]
        for j in range(n):
            x0, x1 = float(x[b, j, 0]), float(x[b, j, 1])
            for k in range(h2n):
                ax[j, k] = w2h[k, 0] * x0 + w2h[k, 1] * x1
        for i in range(n_max):
            x0, x1 = float(x[b, i, 0]), float(x[b, i, 1])
            s1 = 0.0
            for k in range(h1n):
                s1 += w1o[k] * _leaky(w1h[k, 0] * x0 + w1h[k, 1] * x1, slope)
            keep_s1[b, i] = s1
            s1 = _leaky(s1, slope)
            agg = 0.0
            if i < n:
                for p in range(indptr[vo + i], indptr[vo + i + 1]):
                    j, e = cols[p], efeat[p]
                    m = 0.0
                    for k in range(h2n):
                        m += w2o[k] * _leaky(ax[j, k] + w2h[k, 2] * e, slope)
                    agg += _leaky(m, slope)
            keep_agg[b, i] = agg
            out[b, i] = _leaky(c0 * s1 + c1 * agg, slope)
    return out, keep_s1, keep_agg


@njit(cache=True, nogil=True)
def sun_backward(gu, keep_s1, keep_agg, x, state_graph, g_n, g_vo, indptr, cols, efeat,
                 w1h, w1o, w2h, w2o, c, slope):
    """Gradients of ``Σ gu · u`` with respect to (w1h, w1o, w2h, w2o, c), float64, given
    what :func:`sun_forward` kept of the same states."""
    b_n, n_max = x.shape[0], x.shape[1]
    h1n, h2n = w1h.shape[0], w2h.shape[0]
    d1h, d1o = np.zeros(w1h.shape), np.zeros(w1o.shape)
    d2h, d2o = np.zeros(w2h.shape), np.zeros(w2o.shape)
    dc = np.zeros(2)
    ax = np.empty((n_max, h2n))
    pre1 = np.empty(h1n)
    pre2 = np.empty(h2n)
    c0, c1 = c[0], c[1]
    for b in range(b_n):
        g = state_graph[b]
        n, vo = g_n[g], g_vo[g]
        for j in range(n):
            x0, x1 = float(x[b, j, 0]), float(x[b, j, 1])
            for k in range(h2n):
                ax[j, k] = w2h[k, 0] * x0 + w2h[k, 1] * x1
        for i in range(n_max):
            gi = float(gu[b, i])
            if gi == 0.0:
                continue
            x0, x1 = float(x[b, i, 0]), float(x[b, i, 1])
            for k in range(h1n):
                pre1[k] = w1h[k, 0] * x0 + w1h[k, 1] * x1
            s1p, agg = keep_s1[b, i], keep_agg[b, i]
            s1 = _leaky(s1p, slope)
            lo, hi = 0, 0
            if i < n:
                lo, hi = indptr[vo + i], indptr[vo + i + 1]
            pu = c0 * s1 + c1 * agg
            gp = gi if pu > 0 else gi * slope
            dc[0] += gp * s1
            dc[1] += gp * agg
            # f1
            gs = gp * c0
            gs = gs if s1p > 0 else gs * slope
            for k in range(h1n):
                d1o[k] += gs * _leaky(pre1[k], slope)
                gk = gs * w1o[k]
                gk = gk if pre1[k] > 0 else gk * slope
                d1h[k, 0] += gk * x0
                d1h[k, 1] += gk * x1
            # f2, edge by edge
            ga = gp * c1
            for p in range(lo, hi):
                j, e = cols[p], efeat[p]
                m = 0.0
                for k in range(h2n):
                    pre2[k] = ax[j, k] + w2h[k, 2] * e
                    m += w2o[k] * _leaky(pre2[k], slope)
                gm = ga if m > 0 else ga * slope
                xj0, xj1 = float(x[b, j, 0]), float(x[b, j, 1])
                for k in range(h2n):
                    d2o[k] += gm * _leaky(pre2[k], slope)
                    gk = gm * w2o[k]
                    gk = gk if pre2[k] > 0 else gk * slope
                    d2h[k, 0] += gk * xj0
                    d2h[k, 1] += gk * xj1
                    d2h[k, 2] += gk * e
    return d1h, d1o, d2h, d2o, dc
