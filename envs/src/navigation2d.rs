//! Navigation2D (docs/environments.md): a point particle that must reach a goal point; each
//! composable task reaches one line of it. The paper's env has K = 2 (x = -2, y = -2, the goal
//! (-2, -2)); `navigation2d-4` has K = 4, one per direction (x = -2, x = +2, y = -2, y = +2),
//! and a compound task at one of the four corners, which combines the two directions that
//! lead there.

use hiu_shared::{EnvSpec, Rng};

use crate::env::{Env, Snapshot, Truncated, ValueBounds};

const BOUND: f64 = 7.0;
const NOISE_STD: f64 = 0.1;
const GOAL_TOLERANCE: f64 = 0.1;

/// A composable task: reach the line where coordinate `axis` equals `at`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Line {
    axis: usize,
    at: f64,
}

/// What a Navigation2D's tasks ask: its composable tasks' lines, then the compound goal point.
#[derive(Clone, Debug, PartialEq)]
pub struct NavTasks {
    lines: Vec<Line>,
    goal: [f64; 2],
    names: Vec<String>,
}

impl NavTasks {
    /// The compound goal of the paper, and of navigation2d-4 unless its config says otherwise.
    pub const DEFAULT_GOAL: [f64; 2] = [-2.0, -2.0];

    /// The paper's: x = -2, y = -2 and the goal (-2, -2).
    pub fn paper() -> Self {
        let lines = vec![Line { axis: 0, at: -2.0 }, Line { axis: 1, at: -2.0 }];
        let names = ["x", "y", "compound"].map(String::from).to_vec();
        NavTasks {
            lines,
            goal: Self::DEFAULT_GOAL,
            names,
        }
    }

    /// K = 4: left (x = -2), right (x = +2), down (y = -2), up (y = +2), and the compound
    /// task at `goal`, one of the corners (±2, ±2).
    pub fn four_directions(goal: [f64; 2]) -> Result<Self, String> {
        if !goal.iter().all(|g| g.abs() == 2.0) {
            return Err(format!(
                "compound_goal = {goal:?}: must be a corner of the four lines, [±2.0, ±2.0]"
            ));
        }
        let lines = [(0, -2.0), (0, 2.0), (1, -2.0), (1, 2.0)]
            .map(|(axis, at)| Line { axis, at })
            .to_vec();
        let names = ["left", "right", "down", "up", "compound"]
            .map(String::from)
            .to_vec();
        Ok(NavTasks { lines, goal, names })
    }

    /// Where episodes start (up to noise): twice as far from the origin as the goal, on the
    /// other side, so that every corner of `navigation2d-4` is the same problem.
    fn start(&self) -> [f64; 2] {
        self.goal.map(|g| -2.0 * g)
    }

    /// Each composable task's distance from `position` to its line, then the compound task's
    /// to the goal.
    fn distances(&self, position: [f64; 2]) -> impl Iterator<Item = f64> + '_ {
        let lines = self
            .lines
            .iter()
            .map(move |l| (position[l.axis] - l.at).abs());
        lines.chain(std::iter::once(distance(position, self.goal)))
    }

    /// The env tasks' names: the composable tasks, then "compound".
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Rewards of taking `action` (already clipped) in `position`, one per task (the
    /// composable tasks, then the compound one): f(d) - 2.5 |a|^2 with d the distance to the
    /// task's line, and f(d) - 5 |a|^2 with d the distance to the goal, f(d) = -d - 2 ln(1 + 10 d).
    pub fn rewards(&self, position: [f64; 2], action: [f64; 2]) -> impl Iterator<Item = f64> + '_ {
        let shaped = |d: f64| -d - 2.0 * (1.0 + 10.0 * d).ln();
        let action_sq = action[0] * action[0] + action[1] * action[1];
        let k = self.lines.len();
        let weight = move |task: usize| if task < k { 2.5 } else { 5.0 };
        let distances = self.distances(position).enumerate();
        distances.map(move |(task, d)| shaped(d) - weight(task) * action_sq)
    }

    /// Done flags of arriving in `position`, one per task: within the goal tolerance of the
    /// task's line or goal point.
    pub fn dones(&self, position: [f64; 2]) -> impl Iterator<Item = bool> + '_ {
        self.distances(position).map(|d| d <= GOAL_TOLERANCE)
    }
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The particle's position is both state and observation; the action is its velocity.
pub struct Navigation2D {
    spec: EnvSpec,
    tasks: NavTasks,
    max_episode_steps: usize,
    /// Episodes start anywhere in the box instead of near (4, 4) (see `with_uniform_start`).
    uniform_start: bool,
    position: [f64; 2],
    steps: usize,
    rng: Rng,
}

impl Navigation2D {
    pub const ID: &'static str = "navigation2d";
    /// The env of `NavTasks::four_directions`.
    pub const FOUR_ID: &'static str = "navigation2d-4";
    /// Evaluation horizon of the paper.
    pub const HORIZON: usize = 30;
    /// The returns that mean a task was learned (the mean of a run's last 10 evaluations):
    /// the compound task's and each composable task's. Trained policies end near -181 and
    /// -112 (docs/reproduction/report.md); doing nothing scores -519 and -424.
    pub const LEARNED_COMPOUND: f64 = -195.0;
    pub const LEARNED_COMPOSABLE: f64 = -140.0;

    /// The paper's env.
    pub fn new(max_episode_steps: usize) -> Self {
        Self::with_tasks(Self::ID, NavTasks::paper(), max_episode_steps)
    }

    /// The env `id` of `tasks`.
    pub fn with_tasks(id: &str, tasks: NavTasks, max_episode_steps: usize) -> Self {
        let start = tasks.start();
        Navigation2D {
            spec: EnvSpec {
                id: id.to_string(),
                obs_dim: 2,
                action_low: vec![-1.0; 2],
                action_high: vec![1.0; 2],
                task_names: tasks.names.clone(),
                horizon: Self::HORIZON,
            },
            tasks,
            max_episode_steps,
            uniform_start: false,
            position: start,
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
        for (p, start) in self.position.iter_mut().zip(self.tasks.start()) {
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
        for (r, value) in reward.iter_mut().zip(self.tasks.rewards(self.position, a)) {
            *r = value as f32;
        }
        for (p, a) in self.position.iter_mut().zip(a) {
            *p = (*p + a + NOISE_STD * self.rng.normal()).clamp(-BOUND, BOUND);
        }
        for (d, value) in done.iter_mut().zip(self.tasks.dones(self.position)) {
            *d = value;
        }
        self.write_obs(next_obs);
        self.steps += 1;
        self.steps >= self.max_episode_steps
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot {
            joints: Vec::new(),
            arm: vec![self.position],
            object: None,
            goal: Some(self.tasks.goal),
        }
    }
}
