"""The realism radio models (:mod:`mrpatrol.sim.channels`) for the compiled kernel.

``CommBus._radio`` hands each copy of a message that passed the range test to the model,
before the bus's own loss: here :func:`radio_filter` does the same on the kernel's receiver
buffer. The models draw from their own stream, ``random.Random`` seeded with
``SeedSequence([seed, CHANNEL_TAG])`` (:data:`mrpatrol.sim.engine.CHANNEL_TAG`), replayed
with :func:`~mrpatrol.sim.compiled.rng.mt_random`:

* :class:`~mrpatrol.sim.channels.GilbertElliott` — one good/bad chain per directed link
  (``int8`` matrix over every robot of the run, joiners included, −1 until first used: what
  ``Channel.grow`` gives a joiner); per copy: the initial state if new, the loss draw, the
  step (the same draws in the same order).
* :class:`~mrpatrol.sim.channels.PathLoss` — the distance between the two robots' positions
  with CPython's ``math.hypot`` (:func:`py_hypot`), the median received power as
  ``PathLossParams.mean_rx_dbm`` computes it, then the shadowing from ``random.gauss``
  (:func:`py_gauss`, with its cached second value).

* :class:`~mrpatrol.sim.channels.LineOfSight` — both positions to the floor plan's cell
  coordinates (``FloorPlan.world_to_grid``), then :func:`~mrpatrol.sim.compiled.los.los_blocked`
  (the model's clearance pass and supercover walk, operation for operation); no draws.

Counts are kept as the channel's ``stats()`` reports them: copies decided, delivered, and
lost per reason (:data:`REASONS`).
"""

from __future__ import annotations

import math
import random
from typing import Any

import numpy as np
from numba import njit

from mrpatrol.sim.compiled.los import los_blocked, los_grid
from mrpatrol.sim.compiled.rng import mt_random, mt_state

#: radio codes of the kernel (codes from :data:`RADIO_PL` on read the robots' positions)
RADIO_NONE, RADIO_GE, RADIO_PL, RADIO_LOS = 0, 1, 2, 3
RADIO_CODES = {"gilbert_elliott": RADIO_GE, "path_loss": RADIO_PL, "line_of_sight": RADIO_LOS}
#: the lost-copy reasons, in the order of the kernel's counters (``radio_n[2:]``)
REASONS = {RADIO_GE: ("burst", "good_state"), RADIO_PL: ("path_loss",), RADIO_LOS: ("no_line_of_sight",)}
# radio_f: GE: π_b, loss_bad, loss_good, p_bg, p_gb; PL: P_tx, PL(d0), n, d0, σ, sensitivity;
# LOS: origin x, origin y, resolution, sample_cells, pad, need (los.los_grid);
# then the cached second normal value of random.gauss (R_HAS_GAUSS: 1.0 when one is cached)
R_P0, R_P1, R_P2, R_P3, R_P4, R_P5, R_HAS_GAUSS, R_GAUSS = range(8)
N_RF = 8
TWOPI = 2.0 * math.pi  # random.TWOPI
T27 = 134217729.0  # 2²⁷ + 1, Veltkamp's splitter (CPython's vector_norm)


def radio_arrays(comm: str, comm_params: dict | None, n_agents: int, seed: int, graph: Any = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(radio_i, radio_f, radio_mt, radio_gs, radio_n)`` for ``comm`` (``"ideal"``: none).

    ``n_agents``: every robot of the run, the initial team and those that join. The
    Gilbert–Elliott matrix is sized for all of them up front, every link unused (−1): what
    ``Channel.grow`` gives a joiner's links at its join, with no draw, so the two agree.
    ``graph``: the map, for ``line_of_sight``'s floor plan (whose grid, :func:`.los.los_grid`,
    takes the link matrix's slot)."""
    from mrpatrol.sim.engine import CHANNEL_TAG

    radio_i = np.zeros(1, dtype=np.int64)
    radio_f = np.zeros(N_RF)
    radio_gs = np.zeros((0, 0), dtype=np.int8)
    radio_n = np.zeros(4, dtype=np.int64)
    if comm == "ideal":
        return radio_i, radio_f, np.zeros(625, dtype=np.int64), radio_gs, radio_n
    from mrpatrol.sim.channels import make_channel

    rng = random.Random(int(np.random.SeedSequence([seed, CHANNEL_TAG]).generate_state(1)[0]))
    ch = make_channel(comm, n_agents, rng, graph=graph, params=comm_params)
    p = ch.params
    radio_i[0] = RADIO_CODES[comm]
    if comm == "gilbert_elliott":
        radio_f[:5] = p.stationary_bad, p.loss_bad, p.loss_good, p.p_bg, p.p_gb
        radio_gs = np.full((n_agents, n_agents), -1, dtype=np.int8)
    elif comm == "line_of_sight":
        radio_gs, radio_f[:6] = los_grid(ch)
    else:
        radio_f[:6] = (p.tx_power_dbm, p.reference_loss_db, p.exponent, p.d0, p.shadowing_sigma_db,
                       p.sensitivity_dbm)
    return radio_i, radio_f, mt_state(rng), radio_gs, radio_n


def radio_stats(comm: str, radio_n: np.ndarray) -> dict[str, Any]:
    """``Channel.stats()`` from the kernel's counters."""
    reasons = REASONS[RADIO_CODES[comm]]
    lost = {r: int(radio_n[2 + i]) for i, r in enumerate(reasons) if radio_n[2 + i]}
    return {"model": comm, "sent": int(radio_n[0]), "delivered": int(radio_n[1]),
            "lost": dict(sorted(lost.items()))}


@njit(cache=True, nogil=True)
def py_hypot(x, y):
    """CPython 3.11's ``math.hypot(x, y)`` (``Modules/mathmodule.c``, ``vector_norm``):
    lossless scaling by a power of two, Veltkamp splits of each term, three compensated
    sums and one correction step of the square root. libm's ``hypot`` rounds differently."""
    ax, ay = abs(x), abs(y)
    mx = ay if ay > ax else ax
    if math.isinf(mx):
        return mx
    if math.isnan(ax) or math.isnan(ay):
        return math.nan
    if mx == 0.0:
        return mx
    _, max_e = math.frexp(mx)
    outer = 1.0
    if max_e < -1023:  # subnormal: rescale first (CPython divides by DBL_MIN and recurses)
        outer = 2.2250738585072014e-308
        ax, ay, mx = ax / outer, ay / outer, mx / outer
        _, max_e = math.frexp(mx)
    scale = math.ldexp(1.0, -max_e)
    csum, frac1, frac2, frac3 = 1.0, 0.0, 0.0, 0.0
    for i in range(2):
        x = (ax if i == 0 else ay) * scale
        t = x * T27
        hi = t - (t - x)
        lo = x - hi
        x = hi * hi
        old = csum
        csum += x
        frac1 += (old - csum) + x
        x = 2.0 * hi * lo
        old = csum
        csum += x
        frac2 += (old - csum) + x
        frac3 += lo * lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    t = h * T27
    hi = t - (t - h)
    lo = h - hi
    x = -hi * hi
    old = csum
    csum += x
    frac1 += (old - csum) + x
    x = -2.0 * hi * lo
    old = csum
    csum += x
    frac2 += (old - csum) + x
    x = -lo * lo
    old = csum
    csum += x
    frac3 += (old - csum) + x
    x = csum - 1.0 + (frac1 + frac2 + frac3)
    return outer * ((h + x / (2.0 * h)) / scale)


@njit(cache=True, nogil=True)
def py_gauss(mt, rf, sigma):
    """``random.Random.gauss(0.0, sigma)``: Box–Muller, the second value cached for the next call."""
    if rf[R_HAS_GAUSS] != 0.0:
        z = rf[R_GAUSS]
        rf[R_HAS_GAUSS] = 0.0
    else:
        x2pi = mt_random(mt) * TWOPI
        g2rad = math.sqrt(-2.0 * math.log(1.0 - mt_random(mt)))
        z = math.cos(x2pi) * g2rad
        rf[R_GAUSS] = math.sin(x2pi) * g2rad
        rf[R_HAS_GAUSS] = 1.0
    return 0.0 + z * sigma


@njit(cache=True, nogil=True)
def _position(leg, a, t):
    t0, t1 = leg[a, 0], leg[a, 1]
    if t >= t1:
        return leg[a, 4], leg[a, 5]
    f = (t - t0) / (t1 - t0)
    return leg[a, 2] + f * (leg[a, 4] - leg[a, 2]), leg[a, 3] + f * (leg[a, 5] - leg[a, 3])


@njit(cache=True, nogil=True)
def radio_filter(s, t, rbuf, nr, leg, radio_i, radio_f, radio_mt, radio_gs, radio_n):
    """``CommBus._radio``: keep the copies of sender ``s``'s message to ``rbuf[:nr]`` that the
    model delivers (in order); returns how many. The caller counts the rest as lost."""
    code = radio_i[0]
    kept = 0
    if code == RADIO_GE:
        pb, l_bad, l_good, p_bg, p_gb = radio_f[R_P0], radio_f[R_P1], radio_f[R_P2], radio_f[R_P3], \
            radio_f[R_P4]
        for i in range(nr):
            r = rbuf[i]
            st = radio_gs[s, r]
            if st < 0:
                st = 1 if mt_random(radio_mt) < pb else 0
            lost = mt_random(radio_mt) < (l_bad if st else l_good)
            if st:
                radio_gs[s, r] = 0 if mt_random(radio_mt) < p_bg else 1
            else:
                radio_gs[s, r] = 1 if mt_random(radio_mt) < p_gb else 0
            radio_n[0] += 1
            if lost:
                radio_n[2 if st else 3] += 1
            else:
                radio_n[1] += 1
                rbuf[kept] = r
                kept += 1
        return kept
    if code == RADIO_LOS:  # LineOfSight.deliver_many: world_to_grid, then _blocked per receiver
        ox, oy, res, h, pad, need = radio_f[R_P0], radio_f[R_P1], radio_f[R_P2], radio_f[R_P3], \
            np.int64(radio_f[R_P4]), radio_f[R_P5]
        sx, sy = _position(leg, s, t)
        ax, ay = (sx - ox) / res, (sy - oy) / res
        for i in range(nr):
            r = rbuf[i]
            x, y = _position(leg, r, t)
            radio_n[0] += 1
            if los_blocked(radio_gs, pad, h, need, ax, ay, (x - ox) / res, (y - oy) / res):
                radio_n[2] += 1
            else:
                radio_n[1] += 1
                rbuf[kept] = r
                kept += 1
        return kept
    tx, pl0, expo, d0, sigma, sens = radio_f[R_P0], radio_f[R_P1], radio_f[R_P2], radio_f[R_P3], \
        radio_f[R_P4], radio_f[R_P5]
    sx, sy = _position(leg, s, t)
    for i in range(nr):
        r = rbuf[i]
        x, y = _position(leg, r, t)
        d = py_hypot(x - sx, y - sy)
        rx = tx - pl0 - 10.0 * expo * math.log10((d if d > d0 else d0) / d0)
        if sigma > 0:
            rx += py_gauss(radio_mt, radio_f, sigma)
        radio_n[0] += 1
        if rx >= sens:
            radio_n[1] += 1
            rbuf[kept] = r
            kept += 1
        else:
            radio_n[2] += 1
    return kept
