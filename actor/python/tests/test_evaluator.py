"""The evaluator's protocol on an env and a policy whose returns are worked out by hand."""

import math

import numpy as np

from hiu_actor import wire
from hiu_actor.envs import EnvSpec
from hiu_actor.evaluator import scores, summary


class Counter:
    """obs = steps taken; rewards (a, -a, 2a) for the env action a; task 0 is done after 2
    steps, the compound task never; no truncation."""

    def __init__(self):
        self.spec = EnvSpec("counter", 1, np.array([0.0], np.float32), np.array([2.0], np.float32), ["a", "b", "c"], 3)
        self.resets = []

    def reset(self, seed):
        self.resets.append(seed)
        self.steps = 0
        return np.zeros(1, np.float32)

    def step(self, action):
        self.steps += 1
        a = float(action[0])
        done = np.array([self.steps >= 2, False, False])
        return np.full(1, self.steps, np.float32), np.array([a, -a, 2 * a], np.float32), done, False


class FixedMeans:
    """Policy t's mean is params[t], whatever the observation."""

    n_tasks = 2

    def forward(self, params, obs, eps):
        means = np.asarray(params, np.float32).reshape(2, 1, 1)
        return means, None, None


def request(ignore_done):
    r = wire.EvalRequestHeader(
        format=wire.WIRE_FORMAT, n_tasks=3, episodes=2, horizon=3, seed=(1 << 64) - 1, ignore_done=ignore_done
    )
    r.policy_of_task[0], r.policy_of_task[1], r.policy_of_task[2] = 0, 1, 1
    return r


def test_each_task_is_scored_on_its_reward_with_its_policy_and_stops_when_done():
    env = Counter()
    params = np.array([0.5, -0.25], np.float32)
    got = np.array(scores(env, FixedMeans(), params, request(ignore_done=0))).reshape(3, 2, wire.EVAL_EPISODE_VALUES)
    # Env action: 0 + (tanh(m) + 1) / 2 * 2 = tanh(m) + 1.
    a0, a1 = math.tanh(0.5) + 1, math.tanh(-0.25) + 1
    # Per task (both episodes alike): steps, return; task 0 is done after 2 of 3 steps.
    expected = [(2, 2 * a0), (3, 3 * -a1), (3, 3 * 2 * a1)]
    for task, (steps, total) in enumerate(expected):
        assert np.allclose(got[task, :, 0], steps) and np.allclose(got[task, :, 1], total, atol=1e-6)
    # No success measure, no gate: NaN, as the learner expects.
    assert np.isnan(got[:, :, 2:]).all()
    # Episode e starts from seed + e (wrapping at 2^64), for every task.
    assert env.resets == [(1 << 64) - 1, 0] * 3
    # The baseline's and the log's reduction of them.
    means = [mean for mean, _, _ in summary(got.ravel(), 3)]
    assert np.allclose(means, [total for _, total in expected], atol=1e-6)


def test_ignore_done_runs_the_whole_horizon():
    got = scores(Counter(), FixedMeans(), np.array([0.5, -0.25], np.float32), request(ignore_done=1))
    assert got[0] == 3.0 and math.isclose(got[1], 3 * (math.tanh(0.5) + 1), rel_tol=1e-6)
