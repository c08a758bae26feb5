"""Environments an actor can step: what they promise, a Navigation2D port, and Gymnasium.

An env has a `spec` (`EnvSpec`), `reset(seed) -> obs` and
`step(action) -> (next_obs, rewards[T], dones[T], truncated)`, with T = K + 1 tasks ordered as
everywhere in the project: the K composable tasks, then the compound task. `dones` holds
termination only; `truncated` says the time limit cut the episode (the next state has value).
"""

import importlib
from dataclasses import dataclass

import numpy as np

from .tasks import BUILTIN_TASKS, load_tasks, task_names_of


@dataclass
class EnvSpec:
    """Sizes, action bounds and tasks; the learner accepts an actor whose id, obs and action
    sizes and task count equal its own env's."""

    id: str
    obs_dim: int
    action_low: np.ndarray
    action_high: np.ndarray
    task_names: list
    horizon: int

    @property
    def action_dim(self):
        return len(self.action_low)

    @property
    def n_tasks(self):
        return len(self.task_names)


class Navigation2D:
    """A port of `envs/src/navigation2d.rs` (the same dynamics and rewards; its own noise):
    a point at p in [-7, 7]^2 with velocity actions in [-1, 1]^2 must reach the goal g, each
    composable task one line through it. p' = clip(p + a + 0.1 N(0, I), -7, 7);
    p0 = clip(-2 g + 0.1 N(0, I)) ((4, 4) for the paper's g = (-2, -2)). Rewards on the state
    before the action, with f(d) = -d - 2 ln(1 + 10 d): a composable task f(d_line) - 2.5 |a|^2,
    the compound f(|p - g|) - 5 |a|^2. Done on the next state within 0.1 of the task's line or
    point. The paper's tasks: x (x = -2) and y (y = -2). With `uniform_start` (the run's
    `env.uniform_start`) episodes start uniformly anywhere in [-7, 7]^2."""

    HORIZON = 30
    ID = "navigation2d"
    # (axis, value) per composable task, and their names.
    LINES = [(0, -2.0), (1, -2.0)]
    NAMES = ["x", "y"]

    def __init__(self, max_episode_steps=None, uniform_start=False, compound_goal=(-2.0, -2.0)):
        self.uniform_start = uniform_start
        self.spec = EnvSpec(
            id=self.ID,
            obs_dim=2,
            action_low=np.full(2, -1.0, np.float32),
            action_high=np.full(2, 1.0, np.float32),
            task_names=self.NAMES + ["compound"],
            horizon=self.HORIZON,
        )
        self.max_episode_steps = max_episode_steps or self.HORIZON
        self.rng = np.random.default_rng(0)
        self.set_compound_goal(compound_goal)
        self.position = self.start.copy()
        self.steps = 0

    def set_compound_goal(self, goal):
        """The compound task's goal (navigation2d-4: the run's `env.compound_goal`)."""
        self.goal = np.asarray(goal, np.float64)
        self.start = -2.0 * self.goal

    def _distances(self, p):
        lines = [abs(p[axis] - at) for axis, at in self.LINES]
        return np.array(lines + [np.hypot(*(p - self.goal))])

    def reset(self, seed):
        self.rng = np.random.default_rng(seed)
        self.steps = 0
        if self.uniform_start:
            self.position = self.rng.uniform(-7.0, 7.0, 2)
        else:
            self.position = np.clip(self.start + 0.1 * self.rng.standard_normal(2), -7.0, 7.0)
        return self.position.astype(np.float32)

    def step(self, action):
        a = np.clip(np.asarray(action, np.float64), -1.0, 1.0)
        a_sq = float(a @ a)
        d = self._distances(self.position)
        shaped = -d - 2.0 * np.log1p(10.0 * d)
        penalty = np.full(len(d), 2.5 * a_sq)
        penalty[-1] = 5.0 * a_sq
        rewards = (shaped - penalty).astype(np.float32)
        self.position = np.clip(self.position + a + 0.1 * self.rng.standard_normal(2), -7.0, 7.0)
        dones = self._distances(self.position) <= 0.1
        self.steps += 1
        return self.position.astype(np.float32), rewards, dones, self.steps >= self.max_episode_steps


class Navigation2D4(Navigation2D):
    """`navigation2d-4`: K = 4, one task per direction (left x = -2, right x = +2, down
    y = -2, up y = +2), and the compound task at one corner (the run's `env.compound_goal`)."""

    ID = "navigation2d-4"
    LINES = [(0, -2.0), (0, 2.0), (1, -2.0), (1, 2.0)]
    NAMES = ["left", "right", "down", "up"]


def check_step(spec, rewards, dones):
    """One step's task values must be one reward and one done per task of `spec`."""
    if len(rewards) != spec.n_tasks or len(dones) != spec.n_tasks:
        raise ValueError(
            f"env {spec.id} gave {len(rewards)} rewards and {len(dones)} dones; its tasks "
            f"{', '.join(spec.task_names)} need {spec.n_tasks} of each"
        )


class GymEnv:
    """A Gymnasium env whose scalar reward becomes the reward and done vectors of `tasks`
    (`tasks(obs, action, next_obs, info, reward) -> (rewards[K+1], dones[K+1])`, see `tasks.py`).
    Episodes end on the env's termination or its time limit (Gymnasium's truncation): `step`'s
    last value says that the episode ended, for every task."""

    def __init__(self, gym_id, tasks, task_names, max_episode_steps=None):
        try:
            import gymnasium
        except ImportError as e:
            raise ValueError(f"gymnasium:{gym_id} needs Gymnasium: pip install 'gymnasium[mujoco]' ({e})") from e

        kwargs = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
        try:
            self.env = gymnasium.make(gym_id, **kwargs)
        except gymnasium.error.Error as e:
            raise ValueError(f"gymnasium:{gym_id}: {e}") from e
        space = self.env.action_space
        self.tasks = tasks
        self.spec = EnvSpec(
            id=f"gymnasium:{gym_id}",
            obs_dim=int(np.prod(self.env.observation_space.shape)),
            action_low=np.asarray(space.low, np.float32),
            action_high=np.asarray(space.high, np.float32),
            task_names=list(task_names),
            horizon=self.env.spec.max_episode_steps or 1000,
        )
        self.obs = None

    def reset(self, seed):
        obs, _ = self.env.reset(seed=int(seed % (1 << 63)))
        self.obs = np.asarray(obs, np.float32).ravel()
        return self.obs

    def step(self, action):
        next_obs, reward, terminated, truncated, info = self.env.step(action)
        next_obs = np.asarray(next_obs, np.float32).ravel()
        rewards, dones = self.tasks(self.obs, action, next_obs, info, float(reward))
        if terminated:
            # The env's own termination ends the compound task whatever the tasks say.
            dones = np.asarray(dones, bool).copy()
            dones[-1] = True
        self.obs = next_obs
        # A terminated env cannot go on: every task's episode ends here, as a truncation for a
        # task whose own done stays false (it bootstraps from `next_obs`).
        ended = bool(truncated or terminated)
        return next_obs, np.asarray(rewards, np.float32), np.asarray(dones, bool), ended


def make_env(name, max_episode_steps=None, tasks=None):
    """The env `name`: `gymnasium:ID`, with the built-in tasks of ID or `tasks`, the
    `module:function` of a tasks function that has a `task_names` attribute; or
    `module:Factory`, a callable taking `max_episode_steps` (e.g. `hiu_actor.envs:Navigation2D`)."""
    if name.startswith("gymnasium:"):
        gym_id = name.split(":", 1)[1]
        if tasks is not None:
            fn = load_tasks(tasks)
        elif gym_id in BUILTIN_TASKS:
            fn = BUILTIN_TASKS[gym_id]
        else:
            raise ValueError(
                f"--env {name}: no built-in tasks for {gym_id} (built in: "
                f"{', '.join(BUILTIN_TASKS)}); give --tasks module:function or file.py:function"
            )
        return GymEnv(gym_id, fn, task_names_of(fn, f"--env {name}"))
    module, sep, attr = name.partition(":")
    if not sep:
        raise ValueError(f"--env {name}: expected gymnasium:ID or module:Factory")
    try:
        factory = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as e:
        raise ValueError(f"--env {name}: {e}") from e
    return factory(max_episode_steps)
