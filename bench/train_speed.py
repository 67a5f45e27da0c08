"""Training throughput (issues: training our own SUN and MNS; #16 the compiled fast path).

Environment steps per second on this machine, single-threaded:

1. the Gymnasium env (``mrpatrol/Patrol-v0``) with random actions;
2. the Python batched training env (16 episodes stepped together) with random actions;
3. the compiled batched env (:class:`~mrpatrol.learn.fast_env.CompiledBatchedPatrol`) on the
   same graph, and on ``--graphs-per-batch`` graphs × 16 episodes at once; its first call
   (loading the numba cache, or compiling when the cache is cold) is reported separately,
   and ``--cold`` also measures a compile from an empty ``NUMBA_CACHE_DIR`` in a subprocess;
4. full A2C training (rollouts + updates) of the SUN with the default settings, on the
   Python env and on the compiled env (the same weights: the rollouts are bit-identical);
5. A2C with ``sun_kernel="compiled"`` (the SUN's forward and backward in numba) and with
   ``graphs_per_batch`` graphs per update (bigger batches), alone and together;
6. A2C with ``sun_kernel="fused"`` (rollout — actor and critic in one sweep, sampling in numba —
   and the update's gradients in numba; :mod:`mrpatrol.learn.fused`) and ``graphs_per_batch``
   graphs, on one numba thread and on ``--threads`` (default 2).

Each A2C line also gives env steps per CPU second of the process (``time.process_time``),
the figure to compare on a loaded machine.

All on random graphs of the paper's training distribution. Prints the machine load
(the machine is shared, so figures are noisy).

Usage: python bench/train_speed.py [--updates 100] [--graphs 3] [--graphs-per-batch 16] [--threads 2]
[--cold] [--only-fused]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

_COLD = """
import time
import numpy as np
import torch
from mrpatrol.learn.a2c import A2CConfig, training_graph
from mrpatrol.learn.compiled_sun import PackedGraphs, compiled_sun
from mrpatrol.learn.fast_env import CompiledBatchedPatrol
from mrpatrol.models.torch_modules import TorchSUN
g = training_graph(A2CConfig(), 0, 0)
t0 = time.perf_counter()
env = CompiledBatchedPatrol(g, 2, 10, 0)
obs = env.reset()
env.step(env.vertices)
t1 = time.perf_counter()
compiled_sun(TorchSUN(), torch.from_numpy(obs), PackedGraphs([g]), np.zeros(2, np.int64)).sum().backward()
t2 = time.perf_counter()
from mrpatrol.learn.a2c import A2C
A2C(A2CConfig(n_graphs=1, updates_per_graph=1, n_envs=2, n_steps=2, sun_kernel="fused"), seed=0).train()
print(t1 - t0, t2 - t1, time.perf_counter() - t2)
"""


def cold_compile_seconds() -> tuple[float, float, float]:
    """Seconds of the first env reset + step, of the first compiled-SUN forward + backward,
    and of a first (tiny) ``sun_kernel="fused"`` training, with an empty numba cache in a fresh
    process (imports not counted)."""
    with tempfile.TemporaryDirectory() as d:
        out = subprocess.run([sys.executable, "-c", _COLD], env={**os.environ, "NUMBA_CACHE_DIR": d},
                             capture_output=True, text=True, check=True)
    env_s, sun_s, fused_s = out.stdout.strip().splitlines()[-1].split()
    return float(env_s), float(sun_s), float(fused_s)


def random_steps(env, rng: np.random.Generator, batches: int) -> float:
    """Env steps per second of ``batches`` random-action steps."""
    sizes = getattr(env, "env_vertices", None)
    if sizes is None:
        sizes = np.full(env.n_envs, env.graph.n_vertices)
    acts = (rng.random((batches, env.n_envs)) * sizes).astype(np.int64)
    t0 = time.perf_counter()
    for k in range(batches):
        env.step(acts[k])
    return batches * env.n_envs / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=100, help="A2C updates per graph")
    ap.add_argument("--graphs", type=int, default=3)
    ap.add_argument("--steps", type=int, default=20000, help="random-action env steps")
    ap.add_argument("--graphs-per-batch", type=int, default=16, help="graphs of the many-graph lines")
    ap.add_argument("--cold", action="store_true", help="also time a compile from an empty cache")
    ap.add_argument("--threads", type=int, default=2, help="numba threads of the last fused line")
    ap.add_argument("--only-fused", action="store_true", help="only the sun_kernel=fused lines")
    args = ap.parse_args()

    import gymnasium
    import torch

    import mrpatrol.learn  # noqa: F401  (registers the env id)
    from mrpatrol.graph.generators import random_training_graph
    from mrpatrol.learn.a2c import A2C, A2CConfig, training_graph
    from mrpatrol.learn.vector import BatchedPatrol

    torch.set_num_threads(1)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    rng = np.random.default_rng(0)

    env = gymnasium.make("mrpatrol/Patrol-v0", graph=random_training_graph(rng))
    env.reset(seed=0)
    n = env.action_space.n
    t0 = time.perf_counter()
    for _ in range(args.steps):
        _, _, term, trunc, _ = env.step(int(rng.integers(n)))
        if term or trunc:
            env.reset()
    dt = time.perf_counter() - t0
    print(f"gymnasium env, {n} vertices, random actions: {args.steps / dt:,.0f} steps/s")

    g = training_graph(A2CConfig(), 0, 0)
    vec = BatchedPatrol(g, 16, 4 * g.n_vertices, seed=0)
    vec.reset()
    py_rate = random_steps(vec, rng, args.steps // 16)
    print(f"batched env (16 episodes), {g.n_vertices} vertices: {py_rate:,.0f} steps/s")

    t0 = time.perf_counter()
    from mrpatrol.learn.fast_env import CompiledBatchedPatrol

    fast = CompiledBatchedPatrol(g, 16, 4 * g.n_vertices, seed=0)
    fast.reset()
    fast.step(fast.vertices)
    print(f"compiled env first call (import, pack, numba cache load): {time.perf_counter() - t0:.2f} s")
    if args.cold:
        env_s, sun_s, fused_s = cold_compile_seconds()
        print(f"cold compile (empty NUMBA_CACHE_DIR, fresh process): env {env_s:.2f} s, "
              f"compiled SUN {sun_s:.2f} s, fused kernels {fused_s:.2f} s")
    rate = random_steps(fast, rng, 10 * args.steps // 16)
    print(f"compiled batched env (16 episodes), {g.n_vertices} vertices: {rate:,.0f} steps/s "
          f"({rate / py_rate:.0f}× the Python env)")
    k = args.graphs_per_batch
    graphs = [training_graph(A2CConfig(), 0, i) for i in range(k)]
    many = CompiledBatchedPatrol(graphs, 16, [4 * x.n_vertices for x in graphs], list(range(k)))
    many.reset()
    rate = random_steps(many, rng, 20 * args.steps // (16 * k))
    print(f"compiled batched env, {k} graphs × 16 episodes ({many.env_vertices.mean():.0f} vertices "
          f"on average): {rate:,.0f} steps/s")

    def a2c(label: str, cfg: A2CConfig, engine: str) -> float:
        cpu = time.process_time()
        res = A2C(cfg, seed=0, engine=engine).train()
        cpu = time.process_time() - cpu
        print(f"A2C training, {label}: {cfg.n_graphs} graphs × {cfg.updates_per_graph} updates × "
              f"{cfg.n_envs * cfg.graphs_per_batch} episodes × {cfg.n_steps} steps: "
              f"{res.env_steps:,} env steps in {res.wall_seconds:.1f} s = "
              f"{res.steps_per_second:,.0f} env steps/s ({res.updates / res.wall_seconds:.1f} updates/s; "
              f"{res.env_steps / cpu:,.0f} per CPU second)")
        return res.steps_per_second

    k = args.graphs_per_batch
    updates = max(1, args.updates * args.graphs // k)
    many_cfg = A2CConfig(n_graphs=k, graphs_per_batch=k, updates_per_graph=updates)
    t0 = time.perf_counter()
    A2C(A2CConfig(n_graphs=1, updates_per_graph=1, n_steps=2, sun_kernel="fused", threads=args.threads),
        seed=0).train()
    print(f"fused kernels first call (numba cache load or compile): {time.perf_counter() - t0:.2f} s")
    fused = many_cfg.model_copy(update={"sun_kernel": "fused"})
    if args.only_fused:
        a2c(f"graphs_per_batch={k}, sun_kernel=fused, 1 thread", fused, "compiled")
        a2c(f"graphs_per_batch={k}, sun_kernel=fused, threads={args.threads}",
            fused.model_copy(update={"threads": args.threads}), "compiled")
        print(f"load average {os.getloadavg()[0]:.2f}")
        return
    t0 = time.perf_counter()
    A2C(A2CConfig(n_graphs=1, updates_per_graph=1, n_steps=2, sun_kernel="compiled"), seed=0).train()
    print(f"compiled SUN first call (numba cache load or compile): {time.perf_counter() - t0:.2f} s")
    cfg = A2CConfig(n_graphs=args.graphs, updates_per_graph=args.updates)
    a2c("default config, Python env", cfg, "python")
    a2c("default config, compiled env", cfg, "compiled")
    a2c("sun_kernel=compiled, compiled env", cfg.model_copy(update={"sun_kernel": "compiled"}), "compiled")
    a2c(f"graphs_per_batch={k}, compiled env", many_cfg, "compiled")
    a2c(f"graphs_per_batch={k}, sun_kernel=compiled, compiled env",
        many_cfg.model_copy(update={"sun_kernel": "compiled"}), "compiled")
    a2c(f"graphs_per_batch={k}, sun_kernel=fused, 1 thread", fused, "compiled")
    a2c(f"graphs_per_batch={k}, sun_kernel=fused, threads={args.threads}",
        fused.model_copy(update={"threads": args.threads}), "compiled")
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
