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

use hiu_envs::Env;
use hiu_shared::nn::bf16::Bf16Kernel;
use hiu_shared::pid_lock::PidLock;
use hiu_shared::policy::PolicyNet;
use hiu_shared::transition::TransitionLayout;
use hiu_shared::{EnvSpec, Rng};

use super::board::{ActorDelivery, Board, ClosePoint};
use super::error::{io_error, TrainError};
use super::iteration_stats::IterationStats;
use super::memory_check::check_memory;
pub use super::pending::PendingEvaluation;
use super::progress::{
    progress_header, progress_row, status_line, summary_line, DataCounters, RowFacts,
};
use super::progress_file::{ProgressFile, PROGRESS_FILE};
use super::reuse::{recording_source, reused_nets, take_source};
use super::run_lock::lock_run;
use super::run_log::{Display, RunLog};
use crate::algo::batch::Batch;
use crate::algo::hiusac::HiuSac;
use crate::algo::replay::{InvalidTransition, RecordLimits, ReplayBuffer, ValidRecord};
use crate::algo::tasks::{nets_of, TaskMap};
use crate::config::Config;
use crate::eval::{eval_spec, evaluate_tasks, EpisodeRecord, EvalResult, EvalSpec};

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
    /// Transitions offered since the last iteration closed, refused ones included: where the
    /// feeding loop stands in the current iteration.
    pub iteration_steps: usize,
    pub(super) replay_rng: Rng,
    pub(super) batch: Batch<f32>,
    pub eval: EvalSpec,
    /// The envs evaluations run on, one per learner thread (the evaluation shares them);
    /// none for an external env, whose evaluator process scores the policies of `pending`.
    pub(super) eval_envs: Vec<Box<dyn Env>>,
    /// External env: the closed iterations whose scores have not all arrived, oldest first
    /// (their rows are written in order as they complete).
    pub pending: VecDeque<PendingEvaluation>,
    /// External env: the final evaluation's episodes (`eval.final_episodes`), task by task,
    /// once the evaluator has sent them; the multi-process learner asks for them before
    /// `finish`.
    pub external_final: Option<Vec<EpisodeRecord>>,
    /// The run folder's lock (`run_lock.rs`), held for the session's life.
    _lock: PidLock,
    pub(super) log: RunLog,
    pub(super) progress: ProgressFile,
    /// TensorBoard's view of the run (`run.tensorboard`).
    pub(super) board: Board,
    pub(super) start: Instant,
    /// Seconds of training before this process took over (a resumed run's clock goes on).
    pub(super) wall_offset: f64,
    pub(super) stats: IterationStats,
    pub(super) evaluations: Vec<Vec<f64>>,
    /// The point (iteration, iteration_steps) and gradient steps of the last checkpoint.
    pub(super) checkpointed_at: Option<(usize, usize)>,
    pub(super) checkpointed_grad_steps: u64,
    /// Rollbacks to a checkpoint after non-finite values, by this process.
    pub rollbacks: u64,
}

/// What a session holds open in its run folder, the lock taken before the others were opened.
pub(super) struct RunFiles {
    pub lock: PidLock,
    pub log: RunLog,
    pub progress: ProgressFile,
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
            return Err(TrainError::Io(format!(
                "{} already holds a run (progress.csv exists): choose another --run-dir",
                run_dir.display()
            )));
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
        if let Some(line) = take_source(&mut session.agent, config, &reused) {
            session.log(&line);
        }
        let header = progress_header(&session.spec, &session.tasks);
        session.progress.append(&header)?;
        if config.run.tensorboard {
            match Board::create(run_dir, &resolved.to_toml()) {
                Ok(board) => session.board = board,
                Err(warning) => session.log.warning(&warning),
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
        session.start = Instant::now();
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
        Ok(Session {
            replay,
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
            _lock: lock,
            progress,
            board: Board::off(run_dir),
            start: Instant::now(),
            wall_offset: 0.0,
            env_steps: 0,
            grad_steps: 0,
            iteration: 0,
            iteration_steps: 0,
            data: DataCounters::new(),
            evaluations: Vec::new(),
            checkpointed_at: None,
            checkpointed_grad_steps: 0,
            rollbacks: 0,
            spec,
            tasks,
            agent,
            actor_seed,
            replay_rng,
            eval_envs,
            pending: VecDeque::new(),
            external_final: None,
            log,
        })
    }

    /// Why the networks are unusable, if they are: the first NaN or infinite parameter.
    pub fn non_finite_parameters(&self) -> Option<String> {
        let a = &self.agent;
        let nets: [(&str, &[f32]); 6] = [
            ("policy", &a.policy_params),
            ("Q1", &a.q_params[0]),
            ("Q2", &a.q_params[1]),
            ("Q1 target", &a.q_target[0]),
            ("Q2 target", &a.q_target[1]),
            ("temperature", &a.log_alpha),
        ];
        nets.iter().find_map(|(net, params)| {
            let i = params.iter().position(|x| !x.is_finite())?;
            Some(format!("{net} network: parameter {i} is {}", params[i]))
        })
    }

    /// progress.csv's `wall_s`: seconds of training, across resumes.
    pub(super) fn wall(&self) -> f64 {
        self.wall_offset + self.start.elapsed().as_secs_f64()
    }

    /// Writes a line to train.log and shows it per the run's display.
    pub fn log(&mut self, text: &str) {
        self.log.line(text);
    }

    /// Inserts one transition record (the env's `TransitionLayout`) from the in-process actor;
    /// a refused one is counted and leaves the replay untouched.
    pub fn insert(&mut self, record: &[f32]) -> Result<(), InvalidTransition> {
        match self.replay.validate(record) {
            Ok(record) => {
                self.insert_valid(record);
                Ok(())
            }
            Err(e) => {
                self.iteration_steps += 1;
                self.data.transitions_rejected = self.data.transitions_rejected.saturating_add(1);
                Err(e)
            }
        }
    }

    /// Inserts one record validated already (with its whole batch, by ingress).
    pub fn insert_valid(&mut self, record: ValidRecord<'_>) {
        self.iteration_steps += 1;
        self.replay.insert(record);
        let next_obs = &record.values()[self.replay.layout().next_obs()];
        let gate = self
            .eval_envs
            .first()
            .and_then(|env| env.gate_open(next_obs));
        self.stats.add_gate(gate);
        let values = record.values();
        let layout = self.replay.layout();
        let behaviour = self.tasks.behaviour_column();
        let terminated = values[layout.done().start + behaviour] != 0.0;
        let ended = terminated || values[layout.truncated()] != 0.0;
        if ended {
            let env = self.eval_envs.first();
            let success = env.and_then(|env| env.success_in(next_obs, terminated, behaviour));
            self.stats.add_episode_end(success);
        }
        self.data.add_transition(ended);
        self.env_steps += 1;
        if self.env_steps.is_multiple_of(64) {
            self.log.progress(self.env_steps);
        }
    }

    /// Whether the replay holds enough transitions for a gradient step (more than one batch).
    pub fn can_learn(&self) -> bool {
        self.replay.len() > self.config.train.batch_size
    }

    /// One HIU-SAC gradient step on a uniformly sampled mini-batch. A NaN or infinite loss
    /// is an error naming the network (its parameters are then unusable: see `roll_back`),
    /// and the step is not counted.
    pub fn gradient_step(&mut self) -> Result<(), String> {
        self.replay
            .sample(&mut self.replay_rng, &self.tasks.columns, &mut self.batch);
        self.agent.update(&self.batch);
        let s = &self.agent.stats;
        for (net, loss) in [
            ("Q", s.q_loss),
            ("policy", s.policy_loss),
            ("temperature", s.alpha_loss),
        ] {
            if !loss.is_finite() {
                return Err(format!("{net} network: loss is {loss}"));
            }
        }
        self.grad_steps += 1;
        self.stats.add(&self.agent.stats);
        Ok(())
    }

    /// Closes an iteration: evaluates every task and appends its progress.csv row; `actors`
    /// is what each actor process has delivered so far (none in-process).
    pub fn end_iteration(&mut self, actors: &[ActorDelivery]) -> Result<(), TrainError> {
        self.iteration += 1;
        self.iteration_steps = 0;
        self.evaluate_and_record(actors)
    }

    /// Evaluates the policies that close an iteration (or, for an external env, queues them for
    /// the evaluator) and starts the next iteration's sums.
    fn evaluate_and_record(&mut self, actors: &[ActorDelivery]) -> Result<(), TrainError> {
        let now = ClosePoint {
            env_steps: self.env_steps,
            grad_steps: self.grad_steps,
            wall_s: self.wall(),
        };
        let fill = self.replay.len() as f64 / self.replay.capacity() as f64;
        let board = self.board.iteration_data(now, fill, actors);
        let facts = RowFacts {
            iteration: self.iteration,
            env_steps: now.env_steps,
            grad_steps: now.grad_steps,
            wall_s: now.wall_s,
            alphas: (0..self.agent.n_tasks())
                .map(|j| self.agent.alpha(j) as f64)
                .collect(),
            stats: std::mem::replace(
                &mut self.stats,
                IterationStats::new(self.tasks.columns.len()),
            ),
            data: self.data.clone(),
            board,
        };
        if let Some(b) = &mut self.data.batches {
            b.reset_lag();
        }
        if self.eval_envs.is_empty() {
            self.pending.push_back(PendingEvaluation {
                facts,
                params: self.agent.policy_params.clone(),
                results: None,
                request_id: 0,
                requested: false,
            });
            return Ok(());
        }
        let agent = &self.agent;
        let results = evaluate_tasks(
            &mut self.eval_envs,
            agent.lanes(),
            (&agent.policy, &agent.policy_params),
            &self.tasks,
            &self.eval,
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
            .pending
            .iter_mut()
            .find(|p| p.request_id == request_id && request_id != 0 && p.results.is_none());
        let Some(pending) = waiting else {
            return Ok(false);
        };
        pending.results = Some(results);
        while self.pending.front().is_some_and(|p| p.results.is_some()) {
            let done = self.pending.pop_front().expect("a front entry");
            let results = done.results.expect("complete");
            self.record(&done.facts, &results)?;
        }
        Ok(true)
    }

    /// Writes an iteration's row and log lines.
    fn record(&mut self, facts: &RowFacts, results: &[EvalResult]) -> Result<(), TrainError> {
        let row = progress_row(facts, results);
        self.progress.append(&row)?;
        if let Err(warning) = self.board.row(facts, results, &self.spec, &self.tasks) {
            self.log.warning(&warning);
        }
        let summary = summary_line(facts, results, &self.config, &self.spec);
        self.log.line(&summary);
        self.log.progress(self.env_steps);
        let returns: Vec<f64> = results.iter().map(|r| r.mean).collect();
        self.log.status(status_line(
            &returns,
            &self.spec,
            &self.agent,
            &self.tasks,
            facts.grad_steps,
            facts.wall_s,
        ));
        self.evaluations.push(returns);
        Ok(())
    }

    /// Saves the final policy, evaluates it once more if the run is complete and asks for it
    /// (`eval.final_episodes`), and draws the run's `pictures` (which return what to log of the
    /// ones they could not draw).
    pub fn finish(
        mut self,
        pictures: impl FnOnce(&Session) -> Vec<String>,
    ) -> Result<TrainOutcome, TrainError> {
        self.log.finish();
        let policy_path = self.run_dir.join(crate::run::policy_file::POLICY_FILE);
        crate::run::policy_file::save_policy(
            &policy_path,
            &self.agent.policy,
            &self.agent.policy_params,
        )
        .map_err(TrainError::Io)?;
        if self.iteration >= self.config.train.iterations {
            self.final_evaluation(&policy_path)?;
        }
        for line in pictures(&self) {
            self.log.line(&line);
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
