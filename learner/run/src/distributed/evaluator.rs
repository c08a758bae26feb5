//! The evaluator process of an external env's run (`hiu actor --evaluate`): it takes each
//! policy the learner sends, runs the run's evaluation protocol (docs/evaluation.md) on its own
//! env, and sends the episodes back (the learner scores them). The Python actor has the same
//! role, for envs in Python.

use std::collections::BTreeSet;
use std::path::Path;
use std::time::{Duration, Instant};

use hiu_envs::Env;
use hiu_shared::policy::PolicyNet;
use hiu_shared::wire::{
    evaluator_node_name, EvalRequestHeader, EvalResultHeader, EvaluatorPorts, Transport,
    LEARNER_NODE, WIRE_FORMAT,
};

use crate::error::TrainError;
use crate::eval::{episodes_to_wire, evaluate_episodes, EpisodeRecord, EvalSpec};
use hiu_algo::tasks::build_policy;
use hiu_config::{Config, ConfigError};

/// How often an idle evaluator looks whether the learner is still there.
const LEARNER_CHECK_EVERY: Duration = Duration::from_millis(500);

/// Evaluates the policies the learner of the run in `run_dir` sends, on env `env_name` (the
/// run's when `None`), until the learner is gone or the process is asked to stop. Returns the
/// number of evaluations sent.
pub fn run_evaluator(
    run_dir: &Path,
    env_name: Option<&str>,
    log: &mut dyn FnMut(&str),
) -> Result<u64, TrainError> {
    let config = Config::load(&run_dir.join("config.toml"))?;
    if !config.env.external {
        return Err(TrainError::Io(format!(
            "--evaluate: the run's env {} is not external (env.external): its learner evaluates \
             it itself",
            config.env.name
        )));
    }
    let name = env_name.unwrap_or(&config.env.name);
    let (mut env, policy) = env_and_policy(&config, name)?;
    let spec = env.spec().clone();
    let pid = std::process::id();
    let transport = Transport::await_run(run_dir).map_err(TrainError::Io)?;
    let node = transport
        .node(&evaluator_node_name(pid))
        .map_err(TrainError::Io)?;
    // Results hold the largest request the run makes: its final evaluation's, or an iteration's.
    let max_episodes = config.eval.episodes.max(config.eval.final_episodes);
    let ports = transport
        .evaluator_ports(&node, spec.n_tasks(), max_episodes)
        .map_err(TrainError::Io)?;
    log(&format!(
        "evaluator (pid {pid}) on {name}, run {}",
        run_dir.display()
    ));
    // Followed by its unique id: a learner started after this one died is not this run's.
    let learner = transport.live_node_id(LEARNER_NODE);
    let mut answered = BTreeSet::new();
    let mut last_check = Instant::now();
    while node.wait(Duration::ZERO).is_ok() {
        let sample = match ports.requests.receive() {
            Ok(Some(sample)) => sample,
            Ok(None) => {
                if last_check.elapsed() >= LEARNER_CHECK_EVERY {
                    last_check = Instant::now();
                    if !learner.is_some_and(|id| transport.node_is_alive(id)) {
                        log("the learner is gone: stopping");
                        break;
                    }
                }
                std::thread::sleep(Duration::from_millis(1));
                continue;
            }
            Err(e) => return Err(TrainError::Io(format!("receiving requests failed: {e:?}"))),
        };
        let request = *sample.user_header();
        if answered.contains(&request.request_id) {
            continue;
        }
        match check_request(
            &request,
            sample.payload().len(),
            &spec,
            &policy,
            max_episodes,
        ) {
            Ok(()) => {
                let episodes = episodes(env.as_mut(), &policy, sample.payload(), &request);
                send_episodes(&ports, &request, &episodes_to_wire(&episodes))?;
                answered.insert(request.request_id);
                log(&answered_line(&request, &episodes));
            }
            Err(why) => log(&format!(
                "ignored the request for iteration {}: {why}",
                request.iteration
            )),
        }
    }
    Ok(answered.len() as u64)
}

/// The env `name` with the run's evaluation horizon, checked against the run's spec, and the
/// run's policy network.
fn env_and_policy(config: &Config, name: &str) -> Result<(Box<dyn Env>, PolicyNet), TrainError> {
    let env = config
        .env
        .make_named(name, Some(config.eval.horizon))
        .map_err(|e| ConfigError(format!("--env {name}: {}", e.0)))?;
    let run_spec = config.env.spec()?;
    let spec = env.spec().clone();
    if (&spec.id, spec.obs_dim, spec.action_dim(), &spec.task_names)
        != (
            &run_spec.id,
            run_spec.obs_dim,
            run_spec.action_dim(),
            &run_spec.task_names,
        )
    {
        return Err(TrainError::Io(format!(
            "env {name} ({}, {} observations, {} actions, tasks {}) is not the run's ({}, {}, {}, \
             tasks {})",
            spec.id,
            spec.obs_dim,
            spec.action_dim(),
            spec.task_names.join(" "),
            run_spec.id,
            run_spec.obs_dim,
            run_spec.action_dim(),
            run_spec.task_names.join(" ")
        )));
    }
    let (policy, _) = build_policy(config, &spec)?;
    Ok((env, policy))
}

fn check_request(
    request: &EvalRequestHeader,
    values: usize,
    spec: &hiu_shared::EnvSpec,
    policy: &PolicyNet,
    max_episodes: usize,
) -> Result<(), String> {
    if request.format != WIRE_FORMAT {
        return Err(format!("format {}, expected {WIRE_FORMAT}", request.format));
    }
    if request.n_tasks as usize != spec.n_tasks() {
        return Err(format!(
            "{} tasks, the env has {}",
            request.n_tasks,
            spec.n_tasks()
        ));
    }
    if request.param_count as usize != policy.n_params() || values != policy.n_params() {
        return Err(format!(
            "{} parameters ({} sent), the run's policy has {}",
            request.param_count,
            values,
            policy.n_params()
        ));
    }
    let policies = policy.n_tasks();
    if let Some(&p) = request.policy_of_task[..spec.n_tasks()]
        .iter()
        .find(|&&p| p as usize >= policies)
    {
        return Err(format!("policy {p} of {policies}"));
    }
    if request.episodes == 0 || request.horizon == 0 {
        return Err("no episodes or no steps".into());
    }
    if request.episodes as usize > max_episodes {
        return Err(format!(
            "{} episodes, more than the run's config asks for ({max_episodes}, which sized \
             this evaluator's results)",
            request.episodes
        ));
    }
    Ok(())
}

/// Every task's episodes of the request's protocol, task by task (env order).
fn episodes(
    env: &mut dyn Env,
    policy: &PolicyNet,
    params: &[f32],
    request: &EvalRequestHeader,
) -> Vec<EpisodeRecord> {
    let eval = EvalSpec {
        episodes: request.episodes as usize,
        horizon: request.horizon as usize,
        ignore_done: request.ignore_done != 0,
        seed: request.seed,
        sampled: false,
        noise_correlation_steps: 0.0,
    };
    (0..request.n_tasks as usize)
        .flat_map(|column| {
            let task = request.policy_of_task[column] as usize;
            evaluate_episodes(env, policy, params, task, column, &eval)
        })
        .collect()
}

/// The log line of an answered request: each task's mean return.
fn answered_line(request: &EvalRequestHeader, episodes: &[EpisodeRecord]) -> String {
    let means: Vec<String> = episodes
        .chunks_exact(request.episodes as usize)
        .map(|task| format!("{:.1}", EpisodeRecord::summary(task).mean))
        .collect();
    format!(
        "iteration {}, {} episodes per task: {}",
        request.iteration,
        request.episodes,
        means.join(" ")
    )
}

fn send_episodes(
    ports: &EvaluatorPorts,
    request: &EvalRequestHeader,
    values: &[f64],
) -> Result<(), TrainError> {
    let failed = |e: String| TrainError::Io(format!("cannot send the episodes: {e}"));
    let sample = ports
        .results
        .loan_slice_uninit(values.len())
        .map_err(|e| failed(format!("{e:?}")))?;
    let mut sample = sample.write_from_slice(values);
    *sample.user_header_mut() = EvalResultHeader {
        format: WIRE_FORMAT,
        n_tasks: request.n_tasks,
        episodes: request.episodes,
        evaluator_pid: std::process::id(),
        iteration: request.iteration,
        grad_steps: request.grad_steps,
        request_id: request.request_id,
    };
    sample.send().map_err(|e| failed(format!("{e:?}")))?;
    Ok(())
}
