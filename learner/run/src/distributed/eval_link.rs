//! The learner's end of an external env's evaluation services: policies out on
//! `hiu/eval_requests`, episodes back on `hiu/eval_results`, checked like any other input and
//! taken only from the evaluator process the launcher runs. A training's evaluations
//! (`external_eval.rs`) and `hiu eval` of a finished run (`evaluate_external.rs`) both use it.

use hiu_shared::policy::PolicyNet;
use hiu_shared::wire::{
    evaluator_node_name, EvalRequestHeader, EvalResultHeader, LearnerEvalPorts, Transport,
    EVAL_EPISODE_VALUES, MAX_EVAL_TASKS, WIRE_FORMAT,
};
use hiu_shared::EnvSpec;
use iceoryx2::node::Node;
use iceoryx2::prelude::ipc;
use iceoryx2::service::header::payload_header::PayloadHeader;

use crate::eval::{episodes_from_wire, scored_policy, EpisodeRecord, EvalSpec};
use hiu_algo::tasks::TaskMap;

/// What one request asks for: these weights, scored over `episodes` episodes per task.
pub struct Request<'a> {
    pub params: &'a [f32],
    pub iteration: u64,
    pub grad_steps: u64,
    pub request_id: u64,
    pub episodes: usize,
}

/// The run a request's episodes are scored for: its env, protocol and tasks.
pub struct Scoring<'a> {
    pub spec: &'a EnvSpec,
    pub eval: &'a EvalSpec,
    pub tasks: &'a TaskMap,
    pub policy: &'a PolicyNet,
}

/// One result that arrived: its header, and its episodes (task by task, env order) if it is
/// well-formed, has the episodes its request asked for and comes from the run's evaluator.
pub struct Answer {
    pub header: EvalResultHeader,
    pub episodes: Result<Vec<EpisodeRecord>, String>,
}

pub struct EvalLink {
    ports: LearnerEvalPorts,
    transport: Transport,
    /// The pid of the evaluator the launcher runs (none between a crash and its restart):
    /// scores from any other process (a second evaluator, a buggy actor) are refused.
    evaluator: Option<u32>,
    /// That evaluator's iceoryx2 node id, once one of its results has arrived.
    evaluator_node: Option<u128>,
}

impl EvalLink {
    /// Creates the request and result services for policies of `param_count` weights.
    pub fn open(
        transport: &Transport,
        node: &Node<ipc::Service>,
        param_count: usize,
    ) -> Result<Self, String> {
        Ok(EvalLink {
            ports: transport.learner_eval_ports(node, param_count)?,
            transport: transport.clone(),
            evaluator: None,
            evaluator_node: None,
        })
    }

    /// Follows the launcher's evaluator (`pid`, after a start or a restart).
    pub fn set_evaluator(&mut self, pid: Option<u32>) {
        if pid != self.evaluator {
            self.evaluator = pid;
            self.evaluator_node = None;
        }
    }

    /// Sends `request`, to be scored as `scoring` says.
    pub fn send(&self, request: &Request, scoring: &Scoring) -> Result<(), String> {
        let mut header = EvalRequestHeader {
            format: WIRE_FORMAT,
            n_tasks: scoring.spec.n_tasks() as u32,
            episodes: request.episodes as u32,
            horizon: scoring.eval.horizon as u32,
            iteration: request.iteration,
            grad_steps: request.grad_steps,
            request_id: request.request_id,
            param_count: request.params.len() as u64,
            seed: scoring.eval.seed,
            ignore_done: scoring.eval.ignore_done as u64,
            policy_of_task: [0; MAX_EVAL_TASKS],
        };
        for column in 0..scoring.spec.n_tasks() {
            header.policy_of_task[column] =
                scored_policy(scoring.tasks, scoring.policy, column) as u32;
        }
        let failed = |e: &dyn std::fmt::Debug| format!("cannot send an evaluation request: {e:?}");
        let sample = self
            .ports
            .requests
            .loan_slice_uninit(request.params.len())
            .map_err(|e| failed(&e))?;
        let mut sample = sample.write_from_slice(request.params);
        *sample.user_header_mut() = header;
        sample.send().map_err(|e| failed(&e))?;
        Ok(())
    }

    /// The next result that arrived, if any, checked against the `episodes` per task its
    /// request asked for (by request id) and the run's `spec` and `horizon`.
    pub fn receive(
        &mut self,
        spec: &EnvSpec,
        horizon: usize,
        episodes: impl Fn(u64) -> usize,
    ) -> Result<Option<Answer>, String> {
        let sample = match self.ports.results.receive() {
            Ok(Some(sample)) => sample,
            Ok(None) => return Ok(None),
            Err(e) => return Err(format!("receiving evaluation results failed: {e:?}")),
        };
        let header = *sample.user_header();
        let sender = sample.header().node_id().value();
        let expected = episodes(header.request_id);
        let episodes = episodes_of(&header, sample.payload(), spec, horizon, expected)
            .and_then(|records| self.check_sender_is_the_evaluator(sender).map(|()| records));
        Ok(Some(Answer { header, episodes }))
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
}

/// The episodes a result carries (task by task, env order), if it is well-formed and has the
/// `episodes` per task of the request it answers.
fn episodes_of(
    header: &EvalResultHeader,
    values: &[f64],
    spec: &EnvSpec,
    horizon: usize,
    episodes: usize,
) -> Result<Vec<EpisodeRecord>, String> {
    let tasks = spec.n_tasks();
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
        let task_records = episodes_from_wire(values, horizon)
            .map_err(|why| format!("task {}: {why}", spec.task_names[task]))?;
        records.extend(task_records);
    }
    Ok(records)
}
