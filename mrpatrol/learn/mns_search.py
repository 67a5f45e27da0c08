"""Direct search of the MNS's nine weights against the multi-robot patrol itself (issue 14).

The paper trains a single robot with A2C and lets coordination come from announced goals;
the MNS is then a three-neuron stand-in for the trained SUN. Here the nine numbers
(three neurons × ``a``, ``b``, ``alpha``) are instead optimised directly on what is
measured: full multi-robot MNS patrols (``mrpatrol.simulate``, strategy ``mns``) on
random training graphs and several team sizes. The objective of a candidate is the
geometric mean over scenarios of ``sqrt(mean idleness ratio × mean-max idleness
ratio)``, each ratio against conscientious reactive (CR) on the same scenario — both
metrics of the paper's protocol, scale-free across graph sizes; lower is better.

The optimiser is CMA-ES (Hansen & Ostermeier 2001, "Completely derandomized
self-adaptation in evolution strategies", Evolutionary Computation 9(2)), from the
``cma`` package, seeded, started from given weights (by default the package's MNS).
Each candidate's weights are rounded to :data:`SEARCH_DIGITS` significant digits before
they are simulated, so the objective — and therefore the whole search — depends only
on the seeds (the simulator is deterministic given the seed); the best rounded
candidate is the result.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from mrpatrol.errors import ConfigError
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.graph.generators import random_training_graph
from mrpatrol.models.weights import Layer, MNSNeuron, MNSWeights, SUNWeights
from mrpatrol.sim.api import simulate

#: significant digits of every candidate weight (the objective sees only rounded weights)
SEARCH_DIGITS = 10
REFERENCE = "cr"


class SearchSet(BaseModel):
    """The multi-robot scenarios a candidate is scored on (plain data)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    n_graphs: int = Field(10, ge=1)
    team_sizes: tuple[int, ...] = (1, 2, 4, 6, 8, 12)
    duration: float = Field(1800.0, gt=0)
    runs: int = Field(1, ge=1)
    seed: int = 14

    def scenarios(self) -> list[tuple[int, PatrolGraph, int, int]]:
        """(graph index, graph, team size, run seed) for every scenario."""
        return [(i, g, k, run) for i, g in enumerate(_graphs(self.n_graphs, self.seed))
                for k in self.team_sizes if k <= g.n_vertices for run in range(self.runs)]


@lru_cache(maxsize=4)
def _graphs(n: int, seed: int) -> tuple[PatrolGraph, ...]:
    rng = np.random.default_rng(seed)
    return tuple(random_training_graph(rng) for _ in range(n))


def _metrics(g: PatrolGraph, strategy: str, k: int, run: int, duration: float,
             params: dict[str, Any]) -> tuple[float, float]:
    res = simulate(g, strategy=strategy, n_agents=k, duration=duration, seed=run, **params)
    return float(res.mean_idleness), float(res.mean_max_idleness)


@lru_cache(maxsize=4)
def reference_metrics(ss: SearchSet) -> tuple[tuple[float, float], ...]:
    """CR's (mean, mean-max) idleness on every scenario (cached per process)."""
    return tuple(_metrics(g, REFERENCE, k, run, ss.duration, {}) for _, g, k, run in ss.scenarios())


def objective(weights: MNSWeights | SUNWeights, ss: SearchSet) -> float:
    """Geometric mean of ``sqrt(mean ratio × mean-max ratio)`` to CR over ``ss`` (strategy
    ``mns`` or, for SUN weights, ``suns``)."""
    strategy = "suns" if isinstance(weights, SUNWeights) else "mns"
    logs = []
    for (_, g, k, run), (rm, rx) in zip(ss.scenarios(), reference_metrics(ss), strict=True):
        m, x = _metrics(g, strategy, k, run, ss.duration, {"weights": weights})
        logs.append(0.5 * (math.log(m / rm) + math.log(x / rx)))
    return math.exp(float(np.mean(logs)))


def to_vector(w: MNSWeights | SUNWeights) -> np.ndarray:
    """MNS: ``[a0, b0, alpha0, a1, ...]``; SUN: f1_hidden, f1_out, f2_hidden, f2_out
    (row-major), c0, c1."""
    if isinstance(w, SUNWeights):
        mats = [w.f1_hidden.W, w.f1_out.W, w.f2_hidden.W, w.f2_out.W]
        return np.concatenate([np.ravel(np.asarray(m, dtype=float)) for m in mats] + [[w.c0, w.c1]])
    return np.array([v for n in w.neurons for v in (n.a, n.b, n.alpha)], dtype=float)


def sun_from_vector(x: Sequence[float], like: SUNWeights,
                    digits: int = SEARCH_DIGITS) -> SUNWeights:
    """SUN weights shaped as ``like`` from :func:`to_vector`'s layout, rounded."""
    r = np.array([float(f"{float(v):.{digits}g}") for v in x])
    shapes = [np.shape(like.f1_hidden.W), np.shape(like.f1_out.W), np.shape(like.f2_hidden.W),
              np.shape(like.f2_out.W)]
    need = sum(a * b for a, b in shapes) + 2
    if len(r) != need:
        raise ConfigError(f"this SUN needs a vector of {need} numbers, got {len(r)}")
    mats, i = [], 0
    for a, b in shapes:
        mats.append(Layer(W=r[i:i + a * b].reshape(a, b).tolist()))
        i += a * b
    return SUNWeights(f1_hidden=mats[0], f1_out=mats[1], f2_hidden=mats[2], f2_out=mats[3],
                      c0=float(r[i]), c1=float(r[i + 1]), slope=like.slope)


def from_vector(x: Sequence[float], digits: int = SEARCH_DIGITS) -> MNSWeights:
    """MNS weights from ``[a0, b0, alpha0, ...]``, each rounded to ``digits`` significant digits.

    Examples
    --------
    >>> from_vector([1 / 3, -2.0, 0.1]).neurons[0].a
    0.3333333333
    """
    if len(x) % 3 or not len(x):
        raise ConfigError(f"an MNS vector needs 3 numbers per neuron, got {len(x)}")
    r = [float(f"{float(v):.{digits}g}") for v in x]
    return MNSWeights(neurons=[MNSNeuron(a=r[i], b=r[i + 1], alpha=r[i + 2])
                               for i in range(0, len(r), 3)])


@dataclass
class SearchResult:
    weights: MNSWeights | SUNWeights
    score: float
    start_score: float
    evaluations: int
    generations: int
    history: list[dict[str, Any]] = field(default_factory=list)
    wall_seconds: float = 0.0


def search_mns(start: MNSWeights | SUNWeights, ss: SearchSet, *, generations: int = 30, sigma: float = 0.3,
               popsize: int | None = None, seed: int = 0,
               on_generation: Callable[[dict[str, Any]], None] | None = None) -> SearchResult:
    """CMA-ES over the weights of ``start`` (an MNS, or a SUN: then SUNS patrols); the
    best evaluated candidate wins."""
    try:
        import cma  # noqa: F401  (here for the error message; cma_minimise uses it)
    except ImportError:  # pragma: no cover - the learn extra has it
        raise ConfigError("the MNS search needs the cma package: pip install 'mrpatrol[learn]'") \
            from None
    t0 = time.perf_counter()
    x0 = to_vector(start)

    def decode(x: Sequence[float]) -> MNSWeights | SUNWeights:
        return sun_from_vector(x, start) if isinstance(start, SUNWeights) else from_vector(x)

    return cma_minimise(x0, decode, lambda w: objective(w, ss), generations=generations, sigma=sigma,
                        popsize=popsize, seed=seed, on_generation=on_generation, t0=t0)


def cma_minimise(x0: np.ndarray, decode: Callable[[Sequence[float]], Any], score: Callable[[Any], float], *,
                 generations: int, sigma: float, popsize: int | None, seed: int,
                 on_generation: Callable[[dict[str, Any]], None] | None, t0: float) -> SearchResult:
    """CMA-ES from ``x0`` (``cma`` imported by the caller, which names the missing extra):
    ``score(decode(x))`` of each candidate, the best evaluated one wins (the start too).
    The loop of :func:`search_mns` and :func:`mrpatrol.learn.vns_search.search_vns`; ``t0``
    is when the caller started, for the history's seconds."""
    import cma

    start_w = decode(x0)
    best_w, best_s = start_w, score(start_w)
    start_s, evals = best_s, 1
    opts: dict[str, Any] = {"seed": seed + 1, "verbose": -9, "verb_log": 0, "verb_disp": 0,
                            "maxiter": generations}   # cma: seed 0 means "from the clock"
    if popsize is not None:
        opts["popsize"] = popsize
    es = cma.CMAEvolutionStrategy(np.asarray(x0).tolist(), sigma, opts)
    history: list[dict[str, Any]] = []
    for gen in range(generations):
        xs = es.ask()
        cands = [decode(x) for x in xs]
        scores = [score(w) for w in cands]
        evals += len(cands)
        es.tell(xs, scores)
        i = int(np.argmin(scores))
        if scores[i] < best_s:
            best_w, best_s = cands[i], scores[i]
        rec = {"generation": gen + 1, "best": best_s, "generation_best": scores[i],
               "generation_median": float(np.median(scores)), "sigma": float(es.sigma),
               "evaluations": evals, "seconds": time.perf_counter() - t0}
        history.append(rec)
        if on_generation is not None:
            on_generation(rec)
    return SearchResult(best_w, best_s, start_s, evals, len(history), history,
                        time.perf_counter() - t0)
