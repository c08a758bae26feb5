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
