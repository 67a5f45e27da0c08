"""Idleness metrics from a Trace, exact and vectorised (never accumulated step by step).

Definitions (README "Semantics"):

* instantaneous idleness ``I(v, t) = t − last_visit(v)``, every vertex at 0 at t = 0;
* ``idleness_matrix``: I sampled at t = 0, 1, …, floor(T) — shape (T+1, N), float32.
  A sample reads the state as second s begins: a visit at exactly s resets the samples
  after it, so the sample at s holds the full gap (the peak of the sawtooth). Visits at
  integer times (grids, unit speeds) then give the exact maximum, and the sampled mean
  is unbiased whenever visit times are spread over the second;
* mean idleness: mean over samples of the mean over vertices;
* mean-max idleness: mean over vertices of the largest sampled idleness of each vertex;
* worst idleness: the largest sample;
* interval mean: the mean gap between successive visits of a vertex, pooled over all
  gaps (patrolling_sim's "average idleness"; about twice the time average);
* ``time_average_idleness``: the exact continuous-time mean (no sampling), for analytic
  checks and lower bounds.

The examples use one robot patrolling a cycle of four 10 m edges (``cycle:4:10``) at
1 m/s for 400 s: every vertex is visited every 40 s, so the gap between visits — and
the largest idleness — is 40 s, and the time average of the sawtooth tends to 20 s.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mrpatrol.errors import ConfigError
from mrpatrol.sim import budget
from mrpatrol.sim.trace import Trace

_BLOCK_BYTES = 64 * 2**20
#: :func:`summary` reads the idleness matrix up to this size (bit-identical to the
#: metrics on it) and streams longer runs through :func:`sampled_stats`.
MATRIX_SUMMARY_BYTES = 256 * 2**20


def idleness_matrix(trace: Trace) -> np.ndarray:
    """Idleness of every vertex at every whole second.

    A visit at time τ > 0 resets the samples at s > τ (see the module notes); every
    vertex is 0 at s = 0. The matrix is built column block by column block so a
    10,000-vertex graph needs little more than the float32 output.

    Parameters
    ----------
    trace : Trace

    Returns
    -------
    numpy.ndarray
        float32, shape ``(floor(duration) + 1, n_vertices)``: ``I(v, s)`` at s = 0, 1, ….

    Raises
    ------
    ConfigError
        The matrix would exceed the memory limit (:mod:`mrpatrol.sim.budget`);
        :func:`summary` and :func:`sampled_stats` give the metrics without it.

    Examples
    --------
    >>> import mrpatrol
    >>> from mrpatrol import metrics
    >>> trace = mrpatrol.simulate("cycle:4:10", "cr", n_agents=1, duration=400, starts=[0]).trace
    >>> m = metrics.idleness_matrix(trace)
    >>> m.shape, m[9:12, 3].tolist()                # vertex 3 is reached at t = 10
    ((401, 4), [9.0, 10.0, 1.0])
    """
    n_t, n = trace.n_samples, trace.n_vertices
    budget.check_idleness_matrix(n_t, n)
    times = trace.visit_time
    keep = times < n_t - 1
    times, verts = times[keep], trace.visit_vertex[keep].astype(np.int64)
    rows = np.floor(times).astype(np.int64) + 1
    out = np.empty((n_t, n), dtype=np.float32)
    s = np.arange(n_t, dtype=np.float64)[:, None]
    block = max(1, _BLOCK_BYTES // (8 * n_t))
    order = np.argsort(verts, kind="stable")
    verts_sorted = verts[order]
    for c0 in range(0, n, block):
        c1 = min(n, c0 + block)
        lo, hi = np.searchsorted(verts_sorted, [c0, c1])
        idx = order[lo:hi]
        last = np.full((n_t, c1 - c0), -np.inf)
        last[0, :] = 0.0
        np.maximum.at(last, (rows[idx], verts[idx] - c0), times[idx])
        np.maximum.accumulate(last, axis=0, out=last)
        out[:, c0:c1] = s - last
    return out


def _start(warmup: float, n_samples: int) -> int:
    if not (math.isfinite(warmup) and warmup >= 0):
        raise ConfigError(f"warm-up must be a finite number of seconds ≥ 0, got {warmup!r}")
    start = int(np.ceil(warmup))
    if start >= n_samples:
        raise ConfigError(f"warm-up {warmup} s leaves no samples (the run has {n_samples} "
                          "samples, one per second)")
    return start


def _window(mat: np.ndarray, warmup: float) -> np.ndarray:
    return mat[_start(warmup, mat.shape[0]):]


def mean_idleness(mat: np.ndarray, warmup: float = 0.0) -> float:
    """Mean over the 1 s samples (after ``warmup`` seconds) of the mean over vertices.

    Parameters
    ----------
    mat : numpy.ndarray
        An :func:`idleness_matrix`.
    warmup : float, default 0
        Seconds at the start left out.

    Examples
    --------
    >>> import mrpatrol
    >>> from mrpatrol import metrics
    >>> trace = mrpatrol.simulate("cycle:4:10", "cr", n_agents=1, duration=400, starts=[0]).trace
    >>> m = metrics.idleness_matrix(trace)
    >>> round(metrics.mean_idleness(m), 3), round(metrics.mean_idleness(m, warmup=40), 3)
    (19.825, 20.512)
    """
    return float(_window(mat, warmup).mean(dtype=np.float64))


def mean_max_idleness(mat: np.ndarray, warmup: float = 0.0) -> float:
    """Mean over vertices of each vertex's largest 1 s sample (after ``warmup``).

    Examples
    --------
    >>> import mrpatrol
    >>> from mrpatrol import metrics
    >>> trace = mrpatrol.simulate("cycle:4:10", "cr", n_agents=1, duration=400, starts=[0]).trace
    >>> metrics.mean_max_idleness(metrics.idleness_matrix(trace))
    40.0
    """
    return float(_window(mat, warmup).max(axis=0).mean(dtype=np.float64))


def worst_idleness(mat: np.ndarray, warmup: float = 0.0) -> float:
    """The largest 1 s sample of any vertex (after ``warmup``).

    Examples
    --------
    >>> import mrpatrol
    >>> from mrpatrol import metrics
    >>> trace = mrpatrol.simulate("cycle:4:10", "cr", n_agents=1, duration=400, starts=[0]).trace
    >>> metrics.worst_idleness(metrics.idleness_matrix(trace))
    40.0
    """
    return float(_window(mat, warmup).max())


def _by_vertex(t: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``np.lexsort((t, v))``: the visits ordered by vertex, then time, then index.

    Traces list their visits in time order, and then a stable sort by vertex alone gives
    the very same permutation; with vertex ids below 2¹⁶ numpy sorts them as uint16 by
    radix, about ten times faster than the lexsort. Other inputs take the lexsort."""
    if len(t) < 2:
        return np.lexsort((t, v))
    if not bool(np.all(t[1:] >= t[:-1])):
        return np.lexsort((t, v))
    if int(v.min()) >= 0 and int(v.max()) < 1 << 16:
        return np.argsort(v.astype(np.uint16), kind="stable")
    return np.argsort(v, kind="stable")


def _gaps(trace: Trace) -> tuple[np.ndarray, np.ndarray]:
    """Gaps between successive visits of each vertex, and the vertex of each gap."""
    keep = trace.visit_time <= trace.duration
    t, v = trace.visit_time[keep], trace.visit_vertex[keep]
    order = _by_vertex(t, v)
    t, v = t[order], v[order]
    same = v[1:] == v[:-1]
    return np.diff(t)[same], v[1:][same]


def interval_stats(trace: Trace) -> dict[str, float]:
    """patrolling_sim's interval statistics (simulator-notes.md §2.3–2.4).

    Each vertex's first visit gives no sample. ``interval_mean`` pools all gaps;
    ``node_mean``/``node_worst`` average per vertex over the vertices with at least one
    gap (``vertices_without_gap`` counts the others instead of averaging them in as 0).
    """
    gaps, gv = _gaps(trace)
    if len(gaps) == 0:
        nan = float("nan")
        return {"interval_mean": nan, "interval_std": nan, "interval_max": nan,
                "node_mean": nan, "node_worst": nan, "n_intervals": 0,
                "vertices_without_gap": trace.n_vertices}
    counts = np.bincount(gv, minlength=trace.n_vertices)
    sums = np.bincount(gv, weights=gaps, minlength=trace.n_vertices)
    has = counts > 0
    per_node = sums[has] / counts[has]
    return {
        "interval_mean": float(gaps.mean()),
        "interval_std": float(gaps.std()),
        "interval_max": float(gaps.max()),
        "node_mean": float(per_node.mean()),
        "node_worst": float(per_node.max()),
        "n_intervals": len(gaps),
        "vertices_without_gap": int((~has).sum()),
    }


def interval_mean_idleness(trace: Trace) -> float:
    """Mean gap between successive visits of a vertex, pooled over all gaps (s).

    patrolling_sim's "average idleness"; NaN when no vertex is visited twice.

    Examples
    --------
    >>> import mrpatrol
    >>> from mrpatrol import metrics
    >>> trace = mrpatrol.simulate("cycle:4:10", "cr", n_agents=1, duration=400, starts=[0]).trace
    >>> metrics.interval_mean_idleness(trace)
    40.0
    """
    return interval_stats(trace)["interval_mean"]


def time_average_idleness(trace: Trace, start: float = 0.0, end: float | None = None) -> float:
    """Exact mean of I(v, t) over t ∈ [start, end] and all vertices (continuous time).

    Parameters
    ----------
    trace : Trace
    start, end : float
        The time window (default: the whole run).

    Raises
    ------
    ConfigError
        ``end`` is not after ``start``.

    Examples
    --------
    >>> import mrpatrol
    >>> from mrpatrol import metrics
    >>> trace = mrpatrol.simulate("cycle:4:10", "cr", n_agents=1, duration=400, starts=[0]).trace
    >>> metrics.time_average_idleness(trace)
    19.375
    >>> metrics.time_average_idleness(trace, start=40)   # the steady sawtooth
    20.0
    """
    end = trace.duration if end is None else float(end)
    if not (math.isfinite(start) and math.isfinite(end) and end > start):
        raise ConfigError(f"time_average_idleness: need start < end, got start={start!r}, end={end!r}")
    n = trace.n_vertices
    keep = trace.visit_time <= end
    t, v = trace.visit_time[keep], trace.visit_vertex[keep]
    # every vertex "reset" at 0, then its visits, then a sentinel at `end`
    t = np.concatenate([np.zeros(n), t, np.full(n, end)])
    v = np.concatenate([np.arange(n), v, np.arange(n)])
    kind = np.concatenate([np.zeros(n), np.ones(int(keep.sum())), np.full(n, 2)])
    order = np.lexsort((kind, t, v))
    t, v = t[order], v[order]
    seg = v[1:] == v[:-1]
    a, b = t[:-1][seg], t[1:][seg]
    lo, hi = np.maximum(a, start), np.minimum(b, end)
    ok = hi > lo
    area = ((hi - a) ** 2 - (lo - a) ** 2)[ok] / 2.0
    return float(area.sum() / ((end - start) * n))


def first_cover_time(trace: Trace) -> float:
    """First time every vertex has been visited (inf if some never is).

    Examples
    --------
    >>> import mrpatrol
    >>> from mrpatrol import metrics
    >>> trace = mrpatrol.simulate("cycle:4:10", "cr", n_agents=1, duration=400, starts=[0]).trace
    >>> metrics.first_cover_time(trace)
    30.0
    """
    t, v = trace.visit_time, trace.visit_vertex
    # the earliest visit of each vertex: the first of its group in (vertex, time) order
    order = _by_vertex(t, v)
    vs = v[order]
    head = np.ones(len(vs), dtype=bool)
    head[1:] = vs[1:] != vs[:-1]
    if int(head.sum()) < trace.n_vertices:  # some vertex never visited
        return math.inf
    return float(t[order][head].max())


def sample_segments(trace: Trace, start: int) -> tuple[np.ndarray, ...]:
    """The 1 s samples between successive resets of each vertex, from the visits.

    Returns ``v, a, lo, hi, cnt``: each segment's vertex, its last reset (visit) time
    ``a``, and the sample range ``[lo, hi]`` (``cnt`` samples, possibly 0, none before
    ``start``) that read ``s − a`` — the rule of :func:`idleness_matrix`. Shared by
    :func:`sampled_stats` and the weighted metrics (:mod:`mrpatrol.metrics.weighted`).
    """
    n_t, n = trace.n_samples, trace.n_vertices
    last_s = n_t - 1
    keep = trace.visit_time < last_s
    t = np.concatenate([np.zeros(n), trace.visit_time[keep].astype(np.float64)])
    v = np.concatenate([np.arange(n), trace.visit_vertex[keep].astype(np.int64)])
    order = np.lexsort((t, v))
    t, v = t[order], v[order]
    # segment i: last visit a = t[i], next visit b = t[i+1] of the same vertex (or the end)
    nxt = np.empty_like(t)
    nxt[:-1] = t[1:]
    same = np.zeros(len(t), bool)
    same[:-1] = v[1:] == v[:-1]
    hi = np.where(same, np.floor(nxt), float(last_s))
    lo = np.floor(t) + 1.0
    lo[t == 0.0] = 0.0  # the sample at s = 0 reads 0 (a visit at 0 changes nothing)
    lo = np.maximum(lo, float(start))
    cnt = np.maximum(hi - lo + 1.0, 0.0)
    return v, t, lo, hi, cnt


def sampled_stats(trace: Trace, warmup: float = 0.0) -> dict[str, float]:
    """Mean, mean-max and worst of the 1 s samples, from the visits alone.

    Gives what :func:`mean_idleness`, :func:`mean_max_idleness` and :func:`worst_idleness`
    give on :func:`idleness_matrix`, in O(visits) time and memory, never building the
    (T+1) × N matrix. Between successive visits ``a < b`` of a vertex the samples
    ``s ∈ (a, b]`` read ``s − a`` (the matrix's rule: a visit at τ resets the samples
    after τ), so their sum and maximum are closed forms. Maxima are bit-identical to the
    matrix path (float32 rounding is monotone); the mean sums exact float64 values where
    the matrix path sums float32 samples, so the two agree to about 1e-7 relative (exactly
    when visits fall on whole seconds below 2²⁴ s).
    """
    n_t, n = trace.n_samples, trace.n_vertices
    start = _start(warmup, n_t)
    v, t, lo, hi, cnt = sample_segments(trace, start)
    has = cnt > 0
    total = float(np.sum(cnt[has] * ((lo[has] + hi[has]) / 2.0 - t[has])))
    peak = np.zeros(n, np.float32)
    np.maximum.at(peak, v[has], (hi[has] - t[has]).astype(np.float32))
    return {"mean_idleness": total / (float(n_t - start) * n),
            "mean_max_idleness": float(peak.mean(dtype=np.float64)),
            "worst_idleness": float(peak.max())}


def summary(trace: Trace, mat: np.ndarray | None = None, warmup: float = 0.0,
            fresh: Trace | None = None) -> dict[str, Any]:
    """The headline numbers of a run (all in seconds).

    With ``mat`` (the run's :func:`idleness_matrix`), or when that matrix is at most
    :data:`MATRIX_SUMMARY_BYTES` (and the memory limit), the idleness metrics come from the
    matrix; longer runs use :func:`sampled_stats`, so memory stays bounded by the visits
    whatever the duration.

    Parameters
    ----------
    trace : Trace
    mat : numpy.ndarray, optional
        The run's :func:`idleness_matrix`, if already built.
    warmup : float, default 0
        Seconds at the start left out of the sampled metrics.
    fresh : Trace, optional
        For a run with events: the fresh-team run to compare with (docs/open-world.md,
        "Cost of the change"); adds ``cost_of_change`` and ``settled_cost_of_change`` of
        the first change.

    Returns
    -------
    dict
        ``mean_idleness``, ``mean_max_idleness``, ``worst_idleness``,
        ``interval_mean_idleness``, ``n_visits``, ``sim_seconds``, ``first_cover_time``,
        ``messages_sent``, ``messages_delivered``. NaN and inf are possible (e.g. no
        second visit); mrpatrol's JSON writers turn them into ``null``. A run with events
        (docs/open-world.md) adds ``n_events`` and the per-change resilience metrics
        (:func:`mrpatrol.metrics.resilience.change_metrics` with its defaults), flattened
        as ``change{k}_{key}`` (:func:`~mrpatrol.metrics.resilience.flatten_change_metrics`).
        A run with priorities or deadlines (docs/priorities.md) adds the weighted metrics and
        deadline compliance (:func:`mrpatrol.metrics.weighted.priority_summary`).
        A run with interference or a radio model (docs/realism.md) adds ``interferences``,
        ``interferences_per_min``, ``comm_sent``, ``comm_delivered``, ``comm_lost_<reason>``.

    Examples
    --------
    >>> import mrpatrol
    >>> from mrpatrol import metrics
    >>> trace = mrpatrol.simulate("cycle:4:10", "cr", n_agents=1, duration=400, starts=[0]).trace
    >>> s = metrics.summary(trace)
    >>> s["mean_max_idleness"], s["interval_mean_idleness"], s["n_visits"]
    (40.0, 40.0, 41)
    """
    size = trace.n_samples * trace.n_vertices * 4
    if mat is None and size <= min(MATRIX_SUMMARY_BYTES, budget.memory_limit()):
        mat = idleness_matrix(trace)
    if mat is not None:
        # mean_max_idleness and worst_idleness from one pass: the largest sample is the
        # largest per-vertex maximum (max is exact)
        peak = _window(mat, warmup).max(axis=0)
        idle = {"mean_idleness": mean_idleness(mat, warmup),
                "mean_max_idleness": float(peak.mean(dtype=np.float64)),
                "worst_idleness": float(peak.max())}
    else:
        idle = sampled_stats(trace, warmup)
    iv = interval_stats(trace)
    from mrpatrol.metrics.weighted import priority_summary  # weighted builds on this module

    return {
        **idle,
        **priority_summary(trace, mat, warmup),
        **_change_summary(trace, mat, fresh),
        "interval_mean_idleness": iv["interval_mean"],
        "n_visits": trace.n_visits,
        "sim_seconds": trace.duration,
        "first_cover_time": first_cover_time(trace),
        "messages_sent": int(np.sum(trace.messages_sent)) if trace.messages_sent is not None else 0,
        "messages_delivered": int(np.sum(trace.messages_delivered))
        if trace.messages_delivered is not None else 0,
        **_realism_summary(trace),
    }


def _realism_summary(trace: Trace) -> dict[str, Any]:
    """Interference and radio-model counts of a realism run (docs/realism.md; {} otherwise):
    ``interferences`` and ``interferences_per_min`` (patrolling_sim's info.csv rate:
    count / duration · 60), ``comm_sent``, ``comm_delivered`` and ``comm_lost_<reason>``."""
    rz = getattr(trace, "realism", None) or {}
    out: dict[str, Any] = {}
    if "interferences" in rz:
        total = int(sum(rz["interferences"]))
        out["interferences"] = total
        out["interferences_per_min"] = total / trace.duration * 60.0 if trace.duration > 0 else 0.0
    comm = rz.get("comm")
    if comm:
        out["comm_sent"], out["comm_delivered"] = int(comm["sent"]), int(comm["delivered"])
        for reason, k in comm.get("lost", {}).items():
            out[f"comm_lost_{reason}"] = int(k)
    return out


def _change_summary(trace: Trace, mat: np.ndarray | None, fresh: Trace | None = None) -> dict[str, Any]:
    """``n_events`` and the flattened per-change metrics of an open-world run ({} if static)."""
    events = getattr(trace, "events", None)
    if not events:
        return {}
    from mrpatrol.metrics.resilience import change_metrics, flatten_change_metrics, run_resilience

    times = np.unique(np.asarray([float(e["at"]) for e in events]))
    if mat is None:
        mat = idleness_matrix(trace)
    rows = change_metrics(mat, times)
    out = {"n_events": len(events), **flatten_change_metrics(rows)}
    if fresh is not None:
        res = run_resilience(mat, rows, idleness_matrix(fresh))
        out.update(cost_of_change=res["cost_of_change"], settled_cost_of_change=res["settled_cost_of_change"])
    return out
