//! Admission of received batches: header, env spec, sequence numbers and every record are
//! checked once, before anything enters the replay; every batch is counted per stream.
//!
//! A stream is one publisher port on `hiu/transitions`, told apart by iceoryx2's unique
//! publisher id, which a process cannot choose: the header's actor id and pid only label it,
//! so a batch claiming another actor's identity cannot move that actor's sequence.

use std::fmt;

use hiu_shared::transition::TransitionLayout;
use hiu_shared::wire::{
    env_id_str, ActorAck, TransitionBatchHeader, TRANSITION_QUEUE, WIRE_FORMAT,
};
use hiu_shared::EnvSpec;

use super::quarantine::Suspicion;
use crate::board::ActorDelivery;
use hiu_algo::replay::{InvalidTransition, ReplayBuffer};
use hiu_algo::valid_record::ValidRecords;

/// What became of an actor incarnation's process.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StreamState {
    Live,
    /// Exited on its own (its node is gone cleanly).
    Stopped,
    /// Killed or crashed (a dead node, or a non-zero exit of a launched actor).
    Died,
}

impl StreamState {
    pub fn name(self) -> &'static str {
        match self {
            StreamState::Live => "live",
            StreamState::Stopped => "stopped",
            StreamState::Died => "died",
        }
    }
}

/// One publisher port's stream, as the learner has seen it.
#[derive(Clone, Debug, PartialEq)]
pub struct Stream {
    /// iceoryx2's unique id of the publisher port.
    pub publisher: u128,
    /// The actor id and pid its first batch claimed.
    pub actor_id: u32,
    pub incarnation: u32,
    /// The env id its first batch claimed.
    pub env: String,
    pub state: StreamState,
    /// Its env spec differs from the run's: nothing of it enters the replay.
    pub spec_mismatch: bool,
    /// Blamed for a rollback (`quarantine.rs`): nothing more of it enters the replay.
    pub quarantined: bool,
    pub received: u64,
    pub rejected: u64,
    pub missing: u64,
    /// Transitions received (inserted or rejected).
    pub transitions: u64,
    /// One past the newest inserted batch's sequence number.
    pub next_sequence: u64,
    /// One past the newest sequence number seen in order: rejected batches within the queue
    /// move it (so a run of bad batches cannot lock the stream out), wilder ones do not.
    frontier: u64,
    /// Rejected batches between `next_sequence` and `frontier`: not missing.
    rejected_ahead: u64,
    pub lag_sum: u64,
    pub lag_max: u64,
}

impl Stream {
    pub fn lag_mean(&self) -> f64 {
        if self.received == 0 {
            f64::NAN
        } else {
            self.lag_sum as f64 / self.received as f64
        }
    }

    pub fn ack(&self) -> ActorAck {
        ActorAck {
            actor_id: self.actor_id,
            incarnation: self.incarnation,
            next_sequence: self.next_sequence,
            transitions: self.transitions,
            publisher_low: self.publisher as u64,
            publisher_high: (self.publisher >> 64) as u64,
            refused: self.spec_mismatch as u32,
            reserved: 0,
        }
    }
}

/// Why a batch was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum Rejection {
    Format(u32),
    /// The actor's env spec differs from the run's (described as text, both sides, and
    /// what differs).
    SpecMismatch {
        actor: String,
        run: String,
        differs: String,
    },
    /// The header's actor id or pid is not the one the stream's first batch gave.
    Identity {
        actor_id: u32,
        incarnation: u32,
    },
    Length {
        count: u32,
        record_len: u32,
        floats: usize,
    },
    SequenceBack {
        sequence: u64,
        expected: u64,
    },
    /// Further ahead than the publisher's queue could have lost.
    SequenceJump {
        sequence: u64,
        expected: u64,
    },
    Record {
        index: usize,
        reason: InvalidTransition,
    },
    /// The stream was blamed for a rollback.
    Quarantined,
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Rejection::Format(v) => write!(f, "wire format {v}, expected {WIRE_FORMAT}"),
            Rejection::SpecMismatch {
                actor,
                run,
                differs,
            } => write!(
                f,
                "its env spec {actor} differs from the run's {run} in {differs}"
            ),
            Rejection::Identity {
                actor_id,
                incarnation,
            } => write!(
                f,
                "it claims actor {actor_id} (pid {incarnation}), its publisher's first batch \
                 another"
            ),
            Rejection::Length {
                count,
                record_len,
                floats,
            } => write!(
                f,
                "header says {count} records of {record_len} values, the payload has {floats} values"
            ),
            Rejection::SequenceBack { sequence, expected } => write!(
                f,
                "sequence {sequence} after {}: a duplicate or replayed batch",
                expected.saturating_sub(1)
            ),
            Rejection::SequenceJump { sequence, expected } => write!(
                f,
                "sequence {sequence}, expected {expected}: a jump past the {TRANSITION_QUEUE} \
                 batches a publisher queues"
            ),
            Rejection::Record { index, reason } => write!(f, "record {index}: {reason}"),
            Rejection::Quarantined => write!(f, "its stream is quarantined since a rollback"),
        }
    }
}

/// A batch that passed admission: its stream, and its records, which the replay stores without
/// checking again.
pub struct AdmittedBatch<'a> {
    /// The index of its stream in `Ingress::streams`.
    pub stream: usize,
    pub records: ValidRecords<'a>,
}

/// The run's expected batch shape and every stream seen.
pub struct Ingress {
    env_id: String,
    obs_dim: u32,
    action_dim: u32,
    n_tasks: u32,
    record_len: u32,
    pub streams: Vec<Stream>,
    layout: TransitionLayout,
    /// What each stream sent since the newest checkpoint, for a rollback to blame.
    suspicion: Suspicion,
}

impl Ingress {
    pub fn new(spec: &EnvSpec, record_len: usize) -> Self {
        Ingress {
            env_id: spec.id.clone(),
            obs_dim: spec.obs_dim as u32,
            action_dim: spec.action_dim() as u32,
            n_tasks: spec.n_tasks() as u32,
            record_len: record_len as u32,
            streams: Vec::new(),
            layout: TransitionLayout::of(spec),
            suspicion: Suspicion::default(),
        }
    }

    /// Notes a record of stream `s` as it enters the replay.
    pub fn inserted(&mut self, s: usize, record: &[f32]) {
        self.suspicion.note(s, record, &self.layout);
    }

    /// A checkpoint now holds everything inserted.
    pub fn checkpointed(&mut self) {
        self.suspicion.checkpointed();
    }

    /// After a rollback: quarantines the stream that stands out, if one does, and says so.
    pub fn rolled_back(&mut self) -> String {
        match self.suspicion.rolled_back() {
            Some((s, why)) => {
                let stream = &mut self.streams[s];
                stream.quarantined = true;
                format!(
                    "quarantined actor {} (pid {}, publisher {:032x}): {why}; its later batches \
                     are rejected",
                    stream.actor_id, stream.incarnation, stream.publisher
                )
            }
            None => format!(
                "no stream stands out ({}x) in what it sent since the checkpoint: none is \
                 quarantined",
                super::quarantine::RATIO
            ),
        }
    }

    fn describe(env: &str, obs: u32, action: u32, tasks: u32) -> String {
        format!("{env} (obs {obs}, actions {action}, tasks {tasks})")
    }

    /// Checks one batch from publisher port `publisher`. On success returns it admitted; the
    /// caller inserts its records and then calls `accepted`. On refusal the batch has been
    /// counted against its stream (whose index comes with it); the flag says whether this is
    /// the stream's first spec mismatch (worth one log line).
    pub fn admit<'a>(
        &mut self,
        h: &TransitionBatchHeader,
        publisher: u128,
        payload: &'a [f32],
        replay: &ReplayBuffer,
    ) -> Result<AdmittedBatch<'a>, (usize, Rejection, bool)> {
        let s = self.stream_index(h, publisher);
        let outcome = self.check(s, h, payload, replay);
        let stream = &mut self.streams[s];
        match outcome {
            Ok(records) => {
                // What was skipped since the last inserted batch, less what was rejected.
                let gap = h.sequence - stream.next_sequence;
                let lost = gap.saturating_sub(stream.rejected_ahead);
                stream.missing = stream.missing.saturating_add(lost);
                stream.next_sequence = h.sequence.saturating_add(1);
                stream.frontier = stream.next_sequence;
                stream.rejected_ahead = 0;
                Ok(AdmittedBatch { stream: s, records })
            }
            Err(rejection) => {
                stream.rejected = stream.rejected.saturating_add(1);
                stream.transitions = stream.transitions.saturating_add(h.count as u64);
                let in_order = !matches!(
                    rejection,
                    Rejection::SequenceBack { .. } | Rejection::SequenceJump { .. }
                ) && h.sequence >= stream.frontier;
                if in_order {
                    stream.frontier = h.sequence.saturating_add(1);
                    stream.rejected_ahead = stream.rejected_ahead.saturating_add(1);
                }
                let mismatch = matches!(rejection, Rejection::SpecMismatch { .. });
                let first_mismatch = mismatch && !stream.spec_mismatch;
                stream.spec_mismatch |= mismatch;
                Err((s, rejection, first_mismatch))
            }
        }
    }

    fn check<'a>(
        &self,
        s: usize,
        h: &TransitionBatchHeader,
        payload: &'a [f32],
        replay: &ReplayBuffer,
    ) -> Result<ValidRecords<'a>, Rejection> {
        if h.format != WIRE_FORMAT {
            return Err(Rejection::Format(h.format));
        }
        let stream = &self.streams[s];
        if (h.actor_id, h.incarnation) != (stream.actor_id, stream.incarnation) {
            return Err(Rejection::Identity {
                actor_id: h.actor_id,
                incarnation: h.incarnation,
            });
        }
        if stream.quarantined {
            return Err(Rejection::Quarantined);
        }
        let env = env_id_str(&h.env_id);
        let fields = [
            ("obs", h.obs_dim, self.obs_dim),
            ("actions", h.action_dim, self.action_dim),
            ("tasks", h.n_tasks, self.n_tasks),
            ("record length", h.record_len, self.record_len),
        ];
        let mut differs: Vec<String> = fields
            .iter()
            .filter(|(_, actor, run)| actor != run)
            .map(|(name, actor, run)| format!("{name} {actor} (the run's {run})"))
            .collect();
        if env != self.env_id {
            differs.insert(0, format!("env id {env:?} (the run's {:?})", self.env_id));
        }
        if !differs.is_empty() {
            return Err(Rejection::SpecMismatch {
                actor: Self::describe(&env, h.obs_dim, h.action_dim, h.n_tasks),
                run: Self::describe(&self.env_id, self.obs_dim, self.action_dim, self.n_tasks),
                differs: differs.join(", "),
            });
        }
        if h.count as usize * h.record_len as usize != payload.len() || h.count == 0 {
            return Err(Rejection::Length {
                count: h.count,
                record_len: h.record_len,
                floats: payload.len(),
            });
        }
        if h.sequence < stream.frontier {
            return Err(Rejection::SequenceBack {
                sequence: h.sequence,
                expected: stream.frontier,
            });
        }
        if h.sequence - stream.frontier > TRANSITION_QUEUE as u64 {
            return Err(Rejection::SequenceJump {
                sequence: h.sequence,
                expected: stream.frontier,
            });
        }
        replay
            .validate_all(payload)
            .map_err(|(index, reason)| Rejection::Record { index, reason })
    }

    /// Counts an admitted batch whose records were inserted, with its policy lag.
    pub fn accepted(&mut self, s: usize, count: u32, lag: u64) {
        let stream = &mut self.streams[s];
        stream.received = stream.received.saturating_add(1);
        stream.transitions = stream.transitions.saturating_add(count as u64);
        stream.lag_sum = stream.lag_sum.saturating_add(lag);
        stream.lag_max = stream.lag_max.max(lag);
    }

    fn stream_index(&mut self, h: &TransitionBatchHeader, publisher: u128) -> usize {
        if let Some(i) = self.streams.iter().position(|s| s.publisher == publisher) {
            return i;
        }
        self.streams.push(Stream {
            publisher,
            actor_id: h.actor_id,
            incarnation: h.incarnation,
            env: env_id_str(&h.env_id),
            state: StreamState::Live,
            spec_mismatch: false,
            quarantined: false,
            received: 0,
            rejected: 0,
            missing: 0,
            transitions: 0,
            next_sequence: 0,
            frontier: 0,
            rejected_ahead: 0,
            lag_sum: 0,
            lag_max: 0,
        });
        self.streams.len() - 1
    }

    /// Marks the incarnation's process ended (a process never seen sending has no stream).
    pub fn set_state(&mut self, actor_id: u32, incarnation: u32, state: StreamState) {
        for s in &mut self.streams {
            if s.actor_id == actor_id
                && s.incarnation == incarnation
                && s.state == StreamState::Live
            {
                s.state = state;
            }
        }
    }

    /// Acknowledgements of the live streams, for the status broadcast.
    pub fn acks(&self, out: &mut Vec<ActorAck>) {
        out.clear();
        out.extend(
            self.streams
                .iter()
                .filter(|s| s.state == StreamState::Live)
                .map(Stream::ack),
        );
    }

    /// What each actor has delivered so far, by id over its incarnations, in id order.
    pub fn deliveries(&self) -> Vec<ActorDelivery> {
        let mut out: Vec<ActorDelivery> = Vec::new();
        for s in &self.streams {
            let at = match out.binary_search_by_key(&s.actor_id, |d| d.actor_id) {
                Ok(at) => at,
                Err(at) => {
                    let new = ActorDelivery {
                        actor_id: s.actor_id,
                        ..ActorDelivery::default()
                    };
                    out.insert(at, new);
                    at
                }
            };
            out[at].transitions += s.transitions;
            out[at].batches_rejected += s.rejected;
        }
        out
    }

    /// `actors.csv`: one row per stream (actor incarnation).
    pub fn csv(&self) -> String {
        let mut text = String::from(
            "actor_id,pid,env,state,spec_mismatch,batches_received,batches_rejected,batches_missing,transitions,policy_lag_mean,policy_lag_max,publisher\n",
        );
        for s in &self.streams {
            let lag = s.lag_mean();
            text.push_str(&format!(
                "{},{},{},{},{},{},{},{},{},{},{},{:032x}\n",
                s.actor_id,
                s.incarnation,
                s.env,
                s.state.name(),
                s.spec_mismatch,
                s.received,
                s.rejected,
                s.missing,
                s.transitions,
                if lag.is_finite() {
                    format!("{lag:.2}")
                } else {
                    String::new()
                },
                s.lag_max,
                s.publisher
            ));
        }
        text
    }
}
