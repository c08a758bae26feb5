//! A checkpoint's state file: every tensor the session's future depends on, encoded and
//! decoded by the same names, and checked against the run's networks before it is applied.

use std::path::{Path, PathBuf};
use std::time::Instant;

use hiu_envs::acting::ActorState;
use hiu_shared::Rng;

use super::checkpoint::{self, Checkpoint, Counters, Tensor, Tensors, CHECKPOINTS_DIR};
use super::error::TrainError;
use super::iteration_stats::IterationStats;
use super::pending::{decode_pending, PendingEvaluation, PendingWords};
use super::progress::DataCounters;
use super::session::Session;
use super::state_file::{name, read_nets, replay_of};
pub use super::state_file::{REPLAY_FILE, STATE_FILE};
use hiu_algo::adam::Adam;
use hiu_algo::hiusac::HiuSac;
use hiu_algo::replay::ReplayBuffer;
use hiu_algo::reuse::AgentNets;

/// Why a checkpoint was not loaded.
pub(super) enum Refusal {
    /// Its files are not what was written (truncated, damaged, missing): try the previous one.
    Damaged(String),
    /// It is intact but not for this run's config: so is every older one.
    Incompatible(String),
}

/// Everything a checkpoint holds, decoded and checked before any of it replaces the session's.
pub(super) struct Restored {
    pub(super) counters: Counters,
    nets: AgentNets,
    /// Policy, Q1, Q2, temperatures.
    adams: [Adam<f32>; 4],
    agent_rng: Rng,
    replay_rng: Rng,
    pub(super) evaluations: Vec<Vec<f64>>,
    pending: Vec<PendingEvaluation>,
    stats: IterationStats,
    pub(super) replay: Option<ReplayBuffer>,
    actors: Vec<ActorState>,
    pub(super) data: DataCounters,
}

/// The agent's parameters, in the order of `name::NETS`.
fn nets(agent: &HiuSac<f32>) -> [&[f32]; 6] {
    [
        &agent.policy_params,
        &agent.q_params[0],
        &agent.q_params[1],
        &agent.q_target[0],
        &agent.q_target[1],
        &agent.log_alpha,
    ]
}

impl Session {
    /// Whether the config asks for a checkpoint now (`Checkpointer::due`).
    pub fn checkpoint_due(&self) -> bool {
        let iterations = self.config.train.iterations;
        (self.checkpointer).due(&self.config.checkpoint, iterations, &self.trainer)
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
        let name = checkpoint::name(self.trainer.iteration, self.trainer.iteration_steps);
        let mut writer = checkpoint::Writer::begin(&dir, &name).map_err(TrainError::Io)?;
        let owned = self.state_words(actors);
        writer
            .file(STATE_FILE, &self.state_tensors(&owned, actors))
            .map_err(TrainError::Io)?;
        if self.config.checkpoint.include_replay {
            let n = self.trainer.replay.layout().record_len();
            let next = [self.trainer.replay.next_slot() as u64];
            let tensors = [
                (
                    name::RECORDS.to_string(),
                    Tensor::f32(
                        self.trainer.replay.records(),
                        &[self.trainer.replay.len(), n],
                    ),
                ),
                (name::NEXT.to_string(), Tensor::u64(&next, &[1])),
            ];
            writer.file(REPLAY_FILE, &tensors).map_err(TrainError::Io)?;
        }
        let counters = Counters {
            iteration: self.trainer.iteration,
            iteration_steps: self.trainer.iteration_steps,
            env_steps: self.trainer.env_steps,
            grad_steps: self.trainer.grad_steps,
            wall_s: self.recorder.wall(),
            actors: actors.len(),
        };
        let (path, bytes) = writer
            .commit(counters, self.config.checkpoint.keep_last)
            .map_err(TrainError::Io)?;
        self.checkpointer.mark(&self.trainer);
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
        let agent = &self.trainer.agent;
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
        let agent = &self.trainer.agent;
        StateWords {
            adam_steps: self.optimisers().map(|adam| adam.steps),
            rng_agent: agent.rng.to_words(),
            rng_replay: self.trainer.replay_rng.to_words(),
            evaluations: self.recorder.evaluations.concat(),
            stats: self.recorder.stats.to_values(),
            data: self.recorder.data.to_words(),
            pending: PendingWords::of(self.recorder.pending.iter()),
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
        let agent = &self.trainer.agent;
        let vector = |name: &str, v: &'a [f32]| (name.to_string(), Tensor::f32(v, &[v.len()]));
        let mut tensors: Vec<_> = (name::NETS.iter().zip(nets(agent)))
            .map(|(net, params)| vector(net, params))
            .collect();
        tensors.extend([
            (
                name::ADAM_STEPS.into(),
                Tensor::u64(&owned.adam_steps, &[4]),
            ),
            (name::RNG_AGENT.into(), Tensor::u64(&owned.rng_agent, &[6])),
            (
                name::RNG_REPLAY.into(),
                Tensor::u64(&owned.rng_replay, &[6]),
            ),
            (
                name::EVALUATIONS.into(),
                Tensor::f64(
                    &owned.evaluations,
                    &[self.recorder.evaluations.len(), self.spec.n_tasks()],
                ),
            ),
            (
                name::ITERATION_STATS.into(),
                Tensor::f64(&owned.stats, &[owned.stats.len()]),
            ),
            (
                name::DATA_COUNTERS.into(),
                Tensor::u64(&owned.data, &[owned.data.len()]),
            ),
        ]);
        tensors.extend(owned.pending.tensors());
        for (net, adam) in name::ADAM_NETS.iter().zip(self.optimisers()) {
            let [m, v, v_max] = name::adam(net);
            tensors.extend([
                vector(&m, &adam.m),
                vector(&v, &adam.v),
                vector(&v_max, &adam.v_max),
            ]);
        }
        let a_dim = self.spec.action_dim();
        for (i, (actor, (rng, counters))) in actors.iter().zip(&owned.actors).enumerate() {
            let steps = actor.episode_actions.len() / a_dim;
            let [rng_name, counters_name, obs_name, actions_name] = name::actor(i);
            tensors.extend([
                (rng_name, Tensor::u64(rng, &[6])),
                (counters_name, Tensor::u64(counters, &[2])),
                vector(&obs_name, &actor.obs),
                (
                    actions_name,
                    Tensor::f32(&actor.episode_actions, &[steps, a_dim]),
                ),
            ]);
            if !actor.training_starts.is_empty() {
                let starts = &actor.training_starts;
                let tensor = Tensor::f64(starts, &[starts.len()]);
                tensors.push((name::actor_starts(i), tensor));
            }
        }
        tensors
    }

    /// Reads and decodes checkpoint `dir` completely, checking every shape against this
    /// session's networks; nothing of the session changes.
    pub(super) fn read_checkpoint(&self, dir: &Path) -> Result<Restored, Refusal> {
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

    /// Decodes a checkpoint's state (and replay) files for this session's networks.
    fn decode(
        &self,
        counters: Counters,
        state: &Tensors,
        replay: Option<&Tensors>,
    ) -> Result<Restored, String> {
        let rng = |name: &str| -> Result<Rng, String> {
            let words = state.u64(name, &[6])?;
            Rng::from_words(words.try_into().expect("six words"))
                .ok_or_else(|| format!("{name} is no random state"))
        };
        let adams = self.decode_optimisers(state)?;
        let n_tasks = self.spec.n_tasks();
        let t = self.trainer.agent.log_alpha.len();
        let pending = decode_pending(state, t, self.trainer.agent.policy_params.len())?;
        // Row 0 is the evaluation before training; the pending ones are not written yet.
        let rows = (counters.iteration + 1)
            .checked_sub(pending.len())
            .ok_or("more pending evaluations than iterations")?;
        let evaluations = state
            .f64(name::EVALUATIONS, &[rows, n_tasks])?
            .chunks_exact(n_tasks)
            .map(<[f64]>::to_vec)
            .collect();
        let (stats_values, _) =
            state.f64_rows(name::ITERATION_STATS, &[], &IterationStats::values_lens(t))?;
        let stats = IterationStats::from_values(&stats_values, t)
            .ok_or("iteration_stats holds no iteration sums")?;
        let (data_words, _) = DataCounters::read_words(state, name::DATA_COUNTERS, &[])?;
        let mut data = DataCounters::from_words(&data_words);
        let actors = (0..counters.actors)
            .map(|i| self.decode_actor(state, i))
            .collect::<Result<Vec<_>, String>>()?;
        // A build before the episode count: an in-process run's actor counted them too.
        if data.episodes.is_none() && !actors.is_empty() {
            data.episodes = Some(actors.iter().map(|a| a.episodes_finished).sum());
        }
        let replay = replay.map(|r| self.decode_replay(r)).transpose()?;
        let agent = &self.trainer.agent;
        let nets = read_nets(
            state,
            agent.policy_params.len(),
            agent.q_params[0].len(),
            agent.log_alpha.len(),
        )?;
        Ok(Restored {
            nets,
            agent_rng: rng(name::RNG_AGENT)?,
            replay_rng: rng(name::RNG_REPLAY)?,
            adams,
            evaluations,
            pending,
            stats,
            replay,
            actors,
            counters,
            data,
        })
    }

    /// The optimisers' states, shaped like this session's.
    fn decode_optimisers(&self, state: &Tensors) -> Result<[Adam<f32>; 4], String> {
        let adam_steps = state.u64(name::ADAM_STEPS, &[4])?;
        let mut adams = self.optimisers().map(Adam::clone);
        for ((adam, net), steps) in adams.iter_mut().zip(name::ADAM_NETS).zip(adam_steps) {
            let [m, v, v_max] = name::adam(net);
            let n = adam.m.len();
            adam.m = state.f32(&m, &[n])?;
            adam.v = state.f32(&v, &[n])?;
            adam.v_max = state.f32(&v_max, &[n])?;
            adam.steps = steps;
        }
        Ok(adams)
    }

    /// In-process actor `i`'s state.
    fn decode_actor(&self, state: &Tensors, i: usize) -> Result<ActorState, String> {
        let (o, a) = (self.spec.obs_dim, self.spec.action_dim());
        let [rng, counters, obs, actions] = name::actor(i);
        let steps = state.rows(&actions)?;
        let [episode_seed, episodes_finished] = state
            .u64(&counters, &[2])?
            .try_into()
            .expect("two counters");
        // Only an env whose starts learn keeps them; earlier builds kept none.
        let starts = name::actor_starts(i);
        let training_starts = if state.contains(&starts) {
            state.f64_vector(&starts)?
        } else {
            Vec::new()
        };
        Ok(ActorState {
            rng: state.u64(&rng, &[6])?.try_into().expect("six words"),
            episodes_finished,
            episode_seed,
            episode_actions: state.f32(&actions, &[steps, a])?,
            obs: state.f32(&obs, &[o])?,
            training_starts,
        })
    }

    /// The replay buffer of a checkpoint's replay file.
    fn decode_replay(&self, r: &Tensors) -> Result<ReplayBuffer, String> {
        replay_of(
            r,
            self.trainer.replay.layout(),
            self.config.train.replay_capacity,
        )
    }

    /// Replaces the session's state with a checkpoint's; returns its actors' states.
    pub(super) fn apply(&mut self, r: Restored) -> Vec<ActorState> {
        let agent = &mut self.trainer.agent;
        agent.policy_params = r.nets.policy;
        agent.q_params = r.nets.q;
        agent.q_target = r.nets.q_target;
        agent.log_alpha = r.nets.log_alpha;
        agent.rng = r.agent_rng;
        let [policy_adam, q1_adam, q2_adam, alpha_adam] = r.adams;
        agent.policy_adam = policy_adam;
        agent.q_adam = [q1_adam, q2_adam];
        agent.alpha_adam = alpha_adam;
        self.trainer.replay_rng = r.replay_rng;
        if let Some(mut replay) = r.replay {
            replay.set_limits(self.trainer.replay.limits());
            self.trainer.replay = replay;
        }
        self.recorder.evaluations = r.evaluations;
        // Rows after the checkpoint are redone; those it had not written are asked for again.
        self.recorder.pending = r.pending.into();
        self.recorder.stats = r.stats;
        self.recorder.data = r.data;
        let c = r.counters;
        self.trainer.iteration = c.iteration;
        self.trainer.iteration_steps = c.iteration_steps;
        self.trainer.env_steps = c.env_steps;
        self.trainer.grad_steps = c.grad_steps;
        self.recorder.wall_offset = c.wall_s;
        self.recorder.start = Instant::now();
        self.checkpointer.at = Some((c.iteration, c.iteration_steps));
        self.checkpointer.grad_steps = c.grad_steps;
        r.actors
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
    pending: PendingWords,
    actors: Vec<([u64; 6], [u64; 2])>,
}
