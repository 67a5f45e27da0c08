"""The compiled batched training env (issue 16) equals the Python one, array for array.

:class:`~mrpatrol.learn.fast_env.CompiledBatchedPatrol` on one graph must give exactly what
:class:`~mrpatrol.learn.vector.BatchedPatrol` gives, and on several graphs exactly what the
stack of one BatchedPatrol per graph gives (:class:`~mrpatrol.learn.fast_env.StackedPatrol`):
observations, rewards, step durations, truncations, final observations, vertices and
finished returns, for hypothesis-drawn graphs, seeds, options and action sequences.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mrpatrol import generators
from mrpatrol.errors import ConfigError
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.graph.generators import random_training_graph
from mrpatrol.learn.fast_env import (
    CompiledBatchedPatrol,
    StackedPatrol,
    batched_patrol,
    compiled_reason,
)
from mrpatrol.learn.vector import BatchedPatrol
from mrpatrol.testing import irregular_graph

pytest.importorskip("numba")


def detour_graph(seed: int) -> PatrolGraph:
    """Some edges three times longer than the straight line: their direct edge is no shortest
    path, so a one-edge action takes the robot through other vertices first."""
    g = generators.random_euclidean(14, 24, seed=seed)
    lengths = g.edge_lengths.copy()
    lengths[::3] *= 3.0
    return PatrolGraph.from_edges(g.positions, g.edges, lengths, name=f"detour{seed}")


def make_graph(kind: str, seed: int) -> PatrolGraph:
    if kind == "grid":
        return generators.grid(2 + seed % 3, 3, 2.5)
    if kind == "cycle":
        return generators.cycle(4 + seed % 4, 3.0)
    if kind == "detour":
        return detour_graph(seed)
    if kind == "irregular":
        return irregular_graph()
    return random_training_graph(np.random.default_rng(seed))


GRAPHS = st.lists(st.tuples(st.sampled_from(["grid", "cycle", "detour", "irregular", "training"]),
                            st.integers(0, 50)), min_size=1, max_size=3)
OPTIONS = st.fixed_dictionaries({}, optional={
    "reward": st.sampled_from(["absolute", "relative"]),
    "distance_norm": st.sampled_from(["start", "current"]),
    "speed": st.sampled_from([1.0, 0.7, 2.3]),
    "idleness_scale": st.sampled_from([None, 3.7]),
})


def same_step(ref: tuple[np.ndarray, ...], fast: tuple[np.ndarray, ...], what: str) -> None:
    names = ("observations", "rewards", "durations", "truncated")
    for name, x, y in zip(names, ref[:4], fast[:4], strict=True):
        assert x.dtype == y.dtype, f"{what}: {name} dtype {y.dtype} (compiled) != {x.dtype} (python)"
        assert np.array_equal(x, y), f"{what}: {name} differ (python {x!r}, compiled {y!r})"
    t = ref[3]
    assert np.array_equal(ref[4][t], fast[4][t]), f"{what}: final observations differ"


def actions(rng: np.random.Generator, env: Any) -> np.ndarray:
    """Random targets, a third of them the current vertex (a 1 s wait)."""
    act = (rng.random(env.n_envs) * env.env_vertices).astype(np.int64)
    stay = rng.random(env.n_envs) < 1 / 3
    act[stay] = env.vertices[stay]
    return act


def run_pair(ref: Any, fast: Any, steps: int, seed: int, what: str) -> None:
    assert np.array_equal(ref.reset(), fast.reset()), f"{what}: first observations differ"
    rng = np.random.default_rng(seed)
    for k in range(steps):
        act = actions(rng, fast)
        same_step(ref.step(act), fast.step(act), f"{what}, step {k}")
        assert np.array_equal(ref.vertices, fast.vertices), f"{what}, step {k}: vertices differ"
        assert np.array_equal(ref.returns, fast.returns), f"{what}, step {k}: returns differ"
    assert ref.finished_returns == fast.finished_returns, f"{what}: finished returns differ"
    assert ref.n_env_steps == fast.n_env_steps, f"{what}: env step counts differ"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(GRAPHS, st.integers(1, 4), st.lists(st.integers(1, 25), min_size=3, max_size=3),
       st.integers(0, 2**31), OPTIONS)
def test_compiled_env_equals_python_stack(kinds, n_envs, steps, seed, options) -> None:
    graphs = [make_graph(k, s) for k, s in kinds]
    ep = steps[:len(graphs)]
    seeds = [seed + i for i in range(len(graphs))]
    what = f"graphs {kinds}, n_envs {n_envs}, episode_steps {ep}, seed {seed}, {options}"
    ref = StackedPatrol(graphs, n_envs, ep, seeds, **options)
    fast = CompiledBatchedPatrol(graphs, n_envs, ep, seeds, **options)
    run_pair(ref, fast, 60, seed, what)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.integers(1, 6), st.integers(1, 40), OPTIONS)
def test_compiled_env_equals_batched_patrol_on_training_graphs(gseed, n_envs, ep, options) -> None:
    g = random_training_graph(np.random.default_rng(gseed))
    what = f"training graph {gseed}, n_envs {n_envs}, episode_steps {ep}, {options}"
    run_pair(BatchedPatrol(g, n_envs, ep, gseed, **options),
             CompiledBatchedPatrol(g, n_envs, ep, gseed, **options), 80, gseed, what)


def test_padding_and_layout() -> None:
    small, big = generators.cycle(5, 2.0), generators.grid(3, 4, 2.0)
    env = CompiledBatchedPatrol([small, big], 2, [4, 6], [0, 1])
    obs = env.reset()
    assert obs.shape == (4, 12, 2), f"stacked observations have shape {obs.shape}"
    assert env.env_graph.tolist() == [0, 0, 1, 1], "episodes are not graph-major"
    assert not obs[:2, 5:].any(), "padding past a graph's vertices is not zero"
    assert env.valid[:2].sum() == 10 and env.valid[2:].all(), "valid does not mark the vertices"


def test_fallback_and_reasons() -> None:
    g = generators.grid(3, 3, 2.0)
    assert isinstance(batched_patrol(g, 2, 5, 0), CompiledBatchedPatrol), "auto did not compile"
    assert isinstance(batched_patrol(g, 2, 5, 0, engine="python"), BatchedPatrol)
    assert isinstance(batched_patrol([g, g], 2, 5, 0, engine="python"), StackedPatrol)
    events = ["5:close:0-1", "30:open:0-1"]
    why = compiled_reason(g, events)
    assert why is not None and "map events" in why, f"no reason for events: {why!r}"
    assert isinstance(batched_patrol(g, 2, 5, 0, events=events), BatchedPatrol), "events did not fall back"
    with pytest.raises(ConfigError, match="engine 'compiled' cannot run this learning env: map events"):
        batched_patrol(g, 2, 5, 0, engine="compiled", events=events)
    with pytest.raises(ConfigError, match="engine must be one of"):
        batched_patrol(g, 2, 5, 0, engine="fast")


def test_bad_inputs_are_config_errors() -> None:
    g = generators.cycle(5, 2.0)
    env = CompiledBatchedPatrol(g, 2, 5, 0)
    env.reset()
    with pytest.raises(ConfigError, match=r"action 7 is not a vertex \(0\.\.4\)"):
        env.step(np.array([0, 7]))
    with pytest.raises(ConfigError, match="3 values for 2 episodes"):
        env.step(np.array([0, 1, 2]))
    with pytest.raises(ConfigError, match="reward must be"):
        CompiledBatchedPatrol(g, 2, 5, 0, reward="sometimes")
    with pytest.raises(ConfigError, match="episode_steps: 1 values for 2 graphs"):
        CompiledBatchedPatrol([g, g], 2, [5], 0)
    with pytest.raises(ConfigError, match="at least 1"):
        CompiledBatchedPatrol(g, 0, 5, 0)
