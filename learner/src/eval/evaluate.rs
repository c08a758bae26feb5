//! Evaluation (docs/evaluation.md): deterministic (or, as a diagnostic, sampled) rollouts of one
//! task's policy, scored on one reward, with the env's success measure and sparse-reward gate
//! where it has them.

use std::ops::Range;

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
    /// The fraction of the episodes in which the gate opened at all: with `capture` it tells a
    /// policy that seldom reaches the gate from one that reaches it and loses it. `None`
    /// without a gate, and from an evaluator process (its results do not carry it).
    pub captured: Option<f64>,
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
    let mut noise = eval.sampled.then(|| Rng::new(eval.seed ^ NOISE_SALT));
    let episodes = 0..eval.episodes;
    let scores = policy_episodes(
        env,
        (policy, params),
        (task, reward_column),
        eval,
        episodes,
        noise.as_mut(),
    );
    EpisodeScore::summary(&scores)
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
    let scores = episodes_of(env, reward_column, eval, 0..eval.episodes, |s| {
        for a in &mut s.squashed {
            *a = rng.uniform_in(-1.0, 1.0) as f32;
        }
        s.scale(&spec);
    });
    EpisodeScore::summary(&scores)
}

/// Episodes `episodes` of `evaluate`'s rollouts of policy `task` on reward `reward_column`,
/// each scored on its own; actions drawn with `noise`, the deterministic ones without.
pub(super) fn policy_episodes(
    env: &mut dyn Env,
    (policy, params): (&PolicyNet, &[f32]),
    (task, reward_column): (usize, usize),
    eval: &EvalSpec,
    episodes: Range<usize>,
    mut noise: Option<&mut Rng>,
) -> Vec<EpisodeScore> {
    let spec = env.spec().clone();
    let mut buffers = PolicyBuffers::new(policy, 1);
    episodes_of(env, reward_column, eval, episodes, |s| {
        let explore = noise.as_deref_mut();
        s.choose(&spec, (policy, params), task, &mut buffers, explore)
    })
}

/// Episodes `episodes` of the protocol with the actions `choose` puts into the stepper, scored
/// on reward `reward_column`.
fn episodes_of(
    env: &mut dyn Env,
    reward_column: usize,
    eval: &EvalSpec,
    episodes: Range<usize>,
    mut choose: impl FnMut(&mut Stepper),
) -> Vec<EpisodeScore> {
    let mut s = Stepper::new(env.spec());
    episodes
        .map(|episode| run_episode(env, &mut s, reward_column, eval, episode, &mut choose))
        .collect()
}

/// What one evaluation episode scored on one reward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct EpisodeScore {
    total: f64,
    success: Option<bool>,
    gate: Tally,
}

impl EpisodeScore {
    /// The scores of a task's episodes, in episode order (so that the mean's sum runs in the
    /// same order however the episodes were shared out).
    pub(super) fn summary(scores: &[EpisodeScore]) -> EvalResult {
        let n = scores.len() as f64;
        let mean = scores.iter().map(|s| s.total).sum::<f64>() / n;
        let var = scores.iter().map(|s| (s.total - mean).powi(2)).sum::<f64>() / n;
        let mut successes = Tally::default();
        let mut gate = Tally::default();
        let mut captured = Tally::default();
        for s in scores {
            successes.add(s.success);
            gate.yes += s.gate.yes;
            gate.seen += s.gate.seen;
            captured.add((s.gate.seen > 0).then_some(s.gate.yes > 0));
        }
        EvalResult {
            mean,
            std: var.sqrt(),
            episodes: scores.len(),
            success: successes.fraction(),
            capture: gate.fraction(),
            captured: captured.fraction(),
        }
    }
}

/// Episode `episode` of the protocol: from the env's start state of seed `eval.seed +
/// episode`, which fixes its whole course, so it scores the same on any env instance.
fn run_episode(
    env: &mut dyn Env,
    s: &mut Stepper,
    reward_column: usize,
    eval: &EvalSpec,
    episode: usize,
    choose: &mut impl FnMut(&mut Stepper),
) -> EpisodeScore {
    env.reset(eval.seed.wrapping_add(episode as u64), &mut s.obs);
    let mut total = 0.0f64;
    let mut gate = Tally::default();
    for _ in 0..eval.horizon {
        choose(s);
        s.step(env);
        total += s.reward[reward_column] as f64;
        gate.add(env.gate_open(&s.next_obs));
        if !eval.ignore_done && s.done[reward_column] {
            break;
        }
        s.advance();
    }
    EpisodeScore {
        total,
        success: env.success(reward_column),
        gate,
    }
}

/// Counts how often an optional yes/no measure said yes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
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

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(total: f64, success: Option<bool>, (yes, seen): (u64, u64)) -> EpisodeScore {
        EpisodeScore {
            total,
            success,
            gate: Tally { yes, seen },
        }
    }

    #[test]
    fn a_summary_counts_gate_steps_over_all_episodes_and_captured_episodes_among_episodes() {
        let scores = [
            episode(1.0, Some(true), (0, 100)),
            episode(2.0, Some(false), (30, 100)),
            episode(4.0, Some(false), (0, 50)),
            episode(5.0, Some(true), (1, 10)),
        ];
        let r = EpisodeScore::summary(&scores);
        assert_eq!(r.mean, 3.0);
        assert_eq!(r.std, 2.5f64.sqrt());
        assert_eq!(r.episodes, 4);
        assert_eq!(r.success, Some(0.5));
        assert_eq!(r.capture, Some(31.0 / 260.0));
        assert_eq!(r.captured, Some(0.5));

        let no_gate = [episode(1.0, None, (0, 0)), episode(3.0, None, (0, 0))];
        let r = EpisodeScore::summary(&no_gate);
        assert_eq!(
            (r.mean, r.success, r.capture, r.captured),
            (2.0, None, None, None)
        );
    }
}
