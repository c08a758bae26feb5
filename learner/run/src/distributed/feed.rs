//! The learner's side of the actor processes: batches drained and admitted into the replay,
//! gradient steps under the update-to-data ratio, weights and status broadcast, and the
//! bookkeeping of which actors live.

use std::time::{Duration, Instant};

use hiu_shared::wire::{
    ActorAck, LearnerPorts, LearnerStatus, PolicyWeightsHeader, TransitionSample, Transport,
    MAX_ACTORS,
};
use iceoryx2::node::Node;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::port::ReceiveError;
use iceoryx2::prelude::ipc;

use hiu_algo::valid_record::HeldRecords;

use super::external_eval::ExternalEvaluations;
use super::ingress::{Ingress, StreamState};
use super::launcher::Launcher;
use crate::error::TrainError;
use crate::session::Session;

/// The status broadcast repeats at least this often, so late joiners and waiting actors hear.
const STATUS_EVERY: Duration = Duration::from_millis(20);
/// Rejections logged per actor incarnation before the log goes quiet (all are counted).
const REJECTIONS_LOGGED: u64 = 5;

/// What one `ActorFeed::drain` took: batches received, and of them admitted.
#[derive(Clone, Copy, Debug, Default)]
pub struct Drained {
    pub taken: usize,
    pub admitted: usize,
}

/// The learner's side of the actor processes' feed: its ports, the admission of batches, the
/// update-to-data throttle, and the weights and status it broadcasts.
pub struct ActorFeed {
    pub ingress: Ingress,
    ports: LearnerPorts,
    /// The samples of one draining round, one per publisher (kept for its capacity).
    round: Vec<TransitionSample>,
    weights_every: u64,
    version: u64,
    /// The run is over: the status tells the actors to stop.
    pub stopping: bool,
    acks: Vec<ActorAck>,
    last_status: Option<(LearnerStatus, Instant)>,
    utd: f64,
    tolerance: u64,
    total_iterations: usize,
    steps_per_iteration: u64,
    /// Counts of the run before a resume.
    missing_before: u64,
    pub(super) restarts_before: u64,
    /// An external env's evaluations, by the evaluator process.
    pub evaluations: Option<ExternalEvaluations>,
    /// The rest of the batch whose records reached an iteration's end, and its stream: the
    /// loop closes the iteration before they go in.
    held: HeldRecords,
    held_stream: usize,
}

impl ActorFeed {
    /// Opens the learner's ports on `node` and broadcasts the first weights (the actors'
    /// handshake); a resumed run's counters go on from its checkpoint.
    pub fn open(
        session: &mut Session,
        transport: &Transport,
        node: &Node<ipc::Service>,
    ) -> Result<Self, TrainError> {
        let a = &session.config.actors;
        let record_len = session.trainer.replay.layout().record_len();
        let tap_floats = (session.config.ingress.tap).then_some(a.batch_transitions * record_len);
        let ports = transport
            .learner_ports(node, session.trainer.agent.policy_params.len(), tap_floats)
            .map_err(TrainError::Io)?;
        let mut feed = ActorFeed {
            ingress: Ingress::new(&session.spec, record_len),
            ports,
            round: Vec::with_capacity(MAX_ACTORS + 4),
            weights_every: a.weights_every as u64,
            version: 0,
            stopping: false,
            acks: Vec::with_capacity(MAX_ACTORS),
            last_status: None,
            utd: a.utd,
            tolerance: a.utd_tolerance as u64,
            total_iterations: session.config.train.iterations,
            steps_per_iteration: session.config.train.steps_per_iteration as u64,
            missing_before: 0,
            restarts_before: 0,
            evaluations: match session.config.env.external {
                true => Some(ExternalEvaluations::open(session, transport, node)?),
                false => None,
            },
            held: HeldRecords::default(),
            held_stream: 0,
        };
        let before = session.recorder.data.batches_mut();
        feed.missing_before = before.missing;
        feed.restarts_before = before.actor_restarts;
        feed.publish_weights(session)?;
        Ok(feed)
    }

    /// Whether any actor's stream is live.
    pub fn any_live(&self) -> bool {
        let mut streams = self.ingress.streams.iter();
        streams.any(|s| s.state == StreamState::Live)
    }

    /// Takes up to `limit` batches, in rounds of one batch from each actor that has one (so
    /// a busy actor's queue cannot starve another's). Each batch is admitted whole or
    /// refused whole, and its records are inserted one by one up to the end of the iteration
    /// they complete, where the drain stops: the loop closes the iteration, and the next drain
    /// goes on from the record after it. Returns how many batches it took and how many of
    /// them were admitted: refused ones are no progress (the stall watchdog's measure).
    pub fn drain(&mut self, session: &mut Session, limit: usize) -> Result<Drained, TrainError> {
        if self.at_iteration_end(session) || !self.insert_held(session) {
            return Ok(Drained::default());
        }
        let (mut taken, mut admitted) = (0, 0);
        // Samples a previous drain left at an iteration's end come first.
        let mut round = std::mem::take(&mut self.round);
        let outcome = loop {
            if round.is_empty() {
                // The subscriber holds at most one sample per publisher: while this round's
                // are held, `receive` goes on to the next publisher with data.
                while taken + round.len() < limit {
                    match self.ports.transitions.receive() {
                        Ok(Some(sample)) => round.push(sample),
                        Ok(None) | Err(ReceiveError::ExceedsMaxBorrows) => break,
                        Err(e) => {
                            session.log(&format!("receiving transitions failed: {e:?}"));
                            break;
                        }
                    }
                }
                if round.is_empty() {
                    break Ok(());
                }
                taken += round.len();
            }
            match self.take_round(session, &mut round, &mut admitted) {
                Ok(()) if round.is_empty() && !self.at_iteration_end(session) => {}
                other => break other,
            }
        };
        self.round = round;
        let missing = self.ingress.streams.iter().map(|s| s.missing);
        session.recorder.data.batches_mut().missing =
            missing.fold(self.missing_before, u64::saturating_add);
        outcome.map(|()| Drained { taken, admitted })
    }

    /// Takes the round's samples in order until one reaches an iteration's end; the samples
    /// taken leave the round.
    fn take_round(
        &mut self,
        session: &mut Session,
        round: &mut Vec<TransitionSample>,
        admitted: &mut usize,
    ) -> Result<(), TrainError> {
        let mut done = 0;
        let mut outcome = Ok(());
        for sample in round.iter() {
            done += 1;
            match self.take(session, sample) {
                Ok(taken) => *admitted += taken as usize,
                Err(e) => outcome = Err(e),
            }
            if outcome.is_err() || self.at_iteration_end(session) {
                break;
            }
        }
        round.drain(..done);
        outcome
    }

    /// Inserts the records an iteration's end held back; false when the next iteration's end
    /// stops them again.
    fn insert_held(&mut self, session: &mut Session) -> bool {
        while let Some(record) = self.held.next_record() {
            self.ingress.inserted(self.held_stream, record.values());
            session.insert_valid(record);
            if self.at_iteration_end(session) {
                return false;
            }
        }
        true
    }

    /// Admits or refuses one batch, inserts an admitted one, and shows it on the tap; says
    /// whether it was admitted.
    fn take(
        &mut self,
        session: &mut Session,
        sample: &TransitionSample,
    ) -> Result<bool, TrainError> {
        let header = *sample.user_header();
        let payload = sample.payload();
        let publisher = sample.header().publisher_id().value();
        match self
            .ingress
            .admit(&header, publisher, payload, &session.trainer.replay)
        {
            Ok(batch) => {
                // A batch of random actions (version 0) lags no policy.
                let lag = match header.policy_version {
                    0 => 0,
                    v => self.version.saturating_sub(v),
                };
                self.ingress.accepted(batch.stream, header.count, lag);
                let counters = session.recorder.data.batches_mut();
                counters.received = counters.received.saturating_add(1);
                counters.add_lag(lag);
                if let Some(tap) = &self.ports.tap {
                    // Lossy by design: no room for the observer is no reason to wait.
                    if let Ok(out) = tap.loan_slice_uninit(payload.len()) {
                        let mut out = out.write_from_slice(payload);
                        *out.user_header_mut() = header;
                        let _ = out.send();
                    }
                }
                for (i, record) in batch.records.iter().enumerate() {
                    self.ingress.inserted(batch.stream, record.values());
                    session.insert_valid(record);
                    if self.at_iteration_end(session) {
                        self.held.hold(batch.records, i + 1);
                        self.held_stream = batch.stream;
                        break;
                    }
                }
            }
            Err((s, rejection, first_mismatch)) => {
                let counters = session.recorder.data.batches_mut();
                counters.rejected = counters.rejected.saturating_add(1);
                session.recorder.data.transitions_rejected = session
                    .recorder
                    .data
                    .transitions_rejected
                    .saturating_add(header.count as u64);
                let stream = &self.ingress.streams[s];
                let line = format!(
                    "rejected batch {} of actor {} (pid {}): {rejection}{}",
                    header.sequence,
                    header.actor_id,
                    header.incarnation,
                    if first_mismatch {
                        "; none of its batches will enter the replay"
                    } else {
                        ""
                    }
                );
                if first_mismatch || (!stream.spec_mismatch && stream.rejected <= REJECTIONS_LOGGED)
                {
                    session.log(&line);
                }
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// One gradient step, then the weights broadcast when due. A NaN or infinite loss, or
    /// parameters about to be broadcast that are, roll the session back to its newest
    /// checkpoint, whose weights go out at once.
    pub fn learn(&mut self, session: &mut Session) -> Result<(), TrainError> {
        let weights_every = self.weights_every;
        let broadcast_due = |s: &Session| s.trainer.grad_steps.is_multiple_of(weights_every);
        let checked = session.gradient_step().and_then(|()| {
            // Only when due: a scan of every parameter took 4% of the learner's time per step.
            match broadcast_due(session)
                .then(|| session.non_finite_parameters())
                .flatten()
            {
                Some(why) => Err(why),
                None => Ok(()),
            }
        });
        if let Err(why) = checked {
            return self.roll_back(session, &why);
        }
        if broadcast_due(session) {
            self.publish_weights(session)?;
        }
        Ok(())
    }

    /// A checkpoint, unless the networks are not finite: then the rollback.
    pub fn checkpoint(&mut self, session: &mut Session) -> Result<(), TrainError> {
        match session.non_finite_parameters() {
            Some(why) => self.roll_back(session, &why),
            None => {
                session.checkpoint(&[])?;
                self.ingress.checkpointed();
                Ok(())
            }
        }
    }

    /// Back to the newest checkpoint after non-finite values (`why`): the stream that stands
    /// out in what it sent since is quarantined, and the checkpoint's weights go out at once.
    fn roll_back(&mut self, session: &mut Session, why: &str) -> Result<(), TrainError> {
        session.roll_back(why)?;
        let line = self.ingress.rolled_back();
        session.log(&line);
        self.publish_weights(session)
    }

    /// Takes results only from the evaluator `launcher` runs now (after its start, and after
    /// every poll, which restarts a crashed one).
    pub fn follow_evaluator(&mut self, launcher: &Launcher) {
        if let Some(evaluations) = &mut self.evaluations {
            evaluations.set_evaluator(launcher.evaluator_pid());
        }
    }

    /// An external env's requests out and results in (nothing for an env the learner has).
    pub fn evaluation_turn(&mut self, session: &mut Session) -> Result<(), TrainError> {
        match &mut self.evaluations {
            Some(evaluations) => evaluations.turn(session),
            None => Ok(()),
        }
    }

    /// Whether the records inserted have just completed an iteration that is still open.
    pub fn at_iteration_end(&self, session: &Session) -> bool {
        session.trainer.iteration < self.total_iterations
            && session.trainer.env_steps
                == (session.trainer.iteration as u64 + 1) * self.steps_per_iteration
    }

    /// Transitions that count toward the update-to-data ratio: gradient steps start once the
    /// replay holds more than one batch, as in the in-process loop.
    fn learnable(&self, session: &Session) -> u64 {
        session
            .trainer
            .env_steps
            .saturating_sub(session.config.train.batch_size as u64)
    }

    /// Whether a gradient step keeps the learner within the tolerance of `utd` x data.
    pub fn may_step(&self, session: &Session) -> bool {
        self.utd == 0.0
            || ((session.trainer.grad_steps + 1) as f64)
                <= self.utd * (self.learnable(session) + self.tolerance) as f64
    }

    /// The data actors may have handed in before they wait for the learner.
    fn insert_limit(&self, session: &Session) -> u64 {
        if self.utd == 0.0 {
            return u64::MAX;
        }
        session.config.train.batch_size as u64
            + (session.trainer.grad_steps as f64 / self.utd) as u64
            + self.tolerance
    }

    pub fn publish_weights(&mut self, session: &Session) -> Result<(), TrainError> {
        let params = &session.trainer.agent.policy_params;
        // New actors get the history sample only once the publisher has seen them.
        let _ = self.ports.weights.update_connections();
        let mut sample = self
            .ports
            .weights
            .loan_slice_uninit(params.len())
            .map_err(|e| TrainError::Io(format!("cannot loan a weights sample: {e:?}")))?;
        self.version += 1;
        *sample.user_header_mut() = PolicyWeightsHeader {
            version: self.version,
            grad_steps: session.trainer.grad_steps,
            param_count: params.len() as u64,
        };
        sample
            .write_from_slice(params)
            .send()
            .map_err(|e| TrainError::Io(format!("cannot broadcast weights: {e:?}")))?;
        Ok(())
    }

    /// Broadcasts the throttle credit and acknowledgements when they changed (or `force`).
    pub fn publish_status(&mut self, session: &Session, force: bool) {
        self.ingress.acks(&mut self.acks);
        self.acks.truncate(MAX_ACTORS);
        let status = LearnerStatus {
            insert_limit: self.insert_limit(session),
            inserted: session.trainer.env_steps,
            grad_steps: session.trainer.grad_steps,
            policy_version: self.version,
            stopping: self.stopping as u32,
            n_acks: self.acks.len() as u32,
        };
        if let Some((last, at)) = &self.last_status {
            let unchanged = last.insert_limit == status.insert_limit
                && last.stopping == status.stopping
                && last.inserted == status.inserted;
            if !force && unchanged && at.elapsed() < STATUS_EVERY {
                return;
            }
        }
        let _ = self.ports.status.update_connections();
        if let Ok(mut sample) = self.ports.status.loan_slice_uninit(self.acks.len()) {
            *sample.user_header_mut() = status;
            let _ = sample.write_from_slice(&self.acks).send();
        }
        // Connect new actors to the weights history too (the handshake of docs/multiprocess.md,
        // section 5).
        let _ = self.ports.weights.update_connections();
        self.last_status = Some((status, Instant::now()));
    }
}
