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
    actor_node_name, env_id_bytes, ActorAck, LearnerStatus, PolicyWeightsHeader,
    TransitionBatchHeader, Transport, LEARNER_NODE, WIRE_FORMAT,
};
use iceoryx2::service::header::payload_header::PayloadHeader;

/// How long an actor waits for an unresponsive learner before it gives up.
const LEARNER_GONE_AFTER: Duration = Duration::from_secs(2);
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
/// learner is gone. `log` receives progress lines.
pub fn run_remote_actor(
    actor: &mut Actor,
    transport: &Transport,
    options: RemoteActorOptions,
    log: &mut dyn FnMut(&str),
) -> Result<RemoteActorReport, String> {
    if options.batch_transitions == 0 {
        return Err("batch_transitions must be at least 1".into());
    }
    let pid = std::process::id();
    let node = transport.node(&actor_node_name(options.actor_id, pid))?;
    let spec = actor.spec().clone();
    let record_len = actor.layout().record_len();
    let batch_floats = options.batch_transitions * record_len;
    let ports = transport.actor_ports(&node, batch_floats)?;
    let publisher = ports.transitions.id().value();
    // Weights and status are taken from the learner's node only (a second learner is refused
    // by the learner itself, so the name is unique while one runs).
    let learner_node = transport.live_node_id(LEARNER_NODE);
    let from_learner = |sender: u128| learner_node.is_some_and(|id| id == sender);
    let mut refusals = 0u32;
    let mut refused = |why: String, log: &mut dyn FnMut(&str)| {
        refusals += 1;
        if refusals <= REFUSALS_LOGGED {
            log(&why);
        }
    };
    let header = TransitionBatchHeader {
        format: WIRE_FORMAT,
        actor_id: options.actor_id,
        incarnation: pid,
        obs_dim: spec.obs_dim as u32,
        action_dim: spec.action_dim() as u32,
        n_tasks: spec.n_tasks() as u32,
        record_len: record_len as u32,
        count: options.batch_transitions as u32,
        policy_version: 0,
        sequence: 0,
        env_id: env_id_bytes(&spec.id),
    };

    let mut params = vec![0.0f32; actor.param_count()];
    let mut version = 0u64;
    let mut weights_fit = true;
    let mut status = LearnerStatus::default();
    let mut ack = ActorAck::default();
    let (mut sequence, mut transitions_sent) = (0u64, 0u64);
    let mut learner = LearnerWatch::new(transport);

    let mut backoff = MIN_WAIT;
    let stop_reason = loop {
        if node.wait(Duration::ZERO).is_err() {
            break "termination signal".to_string();
        }
        // The newest weights: older samples still queued are skipped.
        while let Some(sample) = ports
            .weights
            .receive()
            .map_err(|e| format!("weights: {e:?}"))?
        {
            let w = sample.user_header();
            let sender = sample.header().node_id().value();
            if let Err(why) = acceptable(w, sample.payload(), version, from_learner(sender)) {
                refused(
                    format!("ignoring weights version {}: {why}", w.version),
                    log,
                );
                continue;
            }
            learner.heard();
            let fits = sample.payload().len() == params.len();
            if fits {
                params.copy_from_slice(sample.payload());
            } else if weights_fit {
                log(&format!(
                    "the run's policy has {} parameters, this env's ({}) needs {}: acting at random",
                    sample.payload().len(),
                    spec.id,
                    params.len()
                ));
            }
            if version == 0 {
                log(&format!(
                    "actor {} (pid {pid}) on {}: connected, weights version {}",
                    options.actor_id, spec.id, w.version
                ));
            }
            weights_fit = fits;
            version = w.version;
        }
        while let Some(sample) = ports
            .status
            .receive()
            .map_err(|e| format!("status: {e:?}"))?
        {
            let sender = sample.header().node_id().value();
            if !from_learner(sender) {
                let stop = if sample.user_header().stopping != 0 {
                    " (a stop)"
                } else {
                    ""
                };
                refused(
                    format!("ignoring a status{stop} from node {sender:x}, not the learner's"),
                    log,
                );
                continue;
            }
            learner.heard();
            status = *sample.user_header();
            if let Some(a) = sample.payload().iter().find(|a| a.is_for(publisher)) {
                ack = *a;
            }
        }
        if status.stopping != 0 {
            break "the learner finished the run".to_string();
        }
        if learner.gone() {
            break "the learner is gone".to_string();
        }
        // The learner's credit is shared evenly by the live actors; an actor with nothing in
        // flight may always send one batch while the credit covers it (so few actors never
        // starve), which bounds the overshoot by one batch per actor.
        let batch = options.batch_transitions as u64;
        let unacked = transitions_sent - ack.transitions.min(transitions_sent);
        let credit = status.insert_limit.saturating_sub(status.inserted);
        let share = credit / status.n_acks.max(1) as u64;
        let allowance = share.max(if credit >= batch { batch } else { 0 });
        let throttled = status.insert_limit != u64::MAX && unacked + batch > allowance;
        // Handshake: stream only after the first weights.
        if version == 0 || throttled {
            std::thread::sleep(backoff);
            backoff = (backoff * 2).min(MAX_WAIT);
            continue;
        }
        backoff = MIN_WAIT;

        let mut sample = ports
            .transitions
            .loan_slice(batch_floats)
            .map_err(|e| format!("cannot loan a batch sample: {e:?}"))?;
        for record in sample.payload_mut().chunks_exact_mut(record_len) {
            if weights_fit && status.inserted >= options.random_steps {
                actor.step(&params, record);
            } else {
                actor.step_random(record);
            }
        }
        *sample.user_header_mut() = TransitionBatchHeader {
            sequence,
            policy_version: if weights_fit { version } else { 0 },
            ..header
        };
        if let Err(e) = sample.send() {
            break format!("send failed: {e:?}");
        }
        sequence += 1;
        transitions_sent += options.batch_transitions as u64;
    };

    // Linger until the learner has taken everything sent.
    let linger_start = Instant::now();
    let acknowledged = loop {
        // Every batch inserted (or rejected: those leave `next_sequence` behind).
        if ack.next_sequence >= sequence || ack.transitions >= transitions_sent {
            break true;
        }
        if linger_start.elapsed() > LINGER || learner.gone() {
            break false;
        }
        while let Ok(Some(sample)) = ports.status.receive() {
            if !from_learner(sample.header().node_id().value()) {
                continue;
            }
            learner.heard();
            if let Some(a) = sample.payload().iter().find(|a| a.is_for(publisher)) {
                ack = *a;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    let report = RemoteActorReport {
        batches_sent: sequence,
        transitions_sent,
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
    Ok(report)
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
    last_heard: Instant,
    last_checked: Instant,
}

impl<'a> LearnerWatch<'a> {
    fn new(transport: &'a Transport) -> Self {
        LearnerWatch {
            transport,
            last_heard: Instant::now(),
            last_checked: Instant::now(),
        }
    }

    fn heard(&mut self) {
        self.last_heard = Instant::now();
    }

    fn gone(&mut self) -> bool {
        if self.last_heard.elapsed() < LEARNER_GONE_AFTER
            || self.last_checked.elapsed() < LEARNER_GONE_AFTER
        {
            return false;
        }
        self.last_checked = Instant::now();
        let alive = self.transport.nodes().iter().any(|(name, state)| {
            name == LEARNER_NODE && matches!(state, iceoryx2::prelude::NodeState::Alive(_))
        });
        if alive {
            self.heard();
        }
        !alive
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
