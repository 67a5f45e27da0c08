"""A :class:`~mrpatrol.models.torch_modules.TorchSUN`'s forward and backward in numba.

``A2CConfig.sun_kernel="compiled"``: the actor's and the critic's SUN run as one
:class:`torch.autograd.Function` whose forward and parameter gradients are the compiled
passes of :mod:`mrpatrol.sim.compiled.sun_grad` — the same function and the same parameters
(the module, its optimiser and its weights files are unchanged), without torch's per-edge
intermediate tensors. Results equal torch's to float rounding, not bit for bit, so it is a
setting of the config (the default, ``"torch"``, is what the shipped weights were trained
with).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from mrpatrol.graph.core import PatrolGraph
from mrpatrol.models.torch_modules import TorchSUN


class PackedGraphs:
    """The graphs' CSR rows concatenated: (vertex count, first row) per graph, senders,
    edge features ``length / mean edge length`` (rounded to float32, as torch sees them),
    and each edge's receiver."""

    def __init__(self, graphs: Sequence[PatrolGraph]) -> None:
        self.g_n = np.array([g.n_vertices for g in graphs], np.int64)
        self.g_vo = np.concatenate([[0], np.cumsum(self.g_n)[:-1]]).astype(np.int64)
        starts = np.concatenate([[0], np.cumsum([len(g.indices) for g in graphs])[:-1]])
        self.indptr = np.concatenate([[0]] + [np.asarray(g.indptr[1:]) + s
                                              for g, s in zip(graphs, starts, strict=True)]).astype(np.int64)
        self.cols = np.concatenate([np.asarray(g.indices) for g in graphs]).astype(np.int64)
        feat = [(g.lengths / g.mean_edge_length).astype(np.float32) for g in graphs]
        #: float32 edge features (the fused kernels' type)
        self.efeat32 = np.ascontiguousarray(np.concatenate(feat), np.float32)
        self.efeat = self.efeat32.astype(np.float64)
        #: each edge's receiver, local to its graph
        self.rows = np.concatenate([np.repeat(np.arange(g.n_vertices), np.diff(g.indptr))
                                    for g in graphs]).astype(np.int64)

    def arrays(self) -> tuple[np.ndarray, ...]:
        return self.g_n, self.g_vo, self.indptr, self.cols, self.efeat


def _params(net: TorchSUN) -> tuple[np.ndarray, ...]:
    return tuple(p.detach().double().numpy().reshape(shape) for p, shape in (
        (net.f1_hidden.weight, net.f1_hidden.weight.shape), (net.f1_out.weight, (-1,)),
        (net.f2_hidden.weight, net.f2_hidden.weight.shape), (net.f2_out.weight, (-1,)), (net.c, (-1,))))


class _SUN(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x, w1h, w1o, w2h, w2o, c, net, packed, state_graph, memo, known):
        from mrpatrol.sim.compiled.sun_grad import sun_forward

        xa = np.ascontiguousarray(x.detach().numpy(), np.float32)
        params = _params(net)
        if known is None:
            out, keep_s1, keep_agg = sun_forward(xa, state_graph, *packed.arrays(), *params,
                                                 float(net.slope))
        else:
            out, keep_s1, keep_agg = known
        if memo is not None:
            memo.append((out, keep_s1, keep_agg))
        ctx.saved = (keep_s1, keep_agg, xa, params, packed, state_graph, float(net.slope))
        return torch.from_numpy(out)

    @staticmethod
    def backward(ctx, gu):
        from mrpatrol.sim.compiled.sun_grad import sun_backward

        keep_s1, keep_agg, xa, params, packed, state_graph, slope = ctx.saved
        grads = sun_backward(np.ascontiguousarray(gu.numpy(), np.float32), keep_s1, keep_agg, xa,
                             state_graph, *packed.arrays(), *params, slope)
        shapes = ((-1, 2), (1, -1), (-1, 3), (1, -1), (-1,))
        out = [torch.from_numpy(gr.reshape(s)).float() for gr, s in zip(grads, shapes, strict=True)]
        return None, *out, None, None, None, None, None


def compiled_sun(net: TorchSUN, x: torch.Tensor, packed: PackedGraphs, state_graph: np.ndarray,
                 memo: list | None = None, known: tuple | None = None) -> torch.Tensor:
    """``net``'s utilities (B, N_max) of states ``x`` (B, N_max, 2), state b on graph
    ``state_graph[b]`` of ``packed``; differentiable in ``net``'s parameters.

    ``memo``: a list the forward pass's results are appended to; ``known``: results of
    earlier passes over exactly these states with exactly these parameters (concatenated),
    used instead of computing them again (A2C's update over its rollout's states)."""
    return _SUN.apply(x, net.f1_hidden.weight, net.f1_out.weight, net.f2_hidden.weight,
                      net.f2_out.weight, net.c, net, packed, np.ascontiguousarray(state_graph, np.int64),
                      memo, known)
