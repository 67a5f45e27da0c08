"""The compiled SUN (``A2CConfig.sun_kernel="compiled"``) computes the TorchSUN's function and
parameter gradients (to float rounding), and A2C trains with it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

torch = pytest.importorskip("torch", reason="the learn extra (PyTorch) is not installed")
pytest.importorskip("safetensors", reason="the learn extra is not installed")
pytest.importorskip("numba")

from mrpatrol.graph.spec import resolve_map  # noqa: E402
from mrpatrol.learn.a2c import A2C, A2CConfig, evaluate_policy  # noqa: E402
from mrpatrol.learn.compiled_sun import PackedGraphs, compiled_sun  # noqa: E402
from mrpatrol.learn.graph_batch import GraphBatch  # noqa: E402
from mrpatrol.models.torch_modules import TorchSUN  # noqa: E402
from tests.conftest import learn_graphs  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")




@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.integers(0, 30), min_size=1, max_size=3), st.integers(1, 3), st.integers(0, 1000),
       st.sampled_from([(4, 6), (3, 2)]))
def test_compiled_sun_equals_torch(seeds, n_envs, seed, hidden):
    graphs = learn_graphs(seeds)
    gen = torch.Generator().manual_seed(seed)
    net = TorchSUN(*hidden, generator=gen)
    batch = GraphBatch(graphs, n_envs, "all")
    ids = np.arange(batch.n_envs).repeat(2)
    n_max = max(g.n_vertices for g in graphs)
    valid = np.arange(n_max)[None, :] < np.repeat([g.n_vertices for g in graphs], n_envs)[ids][:, None]
    x = torch.rand(len(ids), n_max, 2, generator=gen) * torch.from_numpy(valid[..., None]).float()
    gu = torch.randn(len(ids), n_max, generator=gen)
    ref = batch.forward(net, x, ids)
    (ref * gu).sum().backward()
    want = [p.grad.clone() for p in net.parameters()]
    net.zero_grad()
    got = compiled_sun(net, x, PackedGraphs(graphs), ids // n_envs)
    assert torch.allclose(got, ref, rtol=1e-5, atol=1e-6), f"utilities differ by {(got - ref).abs().max()}"
    (got * gu).sum().backward()
    for (name, p), w in zip(net.named_parameters(), want, strict=True):
        assert torch.allclose(p.grad, w, rtol=1e-4, atol=1e-5), \
            f"gradient of {name} differs by {(p.grad - w).abs().max()}"


def test_a2c_with_the_compiled_sun_follows_torch_and_learns():
    cfg = A2CConfig(graph="random:20:30:2:8:1", n_graphs=1, updates_per_graph=2, n_envs=4, n_steps=4)
    a = A2C(cfg, seed=0).train().weights
    b = A2C(cfg.model_copy(update={"sun_kernel": "compiled"}), seed=0).train().weights
    wa, wb = np.array(a.f2_hidden.W), np.array(b.f2_hidden.W)
    assert np.allclose(wa, wb, atol=1e-4), f"two updates apart by {np.abs(wa - wb).max()}"
    cfg = cfg.model_copy(update={"sun_kernel": "compiled", "updates_per_graph": 200, "n_envs": 8,
                                 "n_steps": 8, "lr": 0.01})
    trainer = A2C(cfg, seed=3)
    before = trainer.actor.to_weights()
    after = trainer.train().weights
    g = resolve_map("random:20:30:2:8:1")
    r0, r1 = (evaluate_policy(w, g, episodes=8, seed=11) for w in (before, after))
    assert r1 > 1.3 * r0, f"return {r0:.2f} → {r1:.2f}: the compiled SUN did not learn"
