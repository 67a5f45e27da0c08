"""Priority-weighted attack outcomes: what an attack at a vertex costs (issue 13).

An operator values a vertex by its priority ``w_v`` (:mod:`mrpatrol.graph.priorities`), so
the expected loss of an attack at ``v`` is ``p_success(v) · w_v``. For the adversaries that
score every vertex (``Outcomes.per_vertex``: the columns are the vertices) this module
turns the per-vertex success rates ``q_v`` into

* ``weighted_q`` — ``Σ_v w_v q_v / Σ_v w_v``, the success rate of an attacker who picks its
  target with probability proportional to its value (equal to ``q`` with equal weights);
* ``expected_loss`` — ``max_v w_v q_v``, the expected loss of the best single target for an
  attacker who knows the priorities (in weight units; ``max_v q_v`` with weights 1).

Runs without priorities, or adversaries whose columns are not vertices, give NaN.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: the columns this module adds to an attack table row
LOSS_COLUMNS = ("weighted_q", "expected_loss")


def priority_loss(outcomes: Any, weights: np.ndarray | None) -> dict[str, float]:
    """``weighted_q`` and ``expected_loss`` of one evaluation (module notes); NaN when
    there are no weights or the outcome columns are not the vertices.

    Examples
    --------
    >>> from mrpatrol.adversary.windows import Outcomes
    >>> out = Outcomes(np.array([[1.0, 0.0], [0.0, 0.0]]), np.ones((2, 2), bool), True)
    >>> priority_loss(out, np.array([1.0, 3.0]))     # q = [0.5, 0]
    {'weighted_q': 0.125, 'expected_loss': 0.5}
    """
    nan = {k: float("nan") for k in LOSS_COLUMNS}
    if weights is None or not getattr(outcomes, "per_vertex", False):
        return nan
    q = outcomes.per_column()
    w = np.asarray(weights, np.float64)
    if q.shape != w.shape:
        return nan
    ok = np.isfinite(q)
    if not ok.any():
        return nan
    return {"weighted_q": float(np.dot(w[ok], q[ok]) / w[ok].sum()),
            "expected_loss": float(np.max(w[ok] * q[ok]))}


def trace_weights(trace: Any) -> np.ndarray | None:
    """The vertex weights a run recorded (None: no priorities)."""
    from mrpatrol.metrics.weighted import trace_priorities

    return trace_priorities(trace)[0]
