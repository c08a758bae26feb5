"""A HIU-SAC actor process in Python: steps an env (Gymnasium or your own) with the newest
policy the learner broadcasts and feeds it transitions over the run's shared memory."""

from .actor import Actor, run_actor
from .envs import EnvSpec, GymEnv, Navigation2D, Navigation2D4, make_env
from .policy import PolicyNet, policy_for
from .tasks import BUILTIN_TASKS, reacher_v5
from .wire import Transport

__all__ = [
    "Actor",
    "run_actor",
    "EnvSpec",
    "GymEnv",
    "Navigation2D",
    "Navigation2D4",
    "make_env",
    "PolicyNet",
    "policy_for",
    "BUILTIN_TASKS",
    "reacher_v5",
    "Transport",
]
