//! The learner's side of a run, whatever feeds it: the run folder and its files, the agent,
//! the replay buffer, the counters, and the evaluation after every iteration.
//!
//! The in-process loop (`train/`) and the multi-process learner (`distributed/`) both drive a
//! `Session`: they insert transitions, take gradient steps and close iterations here, and write
//! checkpoints (`state.rs`), from which `resume.rs` rebuilds the session exactly.

use std::collections::VecDeque;
use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::time::Instant;

use hiu_shared::nn::bf16::Bf16Kernel;
use hiu_shared::pid_lock::PidLock;
use hiu_shared::policy::PolicyNet;
use hiu_shared::transition::TransitionLayout;
use hiu_shared::{EnvSpec, Rng};

use super::board::{ActorDelivery, Board, ClosePoint};
use super::checkpointer::Checkpointer;
use super::error::{io_error, TrainError};
use super::iteration_stats::IterationStats;
use super::memory_check::check_memory;
pub use super::pending::PendingEvaluation;
use super::progress::{
    progress_header, progress_row, status_line, summary_line, DataCounters, RowFacts,
};
use super::progress_file::{ProgressFile, PROGRESS_FILE};
use super::recorder::Recorder;
use super::reuse::{recording_source, reused_nets, take_source};
use super::run_lock::lock_run;
use super::run_log::{Display, RunLog};
use super::trainer::Trainer;
use crate::eval::{eval_spec, evaluate_tasks, EvalResult};
use hiu_algo::batch::Batch;
use hiu_algo::hiusac::HiuSac;
use hiu_algo::replay::{InvalidTransition, RecordLimits, ReplayBuffer};
use hiu_algo::tasks::{nets_of, TaskMap};
use hiu_algo::valid_record::ValidRecord;
use hiu_config::Config;

/// A run in memory: its config and task map, and the three parts of its state that change
/// apart: the trainer (what a gradient step changes), the recorder (what the run writes as it
/// goes) and the checkpointer (when the next checkpoint is due). The loops (`train/`,
/// `distributed/`) decide when an iteration closes and a checkpoint is written; the session
/// carries each out across its parts.
pub struct Session {
    pub config: Config,
    pub spec: EnvSpec,
    pub tasks: TaskMap,
    pub run_dir: PathBuf,
    pub trainer: Trainer,
    pub recorder: Recorder,
    pub checkpointer: Checkpointer,
    /// The run folder's lock (`run_lock.rs`), held for the session's life.
    _lock: PidLock,
}

/// What a session holds open in its run folder, the lock taken before the others were opened.
pub(super) struct RunFiles {
    pub lock: PidLock,
    pub log: RunLog,
    pub progress: ProgressFile,
}

/// Why `run_dir`, which holds a run, takes no new one, and what the user can do instead.
fn occupied(run_dir: &Path) -> String {
    let dir = run_dir.display();
    let holds = format!("{dir} already holds a run (progress.csv exists)");
    match crate::checkpoint::list(&run_dir.join(crate::checkpoint::CHECKPOINTS_DIR)).is_empty() {
        false => format!(
            "{holds}: continue it with hiu train --resume {dir}, or choose another --run-dir"
        ),
        true => format!(
            "{holds} that stopped before its first checkpoint (its train.log says why): \
             delete the folder to start again there, or choose another --run-dir"
        ),
    }
}

/// The log line naming the learner's matrix products.
pub(super) fn products_line(kernel: Option<Bf16Kernel>) -> String {
    match kernel {
        Some(k) => format!(
            "matrix products: {} (bf16 operands, f32 accumulation and results)",
            k.name()
        ),
        None => "matrix products: f32".to_string(),
    }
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
        let (spec, policy, tasks) = nets_of(config)?;
        check_memory(config, &spec, &policy)?;
        let reused = reused_nets(config, &policy)?;
        let config = &recording_source(config, &reused);
        let kernel = config.train.precision.kernel()?;

        let lock = lock_run(run_dir)?;
        if run_dir.join(PROGRESS_FILE).exists() {
            return Err(TrainError::Io(occupied(run_dir)));
        }
        let mut resolved = config.resolved()?;
        resolved.run.version = Some(crate::VERSION.to_string());
        let config_path = run_dir.join("config.toml");
        fs::write(&config_path, resolved.to_toml())
            .map_err(|e| io_error("write", &config_path, e))?;
        let log_path = run_dir.join("train.log");
        let log_file = File::create(&log_path).map_err(|e| io_error("create", &log_path, e))?;
        let log = RunLog::new(log_file, display, config.total_env_steps() as u64);
        let progress = ProgressFile::create(run_dir)?;
        let files = RunFiles {
            lock,
            log,
            progress,
        };
        let mut session = Session::assemble(config, spec, policy, tasks, run_dir, files)?;
        if let Some(line) = take_source(&mut session.trainer.agent, config, &reused) {
            session.log(&line);
        }
        let header = progress_header(&session.spec, &session.tasks);
        session.recorder.progress.append(&header)?;
        if config.run.tensorboard {
            match Board::create(run_dir, &resolved.to_toml()) {
                Ok(board) => session.recorder.board = board,
                Err(warning) => session.recorder.log.warning(&warning),
            }
        }
        session.log(&format!(
            "training {} on {} (seed {}), {} iterations x {} env steps, run dir {}, by hiu {}",
            config.run.algo.name(),
            session.spec.id,
            config.run.seed,
            config.train.iterations,
            config.train.steps_per_iteration,
            run_dir.display(),
            crate::VERSION
        ));
        session.log(&products_line(kernel));
        session.recorder.start = Instant::now();
        session.evaluate_and_record(&[])?;
        Ok(session)
    }

    /// A fresh session of `config` writing to `log` and `progress`: every random stream is forked
    /// from the run seed in a fixed order.
    pub(super) fn assemble(
        config: &Config,
        spec: EnvSpec,
        policy: PolicyNet,
        tasks: TaskMap,
        run_dir: &Path,
        files: RunFiles,
    ) -> Result<Session, TrainError> {
        let RunFiles {
            lock,
            log,
            progress,
        } = files;
        let mut seeds = Rng::new(config.run.seed);
        let mut agent = HiuSac::<f32>::new(
            policy,
            config.train.batch_size,
            config.sac.clone(),
            &mut seeds,
        );
        if config.reuse.as_ref().is_some_and(|r| r.freeze) {
            agent.freeze_composable();
        }
        agent.set_lanes(config.train.learner_threads);
        agent.set_products(config.train.precision.kernel()?);
        let actor_seed = seeds.next_u64();
        let replay_rng = seeds.fork();
        let eval_envs = match config.env.external {
            true => Vec::new(),
            false => (0..config.train.learner_threads)
                .map(|_| config.env.make(Some(config.eval.horizon)))
                .collect::<Result<_, _>>()?,
        };
        let layout = TransitionLayout::of(&spec);
        let mut replay = ReplayBuffer::new(layout, config.train.replay_capacity);
        // The env's bounds where the config leaves them unset (a resumed run's are explicit).
        replay.set_limits(RecordLimits::from(&config.resolved()?.ingress));
        let trainer = Trainer {
            agent,
            replay,
            batch: Batch::new(
                config.train.batch_size,
                spec.obs_dim,
                spec.action_dim(),
                tasks.columns.len(),
            ),
            replay_rng,
            actor_seed,
            env_steps: 0,
            grad_steps: 0,
            iteration: 0,
            iteration_steps: 0,
        };
        let recorder = Recorder {
            log,
            progress,
            board: Board::off(run_dir),
            start: Instant::now(),
            wall_offset: 0.0,
            stats: IterationStats::new(tasks.columns.len()),
            data: DataCounters::new(),
            evaluations: Vec::new(),
            eval: eval_spec(config, config.eval.episodes),
            eval_envs,
            pending: VecDeque::new(),
            external_final: None,
        };
        Ok(Session {
            config: config.clone(),
            spec,
            tasks,
            run_dir: run_dir.to_path_buf(),
            trainer,
            recorder,
            checkpointer: Checkpointer::default(),
            _lock: lock,
        })
    }

    /// Why the networks are unusable, if they are: the first NaN or infinite parameter.
    pub fn non_finite_parameters(&self) -> Option<String> {
        self.trainer.non_finite_parameters()
    }

    /// Writes a line to train.log and shows it per the run's display.
    pub fn log(&mut self, text: &str) {
        self.recorder.log.line(text);
    }

    /// Inserts one transition record (the env's `TransitionLayout`) from the in-process actor;
    /// a refused one is counted and leaves the replay untouched.
    pub fn insert(&mut self, record: &[f32]) -> Result<(), InvalidTransition> {
        match self.trainer.replay.validate(record) {
            Ok(record) => {
                self.insert_valid(record);
                Ok(())
            }
            Err(e) => {
                self.trainer.iteration_steps += 1;
                self.recorder.data.transitions_rejected =
                    self.recorder.data.transitions_rejected.saturating_add(1);
                Err(e)
            }
        }
    }

    /// Inserts one record validated already (with its whole batch, by ingress).
    pub fn insert_valid(&mut self, record: ValidRecord<'_>) {
        self.trainer.insert(record);
        let layout = self.trainer.replay.layout();
        let behaviour = self.tasks.behaviour_column();
        let env_steps = self.trainer.env_steps;
        (self.recorder).add_transition(record.values(), layout, behaviour, env_steps);
    }

    /// Whether the replay holds enough transitions for a gradient step (more than one batch).
    pub fn can_learn(&self) -> bool {
        self.trainer.can_learn()
    }

    /// One HIU-SAC gradient step on a uniformly sampled mini-batch, added to the iteration's
    /// sums. A NaN or infinite loss is an error naming the network (its parameters are then
    /// unusable: see `roll_back`), and the step is not counted.
    pub fn gradient_step(&mut self) -> Result<(), String> {
        self.trainer.gradient_step(&self.tasks)?;
        self.recorder.stats.add(&self.trainer.agent.stats);
        Ok(())
    }

    /// Closes an iteration: evaluates every task and appends its progress.csv row; `actors`
    /// is what each actor process has delivered so far (none in-process).
    pub fn end_iteration(&mut self, actors: &[ActorDelivery]) -> Result<(), TrainError> {
        self.trainer.iteration += 1;
        self.trainer.iteration_steps = 0;
        self.evaluate_and_record(actors)
    }

    /// Evaluates the policies that close an iteration (or, for an external env, queues them for
    /// the evaluator) and starts the next iteration's sums.
    fn evaluate_and_record(&mut self, actors: &[ActorDelivery]) -> Result<(), TrainError> {
        let now = ClosePoint {
            env_steps: self.trainer.env_steps,
            grad_steps: self.trainer.grad_steps,
            wall_s: self.recorder.wall(),
        };
        let fill = self.trainer.replay.len() as f64 / self.trainer.replay.capacity() as f64;
        let board = self.recorder.board.iteration_data(now, fill, actors);
        let facts = RowFacts {
            iteration: self.trainer.iteration,
            env_steps: now.env_steps,
            grad_steps: now.grad_steps,
            wall_s: now.wall_s,
            alphas: (0..self.trainer.agent.n_tasks())
                .map(|j| self.trainer.agent.alpha(j) as f64)
                .collect(),
            stats: std::mem::replace(
                &mut self.recorder.stats,
                IterationStats::new(self.tasks.columns.len()),
            ),
            data: self.recorder.data.clone(),
            board,
        };
        if let Some(b) = &mut self.recorder.data.batches {
            b.reset_lag();
        }
        if self.recorder.eval_envs.is_empty() {
            self.recorder.pending.push_back(PendingEvaluation {
                facts,
                params: self.trainer.agent.policy_params.clone(),
                results: None,
                request_id: 0,
                requested: false,
            });
            return Ok(());
        }
        let agent = &self.trainer.agent;
        let results = evaluate_tasks(
            &mut self.recorder.eval_envs,
            agent.lanes(),
            (&agent.policy, &agent.policy_params),
            &self.tasks,
            &self.recorder.eval,
        );
        self.record(&facts, &results)
    }

    /// The evaluator's scores for request `request_id`: whether they were waited for (a
    /// repeated answer, or one for weights rolled back, is not). Rows complete in order are
    /// written at once.
    pub fn record_external(
        &mut self,
        request_id: u64,
        results: Vec<EvalResult>,
    ) -> Result<bool, TrainError> {
        let waiting = self
            .recorder
            .pending
            .iter_mut()
            .find(|p| p.request_id == request_id && request_id != 0 && p.results.is_none());
        let Some(pending) = waiting else {
            return Ok(false);
        };
        pending.results = Some(results);
        while self
            .recorder
            .pending
            .front()
            .is_some_and(|p| p.results.is_some())
        {
            let done = self.recorder.pending.pop_front().expect("a front entry");
            let results = done.results.expect("complete");
            self.record(&done.facts, &results)?;
        }
        Ok(true)
    }

    /// Writes an iteration's row and log lines.
    fn record(&mut self, facts: &RowFacts, results: &[EvalResult]) -> Result<(), TrainError> {
        let row = progress_row(facts, results);
        self.recorder.progress.append(&row)?;
        if let Err(warning) = self
            .recorder
            .board
            .row(facts, results, &self.spec, &self.tasks)
        {
            self.recorder.log.warning(&warning);
        }
        let summary = summary_line(facts, results, &self.config, &self.spec);
        self.recorder.log.line(&summary);
        self.recorder.log.progress(self.trainer.env_steps);
        let returns: Vec<f64> = results.iter().map(|r| r.mean).collect();
        self.recorder.log.status(status_line(
            &returns,
            &self.spec,
            &self.trainer.agent,
            &self.tasks,
            facts.grad_steps,
            facts.wall_s,
        ));
        self.recorder.evaluations.push(returns);
        Ok(())
    }

    /// Saves the final policy, evaluates it once more if the run is complete and asks for it
    /// (`eval.final_episodes`), and draws the run's `pictures` (which return what to log of the
    /// ones they could not draw).
    pub fn finish(mut self, pictures: RunPictures) -> Result<TrainOutcome, TrainError> {
        self.recorder.log.finish();
        let policy_path = self.run_dir.join(crate::policy_file::POLICY_FILE);
        crate::policy_file::save_policy(
            &policy_path,
            &self.trainer.agent.policy,
            &self.trainer.agent.policy_params,
        )
        .map_err(TrainError::Io)?;
        if self.trainer.iteration >= self.config.train.iterations {
            self.final_evaluation(&policy_path)?;
        }
        for line in pictures(&self) {
            self.recorder.log.line(&line);
        }
        let done = format!("done: results in {}", self.run_dir.display());
        self.recorder.log.line(&done);
        Ok(TrainOutcome {
            run_dir: self.run_dir,
            evaluations: self.recorder.evaluations,
            env_steps: self.trainer.env_steps,
            grad_steps: self.trainer.grad_steps,
        })
    }
}

/// Draws the pictures of a finished run into RUN_DIR/plots and returns a line for each it
/// could not draw. The report crate draws them (`hiu_report::plots::run_end::draw_run_end`);
/// the run only says when.
pub type RunPictures = fn(&Session) -> Vec<String>;

/// Pictures for a run that wants none (tests of the loop itself).
pub fn no_pictures(_: &Session) -> Vec<String> {
    Vec::new()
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
