//! One step of a policy in an env, written once for the actor, the evaluation and recorded
//! rollouts: choose the action, scale it to the env's bounds, step, move to the next state.

use hiu_shared::nn::Rows;
use hiu_shared::policy::{PolicyBuffers, PolicyNet};
use hiu_shared::EnvSpec;

use super::Exploration;
use crate::{Env, Truncated};

/// Where one env stands between steps, and the buffers a step fills: nothing allocates once
/// it is built.
pub struct Stepper {
    /// The current observation.
    pub obs: Vec<f32>,
    pub next_obs: Vec<f32>,
    /// The action in [-1, 1]^A, as a transition records it.
    pub squashed: Vec<f32>,
    /// The action in the env's bounds, as the env takes it.
    pub env_action: Vec<f32>,
    pub reward: Vec<f32>,
    pub done: Vec<bool>,
}

impl Stepper {
    /// Buffers for an env of `spec`.
    pub fn new(spec: &EnvSpec) -> Self {
        Stepper {
            obs: vec![0.0; spec.obs_dim],
            next_obs: vec![0.0; spec.obs_dim],
            squashed: vec![0.0; spec.action_dim()],
            env_action: vec![0.0; spec.action_dim()],
            reward: vec![0.0; spec.n_tasks()],
            done: vec![false; spec.n_tasks()],
        }
    }

    /// Chooses policy `task`'s action at `obs` under `params` (`buffers` are the policy's, for
    /// one row): a ~ pi(.|s) with the draws of `explore`, or the deterministic tanh(mean); then
    /// scales it for the env.
    pub fn choose(
        &mut self,
        spec: &EnvSpec,
        (policy, params): (&PolicyNet, &[f32]),
        task: usize,
        buffers: &mut PolicyBuffers<f32>,
        explore: Exploration<'_>,
    ) {
        match explore {
            Exploration::Deterministic => buffers.zero_noise(1),
            Exploration::Independent(rng) => buffers.sample_noise(rng, 1),
            Exploration::Correlated(noise) => noise.draw(&mut buffers.eps[..self.squashed.len()]),
        }
        policy.forward(params, Rows::dense(&self.obs, 1, self.obs.len()), buffers);
        let a_dim = self.squashed.len();
        self.squashed
            .copy_from_slice(&buffers.action[task][..a_dim]);
        self.scale(spec);
    }

    /// `env_action` from `squashed`.
    pub fn scale(&mut self, spec: &EnvSpec) {
        spec.scale_action(&self.squashed, &mut self.env_action);
    }

    /// Applies `env_action` to `env` in the state `obs`, filling the next observation, the
    /// rewards and the done flags.
    pub fn step(&mut self, env: &mut dyn Env) -> Truncated {
        env.step(
            &self.env_action,
            &mut self.next_obs,
            &mut self.reward,
            &mut self.done,
        )
    }

    /// The next state becomes the current one.
    pub fn advance(&mut self) {
        std::mem::swap(&mut self.obs, &mut self.next_obs);
    }
}
