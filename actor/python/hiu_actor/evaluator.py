"""The evaluator of an external env's run (`python -m hiu_actor --evaluate`), as
`learner/run/src/distributed/evaluator.rs` is for Rust envs: it takes each policy the learner sends
on ``hiu/eval_requests``, runs the run's evaluation protocol on its own env (per task, the
deterministic action tanh(mean) of the policy scored on that task's reward, episode e from the
reset with seed `seed + e`), and sends every episode's steps, return and success where the env
measures it (NaN otherwise) on ``hiu/eval_results``; the learner scores them.
"""

import ctypes
import os
import time

import numpy as np

from . import wire
from .actor import _Stop
from .envs import check_step

# How often an idle evaluator looks whether the learner is still there.
LEARNER_CHECK_S = 0.5


def scores(env, policy, params, request):
    """Every episode of the request's protocol as the wire carries it (`rollouts`)."""
    zeros = np.zeros((1, env.spec.action_dim), np.float32)

    def deterministic(obs, column):
        means, _, _ = policy.forward(params, obs[None, :], zeros)
        return np.tanh(means[request.policy_of_task[column], 0])

    return rollouts(env, request, deterministic)


def rollouts(env, protocol, choose):
    """`protocol`'s episodes (it has `n_tasks`, `episodes`, `horizon`, `seed`, `ignore_done`),
    task by task, each as `wire.EVAL_EPISODE_VALUES` values: steps, return, success (1, 0, or
    NaN without `env.success`) and gate-open steps (NaN: these envs have no gate), in a flat
    list; the squashed action in [-1, 1] for task `column` at `obs` is `choose(obs, column)`."""
    spec = env.spec
    low = spec.action_low.astype(np.float32)
    span = (spec.action_high - spec.action_low).astype(np.float32)
    out = []
    for column in range(protocol.n_tasks):
        for episode in range(protocol.episodes):
            obs = np.asarray(env.reset((protocol.seed + episode) % (1 << 64)), np.float32)
            total, steps = 0.0, 0
            for _ in range(protocol.horizon):
                action = choose(obs, column)
                obs, rewards, dones, truncated = env.step(low + (action + 1.0) * 0.5 * span)
                check_step(spec, rewards, dones)
                obs = np.asarray(obs, np.float32)
                total += float(rewards[column])
                steps += 1
                if (not protocol.ignore_done and dones[column]) or truncated:
                    break
            success = float(bool(env.success(column))) if hasattr(env, "success") else float("nan")
            out += [float(steps), total, success, float("nan")]
    return out


def summary(values, n_tasks):
    """Per task (mean return, std, success fraction or NaN) of `rollouts`' values."""
    per_task = np.asarray(values, np.float64).reshape(n_tasks, -1, wire.EVAL_EPISODE_VALUES)
    out = []
    for episodes in per_task:
        returns, success = episodes[:, 1], episodes[:, 2]
        fraction = float("nan") if np.isnan(success).any() else float(success.mean())
        out.append((float(returns.mean()), float(returns.std()), fraction))
    return out


def _problem(request, n_values, spec, policy, max_episodes):
    """Why the evaluator cannot answer `request`, or None."""
    if request.format != wire.WIRE_FORMAT:
        return f"format {request.format}, expected {wire.WIRE_FORMAT}"
    if request.n_tasks != spec.n_tasks:
        return f"{request.n_tasks} tasks, the env has {spec.n_tasks}"
    if not (request.param_count == n_values == policy.n_params):
        return f"{request.param_count} parameters ({n_values} sent), the run's policy has {policy.n_params}"
    if any(request.policy_of_task[c] >= policy.n_tasks for c in range(spec.n_tasks)):
        return "a policy index beyond the run's policies"
    if request.episodes == 0 or request.horizon == 0:
        return "no episodes or no steps"
    if request.episodes > max_episodes:
        return (
            f"{request.episodes} episodes, more than the run's config asks for ({max_episodes}, "
            "which sized this evaluator's results)"
        )
    return None


def run_evaluator(env, policy, transport, max_episodes, log=print):
    """Answers the learner's requests (of up to `max_episodes` episodes per task, which sizes
    its results) until the learner is gone or the process is asked to stop. Returns the number
    of evaluations sent."""
    stop = _Stop()
    pid = os.getpid()
    node = transport.node(f"hiu-evaluator-{pid}")
    requests, results = transport.evaluator_ports(node, env.spec.n_tasks, max_episodes)
    log(f"evaluator (pid {pid}) on {env.spec.id}")
    # Followed by its unique id: a learner started after this one died is not this run's.
    learner_node = transport.live_node_id(wire.LEARNER_NODE)
    answered = set()
    last_check = time.monotonic()
    while not stop.requested:
        sample = requests.receive()
        if sample is None:
            if time.monotonic() - last_check >= LEARNER_CHECK_S:
                last_check = time.monotonic()
                if learner_node is None or not transport.node_is_alive(learner_node):
                    log("the learner is gone: stopping")
                    break
            time.sleep(0.001)
            continue
        request = wire.EvalRequestHeader.from_buffer_copy(sample.user_header().contents)
        n = sample.header.number_of_elements
        params = np.ctypeslib.as_array((ctypes.c_float * n).from_address(sample.payload_ptr)).copy()
        sample.delete()
        if request.request_id in answered:
            continue
        problem = _problem(request, n, env.spec, policy, max_episodes)
        if problem is not None:
            log(f"ignored the request for iteration {request.iteration}: {problem}")
            continue
        values = scores(env, policy, params, request)
        out = results.loan_slice_uninit(len(values))
        view = np.ctypeslib.as_array((ctypes.c_double * len(values)).from_address(out.payload_ptr))
        view[:] = values
        out.user_header()[0] = wire.EvalResultHeader(
            format=wire.WIRE_FORMAT,
            n_tasks=request.n_tasks,
            episodes=request.episodes,
            evaluator_pid=pid,
            iteration=request.iteration,
            grad_steps=request.grad_steps,
            request_id=request.request_id,
        )
        out.assume_init().send()
        answered.add(request.request_id)
        means = " ".join(f"{mean:.1f}" for mean, _, _ in summary(values, request.n_tasks))
        log(f"iteration {request.iteration}, {request.episodes} episodes per task: {means}")
    return len(answered)
