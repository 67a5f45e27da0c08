"""SUNS, the Spatial Utility Network Strategy (Ward, McConville, Hunt; baselines.md §14).

The utility of a neighbour i of the current vertex c is the k = 1 GNN
``u_i = φ(c0·f1(v_i) + c1·Σ_{j∈N(i)} f2([v_j | e_ij]))`` with
``v = [I/I_max, D(c,·)/δ]`` and ``e_ij`` the edge length over the mean edge length.
Only c's neighbours are scored, each from its own neighbours: O(degree²) per decision.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mrpatrol.models.networks import SUN
from mrpatrol.strategies.neural import NeuralStrategy


class SUNS(NeuralStrategy):
    name = "suns"
    model_name = "sun"

    def build_network(self, weights: Any) -> None:
        self.net = SUN(weights)
        self.rebuild_network_tables()

    def rebuild_network_tables(self) -> None:
        g = self.graph
        self._edge_feature = g.lengths / g.mean_edge_length

    def neighbour_utilities(self, c: int, t: float, inv_imax: float) -> list[float]:
        last, k = self.belief.last, self.inv_delta
        f1, f2, combine = self.net.self_term, self.net.edge_term, self.net.combine
        out = []
        sc = self.weight_scale
        if sc is not None:  # priorities: weighted idleness inputs
            for i, d_i, ring in self.views.two_hop(c):
                m = 0.0
                for j, d_j, e in ring:
                    m += f2((t - last[j]) * inv_imax * sc[j], d_j * k, e)
                out.append(combine(f1((t - last[i]) * inv_imax * sc[i], d_i * k), m))
            return out
        for i, d_i, ring in self.views.two_hop(c):
            m = 0.0
            for j, d_j, e in ring:
                m += f2((t - last[j]) * inv_imax, d_j * k, e)
            out.append(combine(f1((t - last[i]) * inv_imax, d_i * k), m))
        return out

    def all_utilities(self, x: np.ndarray) -> np.ndarray:
        g = self.graph
        return self.net.utilities(x, g.indptr, g.indices, self._edge_feature)
