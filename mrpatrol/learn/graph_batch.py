"""The networks' view of a training batch: one graph, or many graphs padded to one size.

With one graph, a batch of states is (B, N, 2) and the SUN runs on the graph's
:class:`~mrpatrol.models.torch_modules.EdgeIndex` — exactly the forward pass A2C always
made. With several graphs (``A2CConfig.graphs_per_batch`` > 1) the states come padded to
(B, N_max, 2) from :class:`~mrpatrol.learn.fast_env.CompiledBatchedPatrol`; the batch is
then one block-diagonal graph of B·N_max vertices (the SUN is local: a vertex's utility
depends on its own input and its neighbours' only), padded vertices have no edges, are
never chosen (their logits are masked like any action outside the action set) and never
the critic's max.

``compiled=True`` (``A2CConfig.sun_kernel="compiled"``) runs every SUN of the batch through
:func:`~mrpatrol.learn.compiled_sun.compiled_sun` instead (same function and parameters,
torch's result to float rounding); an MNS actor stays in torch (it has no edges).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence

import numpy as np
import torch

from mrpatrol.graph.core import PatrolGraph
from mrpatrol.learn.env import edge_inputs
from mrpatrol.models.torch_modules import EdgeIndex, TorchSUN

#: block edge indices kept per batch (keyed by which episodes the rows are)
_CACHE = 16


def action_masks(graph: PatrolGraph, action_set: str, n_envs: int) -> torch.Tensor | None:
    """(E, N, N) booleans: which targets episode e may pick at vertex c; None = all."""
    if action_set == "all":
        return None
    n = graph.n_vertices
    nbr = torch.zeros(n, n, dtype=torch.bool)
    rows = np.repeat(np.arange(n), np.diff(graph.indptr))
    nbr[torch.from_numpy(rows), torch.tensor(graph.indices, dtype=torch.long)] = True
    out = nbr.expand(n_envs, n, n).clone()
    if action_set == "mixed":
        out[0::2] = True  # even episodes: every vertex (the paper's action set)
    return out


class GraphBatch:
    """Forward passes over states of ``n_envs`` episodes on each of ``graphs``."""

    def __init__(self, graphs: Sequence[PatrolGraph], n_envs: int, action_set: str,
                 compiled: bool = False) -> None:
        self.graphs = list(graphs)
        self.single = len(self.graphs) == 1
        self.n_envs = n_envs * len(self.graphs)
        self.packed = None
        if compiled:
            from mrpatrol.learn.compiled_sun import PackedGraphs

            self.packed = PackedGraphs(self.graphs)
            #: each episode's graph (episodes are graph-major)
            self.env_graph = np.repeat(np.arange(len(self.graphs)), n_envs)
        #: compiled passes remembered per network (see :meth:`forward`)
        self._memo: dict[int, list] = {}
        if self.single:
            g = self.graphs[0]
            self.edges = EdgeIndex(*edge_inputs(g), g.n_vertices)
            self.masks = action_masks(g, action_set, n_envs)
            return
        sizes = np.repeat([g.n_vertices for g in self.graphs], n_envs)
        self.n_max = int(sizes.max())
        self.valid = torch.from_numpy(np.arange(self.n_max)[None, :] < sizes[:, None])
        self._inputs = [edge_inputs(g) for g in self.graphs for _ in range(n_envs)]
        masks = torch.zeros(self.n_envs, self.n_max, self.n_max, dtype=torch.bool)
        for j, g in enumerate(self.graphs):
            n, part = g.n_vertices, action_masks(g, action_set, n_envs)
            block = masks[j * n_envs:(j + 1) * n_envs, :n, :n]
            block[:] = True if part is None else part
        self.masks = masks
        self._blocks: OrderedDict[bytes, EdgeIndex] = OrderedDict()

    def _block_edges(self, ids: np.ndarray) -> EdgeIndex:
        """The block-diagonal edges of a batch whose row b is a state of episode ids[b]."""
        key = ids.tobytes()
        hit = self._blocks.get(key)
        if hit is None:
            off = self.n_max
            parts = [self._inputs[e] for e in ids.tolist()]
            rows = np.concatenate([p[0] + b * off for b, p in enumerate(parts)])
            cols = np.concatenate([p[1] + b * off for b, p in enumerate(parts)])
            feat = np.concatenate([p[2] for p in parts])
            hit = self._blocks[key] = EdgeIndex(rows, cols, feat, len(ids) * off)
            if len(self._blocks) > _CACHE:
                self._blocks.popitem(last=False)
        return hit

    def forward(self, net: torch.nn.Module, x: torch.Tensor, ids: np.ndarray, *,
                remember: bool = False, reuse: bool = False) -> torch.Tensor:
        """Utilities (B, N_max) of the states ``x`` (B, N_max, 2) of episodes ``ids``.

        Compiled SUN only (else ignored): ``remember`` keeps this pass's results for ``net``;
        ``reuse`` takes the passes remembered since the last reuse instead of computing
        again — they must be of exactly these states, in order, with ``net``'s parameters
        unchanged since (A2C: the rollout's actor passes, then its update)."""
        if self.packed is not None and isinstance(net, TorchSUN):
            from mrpatrol.learn.compiled_sun import compiled_sun

            known = None
            memo = self._memo.pop(id(net), None) if reuse else None
            if memo and sum(len(m[0]) for m in memo) == x.shape[0]:
                known = tuple(np.concatenate([m[k] for m in memo]) for k in range(3))
            return compiled_sun(net, x, self.packed, self.env_graph[np.asarray(ids, np.int64)],
                                self._memo.setdefault(id(net), []) if remember else None, known)
        if self.single:
            return net(x, self.edges)
        b = x.shape[0]
        out = net(x.reshape(1, b * self.n_max, 2), self._block_edges(np.asarray(ids, np.int64)))
        return out.reshape(b, self.n_max)

    def value(self, critic: torch.nn.Module, x: torch.Tensor, ids: np.ndarray) -> torch.Tensor:
        """The critic's max-pool over each state's own vertices."""
        util = self.forward(critic, x, ids)
        if not self.single:
            util = util.masked_fill(~self.valid[torch.from_numpy(np.asarray(ids, np.int64))], -torch.inf)
        return util.max(dim=-1).values
