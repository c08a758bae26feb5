"""The Python actor's exploration noise: independent draws by default, an AR(1) process with
`noise_correlation_steps`, fresh at every episode."""

import math

import numpy as np

from hiu_actor.actor import Actor
from hiu_actor.envs import Navigation2D
from hiu_actor.policy import policy_for


def draws(correlation_steps, steps=20000):
    """The noise behind `steps` actions of a policy of mean 0 and std 1 (zero parameters), read
    back from the recorded actions a = tanh(eps), with each step's episode number."""
    env = Navigation2D(max_episode_steps=500)
    policy = policy_for("sac", env.spec.obs_dim, env.spec.action_dim, env.spec.n_tasks, 8)
    actor = Actor(env, policy, env.spec.n_tasks - 1, seed=5, noise_correlation_steps=correlation_steps)
    params = np.zeros(policy.n_params, np.float32)
    record = np.zeros(actor.record_len, np.float32)
    eps, episode, episodes = [], 0, []
    for _ in range(steps):
        actor.step(params, record)
        eps.append(np.arctanh(np.clip(record[actor.action_at], -1 + 1e-7, 1 - 1e-7)))
        episodes.append(episode)
        if record[-1] == 1.0 or record[actor.done_at][actor.done_column]:
            episode += 1
    return np.array(eps), np.array(episodes)


def lag_correlation(eps, episodes, lag):
    """Draws `lag` steps apart within an episode, correlated (normalised by the variance, which
    a few hundred correlated draws estimate no better than to 10%)."""
    same = episodes[lag:] == episodes[:-lag]
    return float(np.mean((eps[lag:] * eps[:-lag])[same]) / np.mean(eps**2))


def test_correlated_noise_is_standard_normal_with_lag_correlation_rho_to_the_lag():
    eps, episodes = draws(20.0)
    rho = math.exp(-1.0 / 20.0)
    assert abs(float(np.var(eps)) - 1.0) < 0.1
    assert abs(lag_correlation(eps, episodes, 1) - rho) < 0.03
    assert abs(lag_correlation(eps, episodes, 20) - rho**20) < 0.15
    # A new episode starts from a fresh draw: no correlation across the boundary.
    starts = np.flatnonzero(np.diff(episodes)) + 1
    assert len(starts) >= 30
    across = eps[starts] * eps[starts - 1]
    assert abs(float(np.mean(across))) < 0.25


def test_independent_noise_by_default():
    eps, episodes = draws(0.0)
    assert abs(float(np.var(eps)) - 1.0) < 0.1
    assert abs(lag_correlation(eps, episodes, 1)) < 0.05


def records(actor, params, steps):
    record = np.zeros(actor.record_len, np.float32)
    out = []
    for _ in range(steps):
        actor.step(params, record)
        out.append(record.copy())
    return np.array(out)


def test_envs_side_by_side_hand_out_one_transition_each_env_0_first():
    """Three envs: transitions come env 0, 1, 2, 0, ...; under random actions env 0's are a
    one-env actor's of the same seed bit for bit, and each env's own stream differs."""
    make = lambda: Navigation2D(max_episode_steps=30)
    env = make()
    policy = policy_for("hiusac-2", env.spec.obs_dim, env.spec.action_dim, env.spec.n_tasks, 8)
    one = records(Actor(make(), policy, env.spec.n_tasks - 1, seed=11), None, 100)
    three = records(Actor([make(), make(), make()], policy, env.spec.n_tasks - 1, seed=11), None, 300)
    assert np.array_equal(three[0::3], one)
    assert not np.array_equal(three[1::3], one)
    assert not np.array_equal(three[1::3], three[2::3])
    # Each env's transitions chain: next_obs of one is obs of the next within an episode.
    actor = Actor([make(), make()], policy, env.spec.n_tasks - 1, seed=3)
    rec = records(actor, None, 40)
    lane1 = rec[1::2]
    ended = (lane1[:, -1] == 1.0) | (lane1[:, actor.done_at][:, actor.done_column] == 1.0)
    for a, b, end in zip(lane1[:-1], lane1[1:], ended[:-1]):
        if not end:
            assert np.array_equal(a[actor.next_obs_at], b[actor.obs_at])


def test_one_batched_forward_acts_as_forwards_of_one_row():
    """With weights, env i's action is the policy's at env i's observation and noise, as one
    forward of that row alone gives (to float rounding)."""
    make = lambda: Navigation2D(max_episode_steps=30)
    env = make()
    policy = policy_for("hiusac-2", env.spec.obs_dim, env.spec.action_dim, env.spec.n_tasks, 8)
    params = np.random.default_rng(0).normal(0.0, 0.3, policy.n_params).astype(np.float32)
    actor = Actor([make() for _ in range(4)], policy, env.spec.n_tasks - 1, seed=9)
    obs = np.stack([lane.obs for lane in actor.lanes])
    rec = records(actor, params, 4)
    for i, lane in enumerate(actor.lanes):
        # The same row alone, with that row's noise: the noise is the lane's first draw.
        draw = np.random.default_rng(9 if i == 0 else [9, i])
        draw.integers(0, 1 << 63)  # the reset's seed
        e = draw.standard_normal((1, env.spec.action_dim)).astype(np.float32)
        _, _, actions = policy.forward(params, obs[i : i + 1], e)
        assert np.allclose(rec[i, actor.action_at], actions[policy.behaviour_task, 0], atol=1e-6)
