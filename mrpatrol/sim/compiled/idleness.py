"""The 1 s idleness matrix in one compiled pass, equal to :func:`mrpatrol.metrics.idleness_matrix`.

Same definition (docs of :mod:`mrpatrol.metrics.idleness`): the sample at second s is
``s − (latest visit before s, or 0)`` in float64, stored as float32; a visit at τ resets
the samples from ``floor(τ) + 1`` on, and visits at or after the last sample are ignored.
The visits of a Trace are in time order, so one sweep over the seconds with a running
last-visit row gives every sample in O(T·N + visits), row by row.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mrpatrol.sim import budget
from mrpatrol.sim.trace import Trace


@njit(cache=True, nogil=True)
def _matrix(times, verts, n_t, n):
    out = np.empty((n_t, n), dtype=np.float32)
    cur = np.zeros(n)
    j = 0
    nv = len(times)
    limit = n_t - 1
    for s in range(n_t):
        while j < nv and times[j] < limit and np.floor(times[j]) + 1 <= s:
            v = verts[j]
            if times[j] > cur[v]:
                cur[v] = times[j]
            j += 1
        while j < nv and not times[j] < limit:  # at or after the last sample: ignored
            j += 1
        fs = float(s)
        for v in range(n):
            out[s, v] = fs - cur[v]
    return out


def idleness_matrix(trace: Trace) -> np.ndarray:
    """:func:`mrpatrol.metrics.idleness_matrix`, compiled (falls back to it for visits that
    are not in time order)."""
    from mrpatrol import metrics
    from mrpatrol.sim.compiled.pack import plain

    times = plain(trace.visit_time, np.float64)
    if len(times) > 1 and not bool(np.all(times[1:] >= times[:-1])):
        return metrics.idleness_matrix(trace)
    n_t, n = trace.n_samples, trace.n_vertices
    budget.check_idleness_matrix(n_t, n)
    return _matrix(times, plain(trace.visit_vertex, np.int64), n_t, n)
