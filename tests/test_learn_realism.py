"""The learning environments take the realism options of issue 12 (motion, visits,
interference, radio models) and pass them to the engine."""

from __future__ import annotations

import pytest
from pettingzoo.test import parallel_api_test

from mrpatrol.errors import ConfigError
from mrpatrol.graph.generators import grid
from mrpatrol.learn.env import PatrolEnv
from mrpatrol.learn.parallel_env import PatrolParallelEnv

GRID = grid(3, 3, 5.0)


@pytest.mark.parametrize("options", [{"motion": "kinematic", "interference": True, "visits": "goals"},
                                     {"motion": "stepped", "dt": 1.0},
                                     {"comm": "gilbert_elliott"}])
def test_parallel_env_api_with_realism_options(options):
    env = PatrolParallelEnv(GRID, n_agents=3, duration=600, **options)
    parallel_api_test(env, num_cycles=200)
    for key, value in options.items():
        assert env.session.engine_options.get(key) == value, f"{key} did not reach the engine"


def _decisions(**options) -> int:
    env = PatrolEnv(GRID, duration=900, **options)
    env.reset(seed=3)
    n = 0
    while True:
        _, _, term, trunc, _ = env.step(0)
        n += 1
        if term or trunc:
            return n


def test_kinematic_robot_decides_less_often_than_a_point_robot():
    point, kinematic = _decisions(), _decisions(motion="kinematic")
    assert kinematic < point, (f"a kinematic robot (stops, turns, accelerates) made {kinematic} "
                               f"decisions in 900 s, a point robot {point}: motion was not applied")


def test_unknown_setting_is_one_clear_error():
    with pytest.raises(ConfigError, match="unknown setting 'motoin'"):
        PatrolParallelEnv(GRID, n_agents=2, motoin="kinematic")
