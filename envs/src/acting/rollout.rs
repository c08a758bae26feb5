//! One recorded episode, for logs and pictures (`hiu rollout`).

use hiu_shared::policy::{PolicyBuffers, PolicyNet};
use hiu_shared::Rng;

use super::{Exploration, Stepper};
use crate::{Env, Snapshot};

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
    let mut s = Stepper::new(&spec);
    let mut buffers = None;
    env.reset(seed, &mut s.obs);
    let mut steps = Vec::with_capacity(horizon);
    for _ in 0..horizon {
        let before = env.snapshot();
        match &mut driver {
            Driver::Policy {
                policy,
                params,
                task,
            } => {
                let buffers = buffers.get_or_insert_with(|| PolicyBuffers::new(policy, 1));
                s.choose(
                    &spec,
                    (policy, params),
                    *task,
                    buffers,
                    Exploration::Deterministic,
                );
            }
            Driver::Random(rng) => {
                for (i, a) in s.env_action.iter_mut().enumerate() {
                    *a = rng.uniform_in(spec.action_low[i] as f64, spec.action_high[i] as f64)
                        as f32;
                }
            }
        }
        s.step(env);
        steps.push(RecordedStep {
            before,
            action: s.env_action.clone(),
            reward: s.reward.clone(),
            done: s.done.clone(),
        });
        s.advance();
        if stop_on_done.is_some_and(|task| s.done[task]) {
            break;
        }
    }
    (steps, env.snapshot())
}
