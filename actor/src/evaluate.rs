//! Evaluation (docs/evaluation.md): deterministic rollouts of a task's policy scored on one reward.

use hiu_envs::Env;
use hiu_shared::nn::Rows;
use hiu_shared::policy::{PolicyBuffers, PolicyNet};

/// How evaluation episodes run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EvalSpec {
    pub episodes: usize,
    /// Steps per episode.
    pub horizon: usize,
    /// Navigation2D's protocol: always run the full horizon, ignoring termination.
    pub ignore_done: bool,
    /// Episode e starts from env seed `seed + e`: every evaluation (every iteration, every task)
    /// sees the same start states, so curves compare policies, not luck.
    pub seed: u64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalResult {
    pub mean: f64,
    pub std: f64,
    pub episodes: usize,
}

/// Rolls out the deterministic action tanh(mean) of policy `task` and sums the env reward
/// `reward_column` per episode.
pub fn evaluate(
    env: &mut dyn Env,
    policy: &PolicyNet,
    params: &[f32],
    task: usize,
    reward_column: usize,
    eval: &EvalSpec,
) -> EvalResult {
    let spec = env.spec().clone();
    let (mut obs, mut next_obs) = (vec![0.0; spec.obs_dim], vec![0.0; spec.obs_dim]);
    let mut env_action = vec![0.0; spec.action_dim()];
    let (mut reward, mut done) = (vec![0.0; spec.n_tasks()], vec![false; spec.n_tasks()]);
    let mut buffers = PolicyBuffers::new(policy, 1);
    buffers.zero_noise(1);
    let mut returns = Vec::with_capacity(eval.episodes);
    for episode in 0..eval.episodes {
        env.reset(eval.seed.wrapping_add(episode as u64), &mut obs);
        let mut total = 0.0f64;
        for _ in 0..eval.horizon {
            policy.forward(params, Rows::dense(&obs, 1, spec.obs_dim), &mut buffers);
            spec.scale_action(&buffers.action[task][..spec.action_dim()], &mut env_action);
            env.step(&env_action, &mut next_obs, &mut reward, &mut done);
            total += reward[reward_column] as f64;
            if !eval.ignore_done && done[reward_column] {
                break;
            }
            std::mem::swap(&mut obs, &mut next_obs);
        }
        returns.push(total);
    }
    let n = returns.len() as f64;
    let mean = returns.iter().sum::<f64>() / n;
    let var = returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n;
    EvalResult {
        mean,
        std: var.sqrt(),
        episodes: returns.len(),
    }
}
