"""PettingZoo ``ParallelEnv`` of the multi-robot patrol task, for multi-agent RL users.

Every robot is an agent with SUNS's view of the world (its own idleness belief from its
own visits and the intent messages delivered to it, never the global state) and the
single-robot env's action: a target vertex, of which the robot travels one edge along a
shortest path. Robots decide at arrivals. A step applies the actions of the robots that
are waiting for a decision (the others' actions are ignored: they are on an edge), then
simulates until the next instant at which one or more robots arrive; those are the
waiting robots of the next step (``infos[agent]["waiting"]``). Robots arriving at the
same instant decide simultaneously. Deciding broadcasts SUNS's intent message through
the simulator's communication model (loss, range, delay).

Rewards: each robot earns the true instantaneous idleness of every vertex it reaches
(over ``idleness_scale``), so the team return measures the whole patrol. The episode is
truncated for everyone at ``duration``.

Open world (``events=``, ``graph_knowledge=``; docs/open-world.md), PettingZoo's model of
a changing team: ``possible_agents`` lists every robot that may ever exist (the team and
one per ``join``, ids in join order), ``agents`` the robots alive now. A robot that fails
is reported ``terminated`` once — in the step whose simulated span holds its fail — and
is then removed from ``agents`` (it is never revived); a robot that joins appears in
``agents`` (and in that step's dicts) at its join time, waiting for its first decision.
The other robots are not told of either: they notice only what the simulator lets them
(silence, messages).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from mrpatrol.graph.core import PatrolGraph
from mrpatrol.learn.env import distance_bound, feature_space, resolve_env_graph
from mrpatrol.learn.session import PatrolSession


class PatrolParallelEnv(ParallelEnv):
    """``n_agents`` decentralised robots on one graph (see the module docstring)."""

    metadata: dict[str, Any] = {"name": "mrpatrol_patrol_v0", "render_modes": []}  # noqa: RUF012

    def __init__(self, graph: PatrolGraph | str = "random", n_agents: int = 2, *,
                 duration: float | None = None, speed: float = 1.0,
                 idleness_scale: float | None = None, distance_norm: str = "start",
                 reward: str = "absolute", loss: float = 0.0, comm_range: float | None = None,
                 delay: float = 0.0, graph_seed: int | None = 0, events: Any = (),
                 graph_knowledge: str = "global", **scenario: Any) -> None:
        """``scenario``: any other Engine setting of a Scenario — ``motion``, ``dt``,
        ``visits``, ``interference``, ``comm``, ``comm_params``, ``loss_mode``, ...
        (docs/realism.md) — validated by :class:`~mrpatrol.learn.session.PatrolSession`."""
        self.graph = resolve_env_graph(graph, graph_seed)
        self.session = PatrolSession(self.graph, n_agents, duration=duration, speed=speed,
                                     idleness_scale=idleness_scale, distance_norm=distance_norm,
                                     reward=reward, loss=loss, comm_range=comm_range, delay=delay,
                                     events=events, graph_knowledge=graph_knowledge, **scenario)
        n_possible = self.session.n_possible
        self.possible_agents = [f"robot_{i}" for i in range(n_possible)]
        self.agents: list[str] = []
        self._index = {name: i for i, name in enumerate(self.possible_agents)}
        self._rng = np.random.default_rng()
        self._obs: dict[str, dict[str, Any]] = {}
        n = self.graph.n_vertices
        self._obs_space = spaces.Dict({
            "features": feature_space(n, distance_bound(self.session)),
            "intents": spaces.Box(0.0, float(n_possible), (n,), np.float32),
            "vertex": spaces.Discrete(n),
        })
        self._act_space = spaces.Discrete(n)

    def observation_space(self, agent: str) -> spaces.Space:
        return self._obs_space  # one object for every robot, as PettingZoo requires

    def action_space(self, agent: str) -> spaces.Space:
        return self._act_space

    def _observe(self, waiting: list[int]) -> None:
        s = self.session
        for a in waiting:
            c = s.controller(a)
            self._obs[self.possible_agents[a]] = {
                "features": s.observation(a), "intents": c.intents(), "vertex": c.vertex}

    def _observe_unseen(self, names: list[str]) -> None:
        """A robot with no decision yet (a joiner held on a vertex with no open edge in its
        map): an observation of nothing known — zero features and intents, its vertex."""
        n = self.graph.n_vertices
        for name in names:
            if name not in self._obs:
                a = self._index[name]
                self._obs[name] = {"features": np.zeros((n, 2), np.float32),
                                   "intents": np.zeros(n, np.float32),
                                   "vertex": int(self.session.engine.goal[a])}

    def _infos(self, names: list[str], waiting: list[int]) -> dict[str, dict[str, Any]]:
        t = self.session.time
        return {name: {"waiting": self._index[name] in waiting, "time": t} for name in names}

    def _copy_obs(self, names: list[str]) -> dict[str, dict[str, Any]]:
        return {name: {k: (v.copy() if isinstance(v, np.ndarray) else v)
                       for k, v in self._obs[name].items()} for name in names}

    def _alive_names(self) -> list[str]:
        s = self.session
        return [self.possible_agents[a] for a in range(s.joined) if s.alive(a)]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        waiting = self.session.reset(int(self._rng.integers(2**31)))
        self.agents = self._alive_names()  # a robot failing at t = 0 never acts
        self._obs = {}
        self._observe(waiting)
        self._observe_unseen(self.agents)
        return self._copy_obs(self.agents), self._infos(self.agents, waiting)

    def step(self, actions: dict[str, Any]):
        s = self.session
        targets = {a: int(actions[self.possible_agents[a]]) for a in s.waiting
                   if self.possible_agents[a] in actions}
        waiting, rew = s.step(targets)
        self._observe(waiting)
        ended = s.done
        alive = self._alive_names()
        # this step reports on the robots alive before it and those that joined during it
        names = self.agents + [n for n in alive if n not in self.agents]
        self._observe_unseen(names)
        obs = self._copy_obs(names)
        rewards = {name: float(rew[self._index[name]]) for name in names}
        gone = set(names) - set(alive)
        terminations = {name: name in gone for name in names}
        truncations = {name: ended and name not in gone for name in names}
        infos = self._infos(names, waiting)
        self.agents = [] if ended else alive
        return obs, rewards, terminations, truncations, infos
