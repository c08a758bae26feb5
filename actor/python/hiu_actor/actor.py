"""An actor process: steps its env with the newest policy weights it has received and
publishes batches of transitions to the learner, as `actor/src/remote.rs` does.

Records are written straight into the loaned shared-memory sample through a numpy view (no
copy). The actor streams only after its first weights (the learner's subscriber is connected
by then: iceoryx2 may drop samples sent before), throttles itself to the learner's
update-to-data credit, and on a deliberate stop lingers until the learner has acknowledged its
last batch (a publisher that goes away earlier discards its queued samples). Weights and status
count only from the learner's node: any other process may open those services too.
"""

import ctypes
import os
import signal
import time

import iceoryx2 as iox2
import numpy as np

from . import wire
from .envs import check_step

# How long an actor waits for an unresponsive learner before it gives up.
# How long a silent learner goes unchecked, and how often it is checked after that: an actor
# leaves within 2 s of its learner's death (a resume waits for that).
LEARNER_SILENT_FOR_S = 1.0
LEARNER_CHECK_EVERY_S = 0.25
# How long a stopping actor waits for the learner to acknowledge its last batch.
LINGER_S = 10.0
# Refused weights or status samples logged before the log goes quiet.
REFUSALS_LOGGED = 5
# A throttled actor's waits double from the first to the longest, as the Rust actor's do
# (docs/multiprocess.md, rate control).
# Why an actor whose every batch the learner refuses stops.
REFUSED = (
    "the learner refuses this actor's batches: its env spec differs from the run's "
    "(the run's train.log names both)"
)
MIN_WAIT_S = 0.0001
MAX_WAIT_S = 0.004


def actor_node_name(actor_id, pid):
    """`hiu-actor-ID-PID`: the learner reads slot and incarnation from it."""
    return f"hiu-actor-{actor_id}-{pid}"


class _Lane:
    """One env of an actor, with its own random stream, observation and last noise draw."""

    def __init__(self, env, seed):
        self.env = env
        self.rng = np.random.default_rng(seed)
        self.eps = None  # the episode's last draw; None before its first
        self.obs = self.reset()

    def reset(self):
        self.eps = None
        return np.asarray(self.env.reset(int(self.rng.integers(0, 1 << 63))), np.float32)


class Actor:
    """N envs (N = 1 by default) and the sampling state of the policy acting in them.

    With several envs every step of all of them shares one batched policy forward (N rows
    instead of N forwards of one row, which cost as much as a MuJoCo step each); `step`
    hands their N transitions out one at a time, env 0 first. Env i draws its start states
    and noise from its own stream (seed, or [seed, i] for i > 0), so env 0 acts exactly as a
    one-env actor of that seed would under random actions.
    """

    def __init__(self, envs, policy, done_column, seed, noise_correlation_steps=0.0):
        """`envs`: one env or a list of envs of one spec. `noise_correlation_steps` (the
        run's `train.noise_correlation_steps`): 0 draws each action's Gaussian noise afresh;
        more correlates it over that many steps with an AR(1) process whose every draw is
        still standard normal, as the Rust actor does (`envs/src/acting/exploration.rs`; this
        actor's streams are its own)."""
        envs = list(envs) if isinstance(envs, (list, tuple)) else [envs]
        spec = envs[0].spec
        if any(e.spec.id != spec.id or e.spec.obs_dim != spec.obs_dim for e in envs):
            raise ValueError("an actor's envs must share one spec")
        if policy.obs_dim != spec.obs_dim or policy.action_dim != spec.action_dim:
            raise ValueError("policy and env disagree on the observation or action size")
        self.policy, self.spec = policy, spec
        self.done_column = done_column
        o, a, t = spec.obs_dim, spec.action_dim, spec.n_tasks
        # The record: `obs | action | reward (T) | done (T) | next_obs | truncated`.
        self.obs_at, self.action_at = slice(0, o), slice(o, o + a)
        self.reward_at, self.done_at = slice(o + a, o + a + t), slice(o + a + t, o + a + 2 * t)
        self.next_obs_at = slice(o + a + 2 * t, 2 * o + a + 2 * t)
        self.record_len = 2 * o + a + 2 * t + 1
        self.rho = float(np.exp(-1.0 / noise_correlation_steps)) if noise_correlation_steps > 0 else 0.0
        self.low = spec.action_low.astype(np.float32)
        self.span = (spec.action_high - spec.action_low).astype(np.float32)
        self.lanes = [_Lane(env, seed if i == 0 else [seed, i]) for i, env in enumerate(envs)]
        # One step of every env, handed out by `step`: `queued` of them are left.
        self.queue = np.zeros((len(self.lanes), self.record_len), np.float32)
        self.queued = 0

    @property
    def n_envs(self):
        return len(self.lanes)

    def step(self, params, record):
        """Writes the next transition into `record`: when none is left from the last step of
        the envs, steps each of them with a ~ pi(.|s) from the behaviour policy under `params`
        (None: uniform in the action box) and starts a new episode where one ended."""
        if self.queued == 0:
            self._step_envs(params)
            self.queued = self.n_envs
        record[:] = self.queue[self.n_envs - self.queued]
        self.queued -= 1

    def _step_envs(self, params):
        spec, a = self.spec, self.spec.action_dim
        eps = np.empty((self.n_envs, a), np.float32)
        squashed = np.empty((self.n_envs, a), np.float32)
        for i, lane in enumerate(self.lanes):
            draw = lane.rng.standard_normal((1, a))
            if self.rho > 0.0 and lane.eps is not None:
                draw = self.rho * lane.eps + np.sqrt(1.0 - self.rho**2) * draw
            lane.eps = draw
            eps[i] = draw.astype(np.float32)[0]
            if params is None:
                squashed[i] = lane.rng.uniform(-1.0, 1.0, a).astype(np.float32)
        if params is not None:
            obs = np.stack([lane.obs for lane in self.lanes])
            _, _, actions = self.policy.forward(params, obs, eps)
            squashed = actions[self.policy.behaviour_task]
        # tanh rounds to +-1 at worst; the env receives low + (a + 1) / 2 (high - low).
        squashed = np.clip(squashed, -1.0, 1.0)
        for i, lane in enumerate(self.lanes):
            action = self.low + (squashed[i] + 1.0) * 0.5 * self.span
            next_obs, rewards, dones, truncated = lane.env.step(action)
            check_step(spec, rewards, dones)
            record = self.queue[i]
            record[self.obs_at] = lane.obs
            record[self.action_at] = squashed[i]
            record[self.reward_at] = rewards
            record[self.done_at] = dones
            record[self.next_obs_at] = next_obs
            record[-1] = 1.0 if truncated else 0.0
            if dones[self.done_column] or truncated:
                lane.obs = lane.reset()
            else:
                lane.obs = np.asarray(next_obs, np.float32)


class _Stop:
    """SIGINT and SIGTERM ask the actor to stop (after it has handed in its batches)."""

    def __init__(self):
        self.requested = False
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum, frame):
        self.requested = True


class _LearnerWatch:
    """Tells a busy learner (evaluating, say) from a gone one: after a silent spell the actor
    looks for its learner's node, by the node's unique id (a learner started after this one
    died is not this actor's learner)."""

    def __init__(self, transport, learner_node):
        self.transport = transport
        self.learner_node = learner_node
        self.last_heard = self.last_checked = time.monotonic()
        self.dead = False

    def heard(self):
        self.last_heard = time.monotonic()

    def gone(self):
        if self.dead:
            return True
        now = time.monotonic()
        if now - self.last_heard < LEARNER_SILENT_FOR_S or now - self.last_checked < LEARNER_CHECK_EVERY_S:
            return False
        self.last_checked = now
        if self.learner_node is not None and self.transport.node_is_alive(self.learner_node):
            self.heard()
        else:
            self.dead = True
        return self.dead


def run_actor(actor, transport, actor_id, batch_transitions, log=print, random_steps=0):
    """Runs until the learner says the run is over, the process is asked to stop, or the
    learner is gone. Returns (batches sent, transitions sent, acknowledged, stop reason)."""
    if batch_transitions < 1:
        raise ValueError("batch_transitions must be at least 1")
    stop = _Stop()
    pid = os.getpid()
    spec = actor.spec
    node = transport.node(actor_node_name(actor_id, pid))
    batch_floats = batch_transitions * actor.record_len
    ports = transport.actor_ports(node, batch_floats)
    # The learner finds this actor's ack by its publisher port's unique id.
    publisher = ports.transitions.id.value
    # Weights and status are taken from the learner's node only (a second learner is refused
    # by the learner itself, so the name is unique while one runs).
    learner_node = transport.live_node_id(wire.LEARNER_NODE)
    refusals = 0

    def from_learner(sample, service):
        """Whether a `service` ("weights" or "status") sample's sender is the learner's node;
        the first refusals are logged (in the Rust actor's words)."""
        nonlocal refusals
        sender = sample.header.node_id.value
        if learner_node is not None and sender == learner_node:
            return True
        refusals += 1
        if refusals <= REFUSALS_LOGGED:
            h = sample.user_header().contents
            if service == "weights":
                log(f"ignoring weights version {h.version}: not from the learner's node")
            else:
                stop = " (a stop)" if h.stopping else ""
                log(f"ignoring a status{stop} from node {sender:x}, not the learner's")
        return False
    header = wire.TransitionBatchHeader(
        format=wire.WIRE_FORMAT,
        actor_id=actor_id,
        incarnation=pid,
        obs_dim=spec.obs_dim,
        action_dim=spec.action_dim,
        n_tasks=spec.n_tasks,
        record_len=actor.record_len,
        count=batch_transitions,
        env_id=wire.env_id_bytes(spec.id),
    )
    param_count = actor.policy.n_params
    params = np.zeros(param_count, np.float32)
    version, weights_fit = 0, True
    status = wire.LearnerStatus()  # credit 0 until the learner has spoken
    ack = wire.ActorAck()
    sequence = transitions_sent = 0
    learner = _LearnerWatch(transport, learner_node)

    def take_acks(sample):
        nonlocal ack
        acks = (wire.ActorAck * sample.header.number_of_elements).from_address(sample.payload_ptr)
        for a in acks:
            if a.is_for(publisher):
                ack = wire.ActorAck.from_buffer_copy(a)

    backoff = MIN_WAIT_S
    while True:
        if stop.requested:
            reason = "termination signal"
            break
        # The newest weights, only if newer than those in use, of the expected size and finite.
        while (sample := ports.weights.receive()) is not None:
            if not from_learner(sample, "weights"):
                sample.delete()
                continue
            learner.heard()
            # Copied first, then checked: the sample is shared memory, which a process of the
            # same user could change between a check and a copy.
            w = wire.PolicyWeightsHeader.from_buffer_copy(sample.user_header().contents)
            # The binding's `payload().len()` counts bytes; the header counts elements.
            n = sample.header.number_of_elements
            if w.version > version:
                payload = np.ctypeslib.as_array((ctypes.c_float * n).from_address(sample.payload_ptr)).copy()
                fits = n == param_count and w.param_count == n and bool(np.isfinite(payload).all())
                if fits:
                    params[:] = payload
                elif weights_fit:
                    log(
                        f"the run's policy has {n} parameters (finite: {bool(np.isfinite(payload).all())}), "
                        f"this env's ({spec.id}) needs {param_count}: acting at random"
                    )
                if version == 0:
                    log(f"actor {actor_id} (pid {pid}) on {spec.id}: connected, weights version {w.version}")
                weights_fit, version = fits, w.version
            sample.delete()
        while (sample := ports.status.receive()) is not None:
            if not from_learner(sample, "status"):
                sample.delete()
                continue
            learner.heard()
            s = sample.user_header().contents
            status = wire.LearnerStatus(
                s.insert_limit, s.inserted, s.grad_steps, s.policy_version, s.stopping, s.n_acks
            )
            take_acks(sample)
            sample.delete()
        if status.stopping:
            reason = "the learner finished the run"
            break
        if learner.gone():
            reason = "the learner is gone"
            break
        if ack.refused:
            reason = REFUSED
            break
        # The learner's credit is shared evenly by the live actors; an actor with nothing in
        # flight may always send one batch while the credit covers it (so few actors never
        # starve), which bounds the overshoot by one batch per actor.
        unacked = transitions_sent - min(ack.transitions, transitions_sent)
        credit = max(status.insert_limit - status.inserted, 0)
        share = credit // max(status.n_acks, 1)
        allowance = max(share, batch_transitions if credit >= batch_transitions else 0)
        throttled = status.insert_limit != wire.U64_MAX and unacked + batch_transitions > allowance
        # Handshake: stream only after the first weights.
        if version == 0 or throttled:
            time.sleep(backoff)
            backoff = min(2 * backoff, MAX_WAIT_S)
            continue
        backoff = MIN_WAIT_S

        sample = ports.transitions.loan_slice_uninit(batch_floats)
        records = np.ctypeslib.as_array(
            (ctypes.c_float * batch_floats).from_address(sample.payload_ptr)
        ).reshape(batch_transitions, actor.record_len)
        # Random actions until the learner has inserted the run's `train.random_steps`.
        acting = weights_fit and status.inserted >= random_steps
        for record in records:
            actor.step(params if acting else None, record)
        bad = ~np.isfinite(records)
        if bad.any():
            # The learner would reject the whole batch: say which value, and stop.
            r, i = np.argwhere(bad)[0]
            sample.delete()
            raise ValueError(f"env {spec.id} produced a non-finite value (record {r}, value {i}: {records[r, i]})")
        h = sample.user_header()
        h[0] = header  # a copy into the sample's header
        h.contents.sequence = sequence
        h.contents.policy_version = version if acting else 0
        try:
            sample.assume_init().send()
        except iox2.SendError as e:
            # The learner's subscriber is gone (a run ending while this actor streams): the
            # actor's run ends here, as the Rust actor's does.
            reason = f"send failed: {e!r}"
            break
        sequence += 1
        transitions_sent += batch_transitions

    # Linger until the learner has taken everything sent: every batch inserted, or every
    # transition received (rejected batches leave `next_sequence` behind).
    start = time.monotonic()
    while True:
        if ack.next_sequence >= sequence or ack.transitions >= transitions_sent:
            acknowledged = True
            break
        if time.monotonic() - start > LINGER_S or learner.gone():
            acknowledged = False
            break
        while (sample := ports.status.receive()) is not None:
            if from_learner(sample, "status"):
                learner.heard()
                take_acks(sample)
            sample.delete()
        time.sleep(0.001)
    log(
        f"actor {actor_id} (pid {pid}) stopped ({reason}): sent {sequence} batches "
        f"({transitions_sent} transitions), "
        f"{'all acknowledged' if acknowledged else 'not all acknowledged'}"
    )
    if reason == REFUSED:
        raise wire.WireError(f"actor {actor_id}: {REFUSED}")
    return sequence, transitions_sent, acknowledged, reason
