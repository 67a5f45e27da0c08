"""Training: A2C improves the policy, checkpoints resume exactly, weights round-trip,
the MNS fit, best-of-seeds selection and the ``mrpatrol train`` commands."""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="the learn extra (PyTorch) is not installed")
pytest.importorskip("safetensors", reason="the learn extra is not installed")

from typer.testing import CliRunner  # noqa: E402

from mrpatrol.cli import app  # noqa: E402
from mrpatrol.graph.spec import resolve_map  # noqa: E402
from mrpatrol.learn.a2c import A2C, A2CConfig, evaluate_policy  # noqa: E402
from mrpatrol.learn.env import edge_inputs  # noqa: E402
from mrpatrol.learn.executors import run_jobs  # noqa: E402
from mrpatrol.learn.mns_fit import fit_mns  # noqa: E402
from mrpatrol.models import MNS, SUN, load_weights, save_weights  # noqa: E402
from mrpatrol.models.torch_modules import EdgeIndex, TorchMNS, TorchSUN  # noqa: E402

SMALL = "random:20:30:2:8:1"


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def tiny(**kw) -> A2CConfig:
    return A2CConfig(**{"graph": SMALL, "n_graphs": 1, "updates_per_graph": 200, "n_envs": 8,
                        "n_steps": 8, "lr": 0.01, **kw})


def test_short_training_improves_the_return():
    """200 A2C updates on a 20-vertex graph: the softmax policy's return grows by far."""
    cfg = tiny()
    trainer = A2C(cfg, seed=3)
    before = trainer.actor.to_weights()
    res = trainer.train()
    g = resolve_map(SMALL)
    r0 = evaluate_policy(before, g, episodes=8, seed=11)
    r1 = evaluate_policy(res.weights, g, episodes=8, seed=11)
    assert r1 > 1.3 * r0
    assert res.updates == 200 and res.env_steps == 200 * 8 * 8
    assert res.history[-1]["entropy"] < res.history[0]["entropy"]


def test_neighbour_action_set_masks_everything_else():
    from mrpatrol.learn.a2c import action_masks

    g = resolve_map(SMALL)
    m = action_masks(g, "neighbours", 3)
    for c in range(g.n_vertices):
        assert set(np.flatnonzero(m[1, c].numpy())) == set(g.adjacency[c])
    mixed = action_masks(g, "mixed", 3)
    assert mixed[0].all() and mixed[2].all() and torch.equal(mixed[1], m[1])
    assert action_masks(g, "all", 3) is None
    logits = A2C._mask(torch.zeros(3, g.n_vertices), np.array([0, 1, 2]), m)
    p = torch.softmax(logits, -1)
    for e, c in enumerate([0, 1, 2]):
        assert p[e, list(g.adjacency[c])].sum() == pytest.approx(1.0)
    # a short training run with neighbour actions also learns
    trainer = A2C(tiny(action_set="neighbours", updates_per_graph=120), seed=0)
    before = trainer.actor.to_weights()
    after = trainer.train().weights
    kw = {"episodes": 8, "seed": 11, "action_set": "neighbours"}
    assert evaluate_policy(after, g, **kw) > 1.15 * evaluate_policy(before, g, **kw)


def test_training_is_seeded():
    a = A2C(tiny(updates_per_graph=20), seed=5).train().weights
    b = A2C(tiny(updates_per_graph=20), seed=5).train().weights
    c = A2C(tiny(updates_per_graph=20), seed=6).train().weights
    assert a == b and a != c


class Stop(Exception):
    pass


def test_resume_from_checkpoint_equals_an_uninterrupted_run(tmp_path):
    cfg = tiny(n_graphs=3, updates_per_graph=15, graph=None, n_envs=2, n_steps=4,
               episode_sweeps=0.5)
    whole = A2C(cfg, seed=1, workdir=tmp_path / "whole").train()

    def interrupt(done, total):
        if done > 20:  # during the second graph, after the first checkpoint
            raise Stop

    with pytest.raises(Stop):
        A2C(cfg, seed=1, workdir=tmp_path / "part", progress=interrupt).train()
    meta = json.loads((tmp_path / "part" / "checkpoint.json").read_text())
    assert meta["graphs_done"] == 1
    resumed = A2C(cfg, seed=1, workdir=tmp_path / "part").train()
    assert resumed.weights == whole.weights
    assert resumed.env_steps == whole.env_steps
    # a checkpoint of another config is refused
    from mrpatrol.errors import ConfigError

    with pytest.raises(ConfigError, match="another seed/config"):
        A2C(cfg, seed=2, workdir=tmp_path / "part").train()


def test_weights_round_trip_json_torch_numpy(tmp_path):
    """Trained-style weights → JSON → torch (float64) and numpy: the same utilities."""
    g = resolve_map(SMALL)
    rows, cols, e = edge_inputs(g)
    x = np.random.default_rng(0).random((5, g.n_vertices, 2))
    sun = TorchSUN(generator=torch.Generator().manual_seed(0)).to_weights()
    mns = TorchMNS(generator=torch.Generator().manual_seed(0)).to_weights()
    path = tmp_path / "w.json"
    save_weights(path, sun=sun, mns=mns)
    sun2, mns2 = load_weights(path, "sun"), load_weights(path, "mns")
    assert sun2 == sun and mns2 == mns
    ts = TorchSUN.from_weights(sun2, torch.float64)
    tm = TorchMNS.from_weights(mns2, torch.float64)
    assert ts.to_weights() == sun and tm.to_weights() == mns
    edges = EdgeIndex(rows, cols, e, g.n_vertices, torch.float64)
    with torch.no_grad():
        u_t = ts(torch.tensor(x), edges).numpy()
        m_t = tm(torch.tensor(x)).numpy()
    net, mnet = SUN(sun2), MNS(mns2)
    for b in range(5):
        np.testing.assert_allclose(u_t[b], net.utilities(x[b], g.indptr, g.indices, e),
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(m_t[b], mnet.utilities(x[b]), rtol=1e-12, atol=1e-12)
    # and the scalar closures SUNS uses per decision agree too
    c = int(np.argmax(g.degrees))
    for i in g.adjacency[c]:
        m = sum(net.edge_term(x[0, j, 0], x[0, j, 1], g.adjacency_lengths[i][j] / g.mean_edge_length)
                for j in g.adjacency[i])
        assert net.combine(net.self_term(*x[0, i]), m) == pytest.approx(u_t[0, i], abs=1e-12)


def test_published_weights_load_into_torch_exactly(weights_file):
    w = load_weights(weights_file, "sun")
    assert TorchSUN.from_weights(w, torch.float64).to_weights() == w
    m = load_weights(weights_file, "mns")
    assert TorchMNS.from_weights(m, torch.float64).to_weights() == m


def test_fit_mns_recovers_a_known_network():
    """Data made by an MNS is fitted almost perfectly (R² ≈ 1)."""
    truth = TorchMNS(generator=torch.Generator().manual_seed(4)).to_weights()
    x = np.random.default_rng(1).random((3000, 2))
    u = MNS(truth).utilities(x)
    fit = fit_mns(x, u, restarts=3, iterations=600, seed=0)
    assert fit.r2 > 0.995
    np.testing.assert_allclose(MNS(fit.weights).utilities(x), u, atol=0.05 * np.std(u))


def _square(v: int) -> int:
    return v * v


@pytest.mark.parametrize("executor,workers", [("local", 1), ("local", 2), ("dask", 2)])
def test_executors_return_every_job(executor, workers):
    if executor == "dask":
        pytest.importorskip("dask.distributed")
    got = dict(run_jobs(_square, [1, 2, 3, 4], executor=executor, workers=workers))
    assert got == {0: 1, 1: 4, 2: 9, 3: 16}


TINY_SET = ["--set", "n_graphs=2", "--set", "updates_per_graph=8", "--set", "n_envs=2",
            "--set", "n_steps=4", "--set", "episode_sweeps=1", "--val-graphs", "2",
            "--val-robots", "1,2", "--val-duration", "200"]


def test_cli_train_sun_then_mns(tmp_path, monkeypatch):
    monkeypatch.setenv("COLUMNS", "120")
    out = tmp_path / "run"
    r = CliRunner().invoke(app, ["train", "sun", "--instances", "3", "--workers", "1",
                                 "--out", str(out), *TINY_SET])
    assert r.exit_code == 0, r.output
    best = load_weights(out / "sun.json", "sun")
    table = (out / "validation.csv").read_text().splitlines()
    assert len(table) == 4
    assert table[0].startswith("rank,index,seed,score,snapshot_graph,snapshot_updates,ratio_val0")
    summary = json.loads((out / "validation.json").read_text())
    scores = [row["score"] for row in summary["instances_table"]]
    assert scores == sorted(scores) and len(scores) == 3
    meta = json.loads((out / "sun.json").read_text())["meta"]
    assert meta["seed"] == summary["best"]["seed"]
    # the kept network is the instance's best snapshot (validated after each graph)
    assert meta["snapshot"]["graph"] in (0, 1)
    assert meta["snapshot"]["score"] == pytest.approx(meta["validation_score"])
    inst = json.loads((out / "instances" / "i00_seed0" / "result.json").read_text())
    assert [s["graph"] for s in inst["snapshots"]] == [0, 1]
    assert inst["score"] == pytest.approx(min(s["score"] for s in inst["snapshots"]))
    assert best == load_weights(out / "instances" / f"i{meta['seed']:02d}_seed{meta['seed']}"
                                / "weights.json", "sun")
    log = (out / "instances" / "i00_seed0" / "train_log.csv").read_text().splitlines()
    assert log[0].startswith("update,graph,vertices,env_steps")
    # rerunning finds every instance done and selects the same network
    r = CliRunner().invoke(app, ["train", "sun", "--instances", "3", "--workers", "1",
                                 "--out", str(out), *TINY_SET])
    assert r.exit_code == 0 and load_weights(out / "sun.json", "sun") == best

    r = CliRunner().invoke(app, ["train", "mns", "--from", str(out / "sun.json"), "--out",
                                 str(out), "--graphs", "1", "--restarts", "1", "--val-graphs",
                                 "1", "--val-robots", "2", "--val-duration", "200", "-q"])
    assert r.exit_code == 0, r.output
    rec = json.loads(r.output.strip().splitlines()[-1])
    assert rec["sun_seed"] == meta["seed"] and "training graphs" in rec["graphs"]
    assert rec["mse"] >= 0 and rec["r2"] <= 1.0  # a barely trained SUN fits badly
    assert len(load_weights(out / "mns.json", "mns").neurons) == 3


def test_cli_train_mns_with_a2c(tmp_path):
    out = tmp_path / "m"
    r = CliRunner().invoke(app, ["train", "mns", "--a2c", "--instances", "1", "--workers", "1",
                                 "--out", str(out), *TINY_SET, "--final-only", "-q"])
    assert r.exit_code == 0, r.output
    assert len(load_weights(out / "mns.json", "mns").neurons) == 3
    best = json.loads(r.output.strip().splitlines()[-1])
    assert best["seed"] == 0 and best["snapshot"] is None  # the final network, as asked


@pytest.mark.parametrize("args,message", [
    (["sun", "--set", "nonsense=1"], "unknown setting"),
    (["sun", "--set", "gamma=2"], "--set gamma"),
    (["sun", "--val-graphs", "0"], "validation set is empty"),
    (["sun", "--val-maps", "/nonexistent.graph"], "nonexistent"),
    (["sun", "--executor", "slurm", "--instances", "1"], "--executor 'slurm': choose one of local, dask"),
    (["mns"], "--from"),
    (["mns", "--from", "/nonexistent.json"], "weights file not found"),
])
def test_cli_train_bad_input(tmp_path, args, message):
    r = CliRunner().invoke(app, ["train", *args, "--out", str(tmp_path / "x")])
    assert r.exit_code == 2
    assert message in r.output and r.output.startswith("error: ")
    assert not (tmp_path / "x" / "sun.json").exists()
