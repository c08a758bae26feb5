//! The in-process training loop of the paper: one env step, then one gradient step, with a
//! SPEC §6 evaluation before training and after every iteration.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use hiu_actor::{evaluate, Actor, EvalSpec};
use hiu_envs::make_env;
use hiu_shared::policy::{Composition, PolicyNet};
use hiu_shared::{EnvSpec, Rng};

use crate::config::{Algo, Config, ConfigError};
use crate::{Batch, HiuSac, ReplayBuffer};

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

fn io_error(what: &str, path: &Path, e: std::io::Error) -> TrainError {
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

/// How `hiu train` shows progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Display {
    /// Nothing on stdout (the run's train.log still gets every line).
    Quiet,
    /// One line per iteration: for logs and CI.
    Lines,
    /// One line per iteration above a live bar with rates, latest returns, alphas and ETA.
    Bar,
}

impl Display {
    /// A live bar when stdout is a terminal, plain lines otherwise; nothing when `quiet`.
    pub fn for_stdout(quiet: bool) -> Self {
        use std::io::IsTerminal;
        if quiet {
            Display::Quiet
        } else if std::io::stdout().is_terminal() {
            Display::Bar
        } else {
            Display::Lines
        }
    }
}

/// SPEC §6's evaluation protocol of `config` with `episodes` rollouts per task. The start
/// states depend only on the run seed, so `hiu eval` reproduces a run's own evaluations.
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

/// Writes lines to the run's log file and shows them (and the live bar) per `Display`.
struct RunLog {
    file: BufWriter<File>,
    display: Display,
    bar: Option<indicatif::ProgressBar>,
}

impl RunLog {
    fn new(file: File, display: Display, total_env_steps: u64) -> Self {
        let bar = (display == Display::Bar).then(|| {
            let bar = indicatif::ProgressBar::new(total_env_steps);
            let style = indicatif::ProgressStyle::with_template(
                "[{elapsed_precise}] {bar:28} {pos}/{len} env steps, {per_sec}, ETA {eta}\n{msg}",
            )
            .expect("a valid template");
            bar.set_style(style);
            bar
        });
        RunLog {
            file: BufWriter::new(file),
            display,
            bar,
        }
    }

    fn line(&mut self, text: &str) {
        match (&self.bar, self.display) {
            (Some(bar), _) => bar.println(text),
            (None, Display::Lines) => println!("{text}"),
            _ => {}
        }
        // The log is a convenience copy of what was printed; a full disk must not stop training.
        let _ = writeln!(self.file, "{text}").and_then(|_| self.file.flush());
    }

    fn progress(&self, env_steps: u64) {
        if let Some(bar) = &self.bar {
            bar.set_position(env_steps);
        }
    }

    fn status(&self, text: String) {
        if let Some(bar) = &self.bar {
            bar.set_message(text);
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }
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

/// Means of gradient-step statistics over one iteration.
#[derive(Default)]
struct IterationStats {
    steps: usize,
    q_loss: f64,
    policy_loss: f64,
    alpha_loss: f64,
    entropy: Vec<f64>,
}

impl IterationStats {
    fn new(n_tasks: usize) -> Self {
        IterationStats {
            entropy: vec![0.0; n_tasks],
            ..Default::default()
        }
    }

    fn add(&mut self, s: &crate::UpdateStats) {
        self.steps += 1;
        self.q_loss += s.q_loss;
        self.policy_loss += s.policy_loss;
        self.alpha_loss += s.alpha_loss;
        for (e, &x) in self.entropy.iter_mut().zip(&s.entropy) {
            *e += x;
        }
    }

    /// The mean of `sum`, or NaN (an empty CSV cell) before the first gradient step.
    fn mean(&self, sum: f64) -> f64 {
        if self.steps == 0 {
            f64::NAN
        } else {
            sum / self.steps as f64
        }
    }
}

fn cell(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.6}")
    } else {
        String::new()
    }
}

/// Trains per `config` into `run_dir` (created; must not hold a previous run).
pub fn train(
    config: &Config,
    run_dir: &Path,
    display: Display,
) -> Result<TrainOutcome, TrainError> {
    config.validate()?;
    let spec = make_env(&config.env.name, None)
        .map_err(|e| ConfigError(format!("env.name: {e}")))?
        .spec()
        .clone();
    let (policy, tasks) = build_policy(config, &spec)?;

    if run_dir.join("progress.csv").exists() {
        return Err(TrainError::Io(format!(
            "{} already holds a run (progress.csv exists): choose another --run-dir",
            run_dir.display()
        )));
    }
    fs::create_dir_all(run_dir).map_err(|e| io_error("create run dir", run_dir, e))?;
    let mut resolved = config.clone();
    resolved.run.version = Some(env!("CARGO_PKG_VERSION").to_string());
    let config_path = run_dir.join("config.toml");
    fs::write(&config_path, resolved.to_toml()).map_err(|e| io_error("write", &config_path, e))?;
    let log_path = run_dir.join("train.log");
    let log_file = File::create(&log_path).map_err(|e| io_error("create", &log_path, e))?;
    let mut log = RunLog::new(log_file, display, config.total_env_steps() as u64);
    let csv_path = run_dir.join("progress.csv");
    let csv_file = File::create(&csv_path).map_err(|e| io_error("create", &csv_path, e))?;
    let mut csv = BufWriter::new(csv_file);

    // Every random stream is forked from the run seed in a fixed order.
    let mut seeds = Rng::new(config.run.seed);
    let mut agent = HiuSac::<f32>::new(
        policy.clone(),
        config.train.batch_size,
        config.sac.clone(),
        &mut seeds,
    );
    agent.set_lanes(config.train.learner_threads);
    let mut actor = Actor::new(
        make_env(&config.env.name, Some(config.env.train_episode_length))
            .map_err(|e| ConfigError(e.to_string()))?,
        policy.clone(),
        tasks.columns[policy.behaviour_task()],
        seeds.next_u64(),
    );
    let mut replay_rng = seeds.fork();
    let eval = eval_spec(config, config.eval.episodes);
    let mut eval_env = make_env(&config.env.name, Some(config.eval.horizon))
        .map_err(|e| ConfigError(e.to_string()))?;

    let layout = actor.layout();
    let mut replay = ReplayBuffer::new(layout, config.train.replay_capacity);
    let mut batch = Batch::<f32>::new(
        config.train.batch_size,
        spec.obs_dim,
        spec.action_dim(),
        tasks.columns.len(),
    );
    let mut record = vec![0.0f32; layout.record_len()];

    let header = progress_header(&spec, &tasks);
    writeln!(csv, "{header}").map_err(|e| io_error("write", &csv_path, e))?;
    log.line(&format!(
        "training {} on {} (seed {}), {} iterations x {} env steps, run dir {}",
        config.run.algo.name(),
        spec.id,
        config.run.seed,
        config.train.iterations,
        config.train.steps_per_iteration,
        run_dir.display()
    ));

    let evaluate_all = |agent: &HiuSac<f32>, eval_env: &mut dyn hiu_envs::Env| -> Vec<f64> {
        evaluate_tasks(eval_env, &agent.policy, &agent.policy_params, &tasks, &eval)
            .iter()
            .map(|r| r.mean)
            .collect()
    };

    let start = Instant::now();
    let (mut env_steps, mut grad_steps) = (0u64, 0u64);
    let mut evaluations = vec![evaluate_all(&agent, eval_env.as_mut())];
    let stats0 = IterationStats::new(tasks.columns.len());
    let row = progress_row(
        0,
        env_steps,
        grad_steps,
        start.elapsed().as_secs_f64(),
        &evaluations[0],
        &agent,
        &stats0,
    );
    writeln!(csv, "{row}")
        .and_then(|_| csv.flush())
        .map_err(|e| io_error("write", &csv_path, e))?;
    log.line(&summary_line(
        0,
        config,
        env_steps,
        grad_steps,
        &evaluations[0],
        &spec,
        start.elapsed().as_secs_f64(),
    ));

    for iteration in 1..=config.train.iterations {
        let mut stats = IterationStats::new(tasks.columns.len());
        for _ in 0..config.train.steps_per_iteration {
            actor.step(&agent.policy_params, &mut record);
            env_steps += 1;
            if env_steps % 64 == 0 {
                log.progress(env_steps);
            }
            if let Err(e) = replay.insert(&record) {
                log.line(&format!("rejected transition at env step {env_steps}: {e}"));
                continue;
            }
            if replay.len() > config.train.batch_size {
                for _ in 0..config.train.gradient_steps_per_env_step {
                    replay.sample(&mut replay_rng, &tasks.columns, &mut batch);
                    agent.update(&batch);
                    grad_steps += 1;
                    stats.add(&agent.stats);
                }
            }
        }
        let returns = evaluate_all(&agent, eval_env.as_mut());
        let wall = start.elapsed().as_secs_f64();
        let row = progress_row(
            iteration, env_steps, grad_steps, wall, &returns, &agent, &stats,
        );
        writeln!(csv, "{row}")
            .and_then(|_| csv.flush())
            .map_err(|e| io_error("write", &csv_path, e))?;
        log.line(&summary_line(
            iteration, config, env_steps, grad_steps, &returns, &spec, wall,
        ));
        log.progress(env_steps);
        log.status(status_line(
            &returns, &spec, &agent, &tasks, grad_steps, wall,
        ));
        evaluations.push(returns);
    }
    log.finish();
    let policy_path = run_dir.join(crate::policy_file::POLICY_FILE);
    crate::policy_file::save_policy(&policy_path, &agent.policy, &agent.policy_params)
        .map_err(TrainError::Io)?;
    // A picture is a convenience: a missing font must not fail a finished run.
    let curves = run_dir.join("plots").join("learning_curves.png");
    if let Err(e) = crate::curves::plot_learning_curves(&[run_dir.to_path_buf()], &curves) {
        log.line(&format!("no learning-curve plot: {e}"));
    }
    log.line(&format!("done: results in {}", run_dir.display()));
    Ok(TrainOutcome {
        run_dir: run_dir.to_path_buf(),
        evaluations,
        env_steps,
        grad_steps,
    })
}

fn progress_header(spec: &EnvSpec, tasks: &TaskMap) -> String {
    let mut cols: Vec<String> = ["iteration", "env_steps", "grad_steps", "wall_s"]
        .map(String::from)
        .to_vec();
    cols.push("return_compound".into());
    cols.extend((0..spec.n_composable()).map(|k| format!("return_task_{k}")));
    cols.extend(tasks.labels.iter().map(|l| format!("alpha_{l}")));
    cols.extend(tasks.labels.iter().map(|l| format!("entropy_{l}")));
    cols.extend(["loss_q", "loss_policy", "loss_alpha"].map(String::from));
    cols.join(",")
}

fn progress_row(
    iteration: usize,
    env_steps: u64,
    grad_steps: u64,
    wall_s: f64,
    returns: &[f64],
    agent: &HiuSac<f32>,
    stats: &IterationStats,
) -> String {
    let compound = returns.len() - 1;
    let mut cells = vec![
        iteration.to_string(),
        env_steps.to_string(),
        grad_steps.to_string(),
        format!("{wall_s:.3}"),
    ];
    cells.push(cell(returns[compound]));
    cells.extend(returns[..compound].iter().map(|&r| cell(r)));
    cells.extend((0..agent.n_tasks()).map(|j| cell(agent.alpha(j) as f64)));
    cells.extend(stats.entropy.iter().map(|&e| cell(stats.mean(e))));
    cells.extend([stats.q_loss, stats.policy_loss, stats.alpha_loss].map(|x| cell(stats.mean(x))));
    cells.join(",")
}

/// The live bar's second line: latest returns, temperatures, gradient-step rate.
fn status_line(
    returns: &[f64],
    spec: &EnvSpec,
    agent: &HiuSac<f32>,
    tasks: &TaskMap,
    grad_steps: u64,
    wall: f64,
) -> String {
    let per_task: Vec<String> = spec
        .task_names
        .iter()
        .zip(returns)
        .map(|(n, r)| format!("{n} {r:.1}"))
        .collect();
    let alphas: Vec<String> = tasks
        .labels
        .iter()
        .enumerate()
        .map(|(j, l)| format!("{l} {:.3}", agent.alpha(j)))
        .collect();
    format!(
        "returns: {} | alpha: {} | {:.0} grad steps/s",
        per_task.join(", "),
        alphas.join(", "),
        grad_steps as f64 / wall.max(1e-9)
    )
}

fn summary_line(
    iteration: usize,
    config: &Config,
    env_steps: u64,
    grad_steps: u64,
    returns: &[f64],
    spec: &EnvSpec,
    wall: f64,
) -> String {
    let per_task: Vec<String> = spec
        .task_names
        .iter()
        .zip(returns)
        .map(|(name, r)| format!("{name} {r:.1}"))
        .collect();
    format!(
        "iter {iteration:>4}/{} env {env_steps:>8} grad {grad_steps:>8} | {} | {:.0} grad steps/s",
        config.train.iterations,
        per_task.join("  "),
        grad_steps as f64 / wall.max(1e-9)
    )
}
