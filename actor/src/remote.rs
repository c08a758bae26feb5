//! An actor process: steps its env with the newest policy weights it has received and
//! publishes batches of transitions to the learner through shared memory (`hiu_shared::wire`).
//!
//! Records are written straight into the loaned shared-memory sample: no serialisation and no
//! intermediate copy. The actor streams only after it has received its first weights (the
//! handshake of docs/multiprocess.md, section 5: the learner's subscriber is connected by then),
//! throttles itself to the learner's update-to-data credit, and on a deliberate stop lingers until
//! the learner has acknowledged its last batch (a publisher dropped earlier would discard its
//! queued samples).

use std::time::{Duration, Instant};

use hiu_envs::acting::Actor;
use hiu_shared::wire::{
    actor_node_name, env_id_bytes, ActorAck, ActorPorts, LearnerStatus, PolicyWeightsHeader,
    TransitionBatchHeader, Transport, LEARNER_NODE, WIRE_FORMAT,
};
use iceoryx2::node::Node;
use iceoryx2::service::header::payload_header::PayloadHeader;
use iceoryx2::service::ipc;

use crate::training_starts_file::{StartsKeeper, TrainingStartsFile};

/// How long a silent learner goes unchecked, and how often it is checked after that: an
/// actor leaves within 2 s of its learner's death (resume waits for that).
const LEARNER_SILENT_FOR: Duration = Duration::from_secs(1);
const LEARNER_CHECK_EVERY: Duration = Duration::from_millis(250);
/// How long a stopping actor waits for the learner to acknowledge its last batch.
const LINGER: Duration = Duration::from_secs(10);
/// A throttled actor's waits double from the first to the longest: an actor polling every
/// 200 us took 7% of a core each and, on a machine with no core to spare, preempted the
/// learner's lanes mid-step; 4 ms is 1-2 gradient steps of the learner's credit window.
const MIN_WAIT: Duration = Duration::from_micros(100);
const MAX_WAIT: Duration = Duration::from_millis(4);
/// Refused weights or status samples logged before the log goes quiet.
const REFUSALS_LOGGED: u32 = 5;

/// How an actor process identifies itself and shapes its batches.
#[derive(Clone, Copy, Debug)]
pub struct RemoteActorOptions {
    /// The actor's slot (the launcher numbers its actors 0..N).
    pub actor_id: u32,
    /// Transitions per published batch.
    pub batch_transitions: usize,
    /// Uniformly random actions until the learner has inserted this many transitions.
    pub random_steps: u64,
}

/// Why an actor process stopped, and what it sent.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RemoteActorReport {
    pub batches_sent: u64,
    pub transitions_sent: u64,
    /// The learner acknowledged every batch sent.
    pub acknowledged: bool,
    pub stop_reason: String,
}

/// Runs until the learner says the run is over, the process is asked to terminate, or the
/// learner is gone. With `starts`, the actor goes on from the training starts its slot left
/// there and keeps its own in it. `log` receives progress lines.
/// Why an actor whose every batch the learner refuses stops.
const REFUSED: &str = "the learner refuses this actor's batches: its env spec differs from \
                       the run's (the run's train.log names both)";

pub fn run_remote_actor(
    actor: &mut Actor,
    transport: &Transport,
    options: RemoteActorOptions,
    starts: Option<&TrainingStartsFile>,
    log: &mut dyn FnMut(&str),
) -> Result<RemoteActorReport, String> {
    if options.batch_transitions == 0 {
        return Err("batch_transitions must be at least 1".into());
    }
    let mut keeper = starts.map(|file| StartsKeeper::resume(file, actor, log));
    let pid = std::process::id();
    let node = transport.node(&actor_node_name(options.actor_id, pid))?;
    let mut link = Link::open(transport, &node, actor, options, pid)?;
    let mut backoff = MIN_WAIT;
    let stop_reason = loop {
        if node.wait(Duration::ZERO).is_err() {
            break "termination signal".to_string();
        }
        link.receive_weights(actor, log)?;
        link.receive_status(log)?;
        if link.status.stopping != 0 {
            break "the learner finished the run".to_string();
        }
        if link.learner.gone() {
            break "the learner is gone".to_string();
        }
        if link.ack.refused != 0 {
            break REFUSED.to_string();
        }
        // Handshake: stream only after the first weights.
        if link.version == 0 || link.throttled() {
            std::thread::sleep(backoff);
            backoff = (backoff * 2).min(MAX_WAIT);
            continue;
        }
        backoff = MIN_WAIT;
        if let BatchOutcome::SendFailed(why) = link.send_batch(actor)? {
            break why;
        }
        if let Some(k) = keeper.as_mut().filter(|k| k.due()) {
            k.save(actor, false, log);
        }
    };
    if let Some(k) = keeper.as_mut() {
        k.save(actor, true, log);
    }
    let acknowledged = link.linger();
    let report = RemoteActorReport {
        batches_sent: link.sequence,
        transitions_sent: link.transitions_sent,
        acknowledged,
        stop_reason,
    };
    log(&format!(
        "actor {} (pid {pid}) stopped ({}): sent {} batches ({} transitions), {}",
        options.actor_id,
        report.stop_reason,
        report.batches_sent,
        report.transitions_sent,
        if acknowledged {
            "all acknowledged"
        } else {
            "not all acknowledged"
        }
    ));
    match report.stop_reason == REFUSED {
        true => Err(format!("actor {}: {REFUSED}", options.actor_id)),
        false => Ok(report),
    }
}

/// What became of a batch the env was stepped into.
enum BatchOutcome {
    Sent,
    /// The send failed (the service is gone): the actor's run ends with this reason.
    SendFailed(String),
}

/// An actor process's side of the wire, and what it has heard from the learner.
struct Link<'a> {
    ports: ActorPorts,
    learner_node: Option<u128>,
    learner: LearnerWatch<'a>,
    /// The newest weights taken, and their version (0: none yet).
    params: Vec<f32>,
    /// Where a weights sample is copied before it is checked (then swapped with `params`).
    staged: Vec<f32>,
    version: u64,
    /// Whether the learner's policy fits this env (else the actor acts at random).
    weights_fit: bool,
    status: LearnerStatus,
    /// The learner's acknowledgement of this actor's publisher.
    ack: ActorAck,
    /// Batches and transitions sent.
    sequence: u64,
    transitions_sent: u64,
    /// Refused weights or status samples so far.
    refusals: u32,
    options: RemoteActorOptions,
    pid: u32,
}

impl<'a> Link<'a> {
    /// The actor's ports on `node`, before it has heard from the learner.
    fn open(
        transport: &'a Transport,
        node: &Node<ipc::Service>,
        actor: &Actor,
        options: RemoteActorOptions,
        pid: u32,
    ) -> Result<Self, String> {
        let batch_floats = options.batch_transitions * actor.layout().record_len();
        let ports = transport.actor_ports(node, batch_floats)?;
        // Weights and status are taken from the learner's node only, by its unique id: a
        // learner started after this one died is not this actor's learner.
        let learner_node = transport.live_node_id(LEARNER_NODE);
        Ok(Link {
            ports,
            learner_node,
            learner: LearnerWatch::new(transport, learner_node),
            params: vec![0.0f32; actor.param_count()],
            staged: vec![0.0f32; actor.param_count()],
            version: 0,
            weights_fit: true,
            status: LearnerStatus::default(),
            ack: ActorAck::default(),
            sequence: 0,
            transitions_sent: 0,
            refusals: 0,
            options,
            pid,
        })
    }

    fn is_learner(&self, sender: u128) -> bool {
        self.learner_node.is_some_and(|id| id == sender)
    }

    fn publisher(&self) -> u128 {
        self.ports.transitions.id().value()
    }

    fn refused(&mut self, why: String, log: &mut dyn FnMut(&str)) {
        self.refusals += 1;
        if self.refusals <= REFUSALS_LOGGED {
            log(&why);
        }
    }

    /// Takes the newest acceptable weights: older samples still queued are skipped.
    fn receive_weights(&mut self, actor: &Actor, log: &mut dyn FnMut(&str)) -> Result<(), String> {
        while let Some(sample) = self
            .ports
            .weights
            .receive()
            .map_err(|e| format!("weights: {e:?}"))?
        {
            // Copied first, then checked: the sample is shared memory, which a process of the
            // same user could change between a check and a copy.
            let w = *sample.user_header();
            let from_learner = self.is_learner(sample.header().node_id().value());
            let fits = sample.payload().len() == self.params.len();
            let verdict = match fits {
                true => {
                    self.staged.copy_from_slice(sample.payload());
                    acceptable(&w, &self.staged, self.version, from_learner)
                }
                // Not used for acting (the actor acts at random): checked where it lies.
                false => acceptable(&w, sample.payload(), self.version, from_learner),
            };
            if let Err(why) = verdict {
                self.refused(
                    format!("ignoring weights version {}: {why}", w.version),
                    log,
                );
                continue;
            }
            self.learner.heard();
            if fits {
                std::mem::swap(&mut self.params, &mut self.staged);
            } else if self.weights_fit {
                log(&format!(
                    "the run's policy has {} parameters, this env's ({}) needs {}: acting at random",
                    sample.payload().len(),
                    actor.spec().id,
                    self.params.len()
                ));
            }
            if self.version == 0 {
                log(&format!(
                    "actor {} (pid {}) on {}: connected, weights version {}",
                    self.options.actor_id,
                    self.pid,
                    actor.spec().id,
                    w.version
                ));
            }
            self.weights_fit = fits;
            self.version = w.version;
        }
        Ok(())
    }

    /// Takes the learner's status samples: its credit, and this actor's acknowledgement.
    fn receive_status(&mut self, log: &mut dyn FnMut(&str)) -> Result<(), String> {
        while let Some(sample) = self
            .ports
            .status
            .receive()
            .map_err(|e| format!("status: {e:?}"))?
        {
            let sender = sample.header().node_id().value();
            if !self.is_learner(sender) {
                let stop = if sample.user_header().stopping != 0 {
                    " (a stop)"
                } else {
                    ""
                };
                let why =
                    format!("ignoring a status{stop} from node {sender:x}, not the learner's");
                self.refused(why, log);
                continue;
            }
            self.learner.heard();
            self.status = *sample.user_header();
            let publisher = self.publisher();
            if let Some(a) = sample.payload().iter().find(|a| a.is_for(publisher)) {
                self.ack = *a;
            }
        }
        Ok(())
    }

    /// Whether the learner's credit is used up for this actor. The credit is shared evenly by
    /// the live actors; an actor with nothing in flight may always send one batch while the
    /// credit covers it (so few actors never starve), which bounds the overshoot by one batch
    /// per actor.
    fn throttled(&self) -> bool {
        let (status, sent) = (&self.status, self.transitions_sent);
        let batch = self.options.batch_transitions as u64;
        let unacked = sent - self.ack.transitions.min(sent);
        let credit = status.insert_limit.saturating_sub(status.inserted);
        let share = credit / status.n_acks.max(1) as u64;
        let allowance = share.max(if credit >= batch { batch } else { 0 });
        status.insert_limit != u64::MAX && unacked + batch > allowance
    }

    /// Steps the env into a loaned batch sample and sends it. An error (no sample to loan)
    /// stops the actor with an error; a failed send ends its run cleanly.
    fn send_batch(&mut self, actor: &mut Actor) -> Result<BatchOutcome, String> {
        let spec = actor.spec();
        let record_len = actor.layout().record_len();
        let learned = self.weights_fit && self.status.inserted >= self.options.random_steps;
        let header = TransitionBatchHeader {
            format: WIRE_FORMAT,
            actor_id: self.options.actor_id,
            incarnation: self.pid,
            obs_dim: spec.obs_dim as u32,
            action_dim: spec.action_dim() as u32,
            n_tasks: spec.n_tasks() as u32,
            record_len: record_len as u32,
            count: self.options.batch_transitions as u32,
            // 0: the batch's actions are random (no fitting weights, or `train.random_steps`).
            policy_version: if learned { self.version } else { 0 },
            sequence: self.sequence,
            env_id: env_id_bytes(&spec.id),
        };
        let mut sample = self
            .ports
            .transitions
            .loan_slice(self.options.batch_transitions * record_len)
            .map_err(|e| format!("cannot loan a batch sample: {e:?}"))?;
        for record in sample.payload_mut().chunks_exact_mut(record_len) {
            if learned {
                actor.step(&self.params, record);
            } else {
                actor.step_random(record);
            }
        }
        *sample.user_header_mut() = header;
        if let Err(e) = sample.send() {
            return Ok(BatchOutcome::SendFailed(format!("send failed: {e:?}")));
        }
        self.sequence += 1;
        self.transitions_sent += self.options.batch_transitions as u64;
        Ok(BatchOutcome::Sent)
    }

    /// Lingers until the learner has taken everything sent (inserted, or rejected: those leave
    /// `next_sequence` behind); false if it did not in time or is gone.
    fn linger(&mut self) -> bool {
        let start = Instant::now();
        loop {
            if self.ack.next_sequence >= self.sequence
                || self.ack.transitions >= self.transitions_sent
            {
                return true;
            }
            if start.elapsed() > LINGER || self.learner.gone() {
                return false;
            }
            while let Ok(Some(sample)) = self.ports.status.receive() {
                if !self.is_learner(sample.header().node_id().value()) {
                    continue;
                }
                self.learner.heard();
                let publisher = self.publisher();
                if let Some(a) = sample.payload().iter().find(|a| a.is_for(publisher)) {
                    self.ack = *a;
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

/// Whether a weights sample may replace version `current`: from the learner's node, newer,
/// its header's parameter count that of its payload, and every value finite. (A count other
/// than this env's policy is acceptable: the actor then acts at random, for the learner to
/// reject its env.)
fn acceptable(
    w: &PolicyWeightsHeader,
    payload: &[f32],
    current: u64,
    from_learner: bool,
) -> Result<(), String> {
    if !from_learner {
        return Err("not from the learner's node".into());
    }
    if w.version <= current {
        return Err(format!("not newer than version {current}"));
    }
    if w.param_count != payload.len() as u64 {
        return Err(format!(
            "the header says {} parameters, the payload has {}",
            w.param_count,
            payload.len()
        ));
    }
    match payload.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(format!("parameter {i} is {}", payload[i])),
        None => Ok(()),
    }
}

/// Tells a learner that is busy (evaluating, say) from one that is gone: silence alone is not
/// enough, so after a silent spell the actor looks for the learner's node.
struct LearnerWatch<'a> {
    transport: &'a Transport,
    /// The node id of this actor's learner (none: there was no learner to follow).
    learner: Option<u128>,
    last_heard: Instant,
    last_checked: Instant,
    /// Once seen dead, it stays gone.
    dead: bool,
}

impl<'a> LearnerWatch<'a> {
    fn new(transport: &'a Transport, learner: Option<u128>) -> Self {
        LearnerWatch {
            transport,
            learner,
            last_heard: Instant::now(),
            last_checked: Instant::now(),
            dead: false,
        }
    }

    fn heard(&mut self) {
        self.last_heard = Instant::now();
    }

    fn gone(&mut self) -> bool {
        if self.dead {
            return true;
        }
        if self.last_heard.elapsed() < LEARNER_SILENT_FOR
            || self.last_checked.elapsed() < LEARNER_CHECK_EVERY
        {
            return false;
        }
        self.last_checked = Instant::now();
        match self.learner {
            Some(id) if self.transport.node_is_alive(id) => self.heard(),
            _ => self.dead = true,
        }
        self.dead
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_taken_only_newer_whole_and_finite_from_the_learner() {
        let w = |version, param_count| PolicyWeightsHeader {
            version,
            grad_steps: 0,
            param_count,
        };
        let good = [0.5f32, -0.25, 1.0];
        assert_eq!(acceptable(&w(3, 3), &good, 2, true), Ok(()));
        let refusal = |h, payload: &[f32], from| acceptable(&h, payload, 2, from).unwrap_err();
        assert_eq!(
            refusal(w(3, 3), &good, false),
            "not from the learner's node"
        );
        assert_eq!(refusal(w(2, 3), &good, true), "not newer than version 2");
        assert_eq!(
            refusal(w(3, 4), &good, true),
            "the header says 4 parameters, the payload has 3"
        );
        assert_eq!(
            refusal(w(3, 3), &[0.5, f32::NAN, 1.0], true),
            "parameter 1 is NaN"
        );
    }
}
