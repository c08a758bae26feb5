//! The learner's side of an external env's evaluation: after each iteration it sends the
//! policy to the evaluator process (`hiu/eval_requests`), and writes the iteration's row when the
//! episodes come back (`hiu/eval_results`), checked like any other input and taken only from the
//! evaluator the launcher runs; at the end, the final evaluation's episodes
//! (`eval.final_episodes`) come the same way.

use std::time::{Duration, Instant};

use hiu_shared::wire::{Transport, EVAL_QUEUE};
use iceoryx2::node::Node;
use iceoryx2::prelude::ipc;

use super::eval_link::{EvalLink, Request, Scoring};
use crate::error::TrainError;
use crate::eval::EpisodeRecord;
use crate::session::Session;

/// Unanswered requests go out again this often: a request sent before the evaluator
/// subscribed, or to one that crashed since, is lost (the evaluator skips repeats, so a
/// repeat costs it a look at the header).
pub const RESEND_EVERY: Duration = Duration::from_millis(500);
/// Bad results logged before the log goes quiet (all are counted).
const REJECTIONS_LOGGED: u64 = 5;

pub struct ExternalEvaluations {
    link: EvalLink,
    last_sent: Instant,
    /// The next request's id: from the clock at start, so that no two learners of a run (a
    /// resumed one) hand out the same.
    next_id: u64,
    /// Scores that were not waited for (repeats of an answered request).
    pub repeated: u64,
    /// Results refused: malformed, not the scores of a request, or not from the evaluator.
    pub rejected: u64,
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

impl ExternalEvaluations {
    pub fn open(
        session: &Session,
        transport: &Transport,
        node: &Node<ipc::Service>,
    ) -> Result<Self, TrainError> {
        let link = EvalLink::open(transport, node, session.trainer.agent.policy_params.len())
            .map_err(TrainError::Io)?;
        Ok(ExternalEvaluations {
            link,
            last_sent: Instant::now(),
            next_id: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(1, |d| d.as_nanos() as u64),
            repeated: 0,
            rejected: 0,
            final_request: None,
        })
    }

    /// Follows the launcher's evaluator (`pid`, after a start or a restart).
    pub fn set_evaluator(&mut self, pid: Option<u32>) {
        self.link.set_evaluator(pid);
    }

    /// Asks for the final evaluation of the session's policy (`eval.final_episodes` episodes
    /// per task); its episodes land in `session.recorder.external_final`.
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
        let due: Vec<usize> = (0..session.recorder.pending.len())
            .filter(|&i| {
                let p = &session.recorder.pending[i];
                p.results.is_none() && (resend || !p.requested)
            })
            .take(EVAL_QUEUE / 2)
            .collect();
        for i in due {
            if session.recorder.pending[i].request_id == 0 {
                session.recorder.pending[i].request_id = self.next_id;
                self.next_id += 1;
            }
            let p = &session.recorder.pending[i];
            let request = Request {
                params: &p.params,
                iteration: p.facts.iteration as u64,
                grad_steps: p.facts.grad_steps,
                request_id: p.request_id,
                episodes: session.recorder.eval.episodes,
            };
            send(&self.link, session, &request)?;
            self.last_sent = Instant::now();
            session.recorder.pending[i].requested = true;
        }
        if let Some(f) = &mut self.final_request {
            if !f.answered && (resend || !f.requested) {
                let request = Request {
                    params: &session.trainer.agent.policy_params,
                    iteration: session.trainer.iteration as u64,
                    grad_steps: session.trainer.grad_steps,
                    request_id: f.request_id,
                    episodes: session.config.eval.final_episodes,
                };
                send(&self.link, session, &request)?;
                self.last_sent = Instant::now();
                f.requested = true;
            }
        }
        self.receive(session)
    }

    /// Marks every unanswered request as not sent (the evaluator restarted).
    pub fn forget_sent(&mut self, session: &mut Session) {
        for p in &mut session.recorder.pending {
            p.requested = false;
        }
        if let Some(f) = &mut self.final_request {
            f.requested = false;
        }
    }

    fn receive(&mut self, session: &mut Session) -> Result<(), TrainError> {
        loop {
            let final_id = self.final_request.as_ref().map(|f| f.request_id);
            let episodes = |request_id| match Some(request_id) == final_id {
                true => session.config.eval.final_episodes,
                false => session.recorder.eval.episodes,
            };
            let received =
                self.link
                    .receive(&session.spec, session.recorder.eval.horizon, episodes);
            let answer = match received {
                Ok(Some(answer)) => answer,
                Ok(None) => return Ok(()),
                Err(e) => {
                    session.log(&e);
                    return Ok(());
                }
            };
            let header = answer.header;
            match answer.episodes {
                Ok(records) if Some(header.request_id) == final_id => {
                    let f = self.final_request.as_mut().expect("the final request");
                    if f.answered {
                        self.repeated += 1;
                    } else {
                        f.answered = true;
                        session.recorder.external_final = Some(records);
                    }
                }
                Ok(records) => {
                    let results = records
                        .chunks_exact(session.recorder.eval.episodes)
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
fn send(link: &EvalLink, session: &Session, request: &Request) -> Result<(), TrainError> {
    let scoring = Scoring {
        spec: &session.spec,
        eval: &session.recorder.eval,
        tasks: &session.tasks,
        policy: &session.trainer.agent.policy,
    };
    link.send(request, &scoring).map_err(TrainError::Io)
}
