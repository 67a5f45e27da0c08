"""The single-robot training task of :mod:`mrpatrol.learn`, many episodes per compiled call.

One call of :func:`step_all` takes one decision in every episode of a batch — episodes on
many graphs at once, their graphs concatenated CSR-style with offsets (:mod:`mrpatrol.learn.fast_env`
packs them) — and simulates each robot to its next decision, exactly as
:class:`~mrpatrol.learn.session.PatrolSession` does with the Python engine:

* the action "vertex T" is the goal ``next_hop(c, T)`` (:meth:`ExternalControl.decide`; the
  current vertex when T is c or cannot be reached); the goal c is a wait of
  ``STAY_SECONDS`` (1 s) ending in a visit of c;
* the engine's motion (``Engine._motion``): from v the robot takes the direct edge to the
  goal when it is a shortest path (``length <= D(v, goal)·(1 + 1e-12)``), else the next hop
  of the shortest path, each leg ``length / speed`` seconds, every vertex reached a visit;
* every visit pays the session's reward (``PatrolSession._collect``): the vertex's idleness
  × ``1 / idleness_scale`` ("absolute") or / the largest idleness at that moment
  ("relative", 0 when that is 0), then the vertex's last visit becomes now;
* at the goal the robot decides again: the observation is ``[(t − last)·(1/I_max), D(c,·)·(1/δ)]``
  in float64, stored as float32 (:meth:`NeuralStrategy.features`), ``1/I_max`` taken as 1
  when the largest idleness is 0, δ the start vertex's eccentricity (or the current one's
  with ``distance_norm="current"``).

A lone robot sends no messages and hears none, so its belief is the session's true
last-visit array: one array serves both. The same float operations happen in the same
order as in Python, so every array is bit-identical (tests/test_learn_fast_env.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: the wait of a robot whose goal is its current vertex (``mrpatrol.sim.engine.STAY_SECONDS``)
STAY_SECONDS = 1.0


@njit(cache=True, nogil=True)
def _visit(last, lo, n, v, t, relative, inv_scale):
    """Reward of a visit of ``v`` at ``t`` (then the visit is recorded)."""
    idle = t - last[lo + v]
    if relative:
        m = last[lo]
        for j in range(1, n):
            if last[lo + j] < m:
                m = last[lo + j]
        imax = t - m
        r = idle / imax if imax > 0 else 0.0
    else:
        r = idle * inv_scale
    last[lo + v] = t
    return r


@njit(cache=True, nogil=True)
def _edge(indptr, cols, vo, v, w):
    """CSR position of edge v → w (-1 when w is no neighbour of v); v, w local to the graph."""
    for p in range(indptr[vo + v], indptr[vo + v + 1]):
        if cols[p] == w:
            return p
    return -1


@njit(cache=True, nogil=True)
def _observe(obs, e, last, lo, n, c, t, dist, do, inv_delta):
    """Write episode ``e``'s (n, 2) observation at vertex ``c``, time ``t``."""
    m = last[lo]
    for j in range(1, n):
        if last[lo + j] < m:
            m = last[lo + j]
    imax = t - m
    inv_imax = 1.0 / imax if imax > 0 else 1.0
    row = do + c * n
    for j in range(n):
        obs[e, j, 0] = np.float32((t - last[lo + j]) * inv_imax)
        obs[e, j, 1] = np.float32(dist[row + j] * inv_delta)


@njit(cache=True, nogil=True)
def step_all(actions, env_graph, env_lo, cur, clock, last, inv_delta, steps, returns, ep_steps,
             g_n, g_vo, g_do, indptr, cols, lens, direct, dist, pred, ecc, inv_scale,
             speed, relative, norm_current, obs, rew, dt, trunc):
    """One decision in every episode (see the module notes); fills obs, rew, dt, trunc.

    Episode e plays on graph ``env_graph[e]`` (``g_n`` vertices, CSR rows from ``g_vo``,
    dense distance/predecessor tables from ``g_do``); its last-visit times are
    ``last[env_lo[e]:env_lo[e] + n]``. ``actions`` must be vertices of each episode's graph.
    """
    for e in range(len(actions)):
        g = env_graph[e]
        n = g_n[g]
        vo = g_vo[g]
        do = g_do[g]
        lo = env_lo[e]
        c = cur[e]
        t0 = clock[e]
        t = t0
        target = actions[e]
        goal = c
        if target != c:
            goal = pred[do + target * n + c]
            if goal < 0:  # unreachable: wait a moment
                goal = c
        r = 0.0
        v = c
        if goal == v:
            t = t + STAY_SECONDS
            r += _visit(last, lo, n, v, t, relative, inv_scale[g])
        else:
            while v != goal:
                p = _edge(indptr, cols, vo, v, goal)
                if p >= 0 and direct[p]:
                    nxt = goal
                else:
                    nxt = pred[do + goal * n + v]
                    p = _edge(indptr, cols, vo, v, nxt)
                t = t + lens[p] / speed
                v = nxt
                r += _visit(last, lo, n, v, t, relative, inv_scale[g])
        cur[e] = v
        if norm_current:
            inv_delta[e] = 1.0 / ecc[vo + v]
        _observe(obs, e, last, lo, n, v, t, dist, do, inv_delta[e])
        clock[e] = t
        dt[e] = t - t0
        rew[e] = r
        returns[e] += r
        steps[e] += 1
        trunc[e] = steps[e] >= ep_steps[e]


@njit(cache=True, nogil=True)
def reset_some(which, starts, env_graph, env_lo, cur, clock, last, inv_delta, steps, returns,
               g_n, g_vo, g_do, dist, ecc, obs):
    """Start a new episode at ``starts[i]`` in episode ``which[i]``: t = 0, every last visit
    0, δ the start's eccentricity; writes its first observation."""
    for i in range(len(which)):
        e = which[i]
        g = env_graph[e]
        n = g_n[g]
        lo = env_lo[e]
        s = starts[i]
        for j in range(n):
            last[lo + j] = 0.0
        cur[e] = s
        clock[e] = 0.0
        steps[e] = 0
        returns[e] = 0.0
        inv_delta[e] = 1.0 / ecc[g_vo[g] + s]
        _observe(obs, e, last, lo, n, s, 0.0, dist, g_do[g], inv_delta[e])
