"""Reward and done vectors from a scalar-reward env.

HIU-SAC learns K composable tasks and their compound task from one stream of experience, so
every step needs a reward per task. For an env that gives one scalar reward, the user writes

    tasks(obs, action, next_obs, info) -> (rewards, dones)

with `rewards` and `dones` of length K + 1 (the K composable tasks, then the compound task),
and names the tasks. `dones` is termination only (never the time limit).
"""

import importlib

import numpy as np


def reacher_v5(obs, action, next_obs, info):
    """Gymnasium's MuJoCo `Reacher-v5`: task x and task y are the fingertip-to-target
    components of the observation after the step (entries 8 and 9, where the env measures its
    distance reward), each with the env's control cost:
    r_x = -|dx| + r_ctrl, r_y = -|dy| + r_ctrl, with r_ctrl = -w |a|^2 the env's control cost
    (its `reward_ctrl`); the compound task is the env's own reward, r_dist + r_ctrl with
    r_dist = -|(dx, dy)|. Reacher never terminates."""
    ctrl = info["reward_ctrl"]
    rewards = np.array(
        [-abs(next_obs[8]) + ctrl, -abs(next_obs[9]) + ctrl, info["reward_dist"] + ctrl],
        np.float32,
    )
    return rewards, np.zeros(3, bool)


reacher_v5.task_names = ["x", "y", "compound"]

# Gymnasium ids with tasks built in.
BUILTIN_TASKS = {"Reacher-v5": reacher_v5}


def task_names_of(fn, where):
    """A tasks function's `task_names` attribute: K composable names, then the compound's."""
    names = getattr(fn, "task_names", None)
    if not names or len(names) < 2:
        raise ValueError(f"{where}: the tasks function needs a task_names list of K + 1 >= 2 names")
    return list(names)


def load_tasks(spec):
    """The tasks function `module:function`."""
    module, sep, attr = spec.partition(":")
    if not sep:
        raise ValueError(f"--tasks {spec}: expected module:function")
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as e:
        raise ValueError(f"--tasks {spec}: {e}") from e
