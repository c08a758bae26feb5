//! Reacher (docs/environments.md): the planar 3-DoF arm must bring its end effector to a random
//! goal; the composable tasks reach the goal's x and its y separately.
//!
//! Action: joint torques in [-`TAU_MAX`, `TAU_MAX`] N m (0.4 N m, see `planar_arm` for why),
//! held for the 50 ms control period; values outside are clipped and non-finite ones count as 0.
//! Observation (8): `[q (3), qdot (3), goal_xy - ee_xy (2)]`, rad, rad/s and m.
//! Rewards and dones are functions of the state after the step (s_{t+1}) and of the action.
//! Success (evaluation): the end effector within `SUCCESS_RADIUS` (5 cm) of the goal at the
//! episode's end, on the task's own coordinate (x, y) or in the plane (compound).
//! The arm has no collision shapes here: there is nothing to touch, and the reference's
//! self-collision between non-adjacent links is left out (link 3 comes within 5 cm of link 1 in
//! 0.03% of uniform joint draws within the limits), as in Pusher.

use hiu_shared::{EnvSpec, Rng};

use crate::buffers::{copy_into, write_f32};
use crate::env::{Env, Snapshot, Truncated, ValueBounds};
use crate::planar_arm::{clip_torque, PlanarArm, JOINT_LIMIT, SEGMENTS, TAU_MAX};
use crate::success::planar_success;

/// An episode ends when the end effector crosses behind the base: ee_x <= this (m).
pub const EE_X_MIN: f64 = -0.10;
/// Resampling attempts before a reset falls back to a fixed valid draw (never reached in
/// practice: about 3 in 4 uniform arm draws are valid).
pub(crate) const MAX_DRAWS: usize = 10_000;

/// The distance reward R(d) = 3 exp(-d / 0.4).
pub fn distance_reward(d: f64) -> f64 {
    3.0 * (-d / 0.4).exp()
}

pub struct Reacher {
    spec: EnvSpec,
    max_episode_steps: usize,
    arm: PlanarArm,
    goal: [f64; 2],
    steps: usize,
}

impl Reacher {
    pub const ID: &'static str = "reacher";
    pub const HORIZON: usize = 750;
    pub const OBS_DIM: usize = 8;

    pub fn new(max_episode_steps: usize) -> Self {
        Reacher {
            spec: EnvSpec {
                id: Self::ID.to_string(),
                obs_dim: Self::OBS_DIM,
                action_low: vec![-TAU_MAX as f32; 3],
                action_high: vec![TAU_MAX as f32; 3],
                task_names: vec!["x".into(), "y".into(), "compound".into()],
                horizon: Self::HORIZON,
            },
            max_episode_steps,
            arm: PlanarArm::reference(),
            goal: [0.55, 0.25],
            steps: 0,
        }
    }

    /// Rewards of arriving with the end effector at `ee` under torques `tau` (N m), goal `goal`:
    /// [task x, task y, compound], with ctrl = 0.25 sum (tau / tau_max)^2.
    pub fn rewards(ee: [f64; 2], goal: [f64; 2], tau: [f64; 3]) -> [f64; 3] {
        let ctrl = 0.25 * tau.iter().map(|t| (t / TAU_MAX).powi(2)).sum::<f64>();
        let dx = goal[0] - ee[0];
        let dy = goal[1] - ee[1];
        [
            distance_reward(dx.abs()) - ctrl,
            distance_reward(dy.abs()) - ctrl,
            distance_reward((dx * dx + dy * dy).sqrt()) - ctrl,
        ]
    }

    /// Done flags of arriving with the end effector at `ee`: the same for every task.
    pub fn dones(ee: [f64; 2]) -> [bool; 3] {
        [ee[0] <= EE_X_MIN; 3]
    }

    /// Joint angles of a reset: uniform in the limits, redrawn until the end effector is in
    /// front of the base (ee_x > -0.10).
    pub fn sample_arm(rng: &mut Rng) -> [f64; 3] {
        for _ in 0..MAX_DRAWS {
            let q = [0; 3].map(|_| rng.uniform_in(-JOINT_LIMIT, JOINT_LIMIT));
            if PlanarArm::forward_kinematics(&SEGMENTS, &q)[0] > EE_X_MIN {
                return q;
            }
        }
        [0.0; 3]
    }

    /// A goal of a reset: x in [0.40, 0.70], y in [-0.20, 0.70], redrawn until 0.5 <= |g| <= 0.8.
    pub fn sample_goal(rng: &mut Rng) -> [f64; 2] {
        for _ in 0..MAX_DRAWS {
            let g = [rng.uniform_in(0.40, 0.70), rng.uniform_in(-0.20, 0.70)];
            let norm = (g[0] * g[0] + g[1] * g[1]).sqrt();
            if (0.5..=0.8).contains(&norm) {
                return g;
            }
        }
        [0.55, 0.25]
    }

    pub fn arm(&self) -> &PlanarArm {
        &self.arm
    }

    pub fn goal(&self) -> [f64; 2] {
        self.goal
    }

    /// Puts the arm in state (q, qdot) and the goal at `goal` (for tests and rollouts); the step
    /// count is untouched.
    pub fn set_state(&mut self, q: [f64; 3], qdot: [f64; 3], goal: [f64; 2]) {
        self.arm.set_state(&q, &qdot);
        self.goal = goal;
    }

    /// End-effector position in the plane, as simulated.
    pub fn end_effector(&self) -> [f64; 2] {
        let ee = self.arm.end_effector();
        [ee[0], ee[1]]
    }

    /// Writes `[q, qdot, goal - ee]` (as much of it as `obs` holds).
    pub fn write_obs(&self, obs: &mut [f32]) {
        debug_assert!(obs.len() >= Self::OBS_DIM);
        let (mut q, mut qdot) = ([0.0; 3], [0.0; 3]);
        self.arm.positions(&mut q);
        self.arm.velocities(&mut qdot);
        let ee = self.end_effector();
        let d = [self.goal[0] - ee[0], self.goal[1] - ee[1]];
        write_f32(obs, [&q[..], &qdot, &d]);
    }
}

impl Env for Reacher {
    /// Angles within the joint limits (2.18 rad), speeds measured under 1 rad/s and rewards
    /// under 3 over 150 episodes of random and extreme torques.
    fn value_bounds(&self) -> ValueBounds {
        ValueBounds {
            obs: 10.0,
            reward: 20.0,
        }
    }

    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// Rebuilds the simulation from scratch, so an episode depends on nothing but `seed` and
    /// the actions (no contact or solver caches survive from the previous episode).
    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        let mut rng = Rng::new(seed);
        let q = Self::sample_arm(&mut rng);
        self.goal = Self::sample_goal(&mut rng);
        self.arm = PlanarArm::reference();
        self.arm.set_state(&q, &[0.0; 3]);
        self.steps = 0;
        self.write_obs(obs);
    }

    fn step(
        &mut self,
        action: &[f32],
        next_obs: &mut [f32],
        reward: &mut [f32],
        done: &mut [bool],
    ) -> Truncated {
        let tau = [0, 1, 2].map(|i| clip_torque(action.get(i).copied().unwrap_or(0.0)));
        self.arm.step(&tau);
        let ee = self.end_effector();
        for (r, value) in reward.iter_mut().zip(Self::rewards(ee, self.goal, tau)) {
            *r = value as f32;
        }
        copy_into(done, &Self::dones(ee));
        self.write_obs(next_obs);
        self.steps += 1;
        self.steps >= self.max_episode_steps
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot {
            goal: Some(self.goal),
            ..self.arm.snapshot()
        }
    }

    fn physics_substeps(&self) -> usize {
        self.arm.substeps()
    }

    fn success(&self, task: usize) -> Option<bool> {
        Some(planar_success(self.end_effector(), self.goal, task))
    }

    /// The observation's last two values are goal_xy - ee_xy.
    fn success_in(&self, obs: &[f32], _terminated: bool, task: usize) -> Option<bool> {
        let to_goal = [obs[6] as f64, obs[7] as f64];
        Some(planar_success([0.0; 2], to_goal, task))
    }
}
