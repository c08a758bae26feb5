//! The learner's side of an external env's evaluation: after each iteration it sends the
//! policy to the evaluator process (`hiu/eval_requests`), and writes the iteration's row when the
//! scores come back (`hiu/eval_results`), checked like any other input and taken only from the
//! evaluator the launcher runs.

use std::time::{Duration, Instant};

use hiu_shared::wire::{
    evaluator_node_name, EvalRequestHeader, EvalResultHeader, LearnerEvalPorts, Transport,
    EVAL_QUEUE, MAX_EVAL_TASKS, WIRE_FORMAT,
};
use iceoryx2::node::Node;
use iceoryx2::prelude::ipc;
use iceoryx2::service::header::payload_header::PayloadHeader;

use crate::eval::{scored_policy, EvalResult};
use crate::run::error::TrainError;
use crate::run::session::Session;

/// Unanswered requests go out again this often: a request sent before the evaluator
/// subscribed, or to one that crashed since, is lost (the evaluator skips repeats, so a
/// repeat costs it a look at the header).
const RESEND_EVERY: Duration = Duration::from_millis(500);
/// Bad results logged before the log goes quiet (all are counted).
const REJECTIONS_LOGGED: u64 = 5;

pub struct ExternalEvaluations {
    ports: LearnerEvalPorts,
    last_sent: Instant,
    /// The next request's id: from the clock at start, so that no two learners of a run (a
    /// resumed one) hand out the same.
    next_id: u64,
    /// Scores that were not waited for (repeats of an answered request).
    pub repeated: u64,
    /// Results refused: malformed, not the scores of a request, or not from the evaluator.
    pub rejected: u64,
    /// The pid of the evaluator the launcher runs (none between a crash and its restart):
    /// scores from any other process (a second evaluator, a buggy actor) never fill a row.
    evaluator: Option<u32>,
    /// That evaluator's iceoryx2 node id, once one of its results has arrived.
    evaluator_node: Option<u128>,
    transport: Transport,
}

impl ExternalEvaluations {
    pub fn open(
        session: &Session,
        transport: &Transport,
        node: &Node<ipc::Service>,
    ) -> Result<Self, TrainError> {
        let ports = transport
            .learner_eval_ports(node, session.agent.policy_params.len())
            .map_err(TrainError::Io)?;
        Ok(ExternalEvaluations {
            ports,
            last_sent: Instant::now(),
            next_id: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(1, |d| d.as_nanos() as u64),
            repeated: 0,
            rejected: 0,
            evaluator: None,
            evaluator_node: None,
            transport: transport.clone(),
        })
    }

    /// Follows the launcher's evaluator (`pid`, after a start or a restart).
    pub fn set_evaluator(&mut self, pid: Option<u32>) {
        if pid != self.evaluator {
            self.evaluator = pid;
            self.evaluator_node = None;
        }
    }

    /// Whether node `sender` is the evaluator's: the live node named after the launched pid.
    fn check_sender_is_the_evaluator(&mut self, sender: u128) -> Result<(), String> {
        let Some(pid) = self.evaluator else {
            return Err("no evaluator runs now (it is restarting)".into());
        };
        let name = evaluator_node_name(pid);
        if self.evaluator_node != Some(sender) {
            self.evaluator_node = self.transport.live_node_id(&name);
        }
        match self.evaluator_node == Some(sender) {
            true => Ok(()),
            false => Err(format!(
                "not from the run's evaluator (pid {pid}, node {name}; an actor command that \
                 wraps the evaluator must exec it)"
            )),
        }
    }

    /// Sends the requests not sent yet, and every unanswered one again when `RESEND_EVERY` has
    /// passed; then takes the results that arrived.
    pub fn turn(&mut self, session: &mut Session) -> Result<(), TrainError> {
        let resend = self.last_sent.elapsed() >= RESEND_EVERY;
        // The oldest first, and no more than a subscriber queues.
        let due: Vec<usize> = (0..session.pending.len())
            .filter(|&i| {
                let p = &session.pending[i];
                p.results.is_none() && (resend || !p.requested)
            })
            .take(EVAL_QUEUE / 2)
            .collect();
        for i in due {
            self.send(session, i)?;
        }
        self.receive(session)
    }

    /// Marks every unanswered request as not sent (the evaluator restarted).
    pub fn forget_sent(session: &mut Session) {
        for p in &mut session.pending {
            p.requested = false;
        }
    }

    fn send(&mut self, session: &mut Session, index: usize) -> Result<(), TrainError> {
        if session.pending[index].request_id == 0 {
            session.pending[index].request_id = self.next_id;
            self.next_id += 1;
        }
        let pending = &session.pending[index];
        let mut header = EvalRequestHeader {
            format: WIRE_FORMAT,
            n_tasks: session.spec.n_tasks() as u32,
            episodes: session.eval.episodes as u32,
            horizon: session.eval.horizon as u32,
            iteration: pending.facts.iteration as u64,
            grad_steps: pending.facts.grad_steps,
            request_id: pending.request_id,
            param_count: pending.params.len() as u64,
            seed: session.eval.seed,
            ignore_done: session.eval.ignore_done as u64,
            policy_of_task: [0; MAX_EVAL_TASKS],
        };
        for column in 0..session.spec.n_tasks() {
            header.policy_of_task[column] =
                scored_policy(&session.tasks, &session.agent.policy, column) as u32;
        }
        let sample = self
            .ports
            .requests
            .loan_slice_uninit(pending.params.len())
            .map_err(|e| TrainError::Io(format!("cannot send an evaluation request: {e:?}")))?;
        let mut sample = sample.write_from_slice(&pending.params);
        *sample.user_header_mut() = header;
        sample
            .send()
            .map_err(|e| TrainError::Io(format!("cannot send an evaluation request: {e:?}")))?;
        session.pending[index].requested = true;
        self.last_sent = Instant::now();
        Ok(())
    }

    fn receive(&mut self, session: &mut Session) -> Result<(), TrainError> {
        loop {
            let sample = match self.ports.results.receive() {
                Ok(Some(sample)) => sample,
                Ok(None) => return Ok(()),
                Err(e) => {
                    session.log(&format!("receiving evaluation results failed: {e:?}"));
                    return Ok(());
                }
            };
            let header = *sample.user_header();
            let sender = sample.header().node_id().value();
            let checked = results_of(&header, sample.payload(), session)
                .and_then(|results| self.check_sender_is_the_evaluator(sender).map(|()| results));
            match checked {
                Ok(results) => {
                    if !session.record_external(header.request_id, results)? {
                        self.repeated += 1;
                    }
                }
                Err(why) => {
                    self.rejected += 1;
                    if self.rejected <= REJECTIONS_LOGGED {
                        session.log(&format!(
                            "rejected the evaluation result for iteration {} from pid {}: {why}",
                            header.iteration, header.evaluator_pid
                        ));
                    }
                }
            }
        }
    }
}

/// The scores a result carries, if it is well-formed and answers one of `session`'s requests:
/// per task `mean, std, success, capture`, NaN where not measured.
fn results_of(
    header: &EvalResultHeader,
    values: &[f64],
    session: &Session,
) -> Result<Vec<EvalResult>, String> {
    let tasks = session.spec.n_tasks();
    if header.format != WIRE_FORMAT {
        return Err(format!("format {}, expected {WIRE_FORMAT}", header.format));
    }
    if header.n_tasks as usize != tasks || values.len() != 4 * tasks {
        return Err(format!(
            "{} tasks and {} values; the run's env has {tasks} tasks, so {} values",
            header.n_tasks,
            values.len(),
            4 * tasks
        ));
    }
    if header.episodes as usize != session.eval.episodes {
        return Err(format!(
            "{} episodes, the run evaluates {}",
            header.episodes, session.eval.episodes
        ));
    }
    let fraction = |x: f64| -> Result<Option<f64>, String> {
        match x {
            x if x.is_nan() => Ok(None),
            x if (0.0..=1.0).contains(&x) => Ok(Some(x)),
            x => Err(format!("a success or capture fraction of {x}")),
        }
    };
    values
        .chunks_exact(4)
        .map(|v| {
            if !(v[0].is_finite() && v[1].is_finite() && v[1] >= 0.0) {
                return Err(format!(
                    "mean {} and std {} (must be finite, std >= 0)",
                    v[0], v[1]
                ));
            }
            Ok(EvalResult {
                mean: v[0],
                std: v[1],
                episodes: header.episodes as usize,
                success: fraction(v[2])?,
                capture: fraction(v[3])?,
                captured: None,
            })
        })
        .collect()
}
