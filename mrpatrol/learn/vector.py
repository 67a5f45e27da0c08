"""Several single-robot episodes on one graph, stepped together (for fast CPU training).

The SUN scores all states of a graph in one batched forward pass, so training steps
``n_envs`` independent :class:`~mrpatrol.learn.session.PatrolSession` runs in lock step
and hands out stacked numpy arrays. Episodes end after ``episode_steps`` decisions (a
truncation, so the next state is a real decision state to bootstrap from) and restart
at once with new seeded start vertices.

``events`` (map events only: close, open, slow; docs/open-world.md) are applied in every
episode, at their times from the episode's start; a team event (fail, join, attrition)
would leave a batch slot without its robot, so it is refused.

This is the reference implementation; training steps
:class:`~mrpatrol.learn.fast_env.CompiledBatchedPatrol` (the same arrays, bit for bit, from
one compiled call per step, also over many graphs at once) whenever it runs the options
(:func:`~mrpatrol.learn.fast_env.batched_patrol`).
"""

from __future__ import annotations

import numpy as np

from mrpatrol.errors import ConfigError
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.learn.session import MAP_KINDS, PatrolSession, session_events

#: simulated seconds an episode may last at most; episodes end by decision count
_OPEN_ENDED = 1e12


class BatchedPatrol:
    """``n_envs`` copies of the single-robot task on ``graph`` (see module docstring)."""

    def __init__(self, graph: PatrolGraph, n_envs: int, episode_steps: int, seed: int, *,
                 idleness_scale: float | None = None, distance_norm: str = "start",
                 reward: str = "absolute", speed: float = 1.0, events: object = (),
                 graph_knowledge: str = "global") -> None:
        if n_envs < 1 or episode_steps < 1:
            raise ConfigError("n_envs and episode_steps must be at least 1")
        evs = session_events(events)
        for i, e in enumerate(evs):
            if e.kind not in MAP_KINDS:
                raise ConfigError(f"events[{i}]: BatchedPatrol takes map events only "
                                  f"({', '.join(MAP_KINDS)}), not {e.kind!r}")
        self.graph = graph
        self.speed = float(speed)
        self.n_envs = n_envs
        self.episode_steps = episode_steps
        self.sessions = [PatrolSession(graph, 1, duration=_OPEN_ENDED, speed=speed,
                                       idleness_scale=idleness_scale, reward=reward,
                                       distance_norm=distance_norm, events=evs,
                                       graph_knowledge=graph_knowledge) for _ in range(n_envs)]
        self._rng = np.random.default_rng(seed)
        self.steps = np.zeros(n_envs, dtype=np.int64)
        #: each episode's current vertex (where its robot decides next)
        self.vertices = np.zeros(n_envs, dtype=np.int64)
        self.returns = np.zeros(n_envs)
        #: returns of the episodes finished so far (undiscounted)
        self.finished_returns: list[float] = []
        self.n_env_steps = 0

    def _restart(self, i: int) -> np.ndarray:
        s = self.sessions[i]
        s.reset(int(self._rng.integers(2**31)))
        self.steps[i] = 0
        self.returns[i] = 0.0
        self.vertices[i] = s.controller(0).vertex
        return s.observation(0)

    def reset(self) -> np.ndarray:
        """Start every episode; the (E, N, 2) float32 observations."""
        return np.stack([self._restart(i) for i in range(self.n_envs)])

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, ...]:
        """One decision in every episode: (observations, rewards, seconds the step took,
        truncated, final observations). Where ``truncated``, the observation is already
        the new episode's first one and ``final`` holds the state the old one ended in."""
        n = self.n_envs
        obs = np.empty((n, self.graph.n_vertices, 2), np.float32)
        final = obs.copy()
        rew = np.empty(n)
        dt = np.empty(n)
        trunc = np.zeros(n, dtype=bool)
        for i, s in enumerate(self.sessions):
            t0 = s.time
            _, r = s.step({0: int(actions[i])})
            dt[i] = s.time - t0
            rew[i] = r[0]
            self.returns[i] += r[0]
            self.steps[i] += 1
            obs[i] = s.observation(0)
            self.vertices[i] = s.controller(0).vertex
            if self.steps[i] >= self.episode_steps:
                trunc[i] = True
                final[i] = obs[i]
                self.finished_returns.append(float(self.returns[i]))
                obs[i] = self._restart(i)
        self.n_env_steps += n
        return obs, rew, dt, trunc, final
