"""Numpy/pure-Python inference of the SUN and the minimal network (no torch here).

Each network has two evaluators that compute the same numbers:

* vectorised over a whole graph (``utilities``), for the single-robot long-range target,
  training-time checks and tests;
* scalar closures (``self_term``/``edge_term``/``unit``) used per decision, because a
  robot needs only its neighbours' utilities and a few dozen float operations are far
  cheaper in plain Python than numpy calls on 2-element arrays.

Reference: Ward, McConville, Hunt, "Lightweight Decentralized Neural Network-Based
Strategies for Multi-Robot Patrolling" (arXiv:2412.11916); layouts as in baselines.md
§14–15 and the published weights file.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np

from mrpatrol.models.weights import Layer, MNSWeights, SUNWeights

Activation = Literal["cpp", "julia"]


def leaky(z: np.ndarray, slope: float) -> np.ndarray:
    return np.where(z > 0, z, slope * z)


class _Dense:
    """``φ(x Wᵀ + b)`` for a batch of row vectors, machine-independently.

    No BLAS (whose last bits depend on the CPU's kernel, FMA or not): one elementwise,
    correctly rounded product per weight, summed in input order, in the order the scalar
    closures of :func:`_scalar_mlp` (and the compiled kernel's ``mlp2``/``mlp3``) use —
    the bias added last (``w0·a + w1·b + bias``, hidden layers) or first
    (``bias + w0·h0 + w1·h1 + …``, output layers) — so that every evaluator computes the
    same numbers bit for bit on every machine.
    """

    def __init__(self, layer: Layer, slope: float, bias_first: bool) -> None:
        self.w = np.asarray(layer.W, dtype=np.float64).T.copy()[:, :, None]  # (n_in, n_out, 1)
        b = layer.bias if layer.bias is not None else [0.0] * layer.n_out
        self.b = np.asarray(b, dtype=np.float64)[:, None]  # (n_out, 1)
        self.slope = slope
        self.bias_first = bias_first

    def __call__(self, xt: np.ndarray) -> np.ndarray:
        """``xt``: (n_in, batch), one row per input; returns (n_out, batch)."""
        prod = self.w * xt[:, None, :]  # (n_in, n_out, batch): each product rounded once
        z = prod[0] + self.b if self.bias_first else prod[0]
        for i in range(1, prod.shape[0]):
            z += prod[i]
        if not self.bias_first:
            z += self.b
        return leaky(z, self.slope)


def _scalar_mlp(hidden: Layer, out: Layer, slope: float) -> Callable[..., float]:
    """Pure-Python ``φ(w_out · φ(W x + b) + b_out)`` for 2 or 3 scalar inputs."""
    hb = hidden.bias or [0.0] * hidden.n_out
    ob = out.bias[0] if out.bias else 0.0
    rows = tuple((*w, b, wo) for w, b, wo in zip(hidden.W, hb, out.W[0], strict=True))
    s = slope
    if hidden.n_in == 2:
        def mlp2(a: float, b: float) -> float:
            acc = ob
            for w0, w1, bias, wo in rows:
                z = w0 * a + w1 * b + bias
                acc += wo * (z if z > 0 else s * z)
            return acc if acc > 0 else s * acc
        return mlp2

    def mlp3(a: float, b: float, e: float) -> float:
        acc = ob
        for w0, w1, w2, bias, wo in rows:
            z = w0 * a + w1 * b + w2 * e + bias
            acc += wo * (z if z > 0 else s * z)
        return acc if acc > 0 else s * acc
    return mlp3


class SUN:
    """Spatial Utility Network, k = 1: ``u_i = φ(c0·f1(v_i) + c1·Σ_{j∈N(i)} f2([v_j | e_ij]))``.

    ``v = [idleness / max idleness, shortest-path distance / normaliser]`` and ``e_ij`` is
    the edge length over the graph's mean edge length.
    """

    def __init__(self, weights: SUNWeights) -> None:
        self.weights = weights
        self.slope = weights.slope
        self.c0, self.c1 = weights.c0, weights.c1
        self.self_term = _scalar_mlp(weights.f1_hidden, weights.f1_out, weights.slope)
        self.edge_term = _scalar_mlp(weights.f2_hidden, weights.f2_out, weights.slope)
        s = weights.slope
        self._f1 = (_Dense(weights.f1_hidden, s, False), _Dense(weights.f1_out, s, True))
        self._f2 = (_Dense(weights.f2_hidden, s, False), _Dense(weights.f2_out, s, True))
        self._rows: tuple[np.ndarray, np.ndarray] | None = None  # (indptr, its row per entry)

    def combine(self, s: float, m: float) -> float:
        z = self.c0 * s + self.c1 * m
        return z if z > 0 else self.slope * z

    def f1(self, x: np.ndarray) -> np.ndarray:
        """f1 of each row of the (batch, 2) array ``x``."""
        hidden, out = self._f1
        return out(hidden(np.ascontiguousarray(x.T)))[0]

    def f2(self, z: np.ndarray) -> np.ndarray:
        """f2 of each row of the (batch, 3) array ``z``."""
        hidden, out = self._f2
        return out(hidden(np.ascontiguousarray(z.T)))[0]

    def utilities(self, x: np.ndarray, indptr: np.ndarray, indices: np.ndarray,
                  edge_feature: np.ndarray) -> np.ndarray:
        """Utilities of all vertices. ``x``: (N, 2) features; CSR adjacency with the
        normalised edge weight per directed entry."""
        n = x.shape[0]
        if self._rows is None or self._rows[0] is not indptr:
            self._rows = (indptr, np.repeat(np.arange(n), np.diff(indptr)))
        rows = self._rows[1]
        xt = np.ascontiguousarray(x.T)
        (h1, o1), (h2, o2) = self._f1, self._f2
        msg = o2(h2(np.stack([xt[0][indices], xt[1][indices], edge_feature])))[0]
        agg = np.bincount(rows, weights=msg, minlength=n)
        return leaky(self.c0 * o1(h1(xt))[0] + self.c1 * agg, self.slope)


class MNS:
    """Minimal network: ``u = Σ_k act(a_k·x1 + b_k·x2, alpha_k)``, no biases.

    ``activation="cpp"`` is ``z if z > 0 else alpha·z`` (patrolling_sim, the paper's main
    results); ``"julia"`` is Flux's ``max(alpha·z, z)`` (MAGESim), which differs when
    alpha > 1.
    """

    def __init__(self, weights: MNSWeights, activation: Activation = "cpp") -> None:
        if activation not in ("cpp", "julia"):
            raise ValueError(f"activation must be 'cpp' or 'julia', got {activation!r}")
        self.weights = weights
        self.activation = activation
        neurons = tuple((n.a, n.b, n.alpha) for n in weights.neurons)
        self._a = np.array([n[0] for n in neurons])
        self._b = np.array([n[1] for n in neurons])
        self._alpha = np.array([n[2] for n in neurons])

        self.unit = _mns_unit(neurons, activation)

    def utilities(self, x: np.ndarray) -> np.ndarray:
        z = x[:, :1] * self._a + x[:, 1:2] * self._b
        if self.activation == "cpp":
            act = np.where(z > 0, z, self._alpha * z)
        else:
            act = np.maximum(self._alpha * z, z)
        return act.sum(axis=1)


def _mns_unit(neurons: tuple[tuple[float, float, float], ...],
              activation: Activation) -> Callable[[float, float], float]:
    """Scalar MNS utility; the published three-neuron case is unrolled (hot path)."""
    if len(neurons) == 3 and activation == "cpp":
        (a0, b0, l0), (a1, b1, l1), (a2, b2, l2) = neurons

        def unit3(x1: float, x2: float) -> float:
            z0 = a0 * x1 + b0 * x2
            z1 = a1 * x1 + b1 * x2
            z2 = a2 * x1 + b2 * x2
            return ((z0 if z0 > 0 else l0 * z0) + (z1 if z1 > 0 else l1 * z1)
                    + (z2 if z2 > 0 else l2 * z2))
        return unit3
    if activation == "cpp":
        def unit(x1: float, x2: float) -> float:
            acc = 0.0
            for a, b, al in neurons:
                z = a * x1 + b * x2
                acc += z if z > 0 else al * z
            return acc
        return unit

    def unit_julia(x1: float, x2: float) -> float:
        acc = 0.0
        for a, b, al in neurons:
            z = a * x1 + b * x2
            az = al * z
            acc += az if az > z else z
        return acc
    return unit_julia
