"""CMA-ES search of the VNS network's weights on multi-robot patrols (issue 14).

The same search as :mod:`mrpatrol.learn.mns_search` (its :class:`SearchSet` of random
training graphs and team sizes, CR as the reference, the objective the geometric mean of
``sqrt(mean idleness ratio × mean-max idleness ratio)``), for the strategy ``vns``
(:mod:`mrpatrol.strategies.vns`). Optionally each scenario is also run under message loss
(``losses``), so the weights are not fitted to ideal communication only. Candidates are
rounded to :data:`mrpatrol.learn.mns_search.SEARCH_DIGITS` significant digits before they
are simulated; the best evaluated candidate is the result (a function of the seeds alone).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from functools import lru_cache
from typing import Any

import numpy as np

from mrpatrol.errors import ConfigError
from mrpatrol.learn.mns_search import SEARCH_DIGITS, SearchResult, SearchSet, cma_minimise
from mrpatrol.models.vns_weights import VNSNeuron, VNSWeights
from mrpatrol.sim.api import simulate

REFERENCE = "cr"


def _metrics(g, strategy: str, k: int, run: int, duration: float, loss: float,
             params: dict[str, Any]) -> tuple[float, float]:
    res = simulate(g, strategy=strategy, n_agents=k, duration=duration, seed=run, loss=loss, **params)
    return float(res.mean_idleness), float(res.mean_max_idleness)


@lru_cache(maxsize=4)
def reference_metrics(ss: SearchSet, losses: tuple[float, ...]) -> tuple[tuple[float, float], ...]:
    """CR's (mean, mean-max) idleness on every (scenario, loss), cached per process."""
    return tuple(_metrics(g, REFERENCE, k, run, ss.duration, loss, {})
                 for _, g, k, run in ss.scenarios() for loss in losses)


def objective(weights: VNSWeights, ss: SearchSet, losses: tuple[float, ...] = (0.0,)) -> float:
    """Geometric mean over scenarios × losses of ``sqrt(mean ratio × mean-max ratio)`` to CR."""
    logs = []
    keys = [(g, k, run, loss) for _, g, k, run in ss.scenarios() for loss in losses]
    for (g, k, run, loss), (rm, rx) in zip(keys, reference_metrics(ss, losses), strict=True):
        m, x = _metrics(g, "vns", k, run, ss.duration, loss, {"weights": weights})
        logs.append(0.5 * (math.log(m / rm) + math.log(x / rx)))
    return math.exp(float(np.mean(logs)))


def to_vector(w: VNSWeights) -> np.ndarray:
    """``[a0, b0, g0, alpha0, a1, ..., margin]``."""
    return np.array([v for n in w.neurons for v in (n.a, n.b, n.g, n.alpha)] + [w.margin])


def from_vector(x: Sequence[float], digits: int = SEARCH_DIGITS) -> VNSWeights:
    """VNS weights from :func:`to_vector`'s layout, rounded; the margin is clipped to [0, 10].

    Examples
    --------
    >>> from_vector([1 / 3, -1, 0.5, 0.1, -0.2]).margin
    0.0
    """
    if len(x) % 4 != 1 or len(x) < 5:
        raise ConfigError(f"a VNS vector needs 4 numbers per neuron and a margin, got {len(x)}")
    r = [float(f"{float(v):.{digits}g}") for v in x]
    neurons = [VNSNeuron(a=r[i], b=r[i + 1], g=r[i + 2], alpha=r[i + 3]) for i in range(0, len(r) - 1, 4)]
    return VNSWeights(neurons=neurons, margin=min(max(r[-1], 0.0), 10.0))


def team_indices(w: VNSWeights, frozen_neurons: int) -> list[int]:
    """Indices of :func:`to_vector` that the ``team`` search frees: every neuron's ``g``, all
    of the neurons after the first ``frozen_neurons``, and the margin. With the first
    neurons an MNS (g = 0 at the start), a lone robot keeps those neurons' terms; the freed
    neurons after them act on its idleness and distance inputs too, so it is not exactly
    that MNS.

    Examples
    --------
    >>> from mrpatrol.models.vns_weights import VNSNeuron
    >>> n = VNSNeuron(a=1, b=-1, g=0, alpha=0.1)
    >>> team_indices(VNSWeights(neurons=[n, n]), 1)
    [2, 4, 5, 6, 7, 8]
    """
    out = []
    for k in range(len(w.neurons)):
        out += [4 * k + 2] if k < frozen_neurons else [4 * k, 4 * k + 1, 4 * k + 2, 4 * k + 3]
    return [*out, 4 * len(w.neurons)]


def search_vns(start: VNSWeights, ss: SearchSet, *, losses: tuple[float, ...] = (0.0,),
               generations: int = 20, sigma: float = 0.2, popsize: int | None = None, seed: int = 0,
               free: Sequence[int] | None = None,
               on_generation: Callable[[dict[str, Any]], None] | None = None) -> SearchResult:
    """CMA-ES over the VNS weights (only the :func:`to_vector` indices ``free``, default
    all), started from ``start``; the best evaluated candidate wins."""
    try:
        import cma  # noqa: F401  (here for the error message; cma_minimise uses it)
    except ImportError:  # pragma: no cover - the learn extra has it
        raise ConfigError("the VNS search needs the cma package: pip install 'mrpatrol[learn]'") from None
    t0 = time.perf_counter()
    full = to_vector(start)
    idx = np.arange(len(full)) if free is None else np.asarray(list(free), dtype=int)
    if not len(idx) or idx.min() < 0 or idx.max() >= len(full):
        raise ConfigError(f"free indices must lie in 0..{len(full) - 1}, got {list(idx)}")

    def decode(x: Sequence[float]) -> VNSWeights:
        v = full.copy()
        v[idx] = x
        return from_vector(v)

    return cma_minimise(full[idx], decode, lambda w: objective(w, ss, losses), generations=generations,
                        sigma=sigma, popsize=popsize, seed=seed, on_generation=on_generation, t0=t0)
