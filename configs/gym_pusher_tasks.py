"""Tasks for Gymnasium's MuJoCo Pusher-v5, the worked example of docs/usage.md ("Your own env").

The env's reward is the sum of three weighted terms its `info` gives: `reward_near` (the
fingertip to the object), `reward_dist` (the object to the goal) and `reward_ctrl` (the
control cost). Two composable tasks, each with the control cost: reach the object, push it to
the goal; the compound task is the env's own reward. Pusher never terminates.
"""

import numpy as np


def pusher_v5(obs, action, next_obs, info, reward):
    ctrl = info["reward_ctrl"]
    rewards = np.array(
        [info["reward_near"] + ctrl, info["reward_dist"] + ctrl, reward], np.float32
    )
    return rewards, np.zeros(3, bool)


pusher_v5.task_names = ["reach", "push", "compound"]
