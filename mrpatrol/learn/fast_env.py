"""The batched training env on the compiled fast path (issue 16): many graphs, one call a step.

:class:`CompiledBatchedPatrol` is ``n_envs`` single-robot episodes on *each* of several
graphs, stepped together by one compiled call (:mod:`mrpatrol.sim.compiled.learn_kernel`).
Episode ``g·n_envs + i`` is episode i of graph g, and graph g's episodes are exactly those
of ``BatchedPatrol(graphs[g], n_envs, episode_steps[g], seeds[g], ...)``: the same seeded
restarts (one generator per graph, drawn in episode order), observations, rewards, step
durations and truncations, bit for bit (tests/test_learn_fast_env.py). Observations of the
graphs are stacked in one (E, N_max, 2) float32 array, zero past each graph's vertex count
(:attr:`CompiledBatchedPatrol.valid` says which entries are vertices).

:class:`StackedPatrol` is the same stack of Python :class:`BatchedPatrol` envs — the
reference, and what :func:`batched_patrol` returns when the compiled path cannot run the
options (:func:`compiled_reason` gives the one-line reason: map events, a graph above the
dense-path limit, no numba).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mrpatrol.errors import ConfigError
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.graph.paths import DENSE_LIMIT
from mrpatrol.learn.session import PatrolSession, session_events
from mrpatrol.learn.vector import BatchedPatrol
from mrpatrol.sim.engine import random_starts

ENGINES = ("auto", "compiled", "python")


def _as_list(value: Any, n: int, name: str) -> list[Any]:
    """One value per graph: a sequence of ``n``, or one value for all."""
    if isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) != n:
            raise ConfigError(f"{name}: {len(value)} values for {n} graphs")
        return list(value)
    return [value] * n


def _graphs(graphs: PatrolGraph | Sequence[PatrolGraph]) -> list[PatrolGraph]:
    out = [graphs] if isinstance(graphs, PatrolGraph) else list(graphs)
    if not out:
        raise ConfigError("a batched env needs at least one graph")
    return out


def compiled_reason(graphs: PatrolGraph | Sequence[PatrolGraph], events: Any = ()) -> str | None:
    """None if :class:`CompiledBatchedPatrol` runs these options exactly, else why not."""
    from mrpatrol.sim.compiled import available

    if not available():
        return "numba is not installed (pip install numba)"
    if session_events(events):
        return "map events (close/open/slow) are not compiled for the learning envs"
    big = [g.n_vertices for g in _graphs(graphs) if g.n_vertices > DENSE_LIMIT]
    if big:
        return (f"a {big[0]:,}-vertex graph is above the {DENSE_LIMIT:,}-vertex limit of the "
                "dense shortest-path tables the compiled env uses")
    return None


class _Padded:
    """What every stacked env shares: the graphs, the episode layout, the bookkeeping."""

    def _layout(self, graphs: list[PatrolGraph], n_envs: int) -> None:
        self.graphs = graphs
        #: the first graph (the only one of a single-graph env, as in BatchedPatrol)
        self.graph = graphs[0]
        self.n_graphs = len(graphs)
        self.n_envs_per_graph = n_envs
        self.n_envs = n_envs * len(graphs)
        #: each episode's graph index, and its graph's vertex count
        self.env_graph = np.repeat(np.arange(len(graphs)), n_envs)
        self.env_vertices = np.array([graphs[g].n_vertices for g in self.env_graph], np.int64)
        self.n_max = int(self.env_vertices.max())
        #: (E, N_max) True where an observation entry is a vertex of its episode's graph
        self.valid = np.arange(self.n_max)[None, :] < self.env_vertices[:, None]
        self.finished_returns: list[float] = []
        self.n_env_steps = 0

    def _check_actions(self, actions: np.ndarray) -> np.ndarray:
        act = np.asarray(actions, dtype=np.int64).reshape(-1)
        if act.shape != (self.n_envs,):
            raise ConfigError(f"actions: {act.size} values for {self.n_envs} episodes")
        bad = np.flatnonzero((act < 0) | (act >= self.env_vertices))
        if len(bad):
            i = int(bad[0])
            raise ConfigError(f"robot 0: action {int(act[i])} is not a vertex "
                              f"(0..{int(self.env_vertices[i]) - 1})")
        return act


class StackedPatrol(_Padded):
    """Python :class:`BatchedPatrol` envs, one per graph, stacked (see the module notes)."""

    def __init__(self, graphs: PatrolGraph | Sequence[PatrolGraph], n_envs: int,
                 episode_steps: int | Sequence[int], seed: int | Sequence[int], **options: Any) -> None:
        gs = _graphs(graphs)
        steps, seeds = _as_list(episode_steps, len(gs), "episode_steps"), _as_list(seed, len(gs), "seed")
        self.parts = [BatchedPatrol(g, n_envs, int(k), int(s), **options)
                      for g, k, s in zip(gs, steps, seeds, strict=True)]
        self._layout(gs, n_envs)
        self.speed = self.parts[0].speed
        self.episode_steps = np.repeat(np.array(steps, np.int64), n_envs)

    def _stack(self, arrays: list[np.ndarray]) -> np.ndarray:
        out = np.zeros((self.n_envs, self.n_max, 2), np.float32)
        k = self.n_envs_per_graph
        for g, a in enumerate(arrays):
            out[g * k:(g + 1) * k, :a.shape[1]] = a
        return out

    @property
    def vertices(self) -> np.ndarray:
        return np.concatenate([p.vertices for p in self.parts])

    @property
    def steps(self) -> np.ndarray:
        return np.concatenate([p.steps for p in self.parts])

    @property
    def returns(self) -> np.ndarray:
        return np.concatenate([p.returns for p in self.parts])

    def reset(self) -> np.ndarray:
        """Start every episode; the (E, N_max, 2) float32 observations."""
        return self._stack([p.reset() for p in self.parts])

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, ...]:
        """As :meth:`BatchedPatrol.step`, over the stacked episodes."""
        act = self._check_actions(actions)
        k = self.n_envs_per_graph
        outs = [p.step(act[g * k:(g + 1) * k]) for g, p in enumerate(self.parts)]
        for p in self.parts:
            self.finished_returns.extend(p.finished_returns)
            p.finished_returns = []
        self.n_env_steps += self.n_envs
        obs, final = self._stack([o[0] for o in outs]), self._stack([o[4] for o in outs])
        rew, dt, trunc = (np.concatenate([o[j] for o in outs]) for j in (1, 2, 3))
        return obs, rew, dt, trunc, final


class CompiledBatchedPatrol(_Padded):
    """``n_envs`` single-robot episodes on each of ``graphs``, stepped by one compiled call.

    Parameters
    ----------
    graphs : PatrolGraph or sequence of PatrolGraph
        The graphs; episode ``g·n_envs + i`` plays on ``graphs[g]``.
    n_envs : int
        Episodes per graph.
    episode_steps, seed : int or sequence of int
        Per graph (or one for all): decisions per episode, and the seed of the graph's
        restart generator (as :class:`BatchedPatrol`'s ``seed``).
    idleness_scale, distance_norm, reward, speed, graph_knowledge
        As in :class:`BatchedPatrol` (``idleness_scale``: one value, or per graph).
    events
        Must be empty (map events are not compiled: use :func:`batched_patrol`).
    """

    def __init__(self, graphs: PatrolGraph | Sequence[PatrolGraph], n_envs: int,
                 episode_steps: int | Sequence[int], seed: int | Sequence[int], *,
                 idleness_scale: float | Sequence[float] | None = None, distance_norm: str = "start",
                 reward: str = "absolute", speed: float = 1.0, events: object = (),
                 graph_knowledge: str = "global") -> None:
        gs = _graphs(graphs)
        why = compiled_reason(gs, events)
        if why is not None:
            raise ConfigError(f"the compiled learning env cannot run this: {why}; use engine 'auto' "
                              "or 'python'")
        steps, seeds = _as_list(episode_steps, len(gs), "episode_steps"), _as_list(seed, len(gs), "seed")
        scales = _as_list(idleness_scale, len(gs), "idleness_scale")
        if isinstance(n_envs, bool) or not isinstance(n_envs, int | np.integer) or n_envs < 1 \
                or any(int(k) < 1 for k in steps):
            raise ConfigError("n_envs and episode_steps must be at least 1")
        # one PatrolSession per graph validates the options exactly as BatchedPatrol does and
        # gives the per-graph constants (idleness scale, reward kind, normalisation)
        sessions = []
        for g, sc in zip(gs, scales, strict=True):
            s = PatrolSession(g, 1, duration=1e12, speed=speed, idleness_scale=sc, reward=reward,
                              distance_norm=distance_norm, graph_knowledge=graph_knowledge)
            if not sessions:  # builds an Engine: validates speed and the rest (the same for all graphs)
                s.reset(0)
            sessions.append(s)
        self._layout(gs, int(n_envs))
        self.speed = float(speed)
        self.relative = sessions[0].relative
        self.norm_current = distance_norm == "current"
        self.episode_steps = np.repeat(np.array([int(k) for k in steps], np.int64), n_envs)
        self._rngs = [np.random.default_rng(int(s)) for s in seeds]
        self._pack(gs, [s.idleness_scale for s in sessions])
        e = self.n_envs
        self._env_lo = np.concatenate([[0], np.cumsum(self.env_vertices)[:-1]]).astype(np.int64)
        self._last = np.zeros(int(self.env_vertices.sum()))
        self.vertices = np.zeros(e, np.int64)
        self._clock = np.zeros(e)
        self._inv_delta = np.ones(e)
        self.steps = np.zeros(e, np.int64)
        self.returns = np.zeros(e)

    def _pack(self, graphs: list[PatrolGraph], scales: list[float]) -> None:
        """Concatenate the graphs' CSR rows, lengths, direct-edge flags and dense tables."""
        from mrpatrol.strategies.local_view import local_views

        indptr, cols, lens, direct, dist, pred, ecc = [np.zeros(1, np.int64)], [], [], [], [], [], []
        g_vo, g_do, at, ed, dd = [], [], 0, 0, 0
        for g in graphs:
            n = g.n_vertices
            d, p = g.paths._dense
            views = local_views(g)
            for v in range(n):  # Engine._direct_ok: is the direct edge a shortest path?
                lv = g.adjacency_lengths[v]
                nb = views.neighbour_distances(v)
                for w, dw in zip(g.adjacency[v], nb, strict=True):
                    cols.append(w)
                    lens.append(lv[w])
                    direct.append(lv[w] <= dw * (1 + 1e-12))
                indptr.append(np.array([ed + len(g.adjacency[v])]))
                ed += len(g.adjacency[v])
            dist.append(np.ascontiguousarray(d, np.float64).reshape(-1))
            pred.append(np.ascontiguousarray(p, np.int64).reshape(-1))
            ecc.append(np.array([g.paths.eccentricity(v) for v in range(n)]))
            g_vo.append(at)
            g_do.append(dd)
            at += n
            dd += n * n
        self._g_n = np.array([g.n_vertices for g in graphs], np.int64)
        self._g_vo, self._g_do = np.array(g_vo, np.int64), np.array(g_do, np.int64)
        self._indptr = np.concatenate(indptr).astype(np.int64)
        self._cols = np.array(cols, np.int64)
        self._lens = np.array(lens, np.float64)
        self._direct = np.array(direct, np.bool_)
        self._dist, self._pred, self._ecc = np.concatenate(dist), np.concatenate(pred), np.concatenate(ecc)
        self._inv_scale = np.array([1.0 / s for s in scales])

    # ------------------------------------------------------------------ running
    def _restart(self, which: np.ndarray, obs: np.ndarray) -> None:
        """New episodes in ``which`` (in order): seeds from their graph's generator."""
        from mrpatrol.sim.compiled.learn_kernel import reset_some

        starts = np.empty(len(which), np.int64)
        for i, e in enumerate(which.tolist()):
            g = int(self.env_graph[e])
            seed = int(self._rngs[g].integers(2**31))
            starts[i] = random_starts(self.graphs[g], 1, seed)[0]
        reset_some(which.astype(np.int64), starts, self.env_graph, self._env_lo, self.vertices,
                   self._clock, self._last, self._inv_delta, self.steps, self.returns,
                   self._g_n, self._g_vo, self._g_do, self._dist, self._ecc, obs)

    def reset(self) -> np.ndarray:
        """Start every episode; the (E, N_max, 2) float32 observations."""
        obs = np.zeros((self.n_envs, self.n_max, 2), np.float32)
        self._restart(np.arange(self.n_envs), obs)
        return obs

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, ...]:
        """As :meth:`BatchedPatrol.step`: (observations, rewards, seconds the step took,
        truncated, final observations — meaningful where truncated)."""
        from mrpatrol.sim.compiled.learn_kernel import step_all

        act = self._check_actions(actions)
        e = self.n_envs
        obs = np.zeros((e, self.n_max, 2), np.float32)
        rew, dt, trunc = np.empty(e), np.empty(e), np.empty(e, np.bool_)
        step_all(act, self.env_graph, self._env_lo, self.vertices, self._clock, self._last,
                 self._inv_delta, self.steps, self.returns, self.episode_steps, self._g_n, self._g_vo,
                 self._g_do, self._indptr, self._cols, self._lens, self._direct, self._dist,
                 self._pred, self._ecc, self._inv_scale, self.speed, self.relative,
                 self.norm_current, obs, rew, dt, trunc)
        done = np.flatnonzero(trunc)
        final = obs.copy() if len(done) else obs  # (only the truncated rows are meaningful)
        if len(done):
            self.finished_returns.extend(self.returns[done].tolist())
            self._restart(done, obs)
        self.n_env_steps += e
        return obs, rew, dt, trunc, final


def batched_patrol(graphs: PatrolGraph | Sequence[PatrolGraph], n_envs: int,
                   episode_steps: int | Sequence[int], seed: int | Sequence[int], *,
                   engine: str = "auto", **options: Any) -> Any:
    """The batched env for these options: :class:`CompiledBatchedPatrol` when it runs them
    (``engine="auto"``, or ``"compiled"``, which raises the reason otherwise), else —
    or with ``"python"`` — the Python reference: :class:`BatchedPatrol` for one graph given
    as a PatrolGraph, :class:`StackedPatrol` for a sequence."""
    if engine not in ENGINES:
        raise ConfigError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if engine != "python":
        why = compiled_reason(graphs, options.get("events", ()))
        if why is None:
            return CompiledBatchedPatrol(graphs, n_envs, episode_steps, seed, **options)
        if engine == "compiled":
            raise ConfigError(f"engine 'compiled' cannot run this learning env: {why}; use "
                              "engine 'auto' or 'python'")
    if isinstance(graphs, PatrolGraph):
        return BatchedPatrol(graphs, n_envs, int(episode_steps), int(seed), **options)  # type: ignore[arg-type]
    return StackedPatrol(graphs, n_envs, episode_steps, seed, **options)
