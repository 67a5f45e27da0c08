"""Priority-weighted idleness and deadline compliance (docs/priorities.md).

With weights ``w_v > 0`` (:mod:`mrpatrol.graph.priorities`) and the 1 s samples ``I(v, s)``
of :func:`mrpatrol.metrics.idleness_matrix` (same sampling rule, same ``warmup``):

* weighted mean idleness ``Σ_v w_v · mean_s I(v, s) / Σ_v w_v``;
* weighted mean-max ``Σ_v w_v · max_s I(v, s) / Σ_v w_v``;
* worst weighted idleness ``max_v w_v · max_s I(v, s)``;
* deadline compliance of a vertex with deadline ``d_v``: the fraction of the window in which
  ``I(v, t) ≤ d_v`` — exactly in continuous time from the visits (:func:`compliance_exact`),
  or as the fraction of the 1 s samples (:func:`compliance_sampled`,
  :func:`compliance_streamed`). Vertices without a deadline (``inf``) are always compliant
  and are left out of the mean and the worst.

When every weight is the same (in particular all 1) the weighted means *are* the unweighted
ones and are computed by the very same functions, so they are equal bit for bit; the worst
weighted idleness with all weights 1 is ``max_v (1 · peak_v)``, bit-identical too. The
streamed variants work from the visits alone in O(visits) memory, like
:func:`mrpatrol.metrics.sampled_stats`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mrpatrol.errors import ConfigError
from mrpatrol.metrics.idleness import (
    _start,
    idleness_matrix,
    mean_idleness,
    mean_max_idleness,
    sample_segments,
    sampled_stats,
)
from mrpatrol.sim import budget
from mrpatrol.sim.trace import Trace


def check_weights(weights: Any, n_vertices: int, what: str = "weights") -> np.ndarray:
    """``weights`` as a float64 (N,) array, checked positive and finite.

    Raises
    ------
    ConfigError
        Wrong length, or a weight that is not a positive finite number (naming the vertex).
    """
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (n_vertices,):
        raise ConfigError(f"{what}: expected one value per vertex ({n_vertices}), got shape {w.shape}")
    bad = np.flatnonzero(~(np.isfinite(w) & (w > 0)))
    if len(bad):
        raise ConfigError(f"{what}: vertex {int(bad[0])} has {w[bad[0]]!r}; weights must be positive "
                          "and finite")
    return w


def _check_deadlines(deadlines: Any, n_vertices: int) -> np.ndarray:
    d = np.asarray(deadlines, dtype=np.float64)
    if d.shape != (n_vertices,):
        raise ConfigError(f"deadlines: expected one value per vertex ({n_vertices}), got shape {d.shape}")
    bad = np.flatnonzero(np.isnan(d) | ~(d > 0))
    if len(bad):
        raise ConfigError(f"deadlines: vertex {int(bad[0])} has {d[bad[0]]!r}; deadlines must be "
                          "positive seconds (inf for none)")
    return d


def _uniform(w: np.ndarray) -> bool:
    return bool(np.all(w == w[0]))


# ------------------------------------------------------------------ from the matrix
def weighted_mean_idleness(mat: np.ndarray, weights: Any, warmup: float = 0.0) -> float:
    """``Σ w_v mean_s I(v, s) / Σ w_v`` over the samples after ``warmup``.

    Examples
    --------
    >>> import numpy as np
    >>> mat = np.array([[0, 0], [1, 1], [2, 0], [3, 1]], np.float32)
    >>> weighted_mean_idleness(mat, [1, 1]), weighted_mean_idleness(mat, [3, 1])
    (1.0, 1.25)
    """
    w = check_weights(weights, mat.shape[1])
    if _uniform(w):
        return mean_idleness(mat, warmup)
    win = mat[_start(warmup, mat.shape[0]):]
    col = win.mean(axis=0, dtype=np.float64)
    return float(np.dot(w, col) / w.sum())


def weighted_mean_max_idleness(mat: np.ndarray, weights: Any, warmup: float = 0.0) -> float:
    """``Σ w_v max_s I(v, s) / Σ w_v`` over the samples after ``warmup``."""
    w = check_weights(weights, mat.shape[1])
    if _uniform(w):
        return mean_max_idleness(mat, warmup)
    peak = mat[_start(warmup, mat.shape[0]):].max(axis=0).astype(np.float64)
    return float(np.dot(w, peak) / w.sum())


def worst_weighted_idleness(mat: np.ndarray, weights: Any, warmup: float = 0.0) -> float:
    """``max_v w_v · max_s I(v, s)`` over the samples after ``warmup``."""
    w = check_weights(weights, mat.shape[1])
    peak = mat[_start(warmup, mat.shape[0]):].max(axis=0).astype(np.float64)
    return float(np.max(w * peak))


def compliance_sampled(mat: np.ndarray, deadlines: Any, warmup: float = 0.0) -> np.ndarray:
    """Per vertex, the fraction of 1 s samples after ``warmup`` with ``I(v, s) ≤ d_v`` (N,)."""
    d = _check_deadlines(deadlines, mat.shape[1])
    win = mat[_start(warmup, mat.shape[0]):]
    return (win <= d[None, :]).sum(axis=0).astype(np.float64) / float(win.shape[0])


# ------------------------------------------------------------------ from the visits
def weighted_sampled_stats(trace: Trace, weights: Any, warmup: float = 0.0) -> dict[str, float]:
    """The three weighted metrics from the visits alone (no matrix), like ``sampled_stats``.

    Maxima are bit-identical to the matrix path; means agree to about 1e-7 relative (the
    matrix sums float32 samples). With uniform weights this *is* :func:`sampled_stats`.
    """
    n = trace.n_vertices
    w = check_weights(weights, n)
    start = _start(warmup, trace.n_samples)
    v, a, lo, hi, cnt = sample_segments(trace, start)
    has = cnt > 0
    peak = np.zeros(n, np.float32)
    np.maximum.at(peak, v[has], (hi[has] - a[has]).astype(np.float32))
    worst = float(np.max(w * peak.astype(np.float64)))
    if _uniform(w):
        base = sampled_stats(trace, warmup)
        return {"weighted_mean_idleness": base["mean_idleness"],
                "weighted_mean_max_idleness": base["mean_max_idleness"],
                "worst_weighted_idleness": worst}
    sums = np.bincount(v[has], weights=cnt[has] * ((lo[has] + hi[has]) / 2.0 - a[has]), minlength=n)
    n_s = float(trace.n_samples - start)
    return {"weighted_mean_idleness": float(np.dot(w, sums / n_s) / w.sum()),
            "weighted_mean_max_idleness": float(np.dot(w, peak.astype(np.float64)) / w.sum()),
            "worst_weighted_idleness": worst}


def compliance_streamed(trace: Trace, deadlines: Any, warmup: float = 0.0) -> np.ndarray:
    """:func:`compliance_sampled` from the visits alone (O(visits) memory).

    In a segment the samples ``s ∈ [lo, hi]`` read ``s − a``; those over the deadline are
    ``s > a + d``. Equal to the matrix path whenever ``s − a`` is exact in float32 (e.g.
    visit times on a 1/2ⁿ grid); otherwise a sample within float32 rounding of the deadline
    may count differently.
    """
    n = trace.n_vertices
    d = _check_deadlines(deadlines, n)
    start = _start(warmup, trace.n_samples)
    v, a, lo, hi, _ = sample_segments(trace, start)
    dv = d[v]
    finite = np.isfinite(dv)
    first_over = np.full(len(v), np.inf)
    first_over[finite] = np.floor(a[finite] + dv[finite]) + 1.0
    over = np.clip(hi - np.maximum(lo, first_over) + 1.0, 0.0, None)
    over[~finite] = 0.0
    n_s = float(trace.n_samples - start)
    return (n_s - np.bincount(v, weights=over, minlength=n)) / n_s


def compliance_exact(trace: Trace, deadlines: Any, start: float = 0.0,
                     end: float | None = None) -> np.ndarray:
    """Per vertex, the exact fraction of ``[start, end]`` with ``I(v, t) ≤ d_v`` (N,).

    Continuous time: after a reset at ``a`` (every vertex at t = 0, then each visit) the
    idleness exceeds ``d`` on ``(a + d, b)`` up to the next reset ``b``.

    Examples
    --------
    One robot on a 4-cycle of 10 m edges revisits every vertex every 40 s; a deadline of
    30 s is met three quarters of the time in steady state:

    >>> import mrpatrol
    >>> trace = mrpatrol.simulate("cycle:4:10", "cr", n_agents=1, duration=400, starts=[0]).trace
    >>> float(compliance_exact(trace, [30.0] * 4, start=40)[0])
    0.75
    """
    end = trace.duration if end is None else float(end)
    if not (math.isfinite(start) and math.isfinite(end) and end > start):
        raise ConfigError(f"compliance: need start < end, got start={start!r}, end={end!r}")
    n = trace.n_vertices
    d = _check_deadlines(deadlines, n)
    keep = trace.visit_time <= end
    t = np.concatenate([np.zeros(n), trace.visit_time[keep].astype(np.float64), np.full(n, end)])
    v = np.concatenate([np.arange(n), trace.visit_vertex[keep].astype(np.int64), np.arange(n)])
    kind = np.concatenate([np.zeros(n), np.ones(int(keep.sum())), np.full(n, 2)])
    order = np.lexsort((kind, t, v))
    t, v = t[order], v[order]
    seg = v[1:] == v[:-1]
    a, b, sv = t[:-1][seg], t[1:][seg], v[:-1][seg]
    dv = d[sv]
    lo = np.maximum(a + dv, start)  # inf deadline → lo = inf → no overtime
    hi = np.minimum(b, end)
    over = np.clip(hi - lo, 0.0, None)
    return 1.0 - np.bincount(sv, weights=over, minlength=n) / (end - start)


def compliance_summary(per_vertex: np.ndarray, deadlines: Any,
                       weights: Any | None = None) -> dict[str, Any]:
    """Mean and worst compliance over the vertices that have a deadline.

    Returns
    -------
    dict
        ``compliance_mean`` (mean over vertices with a deadline), ``compliance_weighted``
        (weighted by ``weights`` if given, else equal to the mean), ``compliance_worst`` and
        ``compliance_worst_vertex`` (lowest id on ties), ``n_deadlines``. NaN / -1 when no
        vertex has a deadline.
    """
    comp = np.asarray(per_vertex, np.float64)
    d = _check_deadlines(deadlines, len(comp))
    has = np.isfinite(d)
    if not has.any():
        nan = float("nan")
        return {"compliance_mean": nan, "compliance_weighted": nan, "compliance_worst": nan,
                "compliance_worst_vertex": -1, "n_deadlines": 0}
    sub = comp[has]
    idx = np.flatnonzero(has)
    w = np.ones(len(comp)) if weights is None else check_weights(weights, len(comp))
    worst_i = int(np.argmin(sub))
    return {"compliance_mean": float(sub.mean()),
            "compliance_weighted": float(np.dot(w[has], sub) / w[has].sum()),
            "compliance_worst": float(sub[worst_i]),
            "compliance_worst_vertex": int(idx[worst_i]),
            "n_deadlines": int(has.sum())}


def weighted_summary(trace: Trace, weights: Any, deadlines: Any | None = None,
                     mat: np.ndarray | None = None, warmup: float = 0.0,
                     matrix_bytes: int = 256 * 2**20) -> dict[str, Any]:
    """The weighted metrics and (with ``deadlines``) compliance of a run, matrix or streamed.

    Mirrors :func:`mrpatrol.metrics.summary`: the matrix is used when given or when it fits
    ``matrix_bytes`` and the memory limit, else the visits are streamed. Compliance is
    reported both exactly (``compliance_*``, continuous time over ``[warmup, duration]``)
    and from the samples (``compliance_sampled_mean``).
    """
    size = trace.n_samples * trace.n_vertices * 4
    if mat is None and size <= min(matrix_bytes, budget.memory_limit()):
        mat = idleness_matrix(trace)
    if mat is not None:
        out: dict[str, Any] = {
            "weighted_mean_idleness": weighted_mean_idleness(mat, weights, warmup),
            "weighted_mean_max_idleness": weighted_mean_max_idleness(mat, weights, warmup),
            "worst_weighted_idleness": worst_weighted_idleness(mat, weights, warmup)}
    else:
        out = weighted_sampled_stats(trace, weights, warmup)
    if deadlines is not None:
        d = _check_deadlines(deadlines, trace.n_vertices)
        exact = compliance_exact(trace, d, start=float(warmup))
        out.update(compliance_summary(exact, d, weights))
        sampled = compliance_sampled(mat, d, warmup) if mat is not None else \
            compliance_streamed(trace, d, warmup)
        out["compliance_sampled_mean"] = compliance_summary(sampled, d)["compliance_mean"]
    return out


# ------------------------------------------------------------------ runs and traces
def priorities_record(prio: Any) -> dict[str, Any]:
    """What a Trace's ``scenario`` records of a run's priorities (JSON-able): the weights
    ``resolved_priorities`` and the deadlines ``resolved_deadlines`` (None: no deadline)."""
    d = [None if not math.isfinite(x) else float(x) for x in np.asarray(prio.deadlines).tolist()]
    return {"resolved_priorities": np.asarray(prio.weights, float).tolist(),
            "resolved_deadlines": d if any(x is not None for x in d) else None}


def trace_priorities(trace: Trace) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The ``(weights, deadlines)`` a run recorded (:func:`priorities_record`), None if absent."""
    sc = trace.scenario or {}
    w, d = sc.get("resolved_priorities"), sc.get("resolved_deadlines")
    n = trace.n_vertices
    weights = None if w is None else check_weights(w, n, "resolved_priorities")
    deadlines = None if d is None else _check_deadlines(
        [math.inf if x is None else x for x in d], n)
    return weights, deadlines


#: the weighted columns of a run summary and the result store (NaN without priorities)
SUMMARY_KEYS = ("weighted_mean_idleness", "weighted_mean_max_idleness", "worst_weighted_idleness",
                "compliance_mean", "compliance_weighted", "compliance_worst",
                "compliance_worst_vertex")


def priority_summary(trace: Trace, mat: np.ndarray | None = None,
                     warmup: float = 0.0) -> dict[str, Any]:
    """:func:`weighted_summary` of a run that recorded priorities or deadlines, else {}."""
    weights, deadlines = trace_priorities(trace)
    if weights is None and deadlines is None:
        return {}
    w = np.ones(trace.n_vertices) if weights is None else weights
    return weighted_summary(trace, w, deadlines, mat=mat, warmup=warmup)
