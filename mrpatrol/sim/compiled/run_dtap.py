"""DTAP scenario → packed arrays → :func:`~mrpatrol.sim.compiled.kernel_dtap.run_dtap` → Trace.

The tables come from the very objects the Python strategy reads: the cost rows of
:func:`~mrpatrol.strategies.dta_common.cost_table` (rounded on integral maps), the dense
hop matrix of :func:`~mrpatrol.strategies.dta_common.hop_table` and the hop terms
``θ_hop·N·hops`` of :func:`~mrpatrol.strategies.dta_common.hop_terms`, so the kernel starts
from the same numbers (graphs up to the dense-matrix limit; :mod:`.support` checks it).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mrpatrol.graph.core import PatrolGraph
from mrpatrol.sim.compiled import kernel_dtap as K
from mrpatrol.sim.compiled.pack import CR, graph_arrays, plain, team_arrays


def dtap_tables(graph: PatrolGraph, params: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(costs, hops, hop terms), each (N, N), as :class:`~mrpatrol.strategies.dtap.DTAP` builds them."""
    from mrpatrol.strategies.dta_common import cost_table, cost_unit, hop_table, hop_terms

    n = graph.n_vertices
    table = cost_table(graph, cost_unit(graph, params.cost_unit))
    costs = np.stack([table.row(u) for u in range(n)]) if n else np.zeros((0, 0))
    hops = hop_table(graph)
    terms = hop_terms(graph, params.theta_hop * n)
    hop_mat = np.stack([hops.row(u) for u in range(n)]).astype(np.int64)
    term_mat = np.stack([terms[u] for u in range(n)])
    return plain(costs, np.float64), hop_mat, plain(term_mat, np.float64)


def next_hops(graph: PatrolGraph, g: dict[str, np.ndarray]) -> np.ndarray:
    """``nhop[v, goal]``: the vertex ``Engine._motion`` moves to from ``v`` towards ``goal``
    — the goal when it is a neighbour whose direct edge is a shortest path, else
    ``paths.next_hop(v, goal)`` (the predecessor of v in the dense tree rooted at the goal)."""
    n = graph.n_vertices
    paths = graph.paths
    nhop = np.empty((n, n), dtype=np.int64)
    for goal in range(n):
        nhop[:, goal] = paths._row(goal)[1]  # next_hop(v, goal) for every v
    np.fill_diagonal(nhop, np.arange(n))
    rows = np.repeat(np.arange(n), np.diff(g["indptr"]))
    ok = g["direct"]
    nhop[rows[ok], g["indices"][ok]] = g["indices"][ok]
    return nhop


def pack_dtap(graph: PatrolGraph, params: Any, n_agents: int, *, duration: float, speed: float,
              loss: float, loss_mode: str, comm_range: float | None,
              delay: float) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's (fpar, ipar) for one run."""
    n = graph.n_vertices
    fpar = np.zeros(K.N_F)
    ipar = np.zeros(K.N_I, dtype=np.int64)
    fpar[K.F_SPEED], fpar[K.F_DURATION], fpar[K.F_LOSS], fpar[K.F_DELAY] = speed, duration, loss, delay
    fpar[K.F_RANGE2] = 0.0 if comm_range is None else comm_range * comm_range
    fpar[K.F_TIMEOUT], fpar[K.F_THETA] = params.timeout, params.theta_idleness
    fpar[K.F_GAIN] = 1.0 + params.hist
    fpar[K.F_INIT] = 2.0 * n if params.initial_idleness is None else params.initial_idleness
    fpar[K.F_SILENCE] = 0.0 if params.silence_timeout is None else params.silence_timeout
    ipar[K.I_PER_MESSAGE] = loss_mode == "per_message"
    ipar[K.I_HAS_RANGE] = comm_range is not None
    ipar[K.I_REPLACE] = params.ties == "replace"
    ipar[K.I_QUANTISE] = bool(params.quantise)
    ipar[K.I_LEARN_PASSES] = bool(params.learn_passes)
    ipar[K.I_HAS_SILENCE] = params.silence_timeout is not None
    return fpar, ipar


def run_dtap(scenario: Any, graph: PatrolGraph, starts: list[int], params: Any,
             fail_t: np.ndarray, fail_r: np.ndarray, cap: int) -> tuple[np.ndarray, ...]:
    """The kernel's output arrays for a supported DTAP scenario (:func:`.runner.run_compiled`)."""
    g = graph_arrays(graph, CR, False)
    costs, hops, terms = dtap_tables(graph, params)
    fpar, ipar = pack_dtap(graph, params, scenario.n_agents, duration=float(scenario.duration),
                           speed=float(scenario.speed), loss=float(scenario.loss),
                           loss_mode=scenario.loss_mode, comm_range=scenario.comm_range,
                           delay=float(scenario.delay))
    team = team_arrays(scenario.n_agents, int(scenario.seed), list(starts))
    return K.run_dtap(g["indptr"], g["indices"], g["lengths"], g["positions"], next_hops(graph, g),
                      costs, hops, terms, team["starts"], team["mt"], fpar, ipar,
                      fail_t, fail_r, cap)


__all__: Sequence[str] = ("dtap_tables", "next_hops", "pack_dtap", "run_dtap")
