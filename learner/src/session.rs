//! The learner's side of a run, whatever feeds it: the run folder and its files, the agent,
//! the replay buffer, the counters, and the evaluation after every iteration.
//!
//! The in-process loop (`train`) and the multi-process learner both drive a `Session`: they
//! insert transitions, take gradient steps, and close iterations.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use hiu_actor::EvalSpec;
use hiu_envs::{make_env, Env};
use hiu_shared::{EnvSpec, Rng};

use crate::config::{Config, ConfigError};
use crate::progress::{
    progress_header, progress_row, status_line, summary_line, DataCounters, IterationStats,
};
use crate::replay::InvalidTransition;
use crate::run_log::{Display, RunLog};
use crate::train::{
    build_policy, eval_spec, evaluate_tasks, io_error, TaskMap, TrainError, TrainOutcome,
};
use crate::{Batch, HiuSac, ReplayBuffer};

pub struct Session {
    pub config: Config,
    pub spec: EnvSpec,
    pub tasks: TaskMap,
    pub agent: HiuSac<f32>,
    pub replay: ReplayBuffer,
    /// The seed of the in-process actor, forked from the run seed between the agent's and the
    /// replay's streams.
    pub actor_seed: u64,
    pub run_dir: PathBuf,
    /// Transitions inserted into the replay buffer.
    pub env_steps: u64,
    pub grad_steps: u64,
    /// Iterations closed so far (row 0 of progress.csv is the evaluation before training).
    pub iteration: usize,
    pub data: DataCounters,
    replay_rng: Rng,
    batch: Batch<f32>,
    eval: EvalSpec,
    eval_env: Box<dyn Env>,
    log: RunLog,
    csv: BufWriter<File>,
    csv_path: PathBuf,
    start: Instant,
    stats: IterationStats,
    evaluations: Vec<Vec<f64>>,
}

impl Session {
    /// Validates `config`, creates `run_dir` (which must not hold a previous run) with its
    /// resolved config, log and progress.csv, and evaluates the untrained policies (row 0).
    pub fn create(
        config: &Config,
        run_dir: &Path,
        display: Display,
    ) -> Result<Session, TrainError> {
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
        fs::write(&config_path, resolved.to_toml())
            .map_err(|e| io_error("write", &config_path, e))?;
        let log_path = run_dir.join("train.log");
        let log_file = File::create(&log_path).map_err(|e| io_error("create", &log_path, e))?;
        let log = RunLog::new(log_file, display, config.total_env_steps() as u64);
        let csv_path = run_dir.join("progress.csv");
        let csv_file = File::create(&csv_path).map_err(|e| io_error("create", &csv_path, e))?;

        // Every random stream is forked from the run seed in a fixed order.
        let mut seeds = Rng::new(config.run.seed);
        let mut agent = HiuSac::<f32>::new(
            policy,
            config.train.batch_size,
            config.sac.clone(),
            &mut seeds,
        );
        agent.set_lanes(config.train.learner_threads);
        let actor_seed = seeds.next_u64();
        let replay_rng = seeds.fork();
        let eval_env = make_env(&config.env.name, Some(config.eval.horizon))
            .map_err(|e| ConfigError(e.to_string()))?;
        let layout = hiu_shared::transition::TransitionLayout::new(
            spec.obs_dim,
            spec.action_dim(),
            spec.n_tasks(),
        );
        let mut session = Session {
            replay: ReplayBuffer::new(layout, config.train.replay_capacity),
            batch: Batch::new(
                config.train.batch_size,
                spec.obs_dim,
                spec.action_dim(),
                tasks.columns.len(),
            ),
            eval: eval_spec(config, config.eval.episodes),
            stats: IterationStats::new(tasks.columns.len()),
            config: config.clone(),
            run_dir: run_dir.to_path_buf(),
            csv: BufWriter::new(csv_file),
            csv_path,
            start: Instant::now(),
            env_steps: 0,
            grad_steps: 0,
            iteration: 0,
            data: DataCounters::default(),
            evaluations: Vec::new(),
            spec,
            tasks,
            agent,
            actor_seed,
            replay_rng,
            eval_env,
            log,
        };
        let header = progress_header(&session.spec, &session.tasks);
        session.write_csv_line(&header)?;
        session.log(&format!(
            "training {} on {} (seed {}), {} iterations x {} env steps, run dir {}",
            config.run.algo.name(),
            session.spec.id,
            config.run.seed,
            config.train.iterations,
            config.train.steps_per_iteration,
            run_dir.display()
        ));
        session.start = Instant::now();
        session.evaluate_and_record()?;
        Ok(session)
    }

    /// Writes a line to train.log and shows it per the run's display.
    pub fn log(&mut self, text: &str) {
        self.log.line(text);
    }

    /// Inserts one transition record (the env's `TransitionLayout`); a refused one is counted
    /// and leaves the replay untouched.
    pub fn insert(&mut self, record: &[f32]) -> Result<(), InvalidTransition> {
        if let Err(e) = self.replay.insert(record) {
            self.data.transitions_rejected += 1;
            return Err(e);
        }
        self.env_steps += 1;
        if self.env_steps % 64 == 0 {
            self.log.progress(self.env_steps);
        }
        Ok(())
    }

    /// Whether the replay holds enough transitions for a gradient step (more than one batch).
    pub fn can_learn(&self) -> bool {
        self.replay.len() > self.config.train.batch_size
    }

    /// One HIU-SAC gradient step on a uniformly sampled mini-batch.
    pub fn gradient_step(&mut self) {
        self.replay
            .sample(&mut self.replay_rng, &self.tasks.columns, &mut self.batch);
        self.agent.update(&self.batch);
        self.grad_steps += 1;
        self.stats.add(&self.agent.stats);
    }

    /// Closes an iteration: evaluates every task and appends its progress.csv row.
    pub fn end_iteration(&mut self) -> Result<(), TrainError> {
        self.iteration += 1;
        self.evaluate_and_record()
    }

    fn evaluate_and_record(&mut self) -> Result<(), TrainError> {
        let returns: Vec<f64> = evaluate_tasks(
            self.eval_env.as_mut(),
            &self.agent.policy,
            &self.agent.policy_params,
            &self.tasks,
            &self.eval,
        )
        .iter()
        .map(|r| r.mean)
        .collect();
        let wall = self.start.elapsed().as_secs_f64();
        let row = progress_row(
            self.iteration,
            self.env_steps,
            self.grad_steps,
            wall,
            &returns,
            &self.agent,
            &self.stats,
            &self.data,
        );
        self.write_csv_line(&row)?;
        let summary = summary_line(
            self.iteration,
            &self.config,
            self.env_steps,
            self.grad_steps,
            &returns,
            &self.spec,
            wall,
        );
        self.log.line(&summary);
        self.log.progress(self.env_steps);
        self.log.status(status_line(
            &returns,
            &self.spec,
            &self.agent,
            &self.tasks,
            self.grad_steps,
            wall,
        ));
        self.stats = IterationStats::new(self.tasks.columns.len());
        if let Some(b) = &mut self.data.batches {
            b.reset_lag();
        }
        self.evaluations.push(returns);
        Ok(())
    }

    fn write_csv_line(&mut self, line: &str) -> Result<(), TrainError> {
        writeln!(self.csv, "{line}")
            .and_then(|_| self.csv.flush())
            .map_err(|e| io_error("write", &self.csv_path, e))
    }

    /// Saves the final policy and the learning-curve plot.
    pub fn finish(mut self) -> Result<TrainOutcome, TrainError> {
        self.log.finish();
        let policy_path = self.run_dir.join(crate::policy_file::POLICY_FILE);
        crate::policy_file::save_policy(
            &policy_path,
            &self.agent.policy,
            &self.agent.policy_params,
        )
        .map_err(TrainError::Io)?;
        // A picture is a convenience: a missing font must not fail a finished run.
        let curves = self.run_dir.join("plots").join("learning_curves.png");
        if let Err(e) = crate::curves::plot_learning_curves(&[self.run_dir.clone()], &curves) {
            self.log.line(&format!("no learning-curve plot: {e}"));
        }
        let done = format!("done: results in {}", self.run_dir.display());
        self.log.line(&done);
        Ok(TrainOutcome {
            run_dir: self.run_dir,
            evaluations: self.evaluations,
            env_steps: self.env_steps,
            grad_steps: self.grad_steps,
        })
    }
}
