"""`python -m hiu_actor.baseline --env ENV`: the untrained rows of an env's results: the
evaluation protocol (as the evaluator runs it) with actions drawn uniformly from the action box,
and doing nothing (every action 0, or the nearest bound where the box leaves 0 out).

    python -m hiu_actor.baseline --env gymnasium:Reacher-v5 --episodes 100 --horizon 50
"""

import argparse
import sys
from types import SimpleNamespace

import numpy as np

from .envs import make_env
from .evaluator import rollouts, summary


def random_scores(env, episodes, horizon, seed):
    """Per task (mean return, std, success) of uniformly random actions."""
    rng = np.random.default_rng(seed)
    return _scores(env, episodes, horizon, seed, lambda obs, column: rng.uniform(-1.0, 1.0, env.spec.action_dim))


def zero_action_scores(env, episodes, horizon, seed):
    """Per task (mean return, std, success) of doing nothing: the squashed action of 0."""
    low, high = env.spec.action_low, env.spec.action_high
    zero = np.clip(2.0 * (0.0 - low) / (high - low) - 1.0, -1.0, 1.0)
    return _scores(env, episodes, horizon, seed, lambda obs, column: zero)


def _scores(env, episodes, horizon, seed, act):
    protocol = SimpleNamespace(
        n_tasks=env.spec.n_tasks, episodes=episodes, horizon=horizon, seed=seed, ignore_done=0
    )
    return summary(rollouts(env, protocol, act), env.spec.n_tasks)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m hiu_actor.baseline", description=__doc__)
    parser.add_argument("--env", required=True, help="gymnasium:ID or module:Factory")
    parser.add_argument("--tasks", help="path/to/file.py:function or module:function giving the reward vectors of a gymnasium env")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--horizon", type=int, default=1000, help="at most this many steps per episode")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        env = make_env(args.env, max_episode_steps=args.horizon, tasks=args.tasks)
    except (OSError, ValueError) as e:
        # A user's mistake (no such env, a tasks module that does not load): one line.
        print(f"hiu_actor.baseline: {e}", file=sys.stderr)
        return 2
    for label, scores_of in (("random policy", random_scores), ("zero action", zero_action_scores)):
        try:
            scores = scores_of(env, args.episodes, args.horizon, args.seed)
        except ValueError as e:
            print(f"hiu_actor.baseline: {e}", file=sys.stderr)
            return 2
        print(f"{label} on {env.spec.id}, {args.episodes} episodes per task (mean +- std):")
        for name, (mean, std, _) in zip(env.spec.task_names, scores):
            # NaN rewards come from the tasks function: the learner would refuse them.
            note = "" if np.isfinite(mean) else "  (non-finite rewards: the learner rejects such batches)"
            print(f"  {name}: {mean:.2f} +- {std:.2f}{note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
