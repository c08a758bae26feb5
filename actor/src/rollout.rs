//! One recorded episode, for logs and pictures (`hiu rollout`).

use hiu_envs::{Env, Snapshot};
use hiu_shared::nn::Rows;
use hiu_shared::policy::{PolicyBuffers, PolicyNet};
use hiu_shared::Rng;

/// Who acts in a rollout.
pub enum Driver<'a> {
    /// The deterministic action tanh(mean) of policy `task`.
    Policy {
        policy: &'a PolicyNet,
        params: &'a [f32],
        task: usize,
    },
    /// Uniform random actions in the env's bounds.
    Random(Rng),
}

/// The state before step t, the action taken (env units), and what it earned.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordedStep {
    pub before: Snapshot,
    pub action: Vec<f32>,
    pub reward: Vec<f32>,
    pub done: Vec<bool>,
}

/// Runs one episode from env seed `seed` for up to `horizon` steps, ending early when the env
/// task `stop_on_done` terminates. Returns the steps and the final state.
pub fn rollout(
    env: &mut dyn Env,
    mut driver: Driver<'_>,
    seed: u64,
    horizon: usize,
    stop_on_done: Option<usize>,
) -> (Vec<RecordedStep>, Snapshot) {
    let spec = env.spec().clone();
    let (mut obs, mut next_obs) = (vec![0.0; spec.obs_dim], vec![0.0; spec.obs_dim]);
    let (mut reward, mut done) = (vec![0.0; spec.n_tasks()], vec![false; spec.n_tasks()]);
    let mut action = vec![0.0; spec.action_dim()];
    let mut buffers = match &driver {
        Driver::Policy { policy, .. } => Some(PolicyBuffers::new(policy, 1)),
        Driver::Random(_) => None,
    };
    env.reset(seed, &mut obs);
    let mut steps = Vec::with_capacity(horizon);
    for _ in 0..horizon {
        let before = env.snapshot();
        match (&mut driver, buffers.as_mut()) {
            (
                Driver::Policy {
                    policy,
                    params,
                    task,
                },
                Some(buf),
            ) => {
                buf.zero_noise(1);
                policy.forward(params, Rows::dense(&obs, 1, spec.obs_dim), buf);
                spec.scale_action(&buf.action[*task][..spec.action_dim()], &mut action);
            }
            (Driver::Random(rng), _) => {
                for (i, a) in action.iter_mut().enumerate() {
                    *a = rng.uniform_in(spec.action_low[i] as f64, spec.action_high[i] as f64)
                        as f32;
                }
            }
            (Driver::Policy { .. }, None) => unreachable!("policy drivers get buffers"),
        }
        env.step(&action, &mut next_obs, &mut reward, &mut done);
        steps.push(RecordedStep {
            before,
            action: action.clone(),
            reward: reward.clone(),
            done: done.clone(),
        });
        std::mem::swap(&mut obs, &mut next_obs);
        if stop_on_done.is_some_and(|task| done[task]) {
            break;
        }
    }
    (steps, env.snapshot())
}
