//! Evaluation (docs/evaluation.md): deterministic (or, as a diagnostic, sampled) rollouts of one
//! task's policy, scored on one reward, with the env's success measure and sparse-reward gate
//! where it has them.

use hiu_envs::acting::Stepper;
use hiu_envs::Env;
use hiu_shared::policy::{PolicyBuffers, PolicyNet};
use hiu_shared::Rng;

use super::EvalSpec;

/// One task's scores over an evaluation's episodes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalResult {
    pub mean: f64,
    pub std: f64,
    pub episodes: usize,
    /// The fraction of episodes whose end state is a success for the scored task (`Env::success`);
    /// `None` where the env defines no success measure.
    pub success: Option<f64>,
    /// The fraction of the episodes' steps whose state opens the env's sparse-reward gate
    /// (`Env::gate_open`; Pusher: the cylinder inside the gripper); `None` without a gate.
    pub capture: Option<f64>,
}

/// Rolls out the deterministic action tanh(mean) of policy `task` (with `eval.sampled`, actions
/// drawn from it) and sums the env reward `reward_column` per episode; success is judged for
/// task `reward_column` at each episode's end.
pub fn evaluate(
    env: &mut dyn Env,
    policy: &PolicyNet,
    params: &[f32],
    task: usize,
    reward_column: usize,
    eval: &EvalSpec,
) -> EvalResult {
    let spec = env.spec().clone();
    let mut buffers = PolicyBuffers::new(policy, 1);
    let mut noise = eval.sampled.then(|| Rng::new(eval.seed ^ NOISE_SALT));
    rollouts(env, reward_column, eval, |s| {
        s.choose(&spec, (policy, params), task, &mut buffers, noise.as_mut())
    })
}

/// Mixed into the evaluation seed for the sampled actions' noise, so that it is not the start
/// states' stream.
const NOISE_SALT: u64 = 0xA11_0153;

/// As `evaluate`, with actions drawn uniformly from the action box (the random-policy
/// baseline) by a generator seeded with `seed`.
pub fn evaluate_random(
    env: &mut dyn Env,
    reward_column: usize,
    eval: &EvalSpec,
    seed: u64,
) -> EvalResult {
    let spec = env.spec().clone();
    let mut rng = Rng::new(seed);
    rollouts(env, reward_column, eval, |s| {
        for a in &mut s.squashed {
            *a = rng.uniform_in(-1.0, 1.0) as f32;
        }
        s.scale(&spec);
    })
}

/// The protocol's episodes with the actions `choose` puts into the stepper, scored on reward
/// `reward_column`.
fn rollouts(
    env: &mut dyn Env,
    reward_column: usize,
    eval: &EvalSpec,
    mut choose: impl FnMut(&mut Stepper),
) -> EvalResult {
    let mut s = Stepper::new(env.spec());
    let mut returns = Vec::with_capacity(eval.episodes);
    let mut successes = Tally::default();
    let mut captures = Tally::default();
    for episode in 0..eval.episodes {
        env.reset(eval.seed.wrapping_add(episode as u64), &mut s.obs);
        let mut total = 0.0f64;
        for _ in 0..eval.horizon {
            choose(&mut s);
            s.step(env);
            total += s.reward[reward_column] as f64;
            captures.add(env.gate_open(&s.next_obs));
            if !eval.ignore_done && s.done[reward_column] {
                break;
            }
            s.advance();
        }
        returns.push(total);
        successes.add(env.success(reward_column));
    }
    let n = returns.len() as f64;
    let mean = returns.iter().sum::<f64>() / n;
    let var = returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n;
    EvalResult {
        mean,
        std: var.sqrt(),
        episodes: returns.len(),
        success: successes.fraction(),
        capture: captures.fraction(),
    }
}

/// Counts how often an optional yes/no measure said yes.
#[derive(Default)]
struct Tally {
    yes: u64,
    seen: u64,
}

impl Tally {
    fn add(&mut self, answer: Option<bool>) {
        if let Some(yes) = answer {
            self.yes += yes as u64;
            self.seen += 1;
        }
    }

    fn fraction(&self) -> Option<f64> {
        (self.seen > 0).then(|| self.yes as f64 / self.seen as f64)
    }
}
