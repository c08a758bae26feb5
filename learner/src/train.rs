//! The in-process training loop of the paper: one env step, then one gradient step, with an
//! evaluation (docs/evaluation.md) before training and after every iteration.

use std::path::{Path, PathBuf};

use hiu_actor::{evaluate, Actor, EvalSpec};
use hiu_envs::{Env, Navigation2D};
use hiu_shared::policy::{Composition, PolicyNet};
use hiu_shared::EnvSpec;

use crate::config::{Algo, Config, ConfigError};
pub use crate::run_log::Display;
use crate::session::Session;

/// Constant mixed into the run seed for the evaluation start states.
const EVAL_SEED_SALT: u64 = 0x5EED_E7A1;

/// What went wrong in a run that could not go on (or start).
#[derive(Debug)]
pub enum TrainError {
    Config(ConfigError),
    Io(String),
}

impl std::fmt::Display for TrainError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TrainError::Config(e) => write!(f, "{e}"),
            TrainError::Io(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for TrainError {}

impl From<ConfigError> for TrainError {
    fn from(e: ConfigError) -> Self {
        TrainError::Config(e)
    }
}

pub(crate) fn io_error(what: &str, path: &Path, e: std::io::Error) -> TrainError {
    TrainError::Io(format!("cannot {what} {}: {e}", path.display()))
}

/// The learner's view of the env tasks: which policy and reward column each task uses.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TaskMap {
    /// Per learner task, the env reward/done column it learns from.
    pub columns: Vec<usize>,
    /// Per learner task, its label in progress.csv (`task_0`, ..., `compound`).
    pub labels: Vec<String>,
}

/// The progress.csv label of env task `column`.
pub fn task_label(spec: &EnvSpec, column: usize) -> String {
    if column == spec.compound_index() {
        "compound".to_string()
    } else {
        format!("task_{column}")
    }
}

/// The policy network an algorithm trains on `spec`, and its task map.
pub fn build_policy(config: &Config, spec: &EnvSpec) -> Result<(PolicyNet, TaskMap), ConfigError> {
    let k = spec.n_composable();
    let (n_composable, composition, columns) = match config.run.algo {
        Algo::HiuSac1 => (
            k,
            Some(Composition::WeightedSum),
            (0..spec.n_tasks()).collect(),
        ),
        Algo::HiuSac2 => (k, Some(Composition::Product), (0..spec.n_tasks()).collect()),
        Algo::Sac => (
            0,
            None,
            vec![resolve_task(config.run.task.as_deref(), spec)?],
        ),
    };
    let policy = PolicyNet::new(
        spec.obs_dim,
        spec.action_dim(),
        config.network.hidden,
        n_composable,
        composition,
    )
    .map_err(ConfigError)?;
    let labels = columns.iter().map(|&c| task_label(spec, c)).collect();
    Ok((policy, TaskMap { columns, labels }))
}

/// SAC's task: an env task name or index; the compound task when not given.
fn resolve_task(task: Option<&str>, spec: &EnvSpec) -> Result<usize, ConfigError> {
    let Some(task) = task else {
        return Ok(spec.compound_index());
    };
    if let Some(i) = spec.task_names.iter().position(|n| n == task) {
        return Ok(i);
    }
    match task.parse::<usize>() {
        Ok(i) if i < spec.n_tasks() => Ok(i),
        _ => Err(ConfigError(format!(
            "task = \"{task}\": must be one of {} or an index 0..={} (the last is the compound task)",
            spec.task_names.join(", "),
            spec.compound_index()
        ))),
    }
}

/// The evaluation protocol (docs/evaluation.md) of `config` with `episodes` rollouts per task. The
/// start states depend only on the run seed, so `hiu eval` reproduces a run's own evaluations.
pub fn eval_spec(config: &Config, episodes: usize) -> EvalSpec {
    EvalSpec {
        episodes,
        horizon: config.eval.horizon,
        ignore_done: config.eval.ignore_done,
        seed: config.run.seed ^ EVAL_SEED_SALT,
    }
}

/// Evaluates every env task, in env order (composable tasks, then compound): each task's own
/// policy on its reward; for SAC its one policy plays every reward column, so all columns stay
/// comparable across methods.
pub fn evaluate_tasks(
    env: &mut dyn hiu_envs::Env,
    policy: &PolicyNet,
    params: &[f32],
    tasks: &TaskMap,
    eval: &EvalSpec,
) -> Vec<hiu_actor::EvalResult> {
    (0..env.spec().n_tasks())
        .map(|column| {
            let task = tasks
                .columns
                .iter()
                .position(|&c| c == column)
                .unwrap_or(policy.behaviour_task());
            evaluate(env, policy, params, task, column, eval)
        })
        .collect()
}

/// What a finished run measured.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainOutcome {
    pub run_dir: PathBuf,
    /// Per evaluation (row 0 before training), the mean return of every env task
    /// in env order (composable tasks, then compound).
    pub evaluations: Vec<Vec<f64>>,
    pub env_steps: u64,
    pub grad_steps: u64,
}

/// Trains per `config` into `run_dir` (created; must not hold a previous run): with
/// `actors.count` actor processes, or, with none, stepping the env in this process.
pub fn train(
    config: &Config,
    run_dir: &Path,
    display: Display,
) -> Result<TrainOutcome, TrainError> {
    if config.actors.count == 0 {
        train_in_process(config, run_dir, display)
    } else {
        crate::distributed::train_with_actors(config, run_dir, display)
    }
}

/// The paper's loop in one process: one env step, then `gradient_steps_per_env_step`
/// gradient steps. Deterministic for a seed.
fn train_in_process(
    config: &Config,
    run_dir: &Path,
    display: Display,
) -> Result<TrainOutcome, TrainError> {
    let session = Session::create(config, run_dir, display)?;
    let actor = in_process_actor(&session)?;
    run_until_done_or_stopped(session, actor)
}

/// Runs the in-process loop to its end or, on Ctrl-C/SIGTERM, to the next env step, where it
/// writes a checkpoint to resume from; then saves the results.
fn run_until_done_or_stopped(
    mut session: Session,
    mut actor: Actor,
) -> Result<TrainOutcome, TrainError> {
    crate::stop_signal::install();
    let done = run_in_process(&mut session, &mut actor, |_| {
        crate::stop_signal::requested()
    })?;
    if !done {
        let path = session.checkpoint(&[actor.state()])?;
        let line = format!(
            "stopped by a signal after {} env steps: checkpoint {}; continue with hiu train --resume {}",
            session.env_steps,
            path.display(),
            session.run_dir.display()
        );
        session.log(&line);
    }
    session.finish()
}

/// Continues the run in `run_dir` from its newest intact checkpoint to its end, in the run's
/// mode. In-process, progress.csv, the counters and (with the checkpoint's replay buffer and
/// actor) every number come out as in an uninterrupted run; with actor processes the actors
/// start new episodes.
pub fn resume(run_dir: &Path, display: Display) -> Result<TrainOutcome, TrainError> {
    let (mut session, actors) = Session::resume(run_dir, display)?;
    if session.config.actors.count > 0 {
        // Remote actors start new episodes; the learner's state continues exactly.
        return crate::distributed::run_with_actors(session);
    }
    let mut actor = in_process_actor(&session)?;
    match actors.first() {
        Some(state) => actor
            .restore(state)
            .map_err(|e| TrainError::Io(format!("cannot restore the actor: {e}")))?,
        None => session.log("the checkpoint holds no actor: the actor starts a new episode"),
    }
    run_until_done_or_stopped(session, actor)
}

/// The env training episodes run in: `name` (the run's env, or an actor's `--env`), truncated
/// after `env.train_episode_length` steps, started anywhere in its box with `env.uniform_start`
/// (Navigation2D only: the config refuses it for other envs, and an actor's other `--env` is
/// built as usual, for the learner to reject by its spec).
pub fn make_train_env(config: &Config, name: &str) -> Result<Box<dyn Env>, ConfigError> {
    let length = config.env.train_episode_length;
    if config.env.uniform_start && name == Navigation2D::ID {
        return Ok(Box::new(Navigation2D::new(length).with_uniform_start()));
    }
    config.env.make_named(name, Some(length))
}

/// The actor of the in-process loop, fresh from the session's actor seed.
pub fn in_process_actor(session: &Session) -> Result<Actor, TrainError> {
    let config = &session.config;
    let policy = session.agent.policy.clone();
    let env = make_train_env(config, &config.env.name)?;
    let done_column = session.tasks.columns[policy.behaviour_task()];
    Ok(Actor::new(env, policy, done_column, session.actor_seed))
}

/// The paper's loop from wherever `session` and `actor` stand: an env step, then the gradient
/// steps; an evaluation and, when due, a checkpoint at each iteration's end. Returns true when
/// the run is complete, false when `stop` (asked after every env step) ended it early; the
/// caller may then write a checkpoint (`session.checkpoint(&[actor.state()])`) to resume from.
pub fn run_in_process(
    session: &mut Session,
    actor: &mut Actor,
    mut stop: impl FnMut(&Session) -> bool,
) -> Result<bool, TrainError> {
    let (iterations, steps) = (
        session.config.train.iterations,
        session.config.train.steps_per_iteration,
    );
    let gradient_steps = session.config.train.gradient_steps_per_env_step;
    let mut record = vec![0.0f32; actor.layout().record_len()];
    while session.iteration < iterations {
        while session.iteration_steps < steps {
            if session.env_steps < session.config.train.random_steps as u64 {
                actor.step_random(&mut record);
            } else {
                actor.step(&session.agent.policy_params, &mut record);
            }
            match session.insert(&record) {
                Ok(()) if session.can_learn() => {
                    for _ in 0..gradient_steps {
                        if let Err(why) = session.gradient_step() {
                            if let Some(state) = session.roll_back(&why)?.first() {
                                actor.restore(state).map_err(|e| {
                                    TrainError::Io(format!("cannot restore the actor: {e}"))
                                })?;
                            }
                            break;
                        }
                    }
                    // At an iteration's last step the checkpoint waits for its evaluation row.
                    if session.iteration_steps < steps && session.checkpoint_due() {
                        session.checkpoint(&[actor.state()])?;
                    }
                }
                Ok(()) => {}
                Err(e) => {
                    let line = format!(
                        "rejected transition after {} env steps: {e}",
                        session.env_steps
                    );
                    session.log(&line);
                }
            }
            if stop(session) {
                return Ok(false);
            }
        }
        session.end_iteration()?;
        if session.checkpoint_due() {
            session.checkpoint(&[actor.state()])?;
        }
    }
    Ok(true)
}
