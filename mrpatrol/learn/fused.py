"""A2C updates with ``sun_kernel="fused"``: rollout and gradients in numba, torch only for Adam.

Each update is the same computation as :meth:`mrpatrol.learn.a2c.A2C._update` — ``n_steps``
decisions in every episode, n-step returns bootstrapped with the critic, one Adam step on
``policy loss + value_coef · value loss − entropy_coef · entropy`` with the gradients
clipped — but the SUN work runs in :mod:`mrpatrol.sim.compiled.sun_fused`:

* per decision one compiled call computes, for every episode, the actor's utilities and the
  critic's value in one sweep over the state's vertices and edges and samples the action
  (softmax over the action set, inverse CDF with a uniform number from a numpy generator
  seeded like the torch one of the other kernels — so the actions, and hence the weights,
  are not those of ``"torch"``/``"compiled"``, only drawn from the same distribution);
  the compiled env (:class:`~mrpatrol.learn.fast_env.CompiledBatchedPatrol`) then steps;
* the rollout's values are the update's (the critic does not change during a rollout), so
  the update needs one compiled pass: per state the actor's forward, the loss's gradient with
  respect to its utilities, its backward, and the critic's backward at the max-pooled vertex
  (the only vertex a max-pool passes gradient to).

``A2CConfig.threads`` numba threads split the episodes and states into contiguous chunks;
results depend on the thread count only through float rounding, and are the same for the
same seed and count. The arithmetic is float32 (equal to torch's to float rounding).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch

from mrpatrol.errors import ConfigError
from mrpatrol.learn.compiled_sun import PackedGraphs
from mrpatrol.models.torch_modules import TorchSUN


def _threading_layer() -> None:
    """numba's "workqueue" threading layer for the fused kernels (unless the user set
    ``NUMBA_THREADING_LAYER``): OpenMP's idle workers spin, which on a busy machine (or one
    shared with other processes) cost far more than they save — measured ~5× slower on 2
    loaded cores. Takes effect only before numba's first parallel call in the process."""
    import numba

    if "NUMBA_THREADING_LAYER" not in os.environ:
        numba.config.THREADING_LAYER = "workqueue"


_threading_layer()


def _max_threads() -> int:
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)


@contextmanager
def numba_threads(n: int) -> Iterator[int]:
    """numba's thread count set to ``n`` (at most the machine's) inside the block."""
    import numba

    old = numba.get_num_threads()
    k = max(1, min(int(n), _max_threads()))
    numba.set_num_threads(k)
    try:
        yield k
    finally:
        numba.set_num_threads(old)


def sun_params(net: TorchSUN) -> tuple[np.ndarray, ...]:
    """(w1h, w1o, w2h, w2o, c) of ``net`` as contiguous float32 arrays (views when possible)."""
    return tuple(np.ascontiguousarray(p.detach().numpy(), np.float32).reshape(shape) for p, shape in (
        (net.f1_hidden.weight, net.f1_hidden.weight.shape), (net.f1_out.weight, (-1,)),
        (net.f2_hidden.weight, net.f2_hidden.weight.shape), (net.f2_out.weight, (-1,)), (net.c, (-1,))))


def set_grads(net: TorchSUN, flat: np.ndarray) -> None:
    """Give ``net``'s parameters the gradients ``flat`` (layout w1h, w1o, w2h, w2o, c)."""
    at = 0
    for p in (net.f1_hidden.weight, net.f1_out.weight, net.f2_hidden.weight, net.f2_out.weight, net.c):
        k = p.numel()
        p.grad = torch.from_numpy(flat[at:at + k].astype(np.float32).reshape(p.shape))
        at += k


def max_edges(packed: PackedGraphs) -> int:
    """The most directed edges of one graph of ``packed`` (the width of per-edge buffers)."""
    ip = packed.indptr
    return max(1, max(int(ip[vo + n] - ip[vo]) for n, vo in zip(packed.g_n, packed.g_vo, strict=True)))


def all_actions(action_set: str, n_graphs: int, n_envs: int) -> np.ndarray:
    """Per episode (graph-major): does the softmax range over every vertex (else over the
    current vertex's neighbours)? As :func:`mrpatrol.learn.graph_batch.action_masks`."""
    if action_set == "all":
        return np.ones(n_graphs * n_envs, np.bool_)
    if action_set == "neighbours":
        return np.zeros(n_graphs * n_envs, np.bool_)
    return np.tile(np.arange(n_envs) % 2 == 0, n_graphs)  # "mixed": even episodes all


class FusedUpdater:
    """The fused updates of one graph group (see the module notes)."""

    def __init__(self, trainer: Any, env: Any, graphs: list, seed: int) -> None:
        from mrpatrol.learn.fast_env import CompiledBatchedPatrol

        cfg = trainer.config
        if cfg.actor != "sun":
            raise ConfigError("sun_kernel 'fused' trains a SUN actor; use actor=sun or sun_kernel=compiled")
        if not isinstance(env, CompiledBatchedPatrol):
            raise ConfigError("sun_kernel 'fused' needs the compiled learning env (numba, no map events, "
                              "engine 'auto' or 'compiled'); use sun_kernel=compiled")
        self.trainer, self.env, self.cfg = trainer, env, cfg
        self.packed = PackedGraphs(graphs)
        p = self.packed
        self.graph_arrays = (p.g_n, p.g_vo, p.indptr, p.rows, p.cols, p.efeat32)
        self.all_actions = all_actions(cfg.action_set, len(graphs), cfg.n_envs)
        self.rng = np.random.default_rng(seed)
        self.slope = np.float32(trainer.actor.slope)
        #: chunks of work (numba's thread count is set to this around the updates)
        self.threads = max(1, min(int(cfg.threads), _max_threads()))
        if float(trainer.critic.slope) != float(trainer.actor.slope):
            raise ConfigError("sun_kernel 'fused' needs the actor's and the critic's slopes equal")
        e = env.n_envs
        t_len = cfg.n_steps
        self.env_graph = np.ascontiguousarray(env.env_graph, np.int64)
        self.state_graph = np.tile(self.env_graph, t_len)
        self.state_env = np.tile(np.arange(e, dtype=np.int64), t_len)
        self.buf_obs = np.empty((t_len, e, env.n_max, 2), np.float32)
        self.buf_act = np.empty((t_len, e), np.int64)
        self.buf_vert = np.empty((t_len, e), np.int64)
        self.buf_val = np.empty((t_len, e), np.float32)
        self.buf_arg = np.empty((t_len, e), np.int64)
        me = max_edges(self.packed)
        #: the actor's forward of every rollout state (per edge; per vertex 4 values)
        self.buf_m = np.empty((t_len, e, me), np.float32)
        self.buf_keep = np.empty((t_len, e, 4, env.n_max), np.float32)
        #: its policy: the action set's probabilities and log-sum-exp
        self.buf_p = np.empty((t_len, e, env.n_max))
        self.buf_lse = np.empty((t_len, e))
        #: per episode the time-discount unit τ (its graph's mean edge travel time)
        self.tau = np.array([g.mean_edge_length for g in graphs])[self.env_graph] / env.speed

    def _values(self, obs: np.ndarray, state_graph: np.ndarray, cp: tuple) -> np.ndarray:
        from mrpatrol.sim.compiled import sun_fused as k

        out = np.empty(len(obs), np.float32)
        g_n, g_vo, indptr, _rows, cols, efeat = self.graph_arrays
        if self.threads == 1:  # the serial kernels: no parallel launch (nor its compilation)
            k._values_chunk(0, len(obs), obs, state_graph, g_n, g_vo, indptr, cols, efeat, *cp, self.slope,
                            out)
        else:
            k.values(obs, state_graph, g_n, g_vo, indptr, cols, efeat, *cp, self.slope, self.threads, out)
        return out

    def _policy(self, t: int, obs: np.ndarray, cur: np.ndarray, uniform: np.ndarray, ap: tuple,
                cp: tuple) -> None:
        from mrpatrol.sim.compiled import sun_fused as k

        outs = (self.buf_act[t], self.buf_val[t], self.buf_arg[t], self.buf_m[t], self.buf_keep[t],
                self.buf_p[t], self.buf_lse[t])
        if self.threads == 1:
            k._policy_chunk(0, len(obs), obs, self.env_graph, cur, self.all_actions, uniform,
                            *self.graph_arrays, *ap, *cp, self.slope, *outs)
        else:
            k.policy_step(obs, self.env_graph, cur, self.all_actions, uniform, *self.graph_arrays, *ap, *cp,
                          self.slope, self.threads, *outs)

    def _grads(self, adv: np.ndarray, dvalue: np.ndarray, ap: tuple, cp: tuple) -> tuple[np.ndarray, ...]:
        from mrpatrol.sim.compiled import sun_fused as k

        n_b = len(adv)
        args = (self.buf_obs.reshape(n_b, self.env.n_max, 2), self.buf_m.reshape(n_b, -1),
                self.buf_keep.reshape(n_b, 4, self.env.n_max), self.buf_p.reshape(n_b, -1),
                self.buf_lse.reshape(-1), self.state_graph, self.state_env, self.buf_vert.reshape(-1),
                self.buf_act.reshape(-1), self.all_actions, adv, dvalue, self.buf_arg.reshape(-1),
                float(self.cfg.entropy_coef))
        if self.threads > 1:
            return k.update_grads(*args, *self.graph_arrays, *ap, *cp, self.slope, self.threads)
        pa = sum(a.size for a in ap)
        acc, stats = np.zeros(pa + sum(c.size for c in cp)), np.zeros(2)
        k._grads_chunk(0, n_b, *args, 1.0 / n_b, *self.graph_arrays, *ap, *cp, self.slope, acc, stats)
        return acc[:pa], acc[pa:], stats

    def update(self, obs: np.ndarray) -> tuple[np.ndarray, dict[str, float]]:
        """One update from observations ``obs``; the next observations and the logged stats."""
        cfg, env, tr = self.cfg, self.env, self.trainer
        t_len, n_env = cfg.n_steps, env.n_envs
        ap, cp = sun_params(tr.actor), sun_params(tr.critic)
        buf_rew = np.empty((t_len, n_env))
        buf_disc = np.empty((t_len, n_env))
        buf_trunc = np.zeros((t_len, n_env), dtype=bool)
        finals: list[tuple[int, int, np.ndarray]] = []
        by_time = cfg.discount == "time"
        uniform = self.rng.random((t_len, n_env))
        for t in range(t_len):
            self.buf_obs[t] = obs
            self.buf_vert[t] = env.vertices
            self._policy(t, obs, env.vertices, uniform[t], ap, cp)
            obs, rew, dt, trunc, final = env.step(self.buf_act[t])
            buf_rew[t], buf_trunc[t] = rew, trunc
            buf_disc[t] = cfg.gamma ** (dt / self.tau) if by_time else cfg.gamma
            for i in np.flatnonzero(trunc):
                finals.append((t, int(i), final[i]))
        # bootstrap values (critic's max-pool, in units of (1 - γ) · return)
        boot = np.zeros((t_len, n_env))
        if finals:
            fidx = np.array([f[1] for f in finals], np.int64)
            more = np.concatenate([obs, np.stack([f[2] for f in finals])])
            v = self._values(more, np.concatenate([self.env_graph, self.env_graph[fidx]]), cp)
            boot_last = v[:n_env].astype(np.float64)
            for (t, i, _), fv in zip(finals, v[n_env:], strict=True):
                boot[t, i] = fv
        else:
            boot_last = self._values(obs, self.env_graph, cp).astype(np.float64)
        from mrpatrol.learn.a2c import nstep_returns

        scale = 1.0 - cfg.gamma
        ret = nstep_returns(buf_rew, buf_disc, buf_trunc, boot, boot_last, cfg.gamma, by_time)
        n_b = t_len * n_env
        target = (ret.reshape(-1) * scale).astype(np.float32)
        value = self.buf_val.reshape(-1)
        adv = (target - value).astype(np.float64)
        if cfg.normalise_advantages and n_b > 1:
            adv = (adv - adv.mean()) / (adv.std(ddof=1) + 1e-8)
        diff = value.astype(np.float64) - target
        dvalue = cfg.value_coef * 2.0 * diff / n_b
        ga, gc, st = self._grads(adv, dvalue, ap, cp)
        set_grads(tr.actor, ga)
        set_grads(tr.critic, gc)
        torch.nn.utils.clip_grad_norm_([*tr.actor.parameters(), *tr.critic.parameters()], cfg.max_grad_norm)
        tr.opt.step()
        return obs, {"mean_reward": float(buf_rew.mean()), "policy_loss": float(-st[0] / n_b),
                     "value_loss": float(np.mean(diff * diff)), "entropy": float(st[1] / n_b)}
