"""Resilience metrics: how mean idleness reacts to a change of the team or the map.

All functions read the 1 s idleness matrix ``I`` of shape ``(T+1, N)`` that
:func:`mrpatrol.metrics.idleness_matrix` gives (or its row means, a 1-D series) and the
times of the changes. ``m(s)`` is the mean idleness over vertices at sample ``s = 0 … T``.
A sample reads the state as second ``s`` begins, so sample ``s = a`` still shows the world
*before* a change at ``a``; the samples after a change at ``a`` are ``s > a``.

Changes at the same instant are one change (several robots failing at 1 h are one event).
For a change at ``a``, with the previous change at ``p`` (or none) and the next at ``e``
(or the end of the run ``T``), the **segment** of the change is the samples ``a < s ≤ e``:

* ``mean_before`` — mean of ``m(s)`` over ``max(p, a − window) < s ≤ a`` (and ``s ≥ 0``);
* ``mean_after`` — mean of ``m(s)`` over ``a < s ≤ min(a + window, e)``;
* ``peak_after`` / ``time_to_peak`` — the largest ``m(s)`` in the segment and ``s − a`` there;
* ``steady_state`` ``S`` — mean of ``m(s)`` over the last ``steady_fraction`` of the segment,
  ``e − steady_fraction·(e − a) < s ≤ e`` (at least the segment's last sample);
* ``recovery_time`` — with ``R(s)`` the trailing rolling mean of ``m`` over the last
  ``rolling`` seconds (rounded to whole samples, counting only samples after the change),
  the first sample ``s*`` from which ``|R(s) − S| ≤ tolerance·S`` holds for every sample up to
  ``e``; ``recovery_time = s* − a``, 0 when ``R`` is within the band from the first sample
  after the change, and NaN when the band does not hold at ``e`` (the run ends, or the next
  change comes, before the team settles — "never recovers within the run");
* values over an empty window are NaN: a change at ``t = 0`` has no *before* (sample 0 is
  the all-zero initial state), one at ``T`` no *after*. Strict JSON writers turn NaN into null.

Defaults: ``window = 600`` s (10 min), ``rolling = 300`` s, ``tolerance = 0.10``,
``steady_fraction = 0.25``. A change in the first ``window`` seconds sees the warm-up from
all-zero idleness in its *before* window; pick changes after the warm-up to compare teams.

``cost_of_change`` compares the run after a change with a fresh team of the new size run
from the same start (t = 0, no events) over the same samples ``a < s ≤ e``: the ratio of
mean idleness, > 1 when the change costs more than just having the smaller (or larger)
team from the start. docs/open-world.md has the rationale.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from mrpatrol.errors import ConfigError

DEFAULT_WINDOW = 600.0
DEFAULT_ROLLING = 300.0
DEFAULT_TOLERANCE = 0.10
DEFAULT_STEADY_FRACTION = 0.25
METRIC_KEYS = ("at", "segment_end", "mean_before", "mean_after", "peak_after", "time_to_peak",
               "steady_state", "recovery_time")
_NAN = float("nan")


def mean_idleness_series(idleness: np.ndarray) -> np.ndarray:
    """``m(s)``: the mean over vertices of a ``(T+1, N)`` matrix (float64); 1-D passes through."""
    arr = np.asarray(idleness)
    if arr.ndim == 1:
        out = arr.astype(np.float64, copy=False)
    elif arr.ndim == 2:
        out = arr.mean(axis=1, dtype=np.float64)
    else:
        raise ConfigError(f"idleness must be a (T+1, N) matrix or a (T+1,) series, got shape {arr.shape}")
    if len(out) == 0:
        raise ConfigError("idleness has no samples")
    return out


def _check(window: float, rolling: float, tolerance: float, steady_fraction: float) -> None:
    if not (np.isfinite(window) and window > 0):
        raise ConfigError(f"resilience window must be a positive number of seconds, got {window!r}")
    if not (np.isfinite(rolling) and rolling > 0):
        raise ConfigError(f"resilience rolling window must be a positive number of seconds, got {rolling!r}")
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise ConfigError(f"resilience tolerance must be a number >= 0, got {tolerance!r}")
    if not (0 < steady_fraction <= 1):
        raise ConfigError(f"steady_fraction must be in (0, 1], got {steady_fraction!r}")


def _changes(times: Iterable[float], last: int) -> np.ndarray:
    t = np.unique(np.asarray(list(times), dtype=np.float64))
    bad = ~np.isfinite(t) | (t < 0) | (t > last)
    if bad.any():
        raise ConfigError(f"change time {t[bad][0]!r} is outside the run [0, {last}] s")
    return t


def _lo(bound: float) -> int:
    """First sample index strictly after ``bound``."""
    return max(0, int(np.floor(bound)) + 1) if np.isfinite(bound) else 0


def _mean(x: np.ndarray) -> float:
    return float(x.mean()) if len(x) else _NAN


def rolling_mean(x: np.ndarray, width: int) -> np.ndarray:
    """Trailing mean of ``x`` over the last ``width`` samples (fewer at the start)."""
    c = np.concatenate([[0.0], np.cumsum(x, dtype=np.float64)])
    j = np.arange(1, len(x) + 1)
    start = np.maximum(0, j - width)
    return (c[j] - c[start]) / (j - start)


def recovery_time(seg: np.ndarray, first_sample: int, at: float, steady: float, *,
                  rolling: float = DEFAULT_ROLLING, tolerance: float = DEFAULT_TOLERANCE) -> float:
    """Recovery time of a segment ``seg = m[first_sample:e+1]`` after a change at ``at``.

    See the module notes; NaN when the band does not hold at the segment's last sample.
    """
    if len(seg) == 0 or not np.isfinite(steady):
        return _NAN
    r = rolling_mean(seg, max(1, round(rolling)))
    ok = np.abs(r - steady) <= tolerance * abs(steady)
    if not ok[-1]:
        return _NAN
    bad = np.flatnonzero(~ok)
    if len(bad) == 0:
        return 0.0
    return float(first_sample + bad[-1] + 1 - at)


def change_metrics(idleness: np.ndarray, change_times: Iterable[float], *,
                   window: float = DEFAULT_WINDOW, rolling: float = DEFAULT_ROLLING,
                   tolerance: float = DEFAULT_TOLERANCE,
                   steady_fraction: float = DEFAULT_STEADY_FRACTION) -> list[dict[str, float]]:
    """The resilience metrics of every distinct change time (defined in the module notes).

    Parameters
    ----------
    idleness
        ``(T+1, N)`` idleness matrix at 1 s (or its ``(T+1,)`` row means).
    change_times
        Times of the events (any order, repeats allowed), each in ``[0, T]``.
    window, rolling, tolerance, steady_fraction
        See the module notes.

    Returns
    -------
    list of dict
        One dict per distinct time, in time order, with the keys :data:`METRIC_KEYS`.

    Raises
    ------
    ConfigError
        A bad parameter, idleness shape or change time.

    Examples
    --------
    >>> m = np.r_[np.full(101, 10.0), np.full(100, 20.0)]  # a step at t = 100
    >>> row = change_metrics(m, [100], window=50, rolling=1)[0]
    >>> row["mean_before"], row["mean_after"], row["recovery_time"]
    (10.0, 20.0, 0.0)
    """
    _check(window, rolling, tolerance, steady_fraction)
    m = mean_idleness_series(idleness)
    last = len(m) - 1
    times = _changes(change_times, last)
    rows: list[dict[str, float]] = []
    for k, a in enumerate(times):
        prev = times[k - 1] if k else -np.inf
        end = float(times[k + 1]) if k + 1 < len(times) else float(last)
        before = m[_lo(max(prev, a - window)):int(np.floor(a)) + 1] if a > 0 else m[:0]
        lo = _lo(a)
        hi = int(np.floor(end)) + 1
        seg = m[lo:hi]
        after = m[lo:min(hi, int(np.floor(a + window)) + 1)]
        row = {"at": float(a), "segment_end": end, "mean_before": _mean(before),
               "mean_after": _mean(after), "peak_after": _NAN, "time_to_peak": _NAN,
               "steady_state": _NAN, "recovery_time": _NAN}
        if len(seg):
            peak = int(np.argmax(seg))
            tail = seg[min(len(seg) - 1, max(0, _lo(end - steady_fraction * (end - a)) - lo)):]
            steady = float(tail.mean())
            row.update(peak_after=float(seg[peak]), time_to_peak=float(lo + peak - a),
                       steady_state=steady,
                       recovery_time=recovery_time(seg, lo, float(a), steady, rolling=rolling,
                                                   tolerance=tolerance))
        rows.append(row)
    return rows


def cost_of_change(idleness: np.ndarray, fresh_idleness: np.ndarray, at: float,
                   end: float | None = None, *, steady_fraction: float | None = None) -> float:
    """Mean idleness after a change ÷ that of a fresh team of the new size, same samples.

    Parameters
    ----------
    idleness
        The run with the change: ``(T+1, N)`` matrix or ``(T+1,)`` mean series.
    fresh_idleness
        A run of a fresh team of the size after the change, from the same start (t = 0,
        no events), at least as long as ``end``.
    at, end
        The change time and the end of its segment (default: the end of the run).
    steady_fraction
        Compare only the last fraction of ``(at, end]`` (the settled state); default: all.

    Returns
    -------
    float
        The ratio over samples ``at < s ≤ end``; NaN for an empty window or a zero fresh mean.
    """
    m = mean_idleness_series(idleness)
    f = mean_idleness_series(fresh_idleness)
    last = len(m) - 1 if end is None else float(end)
    if not (np.isfinite(at) and 0 <= at <= last <= len(m) - 1):
        raise ConfigError(f"cost_of_change: need 0 <= at <= end <= {len(m) - 1} s, got at={at!r}, "
                          f"end={end!r}")
    if len(f) - 1 < np.floor(last):
        raise ConfigError(f"cost_of_change: the fresh team's run has {len(f)} samples, fewer than "
                          f"the {int(np.floor(last)) + 1} needed up to t={last:g} s")
    start = at
    if steady_fraction is not None:
        if not 0 < steady_fraction <= 1:
            raise ConfigError(f"steady_fraction must be in (0, 1], got {steady_fraction!r}")
        start = last - steady_fraction * (last - at)
    lo, hi = _lo(start), int(np.floor(last)) + 1
    num, den = _mean(m[lo:hi]), _mean(f[lo:hi])
    return num / den if np.isfinite(den) and den != 0 else _NAN


def flatten_change_metrics(rows: Sequence[dict[str, Any]], prefix: str = "change") -> dict[str, float]:
    """``[{"at": 3600, ...}, ...]`` → ``{"change0_at": 3600, ...}`` for one flat result row."""
    return {f"{prefix}{k}_{key}": float(row[key]) for k, row in enumerate(rows) for key in METRIC_KEYS}


def resilience_from_trace(trace: Any, change_times: Iterable[float], **kwargs: Any) -> list[dict[str, float]]:
    """:func:`change_metrics` of a Trace (its idleness matrix is computed here)."""
    from mrpatrol.metrics.idleness import idleness_matrix

    return change_metrics(idleness_matrix(trace), change_times, **kwargs)


#: seconds per bin of the mean-idleness series a sweep stores per open-world run
SERIES_STEP = 60.0


def binned_series(idleness: np.ndarray, step: float = SERIES_STEP) -> np.ndarray:
    """Bin means of ``m(s)``: bin ``j`` averages the samples ``step·j < s ≤ step·(j+1)``.

    Sample 0 (the all-zero initial state) is left out; the last bin may be shorter. A sweep
    stores this series per run (``idleness_series``) so a report can draw idleness over
    time without traces.

    Examples
    --------
    >>> binned_series(np.arange(7.0), step=3).tolist()
    [2.0, 5.0]
    >>> binned_series(np.arange(8.0), step=3).tolist()
    [2.0, 5.0, 7.0]
    """
    m = mean_idleness_series(idleness)
    if not (np.isfinite(step) and step > 0):
        raise ConfigError(f"series step must be a positive number of seconds, got {step!r}")
    s = np.arange(1, len(m))
    if len(s) == 0:
        return np.zeros(0)
    j = ((s - 1) // step).astype(np.int64)
    sums = np.bincount(j, weights=m[1:])
    counts = np.bincount(j)
    return sums / counts


def _null(x: float) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def run_resilience(idleness: np.ndarray, change_rows: Sequence[dict[str, Any]],
                   fresh_idleness: np.ndarray | None = None,
                   window: tuple[float, float] | None = None) -> dict[str, Any]:
    """The per-run resilience fields of a result row (docs/open-world.md, "Resilience metrics").

    Parameters
    ----------
    idleness
        The run's ``(T+1, N)`` idleness matrix or its mean series ``m(s)``.
    change_rows
        :func:`change_metrics` of the run (one dict per distinct change time).
    fresh_idleness
        The paired fresh-team run (no events), or None when the run has no baseline.
    window
        ``(a, e)``: the samples ``a < s ≤ e`` the cost of the change compares (the first
        change and its segment end); default: the first change row's.

    Returns
    -------
    dict
        ``change_<key>`` for every key of :data:`METRIC_KEYS` of the *first* change (NaN when
        there is none), ``cost_of_change`` (mean of ``m`` over the window ÷ the fresh team's),
        ``settled_cost_of_change`` (the same over the last ``DEFAULT_STEADY_FRACTION`` of the
        window), ``fresh_mean_idleness`` (the fresh team's mean over the window), ``changes``
        (JSON of every change row, NaN written as null), ``idleness_series`` and
        ``series_step`` (:func:`binned_series`).

    Examples
    --------
    >>> m = np.r_[np.full(61, 10.0), np.full(60, 30.0)]
    >>> f = np.full(121, 20.0)
    >>> out = run_resilience(m, change_metrics(m, [60], window=30, rolling=1), f)
    >>> out["change_mean_after"], out["cost_of_change"], out["fresh_mean_idleness"]
    (30.0, 1.5, 20.0)
    """
    import json

    m = mean_idleness_series(idleness)
    first = change_rows[0] if change_rows else {}
    out: dict[str, Any] = {f"change_{k}": float(first.get(k, _NAN)) for k in METRIC_KEYS}
    out.update(cost_of_change=_NAN, settled_cost_of_change=_NAN, fresh_mean_idleness=_NAN)
    if window is None and first:
        window = (float(first["at"]), float(first["segment_end"]))
    if fresh_idleness is not None and window is not None and window[0] < window[1]:
        f = mean_idleness_series(fresh_idleness)
        a, e = window
        out["cost_of_change"] = cost_of_change(m, f, a, e)
        out["settled_cost_of_change"] = cost_of_change(m, f, a, e, steady_fraction=DEFAULT_STEADY_FRACTION)
        out["fresh_mean_idleness"] = _mean(f[_lo(a):int(np.floor(e)) + 1])
    out["changes"] = json.dumps([{k: _null(row[k]) for k in METRIC_KEYS} for row in change_rows])
    out["idleness_series"] = binned_series(m).tolist()
    out["series_step"] = SERIES_STEP
    return out


#: the result-store columns :func:`run_resilience` fills (besides ``n_events``)
RUN_KEYS = (*(f"change_{k}" for k in METRIC_KEYS), "cost_of_change", "settled_cost_of_change",
            "fresh_mean_idleness", "changes", "idleness_series", "series_step")
