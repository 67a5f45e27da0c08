"""``A2CConfig.sun_kernel="fused"`` (issue 16): the fused numba kernels compute TorchSUN's values,
the A2C loss's gradients (to float rounding) and sample the softmax policy; A2C trains with
them, deterministically for a seed and thread count."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

torch = pytest.importorskip("torch", reason="the learn extra (PyTorch) is not installed")
pytest.importorskip("safetensors", reason="the learn extra is not installed")
pytest.importorskip("numba")

from torch.nn import functional as F  # noqa: E402

from mrpatrol.errors import ConfigError  # noqa: E402
from mrpatrol.graph.spec import resolve_map  # noqa: E402
from mrpatrol.learn.a2c import A2C, A2CConfig, evaluate_policy  # noqa: E402
from mrpatrol.learn.compiled_sun import PackedGraphs  # noqa: E402
from mrpatrol.learn.fused import all_actions, max_edges, sun_params  # noqa: E402
from mrpatrol.learn.graph_batch import GraphBatch  # noqa: E402
from mrpatrol.models.torch_modules import TorchSUN  # noqa: E402
from mrpatrol.sim.compiled.sun_fused import policy_step, update_grads, values  # noqa: E402
from tests.conftest import learn_graphs  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")




def problem(seeds, n_envs, seed, hidden, action_set):
    """Graphs, nets, a batch of padded states with current vertices, the torch masks."""
    graphs = learn_graphs(seeds)
    gen = torch.Generator().manual_seed(seed)
    actor, critic = TorchSUN(*hidden, generator=gen), TorchSUN(*hidden, generator=gen)
    batch = GraphBatch(graphs, n_envs, action_set)
    e = batch.n_envs
    sizes = np.repeat([g.n_vertices for g in graphs], n_envs)
    n_max = int(sizes.max())
    rng = np.random.default_rng(seed)
    valid = np.arange(n_max)[None, :] < sizes[:, None]
    x = (rng.random((e, n_max, 2)) * valid[..., None]).astype(np.float32)
    cur = (rng.random(e) * sizes).astype(np.int64)
    return graphs, actor, critic, batch, x, cur


def torch_logits(batch, actor, x, cur):
    ids = np.arange(len(x))
    logits = batch.forward(actor, torch.from_numpy(x), ids)
    return A2C._mask(logits, cur, batch.masks)


def keep_buffers(graphs, x):
    """The per-state buffers policy_step keeps the actor's forward in."""
    return (np.empty((len(x), max_edges(PackedGraphs(graphs))), np.float32),
            np.empty((len(x), 4, x.shape[1]), np.float32), np.empty((len(x), x.shape[1])), np.empty(len(x)))


def kernel_args(graphs, actor, critic):
    p = PackedGraphs(graphs)
    return (p.g_n, p.g_vo, p.indptr, p.rows, p.cols, p.efeat32, *sun_params(actor), *sun_params(critic),
            np.float32(actor.slope))


CASES = dict(seeds=st.lists(st.integers(0, 30), min_size=1, max_size=3), n_envs=st.integers(1, 3),
             seed=st.integers(0, 1000), hidden=st.sampled_from([(4, 6), (3, 2)]),
             action_set=st.sampled_from(["all", "neighbours", "mixed"]), threads=st.sampled_from([1, 2]))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**CASES)
def test_policy_step_values_and_samples_follow_torch(seeds, n_envs, seed, hidden, action_set, threads):
    graphs, actor, critic, batch, x, cur = problem(seeds, n_envs, seed, hidden, action_set)
    e = len(x)
    args = kernel_args(graphs, actor, critic)
    flags = all_actions(action_set, len(graphs), n_envs)
    with torch.no_grad():
        want_v = batch.value(critic, torch.from_numpy(x), np.arange(e)).numpy()
        util = batch.forward(critic, torch.from_numpy(x), np.arange(e)).numpy()
        probs = torch.softmax(torch_logits(batch, actor, x, cur), -1).double().numpy()
    cdf = np.cumsum(probs, axis=1)
    cdf /= cdf[:, -1:]
    g_idx = np.repeat(np.arange(len(graphs)), n_envs)
    for u in np.random.default_rng(seed).random((20, e)):
        act, val, arg = np.empty(e, np.int64), np.empty(e, np.float32), np.empty(e, np.int64)
        policy_step(x, g_idx, cur, flags, u, *args, threads, act, val, arg, *keep_buffers(graphs, x))
        assert np.allclose(val, want_v, rtol=1e-5, atol=1e-6), \
            f"values differ by {np.abs(val - want_v).max()}"
        assert np.allclose(util[np.arange(e), arg], val, rtol=1e-5, atol=1e-6), "value is not at its vertex"
        want_a = (cdf > u[:, None]).argmax(axis=1)  # inverse CDF of torch's softmax
        near = np.abs(cdf - u[:, None]).min(axis=1) < 1e-5
        bad = np.flatnonzero((act != want_a) & ~near)
        assert not len(bad), \
            f"episode {bad[0]}: sampled {act[bad[0]]}, the inverse CDF gives {want_a[bad[0]]}"
        assert probs[np.arange(e), act].min() > 0, "sampled an action outside the action set"
    got = np.empty(e, np.float32)
    values(x, g_idx, args[0], args[1], args[2], args[4], args[5], *args[11:17], threads, got)
    assert np.allclose(got, want_v, rtol=1e-5, atol=1e-6), f"values() differ by {np.abs(got - want_v).max()}"


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**CASES)
def test_update_gradients_equal_torch_autograd(seeds, n_envs, seed, hidden, action_set, threads):
    graphs, actor, critic, batch, x, cur = problem(seeds, n_envs, seed, hidden, action_set)
    e = len(x)
    rng = np.random.default_rng(seed + 1)
    with torch.no_grad():
        probs = torch.softmax(torch_logits(batch, actor, x, cur), -1).numpy().astype(np.float64)
    acts = np.array([rng.choice(len(p), p=p / p.sum()) for p in probs], np.int64)
    adv = rng.normal(size=e)
    target = rng.normal(size=e).astype(np.float32)
    ent_coef, value_coef = 0.05, 0.5
    # torch: the loss A2C._update builds, advantages given
    logp_all = F.log_softmax(torch_logits(batch, actor, x, cur), dim=-1)
    logp = logp_all.gather(1, torch.from_numpy(acts)[:, None])[:, 0]
    entropy = -(logp_all.exp() * logp_all).sum(dim=-1).mean()
    ids = np.arange(e)
    util = batch.forward(critic, torch.from_numpy(x), ids)
    value = batch.value(critic, torch.from_numpy(x), ids)
    arg = util.masked_fill(~torch.from_numpy(np.arange(x.shape[1])[None, :] <
                                             np.repeat([g.n_vertices for g in graphs], n_envs)[:, None]),
                           -torch.inf).argmax(dim=-1).numpy()
    loss = (-(logp * torch.from_numpy(adv).float()).mean()
            + value_coef * F.mse_loss(value, torch.from_numpy(target)) - ent_coef * entropy)
    loss.backward()
    dvalue = value_coef * 2.0 * (value.detach().double().numpy() - target) / e
    args = kernel_args(graphs, actor, critic)
    g_idx = np.repeat(np.arange(len(graphs)), n_envs)
    flags = all_actions(action_set, len(graphs), n_envs)
    keep = keep_buffers(graphs, x)
    policy_step(x, g_idx, cur, flags, rng.random(e), *args, threads, np.empty(e, np.int64),
                np.empty(e, np.float32), np.empty(e, np.int64), *keep)
    ga, gc, stats = update_grads(x, *keep, g_idx, ids.astype(np.int64), cur, acts, flags, adv, dvalue,
                                 arg.astype(np.int64), ent_coef, *args, threads)
    assert np.isclose(-stats[0] / e, -(logp.detach().double().numpy() * adv).mean(), rtol=1e-4, atol=1e-5), \
        "policy loss differs"
    assert np.isclose(stats[1] / e, entropy.item(), rtol=1e-4, atol=1e-5), \
        f"entropy {stats[1] / e} vs {entropy.item()}"
    for name, net, got in (("actor", actor, ga), ("critic", critic, gc)):
        want = np.concatenate([p.grad.double().numpy().reshape(-1) for p in (
            net.f1_hidden.weight, net.f1_out.weight, net.f2_hidden.weight, net.f2_out.weight, net.c)])
        assert np.allclose(got, want, rtol=1e-3, atol=2e-5), \
            f"{name} gradients differ by {np.abs(got - want).max()} (largest {np.abs(want).max()})"


def test_sampler_distribution_matches_the_softmax():
    graphs, actor, critic, batch, x, cur = problem([1], 1, 5, (4, 6), "all")
    with torch.no_grad():
        p = torch.softmax(torch_logits(batch, actor, x, cur), -1).double().numpy()[0]
    args = kernel_args(graphs, actor, critic)
    rng = np.random.default_rng(0)
    draws = 20000
    counts = np.zeros(len(p))
    act, val, arg = np.empty(1, np.int64), np.empty(1, np.float32), np.empty(1, np.int64)
    keep = keep_buffers(graphs, x)
    for u in rng.random(draws):
        policy_step(x, np.zeros(1, np.int64), cur, np.ones(1, np.bool_), np.array([u]), *args, 1,
                    act, val, arg, *keep)
        counts[act[0]] += 1
    expected = p * draws
    keep = expected >= 5
    chi2 = (((counts - expected) ** 2)[keep] / expected[keep]).sum()
    # chi-square with ≤ 20 degrees of freedom: 60 is far in its tail (p < 1e-5)
    assert chi2 < 60, f"sampled frequencies are off the softmax (chi2 {chi2:.1f} over {keep.sum()} bins)"


SMALL = A2CConfig(graph="random:20:30:2:8:1", n_graphs=1, updates_per_graph=3, n_envs=4, n_steps=4,
                  sun_kernel="fused", log_every=1)


def test_fused_training_is_deterministic_and_resumes(tmp_path):
    a = A2C(SMALL, seed=0).train()
    b = A2C(SMALL, seed=0).train()
    assert a.weights == b.weights, "two fused runs with one seed differ"
    assert a.env_steps == 3 * 4 * 4, f"{a.env_steps} env steps"
    c = A2C(SMALL, seed=1).train()
    assert c.weights != a.weights, "the seed had no effect"
    cfg = SMALL.model_copy(update={"graph": None, "n_graphs": 4, "graphs_per_batch": 2, "threads": 2,
                                   "episode_sweeps": 0.3, "action_set": "mixed"})
    whole = A2C(cfg, seed=2, workdir=tmp_path / "w").train()
    again = A2C(cfg, seed=2).train()
    assert whole.weights == again.weights, "a two-thread fused run is not reproducible"
    assert all(np.isfinite(h["policy_loss"]) and np.isfinite(h["value_loss"]) for h in whole.history)

    def interrupt(done, total):
        if done > 3:  # during the second group, after the first checkpoint
            raise Stop

    with pytest.raises(Stop):
        A2C(cfg, seed=2, workdir=tmp_path / "part", progress=interrupt).train()
    resumed = A2C(cfg, seed=2, workdir=tmp_path / "part").train()
    assert resumed.weights == whole.weights, "a resumed fused run differs from an uninterrupted one"


class Stop(Exception):
    pass


def test_fused_a2c_learns_like_the_compiled_sun():
    cfg = SMALL.model_copy(update={"updates_per_graph": 200, "n_envs": 8, "n_steps": 8, "lr": 0.01})
    trainer = A2C(cfg, seed=3)
    before = trainer.actor.to_weights()
    after = trainer.train().weights
    g = resolve_map("random:20:30:2:8:1")
    r0, r1 = (evaluate_policy(w, g, episodes=8, seed=11) for w in (before, after))
    ref = evaluate_policy(A2C(cfg.model_copy(update={"sun_kernel": "compiled"}), seed=3).train().weights, g,
                          episodes=8, seed=11)
    assert r1 > 1.3 * r0, f"return {r0:.2f} → {r1:.2f}: the fused kernel did not learn"
    assert r1 > 0.9 * ref, f"fused training reached {r1:.2f}, the compiled SUN {ref:.2f}"


def test_fused_needs_a_sun_and_the_compiled_env():
    with pytest.raises(ConfigError, match="actor=sun"):
        A2C(SMALL.model_copy(update={"actor": "mns"}), seed=0).train()
    with pytest.raises(ConfigError, match="compiled learning env"):
        A2C(SMALL, seed=0, engine="python").train()


def test_cli_trains_with_the_fused_kernel(tmp_path):
    import json

    from typer.testing import CliRunner

    from mrpatrol.cli import app
    from mrpatrol.models import load_weights

    out = tmp_path / "run"
    r = CliRunner().invoke(app, ["train", "sun", "--instances", "1", "--workers", "1", "--out", str(out),
                                 "--set", "n_graphs=2", "--set", "graphs_per_batch=2", "--set",
                                 "sun_kernel=fused", "--set", "threads=2", "--set", "updates_per_graph=3",
                                 "--set", "n_envs=2", "--set", "n_steps=4", "--set", "episode_sweeps=1",
                                 "--val-graphs", "1", "--val-robots", "1", "--val-duration", "100", "-q"])
    assert r.exit_code == 0, r.output
    assert load_weights(out / "sun.json", "sun") is not None
    meta = json.loads((out / "sun.json").read_text())["meta"]
    assert meta["config"]["sun_kernel"] == "fused" and meta["config"]["threads"] == 2, meta.get("config")
    r = CliRunner().invoke(app, ["train", "sun", "--out", str(tmp_path / "x"), "--set", "threads=0"])
    assert r.exit_code == 2 and r.output.startswith("error: --set threads"), r.output
