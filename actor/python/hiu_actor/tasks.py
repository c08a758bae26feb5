"""Reward and done vectors from a scalar-reward env.

HIU-SAC learns K composable tasks and their compound task from one stream of experience, so
every step needs a reward per task. For an env that gives one scalar reward, the user writes

    tasks(obs, action, next_obs, info, reward) -> (rewards, dones)

(docs/usage.md, "Your own env"): `obs` the observation before the step and `next_obs` the one
after it, both float32 arrays flattened to `obs_dim`; `action` the float32 action in the env's
own units (within its action box); `info` the env's info dict of the step; `reward` the env's
own scalar reward of the step (a float). It returns `rewards` and `dones` of length K + 1 (the
K composable tasks, then the compound task); `dones` is termination only (never the time
limit), and the env's own termination also ends the compound task. The function names its
tasks in a `task_names` attribute. A function of the first four arguments only works too.
"""

import importlib
import importlib.util
import inspect
import os

import numpy as np


def reacher_v5(obs, action, next_obs, info, reward=None):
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
    """The tasks function `module:function` (a module on `sys.path`) or `path/to/file.py:function`
    (a file, relative to the current folder or absolute), taking the env's reward as a fifth
    argument (`with_reward`)."""
    module, sep, attr = spec.rpartition(":")
    if not sep or not module or not attr:
        raise ValueError(f"--tasks {spec}: expected module:function or path/to/file.py:function")
    try:
        if module.endswith(".py"):
            path = os.path.abspath(module)
            if not os.path.isfile(path):
                raise ValueError(f"--tasks {spec}: no file {path}")
            name = os.path.splitext(os.path.basename(path))[0]
            loader = importlib.util.spec_from_file_location(name, path)
            code = importlib.util.module_from_spec(loader)
            loader.loader.exec_module(code)
        else:
            code = importlib.import_module(module)
        return with_reward(getattr(code, attr))
    except (ImportError, AttributeError, SyntaxError) as e:
        raise ValueError(f"--tasks {spec}: {e}") from e


def with_reward(fn):
    """`fn` called as `fn(obs, action, next_obs, info, reward)`; a function of the first four
    arguments only is wrapped to ignore `reward`, and keeps its `task_names`."""
    try:
        params = list(inspect.signature(fn).parameters.values())
    except (TypeError, ValueError):
        return fn
    positional = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    takes = sum(p.kind in positional for p in params)
    if takes >= 5 or any(p.kind == inspect.Parameter.VAR_POSITIONAL for p in params):
        return fn

    def four(obs, action, next_obs, info, reward):
        return fn(obs, action, next_obs, info)

    four.task_names = getattr(fn, "task_names", None)
    return four
