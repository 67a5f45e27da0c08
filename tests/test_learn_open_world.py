"""The learning environments with world events: PettingZoo's open team (``agents`` shrinks
when a robot fails and grows when one joins), the Gymnasium env's termination on its
robot's fail, map events in every env, and up-front validation."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("gymnasium", reason="the learn extra is not installed")
pytest.importorskip("pettingzoo", reason="the learn extra is not installed")

from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

from mrpatrol.errors import ConfigError
from mrpatrol.generators import grid
from mrpatrol.learn.env import PatrolEnv
from mrpatrol.learn.parallel_env import PatrolParallelEnv
from mrpatrol.learn.vector import BatchedPatrol

# grid:4x4:3 — vertex 5 is (1, 1), 6 is (2, 1); 0-1 is the first bottom edge
EVENTS = ["40:fail:1", "60:join:5", "50:close:5-6", "120:open:5-6", "30:slow:0-1:3"]


def run_episode(env: PatrolParallelEnv, seed: int) -> list[tuple[float, list, dict, dict, dict]]:
    """(time, agents after the step, terminations, truncations, infos) per step."""
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    while env.agents:
        acts = {a: int(rng.integers(env.graph.n_vertices)) for a in env.agents}
        _, _, term, trunc, infos = env.step(acts)
        out.append((env.session.time, list(env.agents), term, trunc, infos))
    return out


def test_parallel_api_test_with_every_event_kind() -> None:
    env = PatrolParallelEnv("grid:4x4:3", n_agents=3, duration=300, events=EVENTS)
    assert env.possible_agents == ["robot_0", "robot_1", "robot_2", "robot_3"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(env, num_cycles=500)
    assert [str(w.message) for w in caught] == [], "the API test warned"
    att = PatrolParallelEnv("grid:4x4:3", n_agents=4, duration=300, graph_knowledge="local",
                            events=[{"kind": "attrition", "fraction": 0.5, "between": [50, 150]},
                                    "100:join:0"], loss=0.2)
    parallel_api_test(att, num_cycles=500)


def test_agents_shrink_once_per_fail_and_grow_at_joins() -> None:
    env = PatrolParallelEnv("grid:4x4:3", n_agents=3, duration=300, events=EVENTS)
    steps = run_episode(env, seed=4)
    before = [s for s in steps if s[0] < 40]
    assert all(s[1] == ["robot_0", "robot_1", "robot_2"] for s in before)
    fails = [s for s in steps if s[2].get("robot_1")]
    assert len(fails) == 1, "robot_1 must be reported terminated exactly once"
    t_fail = fails[0][0]
    assert t_fail >= 40 and "robot_1" not in fails[0][1]
    assert all("robot_1" not in s[1] and "robot_1" not in s[2] for s in steps if s[0] > t_fail)
    joined = [s for s in steps if "robot_3" in s[1]]
    assert joined[0][0] == 60.0, "robot_3 appears at its join time"
    assert joined[0][4]["robot_3"]["waiting"] is True, "a joiner waits for its first decision"
    assert env._obs["robot_3"]["vertex"] == env.session.controller(3).vertex
    last = steps[-1]
    assert last[1] == [] and all(last[3][a] for a in ("robot_0", "robot_2", "robot_3"))
    assert not any(last[2].values()), "robots alive at the end are truncated, not terminated"
    # the simulator agrees: no visit of robot 1 after its fail, robot 3's start at 60 on 5
    tr = env.session.engine.result
    assert not (tr.visit_time[tr.visit_agent == 1] >= 40).any()
    first = np.flatnonzero(tr.visit_agent == 3)[0]
    assert (tr.visit_time[first], tr.visit_vertex[first]) == (60.0, 5)
    legs = [(f, t) for a, f, t, s, e in zip(tr.leg_agent, tr.leg_from, tr.leg_to, tr.leg_start,
                                             tr.leg_end, strict=True) if 50 <= s < 120 and f != t]
    assert (5, 6) not in legs and (6, 5) not in legs, "a robot crossed 5-6 while it was closed"


def test_rewards_and_observations_cover_every_possible_robot() -> None:
    env = PatrolParallelEnv("grid:4x4:3", n_agents=2, duration=200, events=["20:join:15"])
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"robot_0", "robot_1"}
    total = dict.fromkeys(env.possible_agents, 0.0)
    while env.agents:
        obs, rew, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
        for a, r in rew.items():
            total[a] += r
        for a, o in obs.items():
            assert env.observation_space(a).contains(o), f"{a}'s observation is outside its space"
    assert total["robot_2"] > 0, "the joiner earns rewards for its visits"


def test_gymnasium_env_terminates_when_its_robot_fails() -> None:
    env = PatrolEnv("grid:4x4:3", duration=300, events=["100:fail:0", "50:close:5-6", "70:slow:0-1:4"])
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    for _ in range(1000):
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        if term or trunc:
            break
    assert term and not trunc, "the robot's fail ends the episode by termination"
    vis = env.session.engine.result
    assert not (vis.visit_time >= 100).any()


def test_map_events_change_what_the_robot_sees() -> None:
    env = PatrolEnv(grid(1, 3, 2.0), duration=100, events=["1:close:0-1"])  # path 0-1-2, 2 m edges
    env.session.fixed_starts = [2]
    obs, _ = env.reset(seed=0)
    assert obs["adjacency"][0, 1] > 0 and obs["vertex"] == 2
    obs, *_ = env.step(0)  # one edge towards 0: at vertex 1 at t = 2, after the closure
    assert (obs["vertex"], env.session.time) == (1, 2.0)
    assert obs["adjacency"][0, 1] == 0 and obs["adjacency"][1, 2] > 0, "the closed edge is gone"
    assert obs["features"][0, 1] == 0, "an unreachable vertex has distance feature 0"
    obs, *_ = env.step(0)  # heading for an unreachable vertex: the robot waits a second
    assert (obs["vertex"], env.session.time) == (1, 3.0)
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"events": ["10:join:3"]}, "PatrolParallelEnv"),
    ({"events": ["10:fail:1"]}, r"events\[0\]"),
    ({"events": ["10:close:0-9"]}, r"events\[0\]"),
    ({"events": ["400:close:0-1"]}, r"events\[0\]"),
    ({"events": ["10:explode:1"]}, "explode"),
    ({"events": "10:fail:0"}, "list of events"),
])
def test_bad_events_fail_up_front(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        PatrolEnv("grid:3x3:3", duration=300, **kwargs)


def test_batched_training_env_takes_map_events_only() -> None:
    g = grid(3, 3, 2.0)
    batch = BatchedPatrol(g, n_envs=2, episode_steps=50, seed=0, events=["5:close:0-1", "30:open:0-1"])
    batch.reset()
    for _ in range(60):
        _, rew, dt, *_ = batch.step(np.zeros(2, dtype=np.int64))
        assert np.isfinite(rew).all() and (dt >= 0).all()
    with pytest.raises(ConfigError, match=r"events\[0\]: BatchedPatrol takes map events only"):
        BatchedPatrol(g, n_envs=1, episode_steps=5, seed=0, events=["5:fail:0"])


def test_fail_at_zero_never_acts_and_episodes_replay_from_their_seed() -> None:
    env = PatrolParallelEnv("grid:4x4:3", n_agents=3, duration=200,
                            events=["0:fail:2", {"kind": "attrition", "fraction": 0.5, "between": [50, 90]}])
    obs, _ = env.reset(seed=7)
    assert env.agents == ["robot_0", "robot_1"] and set(obs) == {"robot_0", "robot_1"}
    first = [(t, agents, sorted(k for k, v in term.items() if v)) for t, agents, term, _, _ in
             run_episode(env, seed=7)]
    again = [(t, agents, sorted(k for k, v in term.items() if v)) for t, agents, term, _, _ in
             run_episode(env, seed=7)]
    assert first == again, "the same seed must give the same episode"
    assert sum(len(k) for _, _, k in first) == 1, "attrition of half of two robots fails one"
