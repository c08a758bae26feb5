//! Navigation2D (docs/environments.md): a point particle that must reach (-2, -2); the composable
//! tasks reach x = -2 and y = -2 separately.

use hiu_shared::{EnvSpec, Rng};

use crate::env::{Env, Snapshot, Truncated, ValueBounds};

const GOAL: [f64; 2] = [-2.0, -2.0];
const START: [f64; 2] = [4.0, 4.0];
const BOUND: f64 = 7.0;
const NOISE_STD: f64 = 0.1;
const GOAL_TOLERANCE: f64 = 0.1;

/// The particle's position is both state and observation; the action is its velocity.
pub struct Navigation2D {
    spec: EnvSpec,
    max_episode_steps: usize,
    /// Episodes start anywhere in the box instead of near (4, 4) (see `with_uniform_start`).
    uniform_start: bool,
    position: [f64; 2],
    steps: usize,
    rng: Rng,
}

impl Navigation2D {
    pub const ID: &'static str = "navigation2d";
    /// Evaluation horizon of the paper.
    pub const HORIZON: usize = 30;
    /// The returns that mean a task was learned (the mean of a run's last 10 evaluations):
    /// the compound task's and each composable task's. Trained policies end near -181 and
    /// -112 (docs/reproduction/report.md); doing nothing scores -519 and -424.
    pub const LEARNED_COMPOUND: f64 = -195.0;
    pub const LEARNED_COMPOSABLE: f64 = -140.0;

    pub fn new(max_episode_steps: usize) -> Self {
        Navigation2D {
            spec: EnvSpec {
                id: Self::ID.to_string(),
                obs_dim: 2,
                action_low: vec![-1.0; 2],
                action_high: vec![1.0; 2],
                task_names: vec!["x".into(), "y".into(), "compound".into()],
                horizon: Self::HORIZON,
            },
            max_episode_steps,
            uniform_start: false,
            position: START,
            steps: 0,
            rng: Rng::new(0),
        }
    }

    /// Starts every episode at a position drawn uniformly from [-7, 7]^2, for training: the
    /// composable policies learn from the compound policy's experience alone, and from (4, 4)
    /// that experience is the diagonal path to the goal, where neither task's critic can tell
    /// its own coordinate and action from the other's (docs/reproduction/hiusac1_asymmetry.md).
    pub fn with_uniform_start(mut self) -> Self {
        self.uniform_start = true;
        self
    }

    /// The current position (for tests and rollouts).
    pub fn position(&self) -> [f64; 2] {
        self.position
    }

    /// Puts the particle at `position` without touching the step count or noise stream.
    pub fn set_position(&mut self, position: [f64; 2]) {
        self.position = position;
    }

    /// Rewards of taking `action` (already clipped) in `position`: [task x, task y, compound].
    pub fn rewards(position: [f64; 2], action: [f64; 2]) -> [f64; 3] {
        let shaped = |d: f64| -d - 2.0 * (1.0 + 10.0 * d).ln();
        let action_sq = action[0] * action[0] + action[1] * action[1];
        let dx = (position[0] - GOAL[0]).abs();
        let dy = (position[1] - GOAL[1]).abs();
        let d = (dx * dx + dy * dy).sqrt();
        [
            shaped(dx) - 2.5 * action_sq,
            shaped(dy) - 2.5 * action_sq,
            shaped(d) - 5.0 * action_sq,
        ]
    }

    /// Done flags of arriving in `position`: [task x, task y, compound].
    pub fn dones(position: [f64; 2]) -> [bool; 3] {
        let dx = (position[0] - GOAL[0]).abs();
        let dy = (position[1] - GOAL[1]).abs();
        [
            dx <= GOAL_TOLERANCE,
            dy <= GOAL_TOLERANCE,
            (dx * dx + dy * dy).sqrt() <= GOAL_TOLERANCE,
        ]
    }

    fn write_obs(&self, obs: &mut [f32]) {
        obs[0] = self.position[0] as f32;
        obs[1] = self.position[1] as f32;
    }
}

impl Env for Navigation2D {
    /// The position is clamped to +-`BOUND` (7); the largest reward magnitude measured over 150
    /// episodes of random and extreme actions is 32.4.
    fn value_bounds(&self) -> ValueBounds {
        ValueBounds {
            obs: 10.0,
            reward: 100.0,
        }
    }

    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.rng = Rng::new(seed);
        self.steps = 0;
        for (p, start) in self.position.iter_mut().zip(START) {
            *p = if self.uniform_start {
                self.rng.uniform_in(-BOUND, BOUND)
            } else {
                (start + NOISE_STD * self.rng.normal()).clamp(-BOUND, BOUND)
            };
        }
        self.write_obs(obs);
    }

    fn step(
        &mut self,
        action: &[f32],
        next_obs: &mut [f32],
        reward: &mut [f32],
        done: &mut [bool],
    ) -> Truncated {
        let a = [
            (action[0] as f64).clamp(-1.0, 1.0),
            (action[1] as f64).clamp(-1.0, 1.0),
        ];
        for (r, value) in reward.iter_mut().zip(Self::rewards(self.position, a)) {
            *r = value as f32;
        }
        for (p, a) in self.position.iter_mut().zip(a) {
            *p = (*p + a + NOISE_STD * self.rng.normal()).clamp(-BOUND, BOUND);
        }
        done.copy_from_slice(&Self::dones(self.position));
        self.write_obs(next_obs);
        self.steps += 1;
        self.steps >= self.max_episode_steps
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot {
            joints: Vec::new(),
            arm: vec![self.position],
            object: None,
            goal: Some(GOAL),
        }
    }
}
