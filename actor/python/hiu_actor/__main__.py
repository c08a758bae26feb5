"""`python -m hiu_actor --run RUN_DIR --env ENV`: one actor process attached to a running
training (by hand, or started by the launcher), as `hiu actor` is; with `--evaluate`, the run's
evaluator (for an external env: it scores the policies the learner sends)."""

import argparse
import os
import sys
import time
import tomllib

import numpy as np

from .actor import Actor, run_actor
from .envs import make_env
from .evaluator import run_evaluator
from .policy import policy_for
from .slot import claim_slot
from .wire import Transport, WireError


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m hiu_actor", description=__doc__)
    parser.add_argument("--run", required=True, help="the running training's folder")
    parser.add_argument(
        "--env",
        required=True,
        help="gymnasium:ID (e.g. gymnasium:Reacher-v5) or module:Factory "
        "(e.g. hiu_actor.envs:Navigation2D)",
    )
    parser.add_argument("--tasks", help="path/to/file.py:function or module:function giving the reward vectors of a gymnasium env")
    parser.add_argument("--seed", type=int, help="default: from the clock and the pid")
    parser.add_argument("--id", type=int, help="the actor's slot; default the first free one from 1000")
    parser.add_argument(
        "--envs",
        type=int,
        default=1,
        help="envs this actor steps side by side, one batched policy forward for all of them "
        "(must divide the run's actors.batch_transitions; default 1)",
    )
    parser.add_argument(
        "--evaluate", action="store_true", help="be the run's evaluator instead of an actor"
    )
    args = parser.parse_args(argv)
    try:
        return _run(args)
    except (OSError, ValueError, KeyError, WireError, tomllib.TOMLDecodeError) as e:
        print(f"hiu_actor: {e}", file=sys.stderr)
        return 1


def _run(args):
    with open(os.path.join(args.run, "config.toml"), "rb") as f:
        config = tomllib.load(f)
    run_env = config["env"]["name"]
    episode = config["env"].get("train_episode_length")
    if args.evaluate:
        episode = config["eval"]["horizon"]
    batch = config.get("actors", {}).get("batch_transitions", 32)
    if args.envs < 1 or (not args.evaluate and batch % args.envs != 0):
        raise ValueError(
            f"--envs {args.envs}: must be at least 1 and divide the run's actors.batch_transitions ({batch})"
        )
    envs = [_env(args, config, episode) for _ in range(1 if args.evaluate else args.envs)]
    env = envs[0]
    spec = env.spec
    run = config.get("run", {})
    algo = run.get("algo", "hiusac-2")
    policy = policy_for(algo, spec.obs_dim, spec.action_dim, spec.n_tasks, config["network"]["hidden"])
    if args.evaluate:
        _check_external_spec(config["env"], spec)
        eval_config = config.get("eval", {})
        max_episodes = max(eval_config.get("episodes", 1), eval_config.get("final_episodes", 0))
        run_evaluator(env, policy, Transport.for_run(args.run), max_episodes, log=lambda line: print(line, flush=True))
        return 0
    if config["env"].get("external"):
        _check_action_box(config["env"], spec)
    done_column = spec.n_tasks - 1 if algo != "sac" else _sac_task(run.get("task"), spec)
    pid = os.getpid()
    seed = args.seed if args.seed is not None else (time.time_ns() ^ (pid << 32)) % (1 << 64)
    correlation = config.get("train", {}).get("noise_correlation_steps", 0.0)
    actor = Actor(envs, policy, done_column, seed, noise_correlation_steps=correlation)
    slot = claim_slot(args.run, args.id)
    actor_id = slot.id
    stepping = f", {args.envs} envs" if args.envs > 1 else ""
    print(f"actor {actor_id} (pid {pid}) on {spec.id} (the run's env: {run_env}){stepping}, seed {seed}, run {args.run}", flush=True)
    random_steps = config.get("train", {}).get("random_steps", 0)
    run_actor(
        actor,
        Transport.for_run(args.run),
        actor_id,
        batch,
        log=lambda line: print(line, flush=True),
        random_steps=random_steps,
    )
    return 0


def _env(args, config, episode):
    """One env as the run's config sets it up."""
    env = make_env(args.env, max_episode_steps=episode, tasks=args.tasks)
    if config["env"].get("uniform_start") and hasattr(env, "uniform_start"):
        env.uniform_start = True
    if config["env"].get("compound_goal") and hasattr(env, "set_compound_goal"):
        env.set_compound_goal(config["env"]["compound_goal"])
    return env


def _check_external_spec(run_env, spec):
    """An evaluator's env must be the one an external run's config describes."""
    if not run_env.get("external"):
        raise ValueError(f"--evaluate: the run's env {run_env['name']} is not external (env.external)")
    mine = (spec.id, spec.obs_dim, spec.action_dim, list(spec.task_names))
    run = (run_env["name"], run_env["obs_dim"], len(run_env["action_low"]), list(run_env["tasks"]))
    if mine != run:
        raise ValueError(
            f"env {spec.id} ({spec.obs_dim} observations, {spec.action_dim} actions, tasks "
            f"{' '.join(spec.task_names)}) is not the run's ({run[0]}, {run[1]}, {run[2]}, tasks {' '.join(run[3])})"
        )
    _check_action_box(run_env, spec)


def _check_action_box(run_env, spec):
    """The env's action box must be the one the run's config gives (`[env] action_low`,
    `action_high`): the learner scales and reports actions by the config's."""
    for side in ("action_low", "action_high"):
        env_side = [float(x) for x in getattr(spec, side)]
        run_side = [float(x) for x in run_env[side]]
        # Compared at f32 precision, as the config's values reach the learner.
        if len(env_side) != len(run_side) or any(
            np.float32(a) != np.float32(b) for a, b in zip(env_side, run_side)
        ):
            raise ValueError(f"env {spec.id} has {side} {env_side}, the run's config says {run_side}")


def _sac_task(task, spec):
    """SAC's task column: a task name or index; the compound task when not given."""
    if task is None:
        return spec.n_tasks - 1
    if task in spec.task_names:
        return spec.task_names.index(task)
    if task.isdigit() and int(task) < spec.n_tasks:
        return int(task)
    raise ValueError(f"run.task = {task!r}: must be one of {', '.join(spec.task_names)} or an index")


if __name__ == "__main__":
    sys.exit(main())
