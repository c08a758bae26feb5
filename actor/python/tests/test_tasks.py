"""The reward-vector protocol on Gymnasium's Reacher-v5, and the Gymnasium adapter."""

import numpy as np

from hiu_actor.envs import make_env


def test_reacher_v5_tasks_split_the_env_reward_into_x_and_y():
    env = make_env("gymnasium:Reacher-v5")
    spec = env.spec
    assert (spec.id, spec.obs_dim, spec.action_dim, spec.task_names) == (
        "gymnasium:Reacher-v5",
        10,
        2,
        ["x", "y", "compound"],
    )
    assert spec.horizon == 50
    # The adapter's own env, stepped alongside, gives the scalar reward to compare with.
    env.reset(3)
    rng = np.random.default_rng(0)
    steps = 0
    truncated = False
    while not truncated:
        action = rng.uniform(-1.0, 1.0, 2).astype(np.float32)
        gym_env = env.env.unwrapped
        next_obs, rewards, dones, truncated = env.step(action)
        ctrl = -gym_env._reward_control_weight * float(action @ action)
        fingertip_to_target = gym_env.get_body_com("fingertip") - gym_env.get_body_com("target")
        np.testing.assert_allclose(next_obs[8:10], fingertip_to_target[:2], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(
            rewards,
            [
                -abs(next_obs[8]) + ctrl,
                -abs(next_obs[9]) + ctrl,
                -np.linalg.norm(fingertip_to_target) + ctrl,
            ],
            rtol=1e-5,
            atol=1e-6,
        )
        assert not dones.any()
        steps += 1
    assert steps == 50


def test_the_compound_reward_is_the_env_reward():
    import gymnasium

    ours = make_env("gymnasium:Reacher-v5")
    plain = gymnasium.make("Reacher-v5")
    ours.reset(11)
    plain.reset(seed=11)
    rng = np.random.default_rng(1)
    for _ in range(20):
        action = rng.uniform(-1.0, 1.0, 2).astype(np.float32)
        _, rewards, _, _ = ours.step(action)
        _, reward, _, _, _ = plain.step(action)
        assert abs(rewards[2] - reward) <= 1e-6 * max(1.0, abs(reward))


def test_the_pusher_v5_example_tasks_file_gives_reach_push_and_the_env_reward():
    """configs/gym_pusher_tasks.py, loaded by its path as `--tasks` gives it: reach and push
    each with the control cost, the compound task the env's own scalar reward."""
    import os

    import gymnasium

    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
    tasks = os.path.join(repo, "configs", "gym_pusher_tasks.py") + ":pusher_v5"
    ours = make_env("gymnasium:Pusher-v5", tasks=tasks)
    assert ours.spec.task_names == ["reach", "push", "compound"]
    assert (ours.spec.obs_dim, ours.spec.action_dim, ours.spec.horizon) == (23, 7, 100)
    plain = gymnasium.make("Pusher-v5")
    ours.reset(5)
    plain.reset(seed=5)
    rng = np.random.default_rng(1)
    for _ in range(20):
        action = rng.uniform(-2.0, 2.0, 7).astype(np.float32)
        _, rewards, dones, _ = ours.step(action)
        _, reward, _, _, info = plain.step(action)
        ctrl = info["reward_ctrl"]
        expected = [info["reward_near"] + ctrl, info["reward_dist"] + ctrl, reward]
        np.testing.assert_allclose(rewards, expected, rtol=1e-5, atol=1e-6)
        assert not dones.any()


def test_a_tasks_function_of_four_arguments_still_works_and_a_missing_file_is_named():
    import pytest

    from hiu_actor.tasks import load_tasks, with_reward

    def four(obs, action, next_obs, info):
        return np.ones(3, np.float32), np.zeros(3, bool)

    four.task_names = ["a", "b", "compound"]
    wrapped = with_reward(four)
    assert wrapped.task_names == ["a", "b", "compound"]
    rewards, _ = wrapped(None, None, None, {}, 1.5)
    assert rewards.tolist() == [1.0, 1.0, 1.0]
    with pytest.raises(ValueError, match="no file .*nowhere.py"):
        load_tasks("nowhere.py:tasks")


def test_a_terminated_gymnasium_env_ends_every_tasks_episode():
    """InvertedDoublePendulum-v5 falls within a few dozen steps of doing nothing. A tasks function
    whose dones never say so still gets the episode ended there, for every task: the compound
    task as terminal, the others as a truncation; the evaluator's episodes stop there too."""
    from hiu_actor.evaluator import rollouts

    def never_done(obs, action, next_obs, info, reward):
        return [reward, reward, reward], [False, False, False]

    never_done.task_names = ["a", "b", "compound"]
    env = make_env("gymnasium:InvertedDoublePendulum-v5", tasks=_module_of(never_done))
    env.reset(0)
    for steps in range(1, 1001):
        _, _, dones, ended = env.step(np.zeros(1, np.float32))
        if ended:
            break
    assert steps < 100, steps
    assert list(dones) == [False, False, True]

    class Protocol:
        n_tasks, episodes, horizon, seed, ignore_done = 3, 2, 1000, 5, False

    values = rollouts(env, Protocol, lambda obs, column: np.zeros(1, np.float32))
    lengths = values[0::4]
    assert all(1 <= n < 100 for n in lengths), lengths


def _module_of(fn):
    """`fn` as a `module:function` that `--tasks` can import."""
    import sys
    import types

    module = types.ModuleType("hiu_test_never_done")
    module.tasks = fn
    sys.modules[module.__name__] = module
    return f"{module.__name__}:tasks"
