"""MNS, the Minimal Network Strategy (Ward, McConville, Hunt; baselines.md §15).

SUNS's coordination with a three-neuron per-vertex utility
``u_v = Σ_k act(a_k·I(v)/I_max + b_k·D(c,v)/δ, alpha_k)``; each neuron has its own learned
slope ``alpha_k`` for negative inputs (``activation``: the C++ form by default, or the
Julia/Flux form ``max(alpha·z, z)``).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from mrpatrol.models.networks import MNS as MNSNetwork
from mrpatrol.strategies.neural import NeuralParams, NeuralStrategy


class MNSParams(NeuralParams):
    activation: Literal["cpp", "julia"] = "cpp"


class MNS(NeuralStrategy):
    name = "mns"
    model_name = "mns"
    Params = MNSParams

    def build_network(self, weights: Any) -> None:
        self.net = MNSNetwork(weights, self.params.activation)

    def neighbour_utilities(self, c: int, t: float, inv_imax: float) -> list[float]:
        last, unit, k = self.belief.last, self.net.unit, self.inv_delta
        sc = self.weight_scale
        if sc is not None:  # priorities: weighted idleness inputs
            return [unit((t - last[w]) * inv_imax * sc[w], d * k)
                    for w, d in zip(self.graph.adjacency[c], self.views.neighbour_distances(c),
                                    strict=True)]
        return [unit((t - last[w]) * inv_imax, d * k)
                for w, d in zip(self.graph.adjacency[c], self.views.neighbour_distances(c),
                                strict=True)]

    def all_utilities(self, x: np.ndarray) -> np.ndarray:
        return self.net.utilities(x)
