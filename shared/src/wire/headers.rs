//! The `#[repr(C)]` headers of the wire, field by field. Every field is a fixed-size integer so
//! the layout is the same in every language; type names are explicit so that binaries built
//! from different crates (and other languages' bindings) open the same services.

use iceoryx2::prelude::ZeroCopySend;

/// Version of the layouts below; a batch carrying another value is rejected.
pub const WIRE_FORMAT: u32 = 4;

/// Bytes of the env id in a batch header (UTF-8, zero-padded): room for every registered
/// Gymnasium id after the Python actor's `gymnasium:` (the longest MuJoCo one,
/// `gymnasium:InvertedDoublePendulum-v5`, has 35).
pub const ENV_ID_LEN: usize = 64;

/// Precedes `count * record_len` `f32`s: `count` transition records.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("HiuTransitionBatchHeader")]
pub struct TransitionBatchHeader {
    /// `WIRE_FORMAT`.
    pub format: u32,
    /// The actor's slot, chosen by whoever started it (the launcher numbers its actors 0..N).
    /// A label for logs and actors.csv: the learner tells streams apart by their publisher port.
    pub actor_id: u32,
    /// The actor process's id (a label too): a restarted actor is a new incarnation of the
    /// same slot, with a new publisher port and its own sequence numbers.
    pub incarnation: u32,
    pub obs_dim: u32,
    pub action_dim: u32,
    /// Reward (and done) entries per transition: K composable tasks and the compound task.
    pub n_tasks: u32,
    /// `f32`s per transition record.
    pub record_len: u32,
    /// Transitions in this batch.
    pub count: u32,
    /// The policy version whose weights chose the actions (0: random actions).
    pub policy_version: u64,
    /// 0, 1, 2, ... per publisher port: a gap is a lost batch; a jump of more than the
    /// publisher's queue (64 batches) is refused.
    pub sequence: u64,
    /// The env's id (`EnvSpec::id`), UTF-8, zero-padded.
    pub env_id: [u8; ENV_ID_LEN],
}

impl Default for TransitionBatchHeader {
    fn default() -> Self {
        TransitionBatchHeader {
            format: 0,
            actor_id: 0,
            incarnation: 0,
            obs_dim: 0,
            action_dim: 0,
            n_tasks: 0,
            record_len: 0,
            count: 0,
            policy_version: 0,
            sequence: 0,
            env_id: [0; ENV_ID_LEN],
        }
    }
}

/// Precedes the policy's `param_count` `f32` parameters.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("HiuPolicyWeightsHeader")]
pub struct PolicyWeightsHeader {
    /// Increases with every broadcast, starting at 1.
    pub version: u64,
    /// The learner's gradient steps when these weights were published.
    pub grad_steps: u64,
    pub param_count: u64,
}

/// The learner's state as actors need it; followed by `n_acks` `ActorAck`s.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("HiuLearnerStatus")]
pub struct LearnerStatus {
    /// Actors may publish while the learner's handled transitions plus their own
    /// unacknowledged ones stay at or below this (update-to-data control); `u64::MAX` when
    /// free-running.
    pub insert_limit: u64,
    /// Transitions the learner has inserted into its replay buffer.
    pub inserted: u64,
    pub grad_steps: u64,
    /// The newest broadcast policy version.
    pub policy_version: u64,
    /// 1 once the run is over: actors stop (heeded only from the learner's node).
    pub stopping: u32,
    pub n_acks: u32,
}

/// How far the learner has handled one publisher port's stream.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("HiuActorAck")]
pub struct ActorAck {
    pub actor_id: u32,
    pub incarnation: u32,
    /// One past the newest inserted batch's sequence number: every batch before it was
    /// inserted, rejected or counted missing. A rejected batch does not move it.
    pub next_sequence: u64,
    /// Transitions of this stream received so far (inserted or rejected).
    pub transitions: u64,
    /// The stream's publisher port on `hiu/transitions` (iceoryx2's unique publisher id,
    /// `Publisher::id().value()`): its low and high 64 bits. An actor finds its own ack by it.
    pub publisher_low: u64,
    pub publisher_high: u64,
    /// 1 when the learner refuses every batch of this stream (its env spec differs from the
    /// run's): the actor should stop with that reason; else 0.
    pub refused: u32,
    pub reserved: u32,
}

impl ActorAck {
    /// Whether this ack is for the publisher port with unique id `publisher`.
    pub fn is_for(&self, publisher: u128) -> bool {
        self.publisher_low == publisher as u64 && self.publisher_high == (publisher >> 64) as u64
    }
}

/// Most tasks (K composable and the compound) an evaluation request or result carries.
pub const MAX_EVAL_TASKS: usize = 16;

/// The `f64` values of one episode in an evaluation result: its steps, its return, its success
/// (1 or 0; NaN where the env has no success measure) and its steps with the sparse-reward gate
/// open (NaN where the env has no gate).
pub const EVAL_EPISODE_VALUES: usize = 4;

/// Precedes the policy's `param_count` `f32` parameters on `hiu/eval_requests`: evaluate these
/// weights, the policy at the end of `iteration`, with the run's protocol (docs/evaluation.md).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("HiuEvalRequestHeader")]
pub struct EvalRequestHeader {
    /// `WIRE_FORMAT`.
    pub format: u32,
    /// The env's tasks (K composable, then the compound), at most `MAX_EVAL_TASKS`.
    pub n_tasks: u32,
    /// Episodes per task.
    pub episodes: u32,
    /// Steps per episode.
    pub horizon: u32,
    /// The iteration whose end these weights are (0: before training).
    pub iteration: u64,
    /// The learner's gradient steps at that point.
    pub grad_steps: u64,
    /// Names this request (a repeat carries the same id; a redone iteration, after a
    /// rollback, another): evaluators skip ids they answered.
    pub request_id: u64,
    pub param_count: u64,
    /// Episode e of every task starts from the env's reset with seed `seed + e`.
    pub seed: u64,
    /// 1: run every episode for `horizon` steps, ignoring the task's done flag.
    pub ignore_done: u64,
    /// Per task (reward column), the policy whose deterministic action is scored on it.
    pub policy_of_task: [u32; MAX_EVAL_TASKS],
}

/// Precedes `n_tasks * episodes * EVAL_EPISODE_VALUES` `f64` on `hiu/eval_results`: every
/// episode of the request, task by task (env order), each task's in episode order. The learner
/// computes the scores (mean, std, success and capture fractions) from them as it does for its
/// own evaluations, and writes them per episode for a final evaluation.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("HiuEvalResultHeader")]
pub struct EvalResultHeader {
    /// `WIRE_FORMAT`.
    pub format: u32,
    pub n_tasks: u32,
    /// Episodes each task's figures average.
    pub episodes: u32,
    /// The evaluator's process id (a label for logs).
    pub evaluator_pid: u32,
    /// The request's iteration, gradient steps and id, echoed.
    pub iteration: u64,
    pub grad_steps: u64,
    pub request_id: u64,
}

/// `name` as a header's env id (truncated to `ENV_ID_LEN` bytes).
pub fn env_id_bytes(name: &str) -> [u8; ENV_ID_LEN] {
    let mut id = [0u8; ENV_ID_LEN];
    let n = name.len().min(ENV_ID_LEN);
    id[..n].copy_from_slice(&name.as_bytes()[..n]);
    id
}

/// A header's env id as text (lossy for bytes that are not UTF-8).
pub fn env_id_str(id: &[u8; ENV_ID_LEN]) -> String {
    let end = id.iter().position(|&b| b == 0).unwrap_or(ENV_ID_LEN);
    String::from_utf8_lossy(&id[..end]).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_layouts_have_no_padding() {
        // 8 x u32, 2 x u64, 64 bytes: a Python ctypes struct with the same fields matches.
        assert_eq!(std::mem::size_of::<TransitionBatchHeader>(), 112);
        assert_eq!(std::mem::size_of::<PolicyWeightsHeader>(), 24);
        assert_eq!(std::mem::size_of::<LearnerStatus>(), 40);
        // 4 x u32, 6 x u64, 16 x u32; 4 x u32, 3 x u64.
        assert_eq!(std::mem::size_of::<EvalRequestHeader>(), 128);
        assert_eq!(std::mem::size_of::<EvalResultHeader>(), 40);
        assert_eq!(std::mem::size_of::<ActorAck>(), 48);
    }

    #[test]
    fn env_ids_round_trip_and_truncate() {
        assert_eq!(env_id_str(&env_id_bytes("navigation2d")), "navigation2d");
        let long = "x".repeat(70);
        assert_eq!(env_id_str(&env_id_bytes(&long)), "x".repeat(ENV_ID_LEN));
    }
}
