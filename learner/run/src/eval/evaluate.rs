//! Evaluation (docs/evaluation.md): deterministic (or, as a diagnostic, sampled) rollouts of one
//! task's policy, scored on one reward, with the env's success measure and sparse-reward gate
//! where it has them.

use std::ops::Range;

use hiu_envs::acting::{CorrelatedNoise, Exploration, Stepper};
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
    /// The mean episode length in steps: the horizon, or fewer where the task terminated
    /// (where an episode's return mostly counts its steps, as Tray's balance, this tells them
    /// apart).
    pub length: f64,
    /// The fraction of episodes whose end state is a success for the scored task (`Env::success`);
    /// `None` where the env defines no success measure.
    pub success: Option<f64>,
    /// The fraction of the episodes' steps whose state opens the env's sparse-reward gate
    /// (`Env::gate_open`; Pusher: the cylinder inside the gripper); `None` without a gate.
    pub capture: Option<f64>,
    /// The fraction of the episodes in which the gate opened at all: with `capture` it tells a
    /// policy that seldom reaches the gate from one that reaches it and loses it. `None`
    /// without a gate.
    pub captured: Option<f64>,
}

/// Rolls out the deterministic action tanh(mean) of policy `task` (with `eval.sampled`, actions
/// drawn from it) and sums the env reward `reward_column` per episode; success is judged for
/// task `reward_column` at each episode's end. `EpisodeRecord::summary` scores them.
pub fn evaluate_episodes(
    env: &mut dyn Env,
    policy: &PolicyNet,
    params: &[f32],
    task: usize,
    reward_column: usize,
    eval: &EvalSpec,
) -> Vec<EpisodeRecord> {
    let mut noise = sampling_noise(eval, policy.action_dim);
    policy_episodes(
        env,
        (policy, params),
        (task, reward_column),
        eval,
        0..eval.episodes,
        noise.as_mut(),
    )
}

/// Mixed into the evaluation seed for the sampled actions' noise, so that it is not the start
/// states' stream.
const NOISE_SALT: u64 = 0xA11_0153;

/// Where a sampled evaluation's draws come from: as training draws them, independent or
/// correlated over steps (`train.noise_correlation_steps`).
pub(super) enum SampledNoise {
    /// One stream over all of a task's episodes.
    Independent(Rng),
    /// Each episode's stream from its start seed, as an actor's is.
    Correlated(CorrelatedNoise),
}

impl SampledNoise {
    fn start_episode(&mut self, episode_seed: u64) {
        if let SampledNoise::Correlated(noise) = self {
            noise.start_episode(episode_seed);
        }
    }

    fn exploration(&mut self) -> Exploration<'_> {
        match self {
            SampledNoise::Independent(rng) => Exploration::Independent(rng),
            SampledNoise::Correlated(noise) => Exploration::Correlated(noise),
        }
    }
}

/// A sampled evaluation's noise for one task (of a policy with `action_dim` actions), the same
/// stream for every task; none for the deterministic protocol.
pub(super) fn sampling_noise(eval: &EvalSpec, action_dim: usize) -> Option<SampledNoise> {
    let steps = eval.noise_correlation_steps;
    eval.sampled.then(|| match steps > 0.0 {
        true => SampledNoise::Correlated(CorrelatedNoise::new(steps, action_dim)),
        false => SampledNoise::Independent(Rng::new(eval.seed ^ NOISE_SALT)),
    })
}

/// As `evaluate_episodes` (scored), with actions drawn uniformly from the action box (the random-policy
/// baseline) by a generator seeded with `seed`.
pub fn evaluate_random(
    env: &mut dyn Env,
    reward_column: usize,
    eval: &EvalSpec,
    seed: u64,
) -> EvalResult {
    let spec = env.spec().clone();
    let mut rng = Rng::new(seed);
    let scores = episodes_of(env, reward_column, eval, 0..eval.episodes, |s, _| {
        for a in &mut s.squashed {
            *a = rng.uniform_in(-1.0, 1.0) as f32;
        }
        s.scale(&spec);
    });
    EpisodeRecord::summary(&scores)
}

/// As `evaluate_episodes` (scored), doing nothing: every action 0 (the nearest bound where an
/// action box leaves 0 out), the floor a learned policy must beat.
pub fn evaluate_zero_action(
    env: &mut dyn Env,
    reward_column: usize,
    eval: &EvalSpec,
) -> EvalResult {
    let spec = env.spec().clone();
    let zero: Vec<f32> = spec
        .action_low
        .iter()
        .zip(&spec.action_high)
        .map(|(&lo, &hi)| (2.0 * (0.0 - lo) / (hi - lo) - 1.0).clamp(-1.0, 1.0))
        .collect();
    let scores = episodes_of(env, reward_column, eval, 0..eval.episodes, |s, _| {
        s.squashed.copy_from_slice(&zero);
        s.scale(&spec);
    });
    EpisodeRecord::summary(&scores)
}

/// Episodes `episodes` of `evaluate_episodes`' rollouts of policy `task` on reward `reward_column`,
/// each scored on its own; actions drawn with `noise`, the deterministic ones without.
pub(super) fn policy_episodes(
    env: &mut dyn Env,
    (policy, params): (&PolicyNet, &[f32]),
    (task, reward_column): (usize, usize),
    eval: &EvalSpec,
    episodes: Range<usize>,
    mut noise: Option<&mut SampledNoise>,
) -> Vec<EpisodeRecord> {
    let spec = env.spec().clone();
    let mut buffers = PolicyBuffers::new(policy, 1);
    episodes_of(env, reward_column, eval, episodes, |s, episode_seed| {
        let explore = match noise.as_deref_mut() {
            Some(noise) => {
                if let Some(seed) = episode_seed {
                    noise.start_episode(seed);
                }
                noise.exploration()
            }
            None => Exploration::Deterministic,
        };
        s.choose(&spec, (policy, params), task, &mut buffers, explore)
    })
}

/// Episodes `episodes` of the protocol with the actions `choose` puts into the stepper (told
/// the episode's start seed at its first step), scored on reward `reward_column`.
fn episodes_of(
    env: &mut dyn Env,
    reward_column: usize,
    eval: &EvalSpec,
    episodes: Range<usize>,
    mut choose: impl FnMut(&mut Stepper, Option<u64>),
) -> Vec<EpisodeRecord> {
    let mut s = Stepper::new(env.spec());
    env.set_active_task(Some(reward_column));
    episodes
        .map(|episode| run_episode(env, &mut s, reward_column, eval, episode, &mut choose))
        .collect()
}

/// What one evaluation episode did, scored on one reward (a row of `hiu eval --episodes-csv`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeRecord {
    /// The sum of the scored reward.
    pub total: f64,
    /// Steps run: the horizon, or fewer where the scored task terminated.
    pub steps: usize,
    /// Whether the end state is a success for the scored task (`Env::success`).
    pub success: Option<bool>,
    /// Steps after which the env's sparse-reward gate was open (`Env::gate_open`), and the
    /// first of them (0-based); `None` without a gate.
    pub gate_open_steps: Option<usize>,
    pub first_gate_open: Option<usize>,
    /// How far (m) the env's object ended from where it started, and from the end effector
    /// (`Snapshot`): 0 moved is a cylinder never touched; `None` without an object.
    pub object_moved: Option<f64>,
    pub object_to_effector: Option<f64>,
    /// And from the robot's shapes (`Env::object_clearance`): about 0 for an object left
    /// against the arm.
    pub object_to_arm: Option<f64>,
    /// And from the goal (an env with an object and a goal): how far a held object stopped
    /// short of it.
    pub object_to_goal: Option<f64>,
}

impl EpisodeRecord {
    /// An episode known by its scores alone, without the object's measures (where no env in
    /// this process ran it, or a test made it up).
    pub fn scored(
        total: f64,
        steps: usize,
        success: Option<bool>,
        gate_open_steps: Option<usize>,
    ) -> Self {
        EpisodeRecord {
            total,
            steps,
            success,
            gate_open_steps,
            first_gate_open: None,
            object_moved: None,
            object_to_effector: None,
            object_to_arm: None,
            object_to_goal: None,
        }
    }

    /// The scores of a task's episodes, in episode order (so that the mean's sum runs in the
    /// same order however the episodes were shared out).
    pub fn summary(records: &[EpisodeRecord]) -> EvalResult {
        let n = records.len() as f64;
        let mean = records.iter().map(|r| r.total).sum::<f64>() / n;
        let var = records
            .iter()
            .map(|r| (r.total - mean).powi(2))
            .sum::<f64>()
            / n;
        let mut successes = Tally::default();
        let mut gate = Tally::default();
        let mut captured = Tally::default();
        for r in records {
            successes.add(r.success);
            if let Some(open) = r.gate_open_steps {
                gate.yes += open as u64;
                gate.seen += r.steps as u64;
                captured.add((r.steps > 0).then_some(open > 0));
            }
        }
        EvalResult {
            mean,
            std: var.sqrt(),
            episodes: records.len(),
            length: records.iter().map(|r| r.steps as f64).sum::<f64>() / n,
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
    choose: &mut impl FnMut(&mut Stepper, Option<u64>),
) -> EpisodeRecord {
    let seed = eval.seed.wrapping_add(episode as u64);
    env.reset(seed, &mut s.obs);
    let object_start = env.snapshot().object;
    let mut total = 0.0f64;
    let mut steps = 0;
    let (mut gate_open_steps, mut first_gate_open) = (None, None);
    for step in 0..eval.horizon {
        choose(s, (step == 0).then_some(seed));
        s.step(env);
        steps += 1;
        total += s.reward[reward_column] as f64;
        if let Some(open) = env.gate_open(&s.next_obs) {
            *gate_open_steps.get_or_insert(0) += open as usize;
            if open {
                first_gate_open.get_or_insert(step);
            }
        }
        if !eval.ignore_done && s.done[reward_column] {
            break;
        }
        s.advance();
    }
    let end = env.snapshot();
    let distance = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let object_moved = end.object.zip(object_start).map(|(a, b)| distance(a, b));
    let effector = end.arm.last().copied();
    EpisodeRecord {
        total,
        steps,
        success: env.success(reward_column),
        gate_open_steps,
        first_gate_open,
        object_moved,
        object_to_effector: end.object.zip(effector).map(|(a, b)| distance(a, b)),
        object_to_arm: env.object_clearance(),
        object_to_goal: end.object.zip(end.goal).map(|(a, b)| distance(a, b)),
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

    fn episode(
        total: f64,
        success: Option<bool>,
        gate: Option<usize>,
        steps: usize,
    ) -> EpisodeRecord {
        EpisodeRecord::scored(total, steps, success, gate)
    }

    #[test]
    fn a_summary_counts_gate_steps_over_all_episodes_and_captured_episodes_among_episodes() {
        let scores = [
            episode(1.0, Some(true), Some(0), 100),
            episode(2.0, Some(false), Some(30), 100),
            episode(4.0, Some(false), Some(0), 50),
            episode(5.0, Some(true), Some(1), 10),
        ];
        let r = EpisodeRecord::summary(&scores);
        assert_eq!(r.mean, 3.0);
        assert_eq!(r.std, 2.5f64.sqrt());
        assert_eq!(r.episodes, 4);
        assert_eq!(r.success, Some(0.5));
        assert_eq!(r.capture, Some(31.0 / 260.0));
        assert_eq!(r.captured, Some(0.5));

        let no_gate = [episode(1.0, None, None, 30), episode(3.0, None, None, 30)];
        let r = EpisodeRecord::summary(&no_gate);
        assert_eq!(
            (r.mean, r.success, r.capture, r.captured),
            (2.0, None, None, None)
        );
    }
}
