//! The learner's side of an external env's evaluation: after each iteration it sends the
//! policy to the evaluator process (`hiu/eval_requests`), and writes the iteration's row when the
//! episodes come back (`hiu/eval_results`), checked like any other input and taken only from the
//! evaluator the launcher runs; at the end, the final evaluation's episodes
//! (`eval.final_episodes`) come the same way.

use std::time::{Duration, Instant};

use hiu_shared::wire::{
    evaluator_node_name, EvalRequestHeader, EvalResultHeader, LearnerEvalPorts, Transport,
    EVAL_EPISODE_VALUES, EVAL_QUEUE, MAX_EVAL_TASKS, WIRE_FORMAT,
};
use iceoryx2::node::Node;
use iceoryx2::prelude::ipc;
use iceoryx2::service::header::payload_header::PayloadHeader;

use crate::eval::{episodes_from_wire, scored_policy, EpisodeRecord};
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
    /// The final evaluation's request, once asked for.
    final_request: Option<FinalRequest>,
}

/// The final policy, to be evaluated on `eval.final_episodes` episodes per task: the session's
/// parameters and counters once training has ended, so they are read from it, not kept.
struct FinalRequest {
    request_id: u64,
    requested: bool,
    /// Its episodes arrived (later answers are repeats).
    answered: bool,
}

/// What one request asks for.
struct Request<'a> {
    params: &'a [f32],
    iteration: u64,
    grad_steps: u64,
    request_id: u64,
    episodes: usize,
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
            final_request: None,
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

    /// Asks for the final evaluation of the session's policy (`eval.final_episodes` episodes
    /// per task); its episodes land in `session.external_final`.
    pub fn request_final(&mut self) {
        self.final_request = Some(FinalRequest {
            request_id: self.next_id,
            requested: false,
            answered: false,
        });
        self.next_id += 1;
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
            if session.pending[i].request_id == 0 {
                session.pending[i].request_id = self.next_id;
                self.next_id += 1;
            }
            let p = &session.pending[i];
            let request = Request {
                params: &p.params,
                iteration: p.facts.iteration as u64,
                grad_steps: p.facts.grad_steps,
                request_id: p.request_id,
                episodes: session.eval.episodes,
            };
            send(&self.ports, session, &request)?;
            self.last_sent = Instant::now();
            session.pending[i].requested = true;
        }
        if let Some(f) = &mut self.final_request {
            if !f.answered && (resend || !f.requested) {
                let request = Request {
                    params: &session.agent.policy_params,
                    iteration: session.iteration as u64,
                    grad_steps: session.grad_steps,
                    request_id: f.request_id,
                    episodes: session.config.eval.final_episodes,
                };
                send(&self.ports, session, &request)?;
                self.last_sent = Instant::now();
                f.requested = true;
            }
        }
        self.receive(session)
    }

    /// Marks every unanswered request as not sent (the evaluator restarted).
    pub fn forget_sent(&mut self, session: &mut Session) {
        for p in &mut session.pending {
            p.requested = false;
        }
        if let Some(f) = &mut self.final_request {
            f.requested = false;
        }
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
            let is_final = self
                .final_request
                .as_ref()
                .is_some_and(|f| f.request_id == header.request_id);
            let episodes = match is_final {
                true => session.config.eval.final_episodes,
                false => session.eval.episodes,
            };
            let checked = episodes_of(&header, sample.payload(), session, episodes)
                .and_then(|records| self.check_sender_is_the_evaluator(sender).map(|()| records));
            match checked {
                Ok(records) if is_final => {
                    let f = self.final_request.as_mut().expect("the final request");
                    if f.answered {
                        self.repeated += 1;
                    } else {
                        f.answered = true;
                        session.external_final = Some(records);
                    }
                }
                Ok(records) => {
                    let results = records
                        .chunks_exact(episodes)
                        .map(EpisodeRecord::summary)
                        .collect();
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

/// Sends `request` for `session`'s run.
fn send(ports: &LearnerEvalPorts, session: &Session, request: &Request) -> Result<(), TrainError> {
    let mut header = EvalRequestHeader {
        format: WIRE_FORMAT,
        n_tasks: session.spec.n_tasks() as u32,
        episodes: request.episodes as u32,
        horizon: session.eval.horizon as u32,
        iteration: request.iteration,
        grad_steps: request.grad_steps,
        request_id: request.request_id,
        param_count: request.params.len() as u64,
        seed: session.eval.seed,
        ignore_done: session.eval.ignore_done as u64,
        policy_of_task: [0; MAX_EVAL_TASKS],
    };
    for column in 0..session.spec.n_tasks() {
        header.policy_of_task[column] =
            scored_policy(&session.tasks, &session.agent.policy, column) as u32;
    }
    let sample = ports
        .requests
        .loan_slice_uninit(request.params.len())
        .map_err(|e| TrainError::Io(format!("cannot send an evaluation request: {e:?}")))?;
    let mut sample = sample.write_from_slice(request.params);
    *sample.user_header_mut() = header;
    sample
        .send()
        .map_err(|e| TrainError::Io(format!("cannot send an evaluation request: {e:?}")))?;
    Ok(())
}

/// The episodes a result carries (task by task, env order), if it is well-formed and has the
/// `episodes` per task of the request it answers.
fn episodes_of(
    header: &EvalResultHeader,
    values: &[f64],
    session: &Session,
    episodes: usize,
) -> Result<Vec<EpisodeRecord>, String> {
    let tasks = session.spec.n_tasks();
    if header.format != WIRE_FORMAT {
        return Err(format!("format {}, expected {WIRE_FORMAT}", header.format));
    }
    if header.episodes as usize != episodes {
        return Err(format!(
            "{} episodes, the request asked for {episodes}",
            header.episodes
        ));
    }
    let expected = tasks * episodes * EVAL_EPISODE_VALUES;
    if header.n_tasks as usize != tasks || values.len() != expected {
        return Err(format!(
            "{} tasks and {} values; the run's env has {tasks} tasks, so {expected} values \
             ({EVAL_EPISODE_VALUES} per episode)",
            header.n_tasks,
            values.len(),
        ));
    }
    let mut records = Vec::with_capacity(tasks * episodes);
    for (task, values) in values
        .chunks_exact(episodes * EVAL_EPISODE_VALUES)
        .enumerate()
    {
        let task_records = episodes_from_wire(values, session.eval.horizon)
            .map_err(|why| format!("task {}: {why}", session.spec.task_names[task]))?;
        records.extend(task_records);
    }
    Ok(records)
}
