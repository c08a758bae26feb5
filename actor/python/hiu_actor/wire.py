"""The run's shared-memory wire, as `shared/src/wire/` defines it on the Rust side.

Four `#[repr(C)]` headers whose fields are fixed-size integers (so ctypes lays them out
exactly as Rust does, without padding) and three publish-subscribe services over slices:

- ``hiu/transitions``: actors -> learner, a `TransitionBatchHeader` over `count` records of
  `record_len` f32 (`obs | action | reward (T) | done (T) | next_obs | truncated`);
- ``hiu/weights``: learner -> actors, a `PolicyWeightsHeader` over the policy's f32 parameters;
- ``hiu/status``: learner -> actors, a `LearnerStatus` over one `ActorAck` per live actor
  (its publisher port's stream, found by the port's unique id);
- ``hiu/eval_requests`` and ``hiu/eval_results`` (runs of an external env): learner ->
  evaluator, an `EvalRequestHeader` over the policy's f32 parameters; evaluator -> learner, an
  `EvalResultHeader` over `n_tasks * episodes * EVAL_EPISODE_VALUES` f64 (per task and
  episode its steps, return, success, gate-open steps; NaN where not measured).

Services are opened with only their types: the learner alone creates them and owns their
limits, and weights and status count only from its node (docs/multiprocess.md).
"""

import ctypes
import os
import time

import iceoryx2 as iox2

WIRE_FORMAT = 4
# Per evaluation episode on hiu/eval_results: steps, return, success, gate-open steps.
EVAL_EPISODE_VALUES = 4
ENV_ID_LEN = 64
TRANSITIONS = "hiu/transitions"
WEIGHTS = "hiu/weights"
STATUS = "hiu/status"
EVAL_REQUESTS = "hiu/eval_requests"
EVAL_RESULTS = "hiu/eval_results"
MAX_EVAL_TASKS = 16
LEARNER_NODE = "hiu-learner"
# How long an actor waits for the learner to create the run's services.
OPEN_TIMEOUT_S = 30.0


class TransitionBatchHeader(ctypes.Structure):
    """Precedes `count * record_len` f32: `count` transition records."""

    _fields_ = [
        ("format", ctypes.c_uint32),
        ("actor_id", ctypes.c_uint32),
        # The actor process's id: a restarted actor is a new incarnation, with a new publisher
        # port and its own sequence. Actor id and pid must stay the same on one port.
        ("incarnation", ctypes.c_uint32),
        ("obs_dim", ctypes.c_uint32),
        ("action_dim", ctypes.c_uint32),
        ("n_tasks", ctypes.c_uint32),
        ("record_len", ctypes.c_uint32),
        ("count", ctypes.c_uint32),
        # The policy version whose weights chose the actions (0: random actions).
        ("policy_version", ctypes.c_uint64),
        # 0, 1, 2, ... per publisher port: a gap is a lost batch, going back a duplicate, a
        # jump of more than the 64 batches a publisher queues is refused.
        ("sequence", ctypes.c_uint64),
        ("env_id", ctypes.c_uint8 * ENV_ID_LEN),
    ]

    @staticmethod
    def type_name():
        return "HiuTransitionBatchHeader"


class PolicyWeightsHeader(ctypes.Structure):
    """Precedes the policy's `param_count` f32 parameters."""

    _fields_ = [
        # Increases with every broadcast, starting at 1.
        ("version", ctypes.c_uint64),
        ("grad_steps", ctypes.c_uint64),
        ("param_count", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name():
        return "HiuPolicyWeightsHeader"


class LearnerStatus(ctypes.Structure):
    """The learner's state as actors need it; followed by `n_acks` `ActorAck`s."""

    _fields_ = [
        # Actors may publish while inserted + their own unacknowledged transitions stay at or
        # below this; 2^64 - 1 when free-running.
        ("insert_limit", ctypes.c_uint64),
        ("inserted", ctypes.c_uint64),
        ("grad_steps", ctypes.c_uint64),
        ("policy_version", ctypes.c_uint64),
        # 1 once the run is over: actors stop.
        ("stopping", ctypes.c_uint32),
        ("n_acks", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name():
        return "HiuLearnerStatus"


class ActorAck(ctypes.Structure):
    """How far the learner has handled one publisher port's stream."""

    _fields_ = [
        ("actor_id", ctypes.c_uint32),
        ("incarnation", ctypes.c_uint32),
        # One past the newest inserted batch's sequence number (rejected batches leave it
        # behind).
        ("next_sequence", ctypes.c_uint64),
        # Transitions of this stream received so far (inserted or rejected).
        ("transitions", ctypes.c_uint64),
        # The stream's publisher port on hiu/transitions (its unique id): low and high 64 bits.
        ("publisher_low", ctypes.c_uint64),
        ("publisher_high", ctypes.c_uint64),
        # 1 when the learner refuses every batch of this stream (its env spec differs).
        ("refused", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]

    def is_for(self, publisher):
        """Whether this ack is for the publisher port with unique id `publisher` (an int)."""
        return self.publisher_low == publisher & U64_MAX and self.publisher_high == publisher >> 64

    @staticmethod
    def type_name():
        return "HiuActorAck"


class EvalRequestHeader(ctypes.Structure):
    """Precedes the policy's `param_count` f32 parameters: evaluate them with this protocol."""

    _fields_ = [
        ("format", ctypes.c_uint32),
        ("n_tasks", ctypes.c_uint32),
        ("episodes", ctypes.c_uint32),
        ("horizon", ctypes.c_uint32),
        ("iteration", ctypes.c_uint64),
        ("grad_steps", ctypes.c_uint64),
        # A repeat carries the same id; evaluators skip ids they answered.
        ("request_id", ctypes.c_uint64),
        ("param_count", ctypes.c_uint64),
        # Episode e starts from the env's reset with seed `seed + e`.
        ("seed", ctypes.c_uint64),
        ("ignore_done", ctypes.c_uint64),
        # Per task (reward column), the policy whose deterministic action is scored on it.
        ("policy_of_task", ctypes.c_uint32 * MAX_EVAL_TASKS),
    ]

    @staticmethod
    def type_name():
        return "HiuEvalRequestHeader"


class EvalResultHeader(ctypes.Structure):
    """Precedes `n_tasks * episodes * EVAL_EPISODE_VALUES` f64: every episode, task by task,
    as its steps, return, success (1 or 0) and gate-open steps (NaN: not measured)."""

    _fields_ = [
        ("format", ctypes.c_uint32),
        ("n_tasks", ctypes.c_uint32),
        ("episodes", ctypes.c_uint32),
        ("evaluator_pid", ctypes.c_uint32),
        ("iteration", ctypes.c_uint64),
        ("grad_steps", ctypes.c_uint64),
        ("request_id", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name():
        return "HiuEvalResultHeader"


U64_MAX = (1 << 64) - 1


def env_id_bytes(name):
    """`name` as a header's env id: UTF-8, truncated to `ENV_ID_LEN` bytes, zero-padded."""
    raw = name.encode("utf-8")[:ENV_ID_LEN]
    return (ctypes.c_uint8 * ENV_ID_LEN)(*raw)


def fnv1a64(data):
    """FNV-1a, the stable hash the Rust side uses for the run folder's path."""
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & U64_MAX
    return h


RUN_KEY_FILE = ".transport_key"


def run_prefix(run_dir):
    """The iceoryx2 file prefix of the run in `run_dir`: `hiu_<fnv1a64 of its canonical path,
    a zero byte and the run's transport key>_`, the key being what the learner wrote to
    `RUN_DIR/.transport_key` (as the Rust side's `Transport::for_run`)."""
    canonical = os.path.realpath(run_dir)
    if not os.path.isdir(canonical):
        raise WireError(f"cannot resolve run dir {run_dir}: not a folder")
    path = os.path.join(canonical, RUN_KEY_FILE)
    try:
        with open(path, encoding="ascii") as f:
            key = f.read().strip()
    except FileNotFoundError:
        raise WireError(
            f"{canonical} has no transport key ({RUN_KEY_FILE}): no learner has started there"
        ) from None
    except (OSError, UnicodeDecodeError) as e:
        raise WireError(f"cannot read {path}: {e}") from None
    if len(key) != 32 or any(c not in "0123456789abcdefABCDEF" for c in key):
        raise WireError(f"{path}: not a transport key (32 hex digits)")
    named = canonical.encode("utf-8") + b"\0" + key.encode("ascii")
    return f"hiu_{fnv1a64(named):016x}_"


class WireError(Exception):
    """The run's services cannot be reached or used."""


class Transport:
    """The iceoryx2 configuration of one run (its own file prefix)."""

    def __init__(self, prefix):
        self.prefix = prefix
        self.config = iox2.config.default()
        self.config.global_cfg.prefix = iox2.FileName.new(prefix)

    @staticmethod
    def for_run(run_dir):
        """The run's transport; waits up to `OPEN_TIMEOUT_S` for its learner to write the key
        (an actor may start first)."""
        deadline = time.monotonic() + OPEN_TIMEOUT_S
        key = os.path.join(run_dir, RUN_KEY_FILE)
        while not os.path.exists(key) and time.monotonic() < deadline:
            time.sleep(0.05)
        return Transport(run_prefix(run_dir))

    def node(self, name):
        # Termination signals are Python's to handle (the actor hands in its batches first).
        return (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(name))
            .config(self.config)
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )

    def live_node_id(self, name):
        """The unique id (an int) of this run's live node named `name`, or None."""
        for state in iox2.Node.list(iox2.ServiceType.Ipc, self.config):
            if isinstance(state, iox2.NodeState.Alive):
                view = state[0]
                details = view.details
                if details is not None and details.name.as_str() == name:
                    return view.id.value
        return None

    def node_is_alive(self, node_id):
        """Whether this run's node with unique id `node_id` (an int) is alive."""
        for state in iox2.Node.list(iox2.ServiceType.Ipc, self.config):
            if isinstance(state, iox2.NodeState.Alive) and state[0].id.value == node_id:
                return True
        return False

    def _opened(self, node, services):
        """The services `(name, element, header)`, once the learner has created them."""
        start = time.monotonic()
        while True:
            try:
                return [_open(node, *service) for service in services]
            except Exception as e:  # the binding raises one exception class per failure kind
                if time.monotonic() - start > OPEN_TIMEOUT_S:
                    raise WireError(
                        f"no learner after {OPEN_TIMEOUT_S:.0f} s (prefix {self.prefix}): {e!r}"
                    ) from e
                time.sleep(0.02)

    def evaluator_ports(self, node, n_tasks, max_episodes):
        """Evaluation requests in, results (up to `max_episodes` per task) out."""
        requests, results = self._opened(
            node,
            [
                (EVAL_REQUESTS, ctypes.c_float, EvalRequestHeader),
                (EVAL_RESULTS, ctypes.c_double, EvalResultHeader),
            ],
        )
        return (
            requests.subscriber_builder().buffer_size(16).create(),
            results.publisher_builder()
            .initial_max_slice_len(max(1, n_tasks * max_episodes * EVAL_EPISODE_VALUES))
            .create(),
        )

    def actor_ports(self, node, max_batch_floats):
        """Batches out, weights and status in, once the learner has created the services."""
        transitions, weights, status = self._opened(
            node,
            [
                (TRANSITIONS, ctypes.c_float, TransitionBatchHeader),
                (WEIGHTS, ctypes.c_float, PolicyWeightsHeader),
                (STATUS, ActorAck, LearnerStatus),
            ],
        )
        return ActorPorts(
            transitions=transitions.publisher_builder()
            .initial_max_slice_len(max(max_batch_floats, 1))
            .backpressure_strategy(iox2.BackpressureStrategy.RetryUntilDelivered)
            .create(),
            weights=weights.subscriber_builder().buffer_size(1).create(),
            status=status.subscriber_builder().buffer_size(1).create(),
        )


class ActorPorts:
    def __init__(self, transitions, weights, status):
        self.transitions = transitions
        self.weights = weights
        self.status = status


def _open(node, name, element, header):
    return (
        node.service_builder(iox2.ServiceName.new(name))
        .publish_subscribe(iox2.Slice[element])
        .user_header(header)
        .open()
    )
