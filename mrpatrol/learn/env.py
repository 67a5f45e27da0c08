"""Gymnasium environment of the paper's SUN training task (one robot).

Ward, McConville, Hunt (arXiv:2412.11916) train the SUN with one agent on random
Euclidean graphs: the action is a vertex; choosing v moves the agent one edge along the
shortest path towards v (choosing the current vertex waits 1 s); on arrival the reward
is proportional to the instantaneous idleness of the vertex reached. The observation is
the SUN's input: per-vertex ``[I/I_max, D(c,·)/δ]`` exactly as SUNS computes it, the
mean-normalised weighted adjacency, and the current vertex.

The dynamics are the simulator's (:class:`~mrpatrol.learn.session.PatrolSession`).
Graphs come from a fixed :class:`PatrolGraph`, a map file/spec, or — with
``graph="random"`` — :func:`~mrpatrol.generators.random_training_graph` at construction
(spaces depend on the vertex count, so a new graph means a new env).

Open world (``events=``, ``graph_knowledge=``; docs/open-world.md): the env controls one
robot, so it accepts map events (close, open, slow) and the fail of its robot — the
episode then *terminates* (``terminated=True``: the robot can do nothing more); joins need
the team env (:class:`~mrpatrol.learn.parallel_env.PatrolParallelEnv`). With map events
the distance feature's bound grows (:func:`distance_bound`): a closure makes detours, a
slow-down lengthens paths.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mrpatrol.errors import ConfigError
from mrpatrol.graph.core import PatrolGraph
from mrpatrol.graph.generators import random_training_graph
from mrpatrol.graph.spec import resolve_map
from mrpatrol.learn.session import PatrolSession


def resolve_env_graph(graph: PatrolGraph | str, seed: int | None) -> PatrolGraph:
    if isinstance(graph, PatrolGraph):
        return graph
    if graph == "random":
        return random_training_graph(np.random.default_rng(seed))
    return resolve_map(graph)


def normalised_adjacency(graph: PatrolGraph) -> np.ndarray:
    """Dense ``W / mean(W)`` (0 where there is no edge), float32."""
    return graph.csr.toarray().astype(np.float32) / np.float32(graph.mean_edge_length)


def distance_bound(session: PatrolSession) -> float:
    """Upper bound of the distance feature D(c,v)/δ of a session's robots.

    2 on a fixed map: δ is the start vertex's eccentricity and D(c,v) ≤ D(c,s) + D(s,v) ≤ 2δ.
    When edges close or slow down, a shortest path (a simple path) is at most the total
    edge length × the largest factor, and δ at least the shortest edge × the smallest
    factor (0 stands for an unreachable vertex), so the bound is their ratio.
    """
    if not session.map_changes:
        return 2.0
    g = session.graph
    top = float(np.sum(g.edge_lengths)) * max(session.max_factor, 1.0)
    low = float(np.min(g.edge_lengths)) * min(session.min_factor, 1.0)
    return max(2.0, top / low)


def adjacency_bound(session: PatrolSession, adjacency: np.ndarray) -> float:
    """Upper bound of the normalised adjacency ``W / mean(W)`` over every map view of a
    session: the map's own maximum, or (map events) the longest edge × the largest factor
    over the shortest × the smallest factor, since a view's mean lies between those."""
    if not session.map_changes:
        return float(adjacency.max())
    g = session.graph
    top = float(np.max(g.edge_lengths)) * max(session.max_factor, 1.0)
    low = float(np.min(g.edge_lengths)) * min(session.min_factor, 1.0)
    return max(float(adjacency.max()), top / low)


def feature_space(n_vertices: int, distance_high: float = 2.0) -> spaces.Box:
    """Box of the (N, 2) SUN input: idleness/I_max ≤ 1, and D(c,v)/δ ≤ ``distance_high``
    (2 on a fixed map, see :func:`distance_bound`)."""
    high = np.broadcast_to(np.array([1.0, distance_high], np.float32), (n_vertices, 2)).copy()
    return spaces.Box(np.zeros((n_vertices, 2), np.float32), high, (n_vertices, 2), np.float32)


def edge_inputs(graph: PatrolGraph) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The SUN's message-passing inputs: (row, column, e_ij) of every directed edge, in
    CSR order, with e_ij = length / mean edge length."""
    rows = np.repeat(np.arange(graph.n_vertices), np.diff(graph.indptr))
    return rows, np.asarray(graph.indices), graph.lengths / graph.mean_edge_length


class PatrolEnv(gym.Env):
    """Single-robot patrolling, one decision per arrival (see the module docstring).

    ``duration`` (simulated seconds per episode; default six sweeps of the graph) ends
    an episode by truncation; the task itself never terminates. ``reward`` is
    ``"absolute"`` or ``"relative"`` (see :class:`~mrpatrol.learn.session.PatrolSession`).
    ``events`` / ``graph_knowledge``: see the module notes; a fail of the robot terminates
    the episode.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self, graph: PatrolGraph | str = "random", *, duration: float | None = None,
                 speed: float = 1.0, idleness_scale: float | None = None,
                 distance_norm: str = "start", reward: str = "absolute",
                 graph_seed: int | None = 0, events: Any = (),
                 graph_knowledge: str = "global", **scenario: Any) -> None:
        """``scenario``: any other Engine setting of a Scenario (``motion``, ``dt``,
        ``visits``, ``interference``, ...; docs/realism.md), validated by
        :class:`~mrpatrol.learn.session.PatrolSession`."""
        self.graph = resolve_env_graph(graph, graph_seed)
        n = self.graph.n_vertices
        self.session = PatrolSession(self.graph, 1, duration=duration, speed=speed,
                                     idleness_scale=idleness_scale, distance_norm=distance_norm,
                                     reward=reward, events=events, graph_knowledge=graph_knowledge,
                                     **scenario)
        if self.session.n_possible > 1:
            raise ConfigError("PatrolEnv controls one robot, so its events cannot add robots "
                              "(join): use mrpatrol.learn.PatrolParallelEnv for an open team")
        self.adjacency = normalised_adjacency(self.graph)
        #: the robot's map view → its normalised adjacency (open world: views change)
        self._adjacency: dict[int, tuple[PatrolGraph, np.ndarray]] = {id(self.graph): (self.graph,
                                                                                       self.adjacency)}
        self.observation_space = spaces.Dict({
            "features": feature_space(n, distance_bound(self.session)),
            "adjacency": spaces.Box(0.0, adjacency_bound(self.session, self.adjacency), (n, n),
                                    np.float32),
            "vertex": spaces.Discrete(n),
        })
        self.action_space = spaces.Discrete(n)

    def _current_adjacency(self) -> np.ndarray:
        """The normalised adjacency of the robot's current map (the map, on a fixed map)."""
        g = self.session.controller(0).graph
        hit = self._adjacency.get(id(g))
        if hit is None or hit[0] is not g:
            hit = self._adjacency[id(g)] = (g, normalised_adjacency(g))
        return hit[1]

    def _obs(self) -> dict[str, Any]:
        s = self.session
        return {"features": s.observation(0), "adjacency": self._current_adjacency().copy(),
                "vertex": s.controller(0).vertex}

    def _info(self) -> dict[str, Any]:
        return {"time": self.session.time}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.session.reset(int(self.np_random.integers(2**31)))
        return self._obs(), self._info()

    def step(self, action):
        waiting, rew = self.session.step({0: int(action)})
        terminated = not self.session.alive(0)  # the robot failed (an event)
        truncated = not waiting and not terminated
        obs = self._obs()
        return obs, float(rew[0]), terminated, truncated, self._info()
