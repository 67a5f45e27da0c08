"""A2C on the compiled batched env (issue 16): same results, and training on many graphs at once.

The compiled env reproduces the Python rollouts bit for bit, so the trained weights and every
logged loss are equal whichever env runs (the shipped weights come from the default config:
docs/model-card.md). ``graphs_per_batch`` trains on several graphs per update; its runs are
the same with the Python stack of envs, resume exactly from a checkpoint, and count their steps.
"""

from __future__ import annotations

import json
import math

import pytest

torch = pytest.importorskip("torch", reason="the learn extra (PyTorch) is not installed")
pytest.importorskip("safetensors", reason="the learn extra is not installed")
pytest.importorskip("numba")

from mrpatrol.errors import ConfigError  # noqa: E402
from mrpatrol.learn.a2c import A2C, A2CConfig  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def losses(history: list[dict]) -> list[dict]:
    """The logged rows without the wall-clock columns."""
    return [{k: v for k, v in h.items() if k not in ("wall_seconds", "steps_per_second")} for h in history]


def same_history(a: list[dict], b: list[dict]) -> bool:
    return all(x.keys() == y.keys() and all(x[k] == y[k] or (math.isnan(x[k]) and math.isnan(y[k]))
                                            for k in x) for x, y in zip(losses(a), losses(b), strict=True))


@pytest.mark.parametrize("kw", [
    {},
    {"actor": "mns", "action_set": "mixed", "reward": "absolute", "discount": "decision"},
    {"distance_norm": "current", "action_set": "neighbours"},
])
def test_compiled_rollouts_leave_training_unchanged(kw):
    cfg = A2CConfig(n_graphs=2, updates_per_graph=4, n_envs=4, n_steps=6, episode_sweeps=0.5, log_every=1,
                    **kw)
    py = A2C(cfg, seed=4, engine="python").train()
    co = A2C(cfg, seed=4, engine="compiled").train()
    assert co.weights == py.weights, f"{kw}: weights differ between the compiled and the Python env"
    assert same_history(py.history, co.history), f"{kw}: logged losses differ"
    assert co.env_steps == py.env_steps == 2 * 4 * 4 * 6


def test_many_graphs_per_batch():
    cfg = A2CConfig(n_graphs=5, graphs_per_batch=2, updates_per_graph=3, n_envs=3, n_steps=5,
                    episode_sweeps=0.3, log_every=1)
    py = A2C(cfg, seed=2, engine="python").train()
    co = A2C(cfg, seed=2, engine="compiled").train()
    assert co.weights == py.weights, "graphs_per_batch: weights differ between the compiled and Python envs"
    assert same_history(py.history, co.history), "graphs_per_batch: logged losses differ"
    # groups {0, 1}, {2, 3}, {4}: 3 updates each, n_envs episodes per graph of the group
    assert co.updates == 9, f"{co.updates} updates, expected 3 groups × 3"
    assert co.env_steps == 3 * 5 * 3 * (2 + 2 + 1), f"{co.env_steps} env steps"
    assert [h["graph"] for h in co.history][::3] == [0, 2, 4], "groups are not logged by their first graph"
    assert all(math.isfinite(h["policy_loss"]) and math.isfinite(h["value_loss"]) for h in co.history)
    single = A2C(cfg.model_copy(update={"graphs_per_batch": 1}), seed=2).train()
    assert single.weights != co.weights, "graphs_per_batch had no effect"


class Stop(Exception):
    pass


def test_group_training_resumes_exactly(tmp_path):
    cfg = A2CConfig(n_graphs=4, graphs_per_batch=2, updates_per_graph=3, n_envs=2, n_steps=4,
                    episode_sweeps=0.3)
    whole = A2C(cfg, seed=1, workdir=tmp_path / "whole").train()

    def interrupt(done, total):
        if done > 3:  # during the second group, after the first checkpoint
            raise Stop

    with pytest.raises(Stop):
        A2C(cfg, seed=1, workdir=tmp_path / "part", progress=interrupt).train()
    meta = json.loads((tmp_path / "part" / "checkpoint.json").read_text())
    assert meta["graphs_done"] == 2, f"checkpoint after {meta['graphs_done']} graphs, expected one group of 2"
    resumed = A2C(cfg, seed=1, workdir=tmp_path / "part").train()
    assert resumed.weights == whole.weights, "a resumed group run differs from an uninterrupted one"


def test_old_checkpoint_without_new_settings_still_resumes(tmp_path):
    cfg = A2CConfig(n_graphs=2, updates_per_graph=2, n_envs=2, n_steps=3, episode_sweeps=0.3)
    A2C(cfg, seed=0, workdir=tmp_path).train()
    path = tmp_path / "checkpoint.json"
    meta = json.loads(path.read_text())
    del meta["config"]["graphs_per_batch"]  # as written before the setting existed
    path.write_text(json.dumps(meta))
    A2C(cfg, seed=0, workdir=tmp_path).train()  # no "another seed/config" error


def test_bad_engine_is_a_config_error():
    with pytest.raises(ConfigError, match="engine must be one of auto, compiled, python"):
        A2C(A2CConfig(), seed=0, engine="gpu")


def test_cli_trains_with_the_fast_settings(tmp_path):
    from typer.testing import CliRunner

    from mrpatrol.cli import app
    from mrpatrol.models import load_weights

    out = tmp_path / "run"
    r = CliRunner().invoke(app, ["train", "sun", "--instances", "1", "--workers", "1", "--out", str(out),
                                 "--set", "n_graphs=2", "--set", "graphs_per_batch=2", "--set",
                                 "sun_kernel=compiled", "--set", "updates_per_graph=4", "--set", "n_envs=2",
                                 "--set", "n_steps=4", "--set", "episode_sweeps=1", "--val-graphs", "1",
                                 "--val-robots", "1", "--val-duration", "100", "-q"])
    assert r.exit_code == 0, r.output
    assert load_weights(out / "sun.json", "sun") is not None
    meta = json.loads((out / "sun.json").read_text())["meta"]
    assert meta["config"]["sun_kernel"] == "compiled", f"config not recorded: {meta.get('config')}"
    r = CliRunner().invoke(app, ["train", "sun", "--out", str(tmp_path / "x"), "--set", "sun_kernel=gpu"])
    assert r.exit_code == 2 and r.output.startswith("error: --set sun_kernel"), r.output
