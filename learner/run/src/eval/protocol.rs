//! The evaluation protocol of a run: how many episodes, how long, from which start states.

use hiu_config::Config;

/// Constant mixed into the run seed for the evaluation start states.
const EVAL_SEED_SALT: u64 = 0x5EED_E7A1;

/// How evaluation episodes run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalSpec {
    pub episodes: usize,
    /// Steps per episode.
    pub horizon: usize,
    /// Navigation2D's protocol: always run the full horizon, ignoring termination.
    pub ignore_done: bool,
    /// Episode e starts from env seed `seed + e`: every evaluation (every iteration, every task)
    /// sees the same start states, so curves compare policies, not luck.
    pub seed: u64,
    /// Act with actions drawn from the policy (the exploration training sees), noise from a
    /// generator seeded by `seed`, instead of the deterministic tanh(mean): a diagnostic, e.g.
    /// for a sparse gate that training opens and the deterministic policy does not.
    pub sampled: bool,
    /// With `sampled`, the draws' correlation time in control steps, as training's
    /// (`train.noise_correlation_steps`; 0: independent from step to step).
    pub noise_correlation_steps: f64,
}

/// The evaluation protocol (docs/evaluation.md) of `config` with `episodes` rollouts per task. The
/// start states depend only on the run seed, so `hiu eval` reproduces a run's own evaluations.
pub fn eval_spec(config: &Config, episodes: usize) -> EvalSpec {
    EvalSpec {
        episodes,
        horizon: config.eval.horizon,
        ignore_done: config.eval.ignore_done,
        seed: config.run.seed ^ EVAL_SEED_SALT,
        sampled: false,
        noise_correlation_steps: config.train.noise_correlation_steps,
    }
}
