//! Steps one environment with the compound (behaviour) policy and writes transitions.

use hiu_shared::policy::{PolicyBuffers, PolicyNet};
use hiu_shared::transition::TransitionLayout;
use hiu_shared::{EnvSpec, Rng};

use super::{CorrelatedNoise, Exploration, Stepper};
use crate::Env;

/// How the last step ended its episode, if it did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EpisodeEnd {
    Running,
    /// The behaviour task's done flag: the env terminated.
    Terminated,
    /// The time limit: the next state still has value.
    Truncated,
}

/// What an actor's future depends on, for checkpoints: its random stream and where its env is.
///
/// Envs have no cheap serialisation (a rapier world least of all), but every env's episode is
/// a function of its reset seed, the actions applied since and the training episode's number
/// (the `Env` contract), so the env's state is stored as exactly that and restored by
/// replaying it.
#[derive(Clone, Debug, PartialEq)]
pub struct ActorState {
    pub rng: [u64; 6],
    pub episodes_finished: u64,
    /// The seed the current episode was reset with.
    pub episode_seed: u64,
    /// The env actions applied since that reset, step after step (steps x action dim).
    pub episode_actions: Vec<f32>,
    /// The current observation: the replay must arrive at it bit for bit.
    pub obs: Vec<f32>,
    /// What the env's training starts learned from its ended episodes
    /// (`Env::training_starts_state`), restored before the replay.
    pub training_starts: Vec<f64>,
}

/// One environment and the sampling state of the policy acting in it.
///
/// The actor never owns policy weights: each step takes the newest parameters it is given, so
/// in-process it reads the learner's directly and across processes the latest broadcast.
pub struct Actor {
    env: Box<dyn Env>,
    policy: PolicyNet,
    layout: TransitionLayout,
    /// Which entry of the env's done vector ends an episode (the behaviour policy's task).
    done_column: usize,
    buffers: PolicyBuffers<f32>,
    rng: Rng,
    /// Draws correlated over steps, when the actor explores with them (`with_correlated_noise`);
    /// otherwise each step's draws come fresh from `rng`.
    correlated: Option<CorrelatedNoise>,
    stepper: Stepper,
    pub episodes_finished: u64,
    episode_seed: u64,
    /// Grows to the longest episode once, then keeps its capacity: steps allocate nothing.
    episode_actions: Vec<f32>,
}

impl Actor {
    /// `policy` must match the env's observation and action sizes; `done_column` is the env task
    /// whose termination ends an episode.
    pub fn new(mut env: Box<dyn Env>, policy: PolicyNet, done_column: usize, seed: u64) -> Self {
        let spec = env.spec().clone();
        assert_eq!(
            policy.obs_dim, spec.obs_dim,
            "policy and env disagree on the observation size"
        );
        assert_eq!(
            policy.action_dim,
            spec.action_dim(),
            "policy and env disagree on the action size"
        );
        let mut rng = Rng::new(seed);
        let mut stepper = Stepper::new(&spec);
        let episode_seed = rng.next_u64();
        env.set_active_task(Some(done_column));
        env.set_training_episode(0);
        env.reset(episode_seed, &mut stepper.obs);
        Actor {
            episode_seed,
            episode_actions: Vec::with_capacity(spec.horizon * spec.action_dim()),
            layout: TransitionLayout::of(&spec),
            done_column,
            buffers: PolicyBuffers::new(&policy, 1),
            rng,
            correlated: None,
            stepper,
            env,
            policy,
            episodes_finished: 0,
        }
    }

    /// The same actor exploring with draws correlated over `steps` control steps
    /// (`CorrelatedNoise`) instead of independent ones; `steps` = 0 keeps them independent.
    /// Call before the first step.
    pub fn with_correlated_noise(mut self, steps: f64) -> Self {
        self.correlated = (steps > 0.0).then(|| {
            let mut noise = CorrelatedNoise::new(steps, self.stepper.squashed.len());
            noise.start_episode(self.episode_seed);
            noise
        });
        self
    }

    pub fn layout(&self) -> TransitionLayout {
        self.layout
    }

    /// Samples a ~ pi(.|s) from the behaviour policy under `params`, steps the env, writes the
    /// transition into `record` (`layout().record_len()` values) and starts a new episode when
    /// this one ended.
    pub fn step(&mut self, params: &[f32], record: &mut [f32]) -> EpisodeEnd {
        let task = self.policy.behaviour_task();
        let (policy, buffers) = ((&self.policy, params), &mut self.buffers);
        let explore = match &mut self.correlated {
            Some(noise) => Exploration::Correlated(noise),
            None => Exploration::Independent(&mut self.rng),
        };
        self.stepper
            .choose(self.env.spec(), policy, task, buffers, explore);
        self.act(record)
    }

    /// Like `step`, with an action drawn uniformly from the action box: for an actor that has
    /// no policy weights fitting its env.
    pub fn step_random(&mut self, record: &mut [f32]) -> EpisodeEnd {
        for a in &mut self.stepper.squashed {
            *a = self.rng.uniform_in(-1.0, 1.0) as f32;
        }
        // Every step of an episode advances the correlated stream, as `restore`'s replay does.
        if let Some(noise) = &mut self.correlated {
            noise.draw(&mut self.buffers.eps[..self.stepper.squashed.len()]);
        }
        self.stepper.scale(self.env.spec());
        self.act(record)
    }

    /// The env's spec.
    pub fn spec(&self) -> &EnvSpec {
        self.env.spec()
    }

    /// What the env's training starts have learned (`Env::training_starts_summary`).
    pub fn training_starts_summary(&self) -> Option<String> {
        self.env.training_starts_summary()
    }

    /// What the env's training starts have learned (`Env::training_starts_state`).
    pub fn training_starts_state(&self) -> Vec<f64> {
        self.env.training_starts_state()
    }

    /// Goes on from the training starts an earlier actor left: `episodes_finished` episodes
    /// done (what a ramp counts) and the env's learned `values`; the current episode, not yet
    /// stepped, starts again from them. Refuses values the env cannot hold, changing nothing.
    pub fn continue_training_starts(
        &mut self,
        episodes_finished: u64,
        values: &[f64],
    ) -> Result<(), String> {
        if !self.episode_actions.is_empty() {
            return Err("the actor has stepped its episode already".into());
        }
        self.reset_with_training_starts(values, episodes_finished, self.episode_seed)?;
        self.episodes_finished = episodes_finished;
        Ok(())
    }

    /// Gives the env training-start `values` and the count of `episodes_finished` they came
    /// with, then resets it into episode `seed`: where `continue_training_starts` and `restore`
    /// begin the episode they take over.
    fn reset_with_training_starts(
        &mut self,
        values: &[f64],
        episodes_finished: u64,
        seed: u64,
    ) -> Result<(), String> {
        self.env.restore_training_starts(values)?;
        self.env.set_training_episode(episodes_finished);
        self.env.reset(seed, &mut self.stepper.obs);
        if let Some(noise) = &mut self.correlated {
            noise.start_episode(seed);
        }
        Ok(())
    }

    /// The number of policy parameters `step` expects.
    pub fn param_count(&self) -> usize {
        self.policy.n_params()
    }

    /// Steps the env with the chosen action, records the transition, and moves on or starts
    /// a new episode.
    fn act(&mut self, record: &mut [f32]) -> EpisodeEnd {
        let s = &mut self.stepper;
        self.episode_actions.extend_from_slice(&s.env_action);
        let truncated = s.step(self.env.as_mut());
        self.layout.write(
            record,
            &s.obs,
            &s.squashed,
            &s.reward,
            &s.done,
            &s.next_obs,
            truncated,
        );

        let end = if s.done[self.done_column] {
            EpisodeEnd::Terminated
        } else if truncated {
            EpisodeEnd::Truncated
        } else {
            EpisodeEnd::Running
        };
        if end == EpisodeEnd::Running {
            s.advance();
        } else {
            self.episodes_finished += 1;
            self.env.training_episode_ended();
            self.episode_seed = self.rng.next_u64();
            self.env.set_training_episode(self.episodes_finished);
            self.env.reset(self.episode_seed, &mut s.obs);
            if let Some(noise) = &mut self.correlated {
                noise.start_episode(self.episode_seed);
            }
            self.episode_actions.clear();
        }
        end
    }

    pub fn state(&self) -> ActorState {
        ActorState {
            rng: self.rng.to_words(),
            episodes_finished: self.episodes_finished,
            episode_seed: self.episode_seed,
            episode_actions: self.episode_actions.clone(),
            obs: self.stepper.obs.clone(),
            training_starts: self.env.training_starts_state(),
        }
    }

    /// Puts the actor where `state` was: resets its env with the episode's seed and replays the
    /// episode's actions. Refuses a state of another shape, and one whose replay does not arrive
    /// at the recorded observation (another env, or a build whose physics differ); after such
    /// an error the actor is mid-replay and must be rebuilt.
    pub fn restore(&mut self, state: &ActorState) -> Result<(), String> {
        let a_dim = self.stepper.env_action.len();
        let rng = Rng::from_words(state.rng).ok_or("the actor's random state is invalid")?;
        let actions = state.episode_actions.chunks_exact(a_dim);
        if state.obs.len() != self.stepper.obs.len() || !actions.remainder().is_empty() {
            return Err(format!(
                "the actor state holds an observation of {} values and {} action values; this env \
                 needs {} per observation and {a_dim} per action",
                state.obs.len(),
                state.episode_actions.len(),
                self.stepper.obs.len()
            ));
        }
        let (starts, finished) = (&state.training_starts, state.episodes_finished);
        self.reset_with_training_starts(starts, finished, state.episode_seed)?;
        let s = &mut self.stepper;
        for action in actions {
            s.env_action.copy_from_slice(action);
            s.step(self.env.as_mut());
            s.advance();
            // The noise's stream goes on from where the episode stood.
            if let Some(noise) = &mut self.correlated {
                noise.draw(&mut self.buffers.eps[..a_dim]);
            }
        }
        let same = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        if !same(&s.obs, &state.obs) {
            return Err(format!(
                "replaying the episode's {} actions does not reach the recorded observation (another build of the env?)",
                state.episode_actions.len() / a_dim
            ));
        }
        self.rng = rng;
        self.episodes_finished = state.episodes_finished;
        self.episode_seed = state.episode_seed;
        self.episode_actions.clear();
        self.episode_actions
            .extend_from_slice(&state.episode_actions);
        Ok(())
    }
}
