//! The learner's side of a run, whatever feeds it: the run folder and its files, the agent,
//! the replay buffer, the counters, and the evaluation after every iteration.
//!
//! The in-process loop (`train`) and the multi-process learner both drive a `Session`: they
//! insert transitions, take gradient steps, close iterations, and write checkpoints
//! (`checkpoint`), from which `resume` rebuilds the session exactly.

use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use hiu_actor::{ActorState, EvalSpec};
use hiu_envs::{Env, Navigation2D};
use hiu_shared::nn::bf16::Bf16Kernel;
use hiu_shared::policy::PolicyNet;
use hiu_shared::transition::TransitionLayout;
use hiu_shared::{EnvSpec, Rng};

use crate::adam::Adam;
use crate::checkpoint::{self, Checkpoint, Counters, Tensor, Tensors, CHECKPOINTS_DIR};
use crate::config::{kernel_name, Config, ConfigError, Precision};
use crate::progress::{
    progress_header, progress_row, status_line, summary_line, DataCounters, IterationStats,
};
use crate::qnet::QNet;
use crate::replay::InvalidTransition;
use crate::run_log::{Display, RunLog};
use crate::train::{
    build_policy, eval_spec, evaluate_tasks, io_error, TaskMap, TrainError, TrainOutcome,
};
use crate::{Batch, HiuSac, ReplayBuffer};

/// A checkpoint's networks, optimiser states, random states, evaluations and actors.
pub const STATE_FILE: &str = "state.safetensors";
/// A checkpoint's replay buffer (absent with `checkpoint.include_replay = false`).
pub const REPLAY_FILE: &str = "replay.safetensors";
/// The Q-value contours of Navigation2D (paper Fig. 4b), drawn at the end of a run.
pub const Q_CONTOURS_FILE: &str = "q_contours.png";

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
    replay_rng: Rng,
    batch: Batch<f32>,
    eval: EvalSpec,
    eval_env: Box<dyn Env>,
    log: RunLog,
    csv: BufWriter<File>,
    csv_path: PathBuf,
    start: Instant,
    /// Seconds of training before this process took over (a resumed run's clock goes on).
    wall_offset: f64,
    stats: IterationStats,
    evaluations: Vec<Vec<f64>>,
    /// The point (iteration, iteration_steps) and gradient steps of the last checkpoint.
    checkpointed_at: Option<(usize, usize)>,
    checkpointed_grad_steps: u64,
    /// Rollbacks to a checkpoint after non-finite values, by this process.
    pub rollbacks: u64,
}

/// Rollbacks one process does before it stops the run: data that poisons the networks once
/// mostly poisons them again.
const MAX_ROLLBACKS: u64 = 3;

/// Why a checkpoint was not loaded.
enum Refusal {
    /// Its files are not what was written (truncated, damaged, missing): try the previous one.
    Damaged(String),
    /// It is intact but not for this run's config: so is every older one.
    Incompatible(String),
}

/// Everything a checkpoint holds, decoded and checked before any of it replaces the session's.
struct Restored {
    counters: Counters,
    policy: Vec<f32>,
    q: [Vec<f32>; 2],
    q_target: [Vec<f32>; 2],
    /// Policy, Q1, Q2, temperatures.
    adams: [Adam<f32>; 4],
    log_alpha: Vec<f32>,
    agent_rng: Rng,
    replay_rng: Rng,
    evaluations: Vec<Vec<f64>>,
    stats: IterationStats,
    replay: Option<ReplayBuffer>,
    actors: Vec<ActorState>,
    data: DataCounters,
}

/// The names of optimiser `net`'s tensors.
fn adam_names(net: &str) -> [String; 3] {
    ["m", "v", "v_max"].map(|part| format!("{net}_adam_{part}"))
}

const ADAM_NETS: [&str; 4] = ["policy", "q1", "q2", "log_alpha"];

/// The env, the policy network and the task map a config describes.
pub(crate) fn nets_of(config: &Config) -> Result<(EnvSpec, PolicyNet, TaskMap), ConfigError> {
    let spec = config.env.make(None)?.spec().clone();
    let (policy, tasks) = build_policy(config, &spec)?;
    Ok((spec, policy, tasks))
}

fn products_line(kernel: Option<Bf16Kernel>) -> String {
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
        let kernel = config.train.precision.kernel()?;

        if run_dir.join("progress.csv").exists() {
            return Err(TrainError::Io(format!(
                "{} already holds a run (progress.csv exists): choose another --run-dir",
                run_dir.display()
            )));
        }
        fs::create_dir_all(run_dir).map_err(|e| io_error("create run dir", run_dir, e))?;
        let mut resolved = config.resolved()?;
        resolved.run.version = Some(env!("CARGO_PKG_VERSION").to_string());
        let config_path = run_dir.join("config.toml");
        fs::write(&config_path, resolved.to_toml())
            .map_err(|e| io_error("write", &config_path, e))?;
        let log_path = run_dir.join("train.log");
        let log_file = File::create(&log_path).map_err(|e| io_error("create", &log_path, e))?;
        let log = RunLog::new(log_file, display, config.total_env_steps() as u64);
        let csv_path = run_dir.join("progress.csv");
        let csv_file = File::create(&csv_path).map_err(|e| io_error("create", &csv_path, e))?;
        let mut session = Session::assemble(config, spec, policy, tasks, run_dir, log, csv_file)?;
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
        session.log(&products_line(kernel));
        session.start = Instant::now();
        session.evaluate_and_record()?;
        Ok(session)
    }

    /// A fresh session of `config` writing to `log` and `csv`: every random stream is forked
    /// from the run seed in a fixed order.
    fn assemble(
        config: &Config,
        spec: EnvSpec,
        policy: PolicyNet,
        tasks: TaskMap,
        run_dir: &Path,
        log: RunLog,
        csv: File,
    ) -> Result<Session, TrainError> {
        let mut seeds = Rng::new(config.run.seed);
        let mut agent = HiuSac::<f32>::new(
            policy,
            config.train.batch_size,
            config.sac.clone(),
            &mut seeds,
        );
        agent.set_lanes(config.train.learner_threads);
        agent.set_products(config.train.precision.kernel()?);
        let actor_seed = seeds.next_u64();
        let replay_rng = seeds.fork();
        let eval_env = config.env.make(Some(config.eval.horizon))?;
        let layout = TransitionLayout::new(spec.obs_dim, spec.action_dim(), spec.n_tasks());
        let mut replay = ReplayBuffer::new(layout, config.train.replay_capacity);
        replay.set_limits(config.ingress.limits());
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
            csv: BufWriter::new(csv),
            csv_path: run_dir.join("progress.csv"),
            start: Instant::now(),
            wall_offset: 0.0,
            env_steps: 0,
            grad_steps: 0,
            iteration: 0,
            iteration_steps: 0,
            data: DataCounters::default(),
            evaluations: Vec::new(),
            checkpointed_at: None,
            checkpointed_grad_steps: 0,
            rollbacks: 0,
            spec,
            tasks,
            agent,
            actor_seed,
            replay_rng,
            eval_env,
            log,
        })
    }

    /// Rebuilds the session of the run in `run_dir` from its newest intact checkpoint, with
    /// progress.csv cut back to the checkpoint's rows; also returns the in-process actors'
    /// states it holds. Damaged checkpoints are reported by file, moved aside (`NAME.refused`)
    /// and skipped; one that is intact but does not fit the run's config stops the resume.
    pub fn resume(
        run_dir: &Path,
        display: Display,
    ) -> Result<(Session, Vec<ActorState>), TrainError> {
        let mut config = Config::load(&run_dir.join("config.toml"))?;
        if config.run.kernel.is_none() {
            // Written before `train.precision` existed, when every product was f32: resume
            // in f32, not in the default that came later.
            config.train.precision = Precision::F32;
        }
        let (spec, policy, tasks) = nets_of(&config)?;
        let dir = run_dir.join(CHECKPOINTS_DIR);
        if checkpoint::list(&dir).is_empty() {
            return Err(TrainError::Io(format!(
                "{} holds no checkpoint to resume from",
                dir.display()
            )));
        }
        let log_path = run_dir.join("train.log");
        let log_file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .map_err(|e| io_error("open", &log_path, e))?;
        let log = RunLog::new(log_file, display, config.total_env_steps() as u64);
        let csv_path = run_dir.join("progress.csv");
        // Appends go to the end of the file even after the truncation below.
        let csv = OpenOptions::new()
            .append(true)
            .open(&csv_path)
            .map_err(|e| io_error("open", &csv_path, e))?;
        let mut session = Session::assemble(&config, spec, policy, tasks, run_dir, log, csv)?;

        let (path, restored) = session.newest_checkpoint("resuming from")?;
        session.truncate_progress(restored.evaluations.len())?;
        if restored.replay.is_none() {
            session.log.warning(
                "the checkpoint holds no replay buffer (checkpoint.include_replay = false): \
                 training goes on from an empty one, unlike an uninterrupted run",
            );
        }
        let actors = session.apply(restored);
        session.log(&format!(
            "resumed from {} at iteration {} (+{} env steps), {} env steps, {} grad steps",
            path.display(),
            session.iteration,
            session.iteration_steps,
            session.env_steps,
            session.grad_steps
        ));
        let kernel = session.agent.products();
        session.log(&products_line(kernel));
        if let Some(recorded) = config.run.kernel.as_deref() {
            if recorded != kernel_name(kernel) {
                session.log.warning(&format!(
                    "the run's products ran on {recorded} and now run on {}: the resumed run \
                     no longer matches an uninterrupted one bit for bit",
                    kernel_name(kernel)
                ));
            }
        }
        session.log.progress(session.env_steps);
        Ok((session, actors))
    }

    /// The newest intact checkpoint of the run, decoded. Damaged ones are reported by file,
    /// moved aside (`NAME.refused`) and skipped; one that is intact but does not fit the run's
    /// config is an error.
    fn newest_checkpoint(&mut self, purpose: &str) -> Result<(PathBuf, Restored), TrainError> {
        let dir = self.run_dir.join(CHECKPOINTS_DIR);
        let mut refused = 0;
        let mut chosen = None;
        for candidate in checkpoint::list(&dir) {
            match self.read_checkpoint(&candidate) {
                Ok(restored) => {
                    chosen = Some((candidate, restored));
                    break;
                }
                Err(Refusal::Damaged(why)) => {
                    refused += 1;
                    let mut aside = candidate.clone().into_os_string();
                    aside.push(".refused");
                    let moved = match fs::rename(&candidate, &aside) {
                        Ok(()) => format!("; moved to {}", Path::new(&aside).display()),
                        Err(_) => String::new(),
                    };
                    self.log.warning(&format!(
                        "refusing checkpoint {}: {why}{moved}",
                        candidate.display()
                    ));
                }
                Err(Refusal::Incompatible(why)) => {
                    return Err(TrainError::Io(format!(
                        "checkpoint {} does not fit {}: {why}",
                        candidate.display(),
                        self.run_dir.join("config.toml").display()
                    )))
                }
            }
        }
        let (path, restored) = chosen.ok_or_else(|| {
            TrainError::Io(format!("no intact checkpoint left in {}", dir.display()))
        })?;
        if refused > 0 {
            self.log.warning(&format!(
                "{purpose} the newest intact checkpoint, {}",
                path.display()
            ));
        }
        Ok((path, restored))
    }

    /// After a gradient step whose loss or parameters are not finite (`why`, naming the
    /// network): logs one line, and goes back to the newest checkpoint (its networks, replay
    /// and progress rows; the data counters go on) so that the bad values are never trained
    /// on, saved or broadcast. Returns the checkpoint's in-process actor states. Without a
    /// checkpoint, or after `MAX_ROLLBACKS` (the same data would fail the same way), the run
    /// stops with an error.
    pub fn roll_back(&mut self, why: &str) -> Result<Vec<ActorState>, TrainError> {
        self.rollbacks = self.rollbacks.saturating_add(1);
        let at = format!(
            "iteration {} (gradient step {}): {why}",
            self.iteration, self.grad_steps
        );
        let dir = self.run_dir.join(CHECKPOINTS_DIR);
        if self.rollbacks > MAX_ROLLBACKS || checkpoint::list(&dir).is_empty() {
            let reason = if self.rollbacks > MAX_ROLLBACKS {
                format!("{MAX_ROLLBACKS} rollbacks already")
            } else {
                "no checkpoint to roll back to".to_string()
            };
            let line = format!("{at}; {reason}: stopping the run");
            self.log(&line);
            return Err(TrainError::Io(line));
        }
        let (path, restored) = self.newest_checkpoint("rolling back to")?;
        self.log(&format!(
            "{at}; rollback {} to checkpoint {}",
            self.rollbacks,
            path.display()
        ));
        self.csv
            .flush()
            .map_err(|e| io_error("write", &self.csv_path, e))?;
        self.truncate_progress(restored.evaluations.len())?;
        // A new run's file is not in append mode: rows go on where the file now ends.
        self.csv
            .get_mut()
            .seek(SeekFrom::End(0))
            .map_err(|e| io_error("seek", &self.csv_path, e))?;
        let data = self.data.clone();
        let actors = self.apply(restored);
        self.data = data;
        Ok(actors)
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

    /// Cuts progress.csv back to its header and `rows` rows: rows written after the
    /// checkpoint are redone.
    fn truncate_progress(&self, rows: usize) -> Result<(), TrainError> {
        let path = &self.csv_path;
        let text = fs::read_to_string(path).map_err(|e| io_error("read", path, e))?;
        let header = progress_header(&self.spec, &self.tasks);
        if text.lines().next() != Some(header.as_str()) {
            return Err(TrainError::Io(format!(
                "{}: the header is not the one this run's config writes",
                path.display()
            )));
        }
        let kept: Vec<&str> = text
            .split_inclusive('\n')
            .take(rows + 1)
            .filter(|l| l.ends_with('\n'))
            .collect();
        if kept.len() < rows + 1 {
            return Err(TrainError::Io(format!(
                "{} has {} complete rows, the checkpoint was taken after {rows}",
                path.display(),
                kept.len().saturating_sub(1)
            )));
        }
        let bytes: usize = kept.iter().map(|l| l.len()).sum();
        OpenOptions::new()
            .write(true)
            .open(path)
            .and_then(|f| f.set_len(bytes as u64))
            .map_err(|e| io_error("truncate", path, e))
    }

    /// Whether the config asks for a checkpoint now: at an iteration's end that is a multiple
    /// of `checkpoint.every_iterations` or the run's last, or anywhere once `every_grad_steps`
    /// gradient steps have passed since the last checkpoint. Never twice at one point.
    pub fn checkpoint_due(&self) -> bool {
        let c = &self.config.checkpoint;
        let iteration_end = self.iteration_steps == 0;
        let at_end = iteration_end && self.iteration >= self.config.train.iterations;
        let by_iterations =
            iteration_end && self.iteration.checked_rem(c.every_iterations) == Some(0);
        let by_grad_steps = c.every_grad_steps > 0
            && self.grad_steps >= self.checkpointed_grad_steps + c.every_grad_steps;
        self.checkpointed_at != Some((self.iteration, self.iteration_steps))
            && (at_end || by_iterations || by_grad_steps)
    }

    /// Writes a checkpoint of the run as it stands, with the in-process actors' `actors`
    /// states (none when the actors are other processes), and keeps the newest
    /// `checkpoint.keep_last`. Any point works: between iterations, or between two steps of one.
    pub fn checkpoint(&mut self, actors: &[ActorState]) -> Result<PathBuf, TrainError> {
        if let Some(why) = self.non_finite_parameters() {
            return Err(TrainError::Io(format!("not saving a checkpoint: {why}")));
        }
        let started = Instant::now();
        let dir = self.run_dir.join(CHECKPOINTS_DIR);
        let name = checkpoint::name(self.iteration, self.iteration_steps);
        let mut writer = checkpoint::Writer::begin(&dir, &name).map_err(TrainError::Io)?;
        let owned = self.state_words(actors);
        writer
            .file(STATE_FILE, &self.state_tensors(&owned, actors))
            .map_err(TrainError::Io)?;
        if self.config.checkpoint.include_replay {
            let n = self.replay.layout().record_len();
            let next = [self.replay.next_slot() as u64];
            let tensors = [
                (
                    "records".to_string(),
                    Tensor::f32(self.replay.records(), &[self.replay.len(), n]),
                ),
                ("next".to_string(), Tensor::u64(&next, &[1])),
            ];
            writer.file(REPLAY_FILE, &tensors).map_err(TrainError::Io)?;
        }
        let counters = Counters {
            iteration: self.iteration,
            iteration_steps: self.iteration_steps,
            env_steps: self.env_steps,
            grad_steps: self.grad_steps,
            wall_s: self.wall(),
            actors: actors.len(),
        };
        let (path, bytes) = writer
            .commit(counters, self.config.checkpoint.keep_last)
            .map_err(TrainError::Io)?;
        self.checkpointed_at = Some((self.iteration, self.iteration_steps));
        self.checkpointed_grad_steps = self.grad_steps;
        self.log(&format!(
            "checkpoint {}: {:.2} MB in {:.0} ms",
            path.display(),
            bytes as f64 / 1e6,
            started.elapsed().as_secs_f64() * 1e3
        ));
        Ok(path)
    }

    /// The agent's optimisers, in the order of `ADAM_NETS`.
    fn optimisers(&self) -> [&Adam<f32>; 4] {
        let agent = &self.agent;
        [
            &agent.policy_adam,
            &agent.q_adam[0],
            &agent.q_adam[1],
            &agent.alpha_adam,
        ]
    }

    /// The small values of the state file, owned here so that tensors can borrow them: the
    /// optimisers' step counts, the random states, the evaluations, the iteration's sums, and
    /// per actor its random state and (episode seed, episodes finished).
    fn state_words(&self, actors: &[ActorState]) -> StateWords {
        let agent = &self.agent;
        StateWords {
            adam_steps: self.optimisers().map(|adam| adam.steps),
            rng_agent: agent.rng.to_words(),
            rng_replay: self.replay_rng.to_words(),
            evaluations: self.evaluations.concat(),
            stats: self.stats.to_values(),
            data: self.data.to_words(),
            actors: actors
                .iter()
                .map(|a| (a.rng, [a.episode_seed, a.episodes_finished]))
                .collect(),
        }
    }

    fn state_tensors<'a>(
        &'a self,
        owned: &'a StateWords,
        actors: &'a [ActorState],
    ) -> Vec<(String, Tensor<'a>)> {
        let agent = &self.agent;
        let vector = |name: &str, v: &'a [f32]| (name.to_string(), Tensor::f32(v, &[v.len()]));
        let mut tensors = vec![
            vector("policy", &agent.policy_params),
            vector("q1", &agent.q_params[0]),
            vector("q2", &agent.q_params[1]),
            vector("q1_target", &agent.q_target[0]),
            vector("q2_target", &agent.q_target[1]),
            vector("log_alpha", &agent.log_alpha),
            ("adam_steps".into(), Tensor::u64(&owned.adam_steps, &[4])),
            ("rng_agent".into(), Tensor::u64(&owned.rng_agent, &[6])),
            ("rng_replay".into(), Tensor::u64(&owned.rng_replay, &[6])),
            (
                "evaluations".into(),
                Tensor::f64(
                    &owned.evaluations,
                    &[self.evaluations.len(), self.spec.n_tasks()],
                ),
            ),
            (
                "iteration_stats".into(),
                Tensor::f64(&owned.stats, &[owned.stats.len()]),
            ),
            (
                "data_counters".into(),
                Tensor::u64(&owned.data, &[owned.data.len()]),
            ),
        ];
        for (net, adam) in ADAM_NETS.iter().zip(self.optimisers()) {
            let [m, v, v_max] = adam_names(net);
            tensors.extend([
                vector(&m, &adam.m),
                vector(&v, &adam.v),
                vector(&v_max, &adam.v_max),
            ]);
        }
        let a_dim = self.spec.action_dim();
        for (i, (actor, (rng, counters))) in actors.iter().zip(&owned.actors).enumerate() {
            let steps = actor.episode_actions.len() / a_dim;
            tensors.extend([
                (format!("actor{i}_rng"), Tensor::u64(rng, &[6])),
                (format!("actor{i}_counters"), Tensor::u64(counters, &[2])),
                vector(&format!("actor{i}_obs"), &actor.obs),
                (
                    format!("actor{i}_actions"),
                    Tensor::f32(&actor.episode_actions, &[steps, a_dim]),
                ),
            ]);
        }
        tensors
    }

    /// Reads and decodes checkpoint `dir` completely, checking every shape against this
    /// session's networks; nothing of the session changes.
    fn read_checkpoint(&self, dir: &Path) -> Result<Restored, Refusal> {
        let ckpt = Checkpoint::open(dir).map_err(Refusal::Damaged)?;
        let state = ckpt.read(STATE_FILE).map_err(Refusal::Damaged)?;
        let replay = if ckpt.has(REPLAY_FILE) {
            Some(ckpt.read(REPLAY_FILE).map_err(Refusal::Damaged)?)
        } else {
            None
        };
        self.decode(ckpt.meta.counters, &state, replay.as_ref())
            .map_err(Refusal::Incompatible)
    }

    fn decode(
        &self,
        counters: Counters,
        state: &Tensors,
        replay: Option<&Tensors>,
    ) -> Result<Restored, String> {
        let agent = &self.agent;
        let (n_policy, n_q, t) = (
            agent.policy_params.len(),
            agent.q_params[0].len(),
            agent.log_alpha.len(),
        );
        let rng = |name: &str| -> Result<Rng, String> {
            let words = state.u64(name, &[6])?;
            Rng::from_words(words.try_into().expect("six words"))
                .ok_or_else(|| format!("{name} is no random state"))
        };
        let adam_steps = state.u64("adam_steps", &[4])?;
        let mut adams = self.optimisers().map(Adam::clone);
        for ((adam, net), steps) in adams.iter_mut().zip(ADAM_NETS).zip(adam_steps) {
            let [m, v, v_max] = adam_names(net);
            let n = adam.m.len();
            adam.m = state.f32(&m, &[n])?;
            adam.v = state.f32(&v, &[n])?;
            adam.v_max = state.f32(&v_max, &[n])?;
            adam.steps = steps;
        }
        let n_tasks = self.spec.n_tasks();
        let rows = counters.iteration + 1;
        let evaluations = state
            .f64("evaluations", &[rows, n_tasks])?
            .chunks_exact(n_tasks)
            .map(<[f64]>::to_vec)
            .collect();
        let stats_values = state.f64("iteration_stats", &[IterationStats::values_len(t)])?;
        let stats = IterationStats::from_values(&stats_values)
            .ok_or("iteration_stats holds no iteration sums")?;
        let data_words = state.u64("data_counters", &[DataCounters::WORDS])?;
        let data = DataCounters::from_words(&data_words);
        let (o, a) = (self.spec.obs_dim, self.spec.action_dim());
        let actors = (0..counters.actors)
            .map(|i| {
                let actions = format!("actor{i}_actions");
                let steps = state.rows(&actions)?;
                let [episode_seed, episodes_finished] = state
                    .u64(&format!("actor{i}_counters"), &[2])?
                    .try_into()
                    .expect("two counters");
                Ok(ActorState {
                    rng: state
                        .u64(&format!("actor{i}_rng"), &[6])?
                        .try_into()
                        .expect("six words"),
                    episodes_finished,
                    episode_seed,
                    episode_actions: state.f32(&actions, &[steps, a])?,
                    obs: state.f32(&format!("actor{i}_obs"), &[o])?,
                })
            })
            .collect::<Result<Vec<_>, String>>()?;
        let replay = replay
            .map(|r| {
                let layout = self.replay.layout();
                let n = layout.record_len();
                let len = r.rows("records")?;
                let next = r.u64("next", &[1])?[0] as usize;
                ReplayBuffer::from_records(
                    layout,
                    self.config.train.replay_capacity,
                    r.f32("records", &[len, n])?,
                    next,
                )
            })
            .transpose()?;
        let params = |name: &str, n: usize| -> Result<Vec<f32>, String> {
            let values = state.f32(name, &[n])?;
            match values.iter().position(|x| !x.is_finite()) {
                Some(i) => Err(format!("{name}[{i}] is NaN or infinite")),
                None => Ok(values),
            }
        };
        Ok(Restored {
            policy: params("policy", n_policy)?,
            q: [params("q1", n_q)?, params("q2", n_q)?],
            q_target: [params("q1_target", n_q)?, params("q2_target", n_q)?],
            log_alpha: params("log_alpha", t)?,
            agent_rng: rng("rng_agent")?,
            replay_rng: rng("rng_replay")?,
            adams,
            evaluations,
            stats,
            replay,
            actors,
            counters,
            data,
        })
    }

    /// Replaces the session's state with a checkpoint's; returns its actors' states.
    fn apply(&mut self, r: Restored) -> Vec<ActorState> {
        let agent = &mut self.agent;
        agent.policy_params = r.policy;
        agent.q_params = r.q;
        agent.q_target = r.q_target;
        agent.log_alpha = r.log_alpha;
        agent.rng = r.agent_rng;
        let [policy_adam, q1_adam, q2_adam, alpha_adam] = r.adams;
        agent.policy_adam = policy_adam;
        agent.q_adam = [q1_adam, q2_adam];
        agent.alpha_adam = alpha_adam;
        self.replay_rng = r.replay_rng;
        if let Some(mut replay) = r.replay {
            replay.set_limits(self.replay.limits());
            self.replay = replay;
        }
        self.evaluations = r.evaluations;
        self.stats = r.stats;
        self.data = r.data;
        let c = r.counters;
        self.iteration = c.iteration;
        self.iteration_steps = c.iteration_steps;
        self.env_steps = c.env_steps;
        self.grad_steps = c.grad_steps;
        self.wall_offset = c.wall_s;
        self.start = Instant::now();
        self.checkpointed_at = Some((c.iteration, c.iteration_steps));
        self.checkpointed_grad_steps = c.grad_steps;
        r.actors
    }

    /// progress.csv's `wall_s`: seconds of training, across resumes.
    fn wall(&self) -> f64 {
        self.wall_offset + self.start.elapsed().as_secs_f64()
    }

    /// Writes a line to train.log and shows it per the run's display.
    pub fn log(&mut self, text: &str) {
        self.log.line(text);
    }

    /// Inserts one transition record (the env's `TransitionLayout`); a refused one is counted
    /// and leaves the replay untouched.
    pub fn insert(&mut self, record: &[f32]) -> Result<(), InvalidTransition> {
        if let Err(e) = self.replay.validate(record) {
            self.iteration_steps += 1;
            self.data.transitions_rejected = self.data.transitions_rejected.saturating_add(1);
            return Err(e);
        }
        self.insert_admitted(record);
        Ok(())
    }

    /// Inserts one record that ingress has validated already (with its whole batch).
    pub fn insert_admitted(&mut self, record: &[f32]) {
        self.iteration_steps += 1;
        self.replay.insert_valid(record);
        let next_obs = &record[self.replay.layout().next_obs()];
        self.stats.add_gate(self.eval_env.gate_open(next_obs));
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

    /// Closes an iteration: evaluates every task and appends its progress.csv row.
    pub fn end_iteration(&mut self) -> Result<(), TrainError> {
        self.iteration += 1;
        self.iteration_steps = 0;
        self.evaluate_and_record()
    }

    fn evaluate_and_record(&mut self) -> Result<(), TrainError> {
        let results = evaluate_tasks(
            self.eval_env.as_mut(),
            &self.agent.policy,
            &self.agent.policy_params,
            &self.tasks,
            &self.eval,
        );
        let returns: Vec<f64> = results.iter().map(|r| r.mean).collect();
        let wall = self.wall();
        let row = progress_row(
            self.iteration,
            self.env_steps,
            self.grad_steps,
            wall,
            &results,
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
            &results,
            &self.stats,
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

    /// Saves the final policy, the learning-curve plot and, for Navigation2D, the Q contours.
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
        if self.spec.id == Navigation2D::ID {
            let out = self.run_dir.join("plots").join(Q_CONTOURS_FILE);
            let agent = &self.agent;
            let params = (
                &agent.policy_params[..],
                [&agent.q_params[0][..], &agent.q_params[1][..]],
            );
            let drawn = crate::q_contours::plot_q_contours(
                &out,
                &agent.policy,
                &agent.q,
                params,
                &self.spec,
                &self.tasks,
            );
            if let Err(e) = drawn {
                self.log.line(&format!("no Q-contour plot: {e}"));
            }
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

/// The owned small values a checkpoint's state file borrows (see `Session::state_words`).
struct StateWords {
    adam_steps: [u64; 4],
    rng_agent: [u64; 6],
    rng_replay: [u64; 6],
    evaluations: Vec<f64>,
    stats: Vec<f64>,
    data: [u64; DataCounters::WORDS],
    actors: Vec<([u64; 6], [u64; 2])>,
}

/// The policy and Q1, Q2 parameters of checkpoint `dir`, checked against `policy` and `q`.
pub fn checkpoint_nets(
    dir: &Path,
    policy: &PolicyNet,
    q: &QNet,
) -> Result<(Vec<f32>, [Vec<f32>; 2]), String> {
    let state = Checkpoint::open(dir)?.read(STATE_FILE)?;
    let (n_policy, n_q) = (policy.n_params(), q.n_params());
    Ok((
        state.f32("policy", &[n_policy])?,
        [state.f32("q1", &[n_q])?, state.f32("q2", &[n_q])?],
    ))
}

/// `checkpoint_nets` of the newest checkpoint of run `run_dir` that has them intact, and
/// that checkpoint; or why there is none.
#[allow(clippy::type_complexity)]
pub fn newest_checkpoint_nets(
    run_dir: &Path,
    policy: &PolicyNet,
    q: &QNet,
) -> Result<(PathBuf, Vec<f32>, [Vec<f32>; 2]), String> {
    let dir = run_dir.join(CHECKPOINTS_DIR);
    let mut why = format!("{} holds no checkpoint", dir.display());
    for candidate in checkpoint::list(&dir) {
        match checkpoint_nets(&candidate, policy, q) {
            Ok((p, q)) => return Ok((candidate, p, q)),
            Err(e) => why = e,
        }
    }
    Err(why)
}
