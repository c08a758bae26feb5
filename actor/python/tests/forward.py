"""The numpy forward pass on inputs a test wrote, for comparison with the Rust forward.

    python forward.py ALGO OBS_DIM ACTION_DIM HIDDEN N_TASKS ROWS IN OUT

IN holds little-endian f32: the parameters, then ROWS x OBS_DIM observations, then
ROWS x ACTION_DIM noise. OUT receives f32 means, stds and actions, each (tasks, ROWS, A).
"""

import sys

import numpy as np

from hiu_actor.policy import policy_for


def main(algo, obs_dim, action_dim, hidden, n_tasks, rows, src, dst):
    obs_dim, action_dim, hidden, n_tasks, rows = map(int, (obs_dim, action_dim, hidden, n_tasks, rows))
    policy = policy_for(algo, obs_dim, action_dim, n_tasks, hidden)
    data = np.fromfile(src, dtype="<f4")
    expected = policy.n_params + rows * (obs_dim + action_dim)
    if data.size != expected:
        sys.exit(f"{src}: {data.size} values, the {algo} policy and inputs need {expected}")
    params = data[: policy.n_params]
    obs = data[policy.n_params : policy.n_params + rows * obs_dim].reshape(rows, obs_dim)
    eps = data[policy.n_params + rows * obs_dim :].reshape(rows, action_dim)
    means, stds, actions = policy.forward(params, obs, eps)
    np.concatenate([means.ravel(), stds.ravel(), actions.ravel()]).astype("<f4").tofile(dst)


if __name__ == "__main__":
    main(*sys.argv[1:])
