"""Advantage actor–critic (A2C) training of the SUN (or the MNS) on the patrol task.

As in Ward, McConville, Hunt (arXiv:2412.11916): the actor is a SUN whose utilities
feed a softmax over all vertices (the action is a target vertex); the critic is a
separate SUN whose utilities feed a max-pool (the state value); one robot; k = 1; the
networks are trained sequentially on ``n_graphs`` random Euclidean graphs of the
paper's training distribution (:func:`~mrpatrol.generators.random_training_graph`).

Each update collects ``n_steps`` decisions from ``n_envs`` episodes stepped together
(:func:`~mrpatrol.learn.fast_env.batched_patrol`: the compiled env when it runs the options,
bit-identical to the Python :class:`~mrpatrol.learn.vector.BatchedPatrol`, so the engine
never changes a result), forms n-step discounted returns
bootstrapped with the critic (also at truncations), and takes one Adam step on
``policy loss + value_coef · value loss − entropy_coef · entropy``. The critic predicts
``(1 − γ) ·`` return, which keeps its targets O(1).

Everything random is drawn from generators seeded by ``(seed, graph index)``, so a run
resumed from a checkpoint (written after every graph) equals an uninterrupted one.

``graphs_per_batch`` > 1 (not the paper's protocol; for throughput) trains on that many
graphs at once: each update steps ``n_envs`` episodes on each graph of the group (the
group's graphs, env seeds and episode lengths are those the graphs have when trained one
by one), padded into one batch (:mod:`mrpatrol.learn.graph_batch`); a group counts as
its graphs for ``n_graphs``, the checkpoint and the snapshots; its log rows name its first
graph and its largest vertex count.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field
from torch.nn import functional as F

from mrpatrol.graph.core import PatrolGraph
from mrpatrol.graph.generators import random_training_graph
from mrpatrol.graph.spec import resolve_map
from mrpatrol.learn.checkpoint import load_checkpoint, save_checkpoint
from mrpatrol.learn.fast_env import ENGINES, batched_patrol
from mrpatrol.learn.graph_batch import GraphBatch, action_masks  # noqa: F401  (action_masks: re-exported)
from mrpatrol.models.torch_modules import TorchMNS, TorchSUN
from mrpatrol.models.weights import MNSWeights, SUNWeights

_GRAPH, _ENV, _TORCH, _INIT = 0x6772, 0x656E, 0x7468, 0x696E  # seed-sequence tags


class A2CConfig(BaseModel):
    """Hyper-parameters of one training instance (validated; unknown keys rejected)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    actor: Literal["sun", "mns"] = "sun"
    n_graphs: int = Field(10, ge=1)
    updates_per_graph: int = Field(100, ge=1)
    n_envs: int = Field(16, ge=1)
    n_steps: int = Field(16, ge=1)
    #: episode length in decisions = episode_sweeps × vertices
    episode_sweeps: float = Field(4.0, gt=0)
    #: "time": a reward earned Δt seconds later is discounted by gamma^(Δt / τ), τ the
    #: mean edge's travel time (the return then tracks the time-integral of idleness);
    #: "decision": by gamma per decision, whatever it took
    discount: Literal["time", "decision"] = "time"
    gamma: float = Field(0.95, gt=0, lt=1)
    #: reward per visit: idleness / a graph time scale, or idleness / current max idleness
    reward: Literal["absolute", "relative"] = "relative"
    #: which vertices the softmax ranges over: "all" (the paper), "neighbours" of the
    #: current vertex (what multi-robot SUNS compares), or "mixed" (half the episodes each)
    action_set: Literal["all", "neighbours", "mixed"] = "all"
    lr: float = Field(3e-3, gt=0)
    entropy_coef: float = Field(0.01, ge=0)
    value_coef: float = Field(0.5, ge=0)
    max_grad_norm: float = Field(1.0, gt=0)
    normalise_advantages: bool = True
    distance_norm: Literal["start", "current"] = "start"
    #: a map file or generator spec to train on instead of random graphs (tests, studies)
    graph: str | None = None
    log_every: int = Field(10, ge=1)
    #: graphs trained at once, ``n_envs`` episodes each (1: one graph after the other, as in
    #: the paper; more: bigger batches, more env steps per second — see the module notes)
    graphs_per_batch: int = Field(1, ge=1)
    #: how the SUNs' forward and backward passes run: "torch" (what the shipped weights were
    #: trained with) or "compiled" (numba, :mod:`mrpatrol.learn.compiled_sun`: the same
    #: function, several times faster, equal to torch's to float rounding) or "fused" (the
    #: whole rollout and update in numba, :mod:`mrpatrol.learn.fused`: actor and critic in one
    #: sweep, actions sampled in numba from a numpy generator — the same distribution, other
    #: draws — float32; needs the compiled env and a SUN actor; the fastest)
    sun_kernel: Literal["torch", "compiled", "fused"] = "torch"
    #: numba threads of ``sun_kernel="fused"`` (at most the machine's; results depend on the
    #: count only through float rounding); the other kernels use one thread
    threads: int = Field(1, ge=1)


@dataclass
class TrainResult:
    weights: SUNWeights | MNSWeights
    env_steps: int
    updates: int
    wall_seconds: float
    history: list[dict[str, float]] = field(default_factory=list)
    #: after each graph (when a snapshot scorer was given): graph, updates, score
    snapshots: list[dict[str, Any]] = field(default_factory=list)
    #: the best-scoring snapshot (lowest score), or None
    best: dict[str, Any] | None = None

    @property
    def steps_per_second(self) -> float:
        return self.env_steps / self.wall_seconds if self.wall_seconds > 0 else float("nan")


def training_graph(config: A2CConfig, seed: int, k: int) -> PatrolGraph:
    """Graph ``k`` of the instance with ``seed`` (a function of both only)."""
    if config.graph is not None:
        return resolve_map(config.graph)
    return random_training_graph(np.random.default_rng(np.random.SeedSequence([seed, k, _GRAPH])))


def _derived(seed: int, *key: int) -> int:
    return int(np.random.SeedSequence([seed, *key]).generate_state(1)[0])


class A2C:
    """One seeded training instance; ``train()`` returns the actor's weights."""

    def __init__(self, config: A2CConfig, seed: int, *, workdir: Path | None = None,
                 progress: Callable[[int, int], None] | None = None,
                 init: SUNWeights | MNSWeights | None = None,
                 score_snapshot: Callable[[Any], float] | None = None,
                 engine: str = "auto") -> None:
        """``score_snapshot(weights) -> score`` (lower is better), if given, rates the
        actor after every graph; the best snapshot is kept (validation early stopping).
        ``engine``: the batched env's (:func:`~mrpatrol.learn.fast_env.batched_patrol`);
        results do not depend on it."""
        if engine not in ENGINES:
            from mrpatrol.errors import ConfigError
            raise ConfigError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
        self.engine = engine
        self.config = config
        self.score_snapshot = score_snapshot
        self.snapshots: list[dict[str, Any]] = []
        self.best: dict[str, Any] | None = None
        self.seed = int(seed)
        self.workdir = Path(workdir) if workdir is not None else None
        self.progress = progress
        gen = torch.Generator().manual_seed(_derived(self.seed, _INIT))
        if config.actor == "sun":
            self.actor: torch.nn.Module = (TorchSUN.from_weights(init) if init is not None
                                           else TorchSUN(generator=gen))
        else:
            self.actor = TorchMNS.from_weights(init) if init is not None else TorchMNS(generator=gen)
        self.critic = TorchSUN(generator=gen)
        self.opt = torch.optim.Adam([*self.actor.parameters(), *self.critic.parameters()],
                                    lr=config.lr)
        self.graphs_done = 0
        self.updates = 0
        self.env_steps = 0
        self.wall = 0.0
        self.history: list[dict[str, float]] = []

    # ------------------------------------------------------------------ persistence
    @property
    def total_updates(self) -> int:
        return self.config.n_graphs * self.config.updates_per_graph

    def _stem(self) -> Path | None:
        return None if self.workdir is None else self.workdir / "checkpoint"

    def _save(self) -> None:
        stem = self._stem()
        if stem is None:
            return
        meta = {"seed": self.seed, "config": self.config.model_dump(),
                "graphs_done": self.graphs_done, "updates": self.updates,
                "env_steps": self.env_steps, "wall_seconds": self.wall,
                "snapshots": self.snapshots, "best": self.best}
        save_checkpoint(stem, {"actor": self.actor, "critic": self.critic}, self.opt, meta)

    def _load(self) -> None:
        stem = self._stem()
        if stem is None:
            return
        meta = load_checkpoint(stem, {"actor": self.actor, "critic": self.critic}, self.opt)
        if meta is None:
            return
        # settings added since the checkpoint was written take their defaults
        stored = {**A2CConfig().model_dump(), **meta["config"]}
        if meta["seed"] != self.seed or stored != self.config.model_dump():
            from mrpatrol.errors import ConfigError
            raise ConfigError(f"{stem}.json: checkpoint of another seed/config; "
                              "use a fresh --out directory")
        self.graphs_done = meta["graphs_done"]
        self.updates = meta["updates"]
        self.env_steps = meta["env_steps"]
        self.wall = meta["wall_seconds"]
        self.snapshots = meta.get("snapshots", [])
        self.best = meta.get("best")

    # ------------------------------------------------------------------ training
    def train(self) -> TrainResult:
        self._load()
        if self.progress is not None:
            self.progress(self.updates, self.total_updates)
        log = self._open_log()
        try:
            while self.graphs_done < self.config.n_graphs:
                t0 = time.perf_counter()
                group = list(range(self.graphs_done, min(self.graphs_done + self.config.graphs_per_batch,
                                                         self.config.n_graphs)))
                self._train_graphs(group, log)
                self.wall += time.perf_counter() - t0
                self._snapshot(group[-1])
                self.graphs_done += len(group)
                self._save()
        finally:
            if log is not None:
                log[0].close()
        best = None
        if self.best is not None:
            cls = SUNWeights if self.config.actor == "sun" else MNSWeights
            best = {**self.best, "weights": cls.model_validate(self.best["weights"])}
        return TrainResult(self.actor.to_weights(), self.env_steps, self.updates, self.wall,
                           self.history, list(self.snapshots), best)

    def _snapshot(self, k: int) -> None:
        if self.score_snapshot is None:
            return
        w = self.actor.to_weights()
        score = float(self.score_snapshot(w))
        self.snapshots.append({"graph": k, "updates": self.updates, "score": score})
        if self.best is None or score < self.best["score"]:
            self.best = {"graph": k, "updates": self.updates, "score": score,
                         "weights": w.model_dump()}

    def _open_log(self):
        if self.workdir is None:
            return None
        self.workdir.mkdir(parents=True, exist_ok=True)
        path = self.workdir / "train_log.csv"
        fh = path.open("a", newline="", encoding="utf-8")
        writer = csv.DictWriter(fh, fieldnames=LOG_FIELDS)
        if path.stat().st_size == 0:
            writer.writeheader()
        return fh, writer

    def _train_graphs(self, ks: list[int], log) -> None:
        """``updates_per_graph`` updates on graphs ``ks`` (one graph: the paper's protocol)."""
        cfg = self.config
        graphs = [training_graph(cfg, self.seed, k) for k in ks]
        n = max(g.n_vertices for g in graphs)
        steps = [max(1, round(cfg.episode_sweeps * g.n_vertices)) for g in graphs]
        seeds = [_derived(self.seed, k, _ENV) for k in ks]
        single = len(graphs) == 1
        env = batched_patrol(graphs[0] if single else graphs, cfg.n_envs, steps[0] if single else steps,
                             seeds[0] if single else seeds, engine=self.engine,
                             distance_norm=cfg.distance_norm, reward=cfg.reward)
        if cfg.sun_kernel == "fused":
            from mrpatrol.learn.fused import FusedUpdater, numba_threads

            fused = FusedUpdater(self, env, graphs, _derived(self.seed, ks[0], _TORCH))
            with numba_threads(cfg.threads):
                self._run_updates(ks, n, env, lambda o: fused.update(o), log)
            return
        batch = GraphBatch(graphs, cfg.n_envs, cfg.action_set, compiled=cfg.sun_kernel == "compiled")
        gen = torch.Generator().manual_seed(_derived(self.seed, ks[0], _TORCH))
        self._run_updates(ks, n, env, lambda o: self._update(env, batch, o, gen), log)

    def _run_updates(self, ks: list[int], n: int, env: Any,
                     update: Callable[[np.ndarray], tuple[np.ndarray, dict[str, float]]], log) -> None:
        """``updates_per_graph`` calls of ``update`` from the env's first observations, logged."""
        cfg = self.config
        obs = env.reset()
        t_graph = time.perf_counter()
        steps_at_start = env.n_env_steps
        stats: dict[str, float] = {}
        for _u in range(cfg.updates_per_graph):
            obs, stats = update(obs)
            self.updates += 1
            if self.updates % cfg.log_every == 0 or _u == cfg.updates_per_graph - 1:
                done = env.finished_returns
                row = {"update": self.updates, "graph": ks[0], "vertices": n,
                       "env_steps": self.env_steps + env.n_env_steps,
                       "wall_seconds": round(self.wall + time.perf_counter() - t_graph, 3),
                       "episode_return": float(np.mean(done)) if done else math.nan,
                       "steps_per_second": (env.n_env_steps - steps_at_start)
                       / max(time.perf_counter() - t_graph, 1e-9),
                       **stats}
                env.finished_returns = []
                self.history.append(row)
                if log is not None:
                    log[1].writerow(row)
                    log[0].flush()
                if self.progress is not None:
                    self.progress(self.updates, self.total_updates)
        self.env_steps += env.n_env_steps

    def _update(self, env: Any, batch: GraphBatch, obs: np.ndarray,
                gen: torch.Generator) -> tuple[np.ndarray, dict[str, float]]:
        cfg = self.config
        t_len, n_env = cfg.n_steps, env.n_envs
        n = obs.shape[1]
        masks = batch.masks
        ids = np.arange(n_env)
        buf_obs = np.empty((t_len, n_env, n, 2), np.float32)
        buf_act = np.empty((t_len, n_env), np.int64)
        buf_rew = np.empty((t_len, n_env))
        buf_disc = np.empty((t_len, n_env))
        buf_trunc = np.zeros((t_len, n_env), dtype=bool)
        buf_vert = np.empty((t_len, n_env), np.int64)
        finals: list[tuple[int, int, np.ndarray]] = []
        by_time = cfg.discount == "time"
        tau = (env.graph.mean_edge_length / env.speed if batch.single else
               np.array([g.mean_edge_length for g in env.graphs])[env.env_graph] / env.speed)
        with torch.no_grad():
            for t in range(t_len):
                buf_obs[t] = obs
                buf_vert[t] = env.vertices
                logits = self._mask(batch.forward(self.actor, torch.from_numpy(obs), ids, remember=True),
                                    env.vertices, masks)
                probs = torch.softmax(logits, dim=-1)
                act = torch.multinomial(probs, 1, generator=gen)[:, 0].numpy()
                obs, rew, dt, trunc, final = env.step(act)
                buf_act[t], buf_rew[t], buf_trunc[t] = act, rew, trunc
                buf_disc[t] = cfg.gamma ** (dt / tau) if by_time else cfg.gamma
                for i in np.flatnonzero(trunc):
                    finals.append((t, int(i), final[i]))
            # bootstrap values (critic's max-pool, in units of (1 - γ) · return)
            boot = np.zeros((t_len, n_env))
            boot_last = batch.value(self.critic, torch.from_numpy(obs), ids).numpy()
            if finals:
                fv = batch.value(self.critic, torch.from_numpy(np.stack([f[2] for f in finals])),
                                 np.array([f[1] for f in finals])).numpy()
                for (t, i, _), v in zip(finals, fv, strict=True):
                    boot[t, i] = v
        scale = 1.0 - cfg.gamma
        ret = nstep_returns(buf_rew, buf_disc, buf_trunc, boot, boot_last, cfg.gamma, by_time)
        x = torch.from_numpy(buf_obs.reshape(t_len * n_env, n, 2))
        all_ids = np.tile(ids, t_len)
        logits = self._mask(batch.forward(self.actor, x, all_ids, reuse=True), buf_vert.reshape(-1), masks)
        logp_all = F.log_softmax(logits, dim=-1)
        acts = torch.from_numpy(buf_act.reshape(-1))
        logp = logp_all.gather(1, acts[:, None])[:, 0]
        entropy = -(logp_all.exp() * logp_all).sum(dim=-1).mean()
        value = batch.value(self.critic, x, all_ids)
        target = torch.from_numpy((ret.reshape(-1) * scale).astype(np.float32))
        adv = (target - value).detach()
        if cfg.normalise_advantages and adv.numel() > 1:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        policy_loss = -(logp * adv).mean()
        value_loss = F.mse_loss(value, target)
        loss = policy_loss + cfg.value_coef * value_loss - cfg.entropy_coef * entropy
        self.opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_([*self.actor.parameters(), *self.critic.parameters()],
                                       cfg.max_grad_norm)
        self.opt.step()
        return obs, {"mean_reward": float(buf_rew.mean()), "policy_loss": policy_loss.item(),
                     "value_loss": value_loss.item(), "entropy": entropy.item()}

    @staticmethod
    def _mask(logits: torch.Tensor, vertices: np.ndarray, masks: torch.Tensor | None) -> torch.Tensor:
        """Logits outside the action set → -1e9 (not -inf: keeps p·log p finite)."""
        if masks is None:
            return logits
        n_env = masks.shape[0]
        rows = torch.arange(len(vertices)) % n_env
        allowed = masks[rows, torch.from_numpy(np.asarray(vertices))]
        return logits.masked_fill(~allowed, -1e9)



def nstep_returns(rew: np.ndarray, disc: np.ndarray, trunc: np.ndarray, boot: np.ndarray,
                  boot_last: np.ndarray, gamma: float, by_time: bool) -> np.ndarray:
    """(T, E) n-step discounted returns of a rollout: bootstrapped with the critic's values
    ``boot_last`` after the last step and ``boot[t]`` where step t truncated (both in units of
    ``(1 − γ) ·`` return); ``by_time``: G = γ_k (r_k + G'), the reward arriving after the step,
    with ``disc`` the per-step γ_k; else G = r_k + γ G'."""
    scale = 1.0 - gamma
    ret = np.empty(rew.shape)
    nxt = boot_last / scale
    for t in range(rew.shape[0] - 1, -1, -1):
        nxt = np.where(trunc[t], boot[t] / scale, nxt)
        nxt = disc[t] * (rew[t] + nxt) if by_time else rew[t] + gamma * nxt
        ret[t] = nxt
    return ret


LOG_FIELDS = ["update", "graph", "vertices", "env_steps", "wall_seconds", "mean_reward",
              "episode_return", "policy_loss", "value_loss", "entropy", "steps_per_second"]


def evaluate_policy(weights: SUNWeights | MNSWeights, graph: PatrolGraph, *, episodes: int = 4,
                    episode_sweeps: float = 4.0, seed: int = 0, greedy: bool = False,
                    distance_norm: str = "start", action_set: str = "all",
                    engine: str = "auto") -> float:
    """Mean undiscounted return of the softmax (or argmax) policy of ``weights`` on
    ``graph``: the single-robot training task, scored the way training sees it."""
    actor: Any = (TorchSUN.from_weights(weights) if isinstance(weights, SUNWeights)
                  else TorchMNS.from_weights(weights))
    batch = GraphBatch([graph], episodes, action_set)
    ids = np.arange(episodes)
    steps = max(1, round(episode_sweeps * graph.n_vertices))
    env = batched_patrol(graph, episodes, steps, seed, engine=engine, distance_norm=distance_norm)
    masks = batch.masks
    gen = torch.Generator().manual_seed(seed)
    obs = env.reset()
    with torch.no_grad():
        for _ in range(steps):
            logits = A2C._mask(batch.forward(actor, torch.from_numpy(obs), ids), env.vertices, masks)
            if greedy:
                act = logits.argmax(dim=-1).numpy()
            else:
                act = torch.multinomial(torch.softmax(logits, -1), 1, generator=gen)[:, 0].numpy()
            obs, *_ = env.step(act)
    return float(np.mean(env.finished_returns))
