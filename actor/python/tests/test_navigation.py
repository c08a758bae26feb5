"""The Navigation2D ports against hand-computed rewards and dones, the paper's K = 2 and
navigation2d-4's K = 4 (the values envs/tests/navigation2d.rs checks in Rust)."""

import math

import numpy as np

from hiu_actor.envs import Navigation2D, Navigation2D4


def shaped(d):
    return -d - 2.0 * math.log(1.0 + 10.0 * d)


def step_from(env, position, action):
    env.reset(0)
    env.position = np.array(position, np.float64)
    return env.step(action)


def test_the_paper_env_rewards_each_axis_and_the_goal():
    env = Navigation2D()
    assert env.spec.task_names == ["x", "y", "compound"]
    _, rewards, _, _ = step_from(env, [4.0, 4.0], [0.5, -1.0])
    task = -6.0 - 2.0 * math.log(61.0) - 2.5 * 1.25
    d = math.sqrt(72.0)
    expected = [task, task, shaped(d) - 5.0 * 1.25]
    assert np.allclose(rewards, expected, atol=1e-5)
    assert abs(rewards[0] - -17.346748) < 1e-4


def test_navigation2d_4_rewards_each_direction_and_the_corner():
    env = Navigation2D4()
    env.set_compound_goal([2.0, -2.0])
    assert env.spec.id == "navigation2d-4"
    assert env.spec.task_names == ["left", "right", "down", "up", "compound"]
    assert np.allclose(env.reset(3), [-4.0, 4.0], atol=0.5)
    _, rewards, _, _ = step_from(env, [1.0, 3.0], [0.6, 0.8])
    expected = [shaped(3.0) - 2.5, shaped(1.0) - 2.5, shaped(5.0) - 2.5, shaped(1.0) - 2.5,
                shaped(math.sqrt(26.0)) - 5.0]
    assert np.allclose(rewards, expected, atol=1e-5)
    assert abs(rewards[1] - -8.295791) < 1e-4
    # Done on arrival, per line and at the corner.
    env.reset(0)
    env.position = np.array([1.95, -2.05])
    env.rng = np.random.default_rng(1)
    _, _, dones, _ = env.step([0.0, 0.0])
    assert len(dones) == 5 and dones[4] == (np.hypot(*(env.position - [2.0, -2.0])) <= 0.1)
