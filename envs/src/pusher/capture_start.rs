//! Capture starts: training episodes that begin with the cylinder already between the fingers
//! (`Pusher::with_capture_starts`). Not the paper's set-up, and off by default: the learned
//! policies hold a captured cylinder but reach the pocket from few start states
//! (docs/reproduction/pusher.md), and starting some episodes at the capture is the classic
//! remedy (a start-state curriculum) for a sparse reward that exploration seldom reaches.
//! Evaluations keep the paper's starts. With a reach the cylinder starts anywhere from the
//! pocket to that far ahead of it on the gripper's axis, so that the data also holds the last
//! approach: driving straight onto a cylinder in front; with a spread across the axis also off
//! it, so that the approach must steer. With a ramp the starts move out from the pocket and
//! thin out over the env's first training episodes, until they are the paper's.

use super::scene::Pusher;
use super::CYLINDER_RADIUS;
use crate::planar_arm::{PlanarArm, SEGMENTS};
use crate::reacher::EE_X_MIN;
use crate::EnvError;
use hiu_shared::Rng;

/// How far in front of the end effector a capture start puts the cylinder's centre (m): the
/// crossbar's face is 4.5 cm behind the end effector and the fingers' inner faces 6 cm to
/// either side, so the cylinder (radius 5 cm) has 1 cm all round, its centre inside the 3 cm
/// gate.
pub const POCKET_OFFSET: f64 = 0.015;
/// The largest capture-start reach or spread (m): a capture start is meant to lie near the
/// pocket, and 0.5 m is most of the arm's 0.8 m reach.
pub const MAX_CAPTURE_START_REACH: f64 = 0.5;
/// The least clearance (m) between a capture start's cylinder and every arm shape.
const POCKET_CLEARANCE: f64 = 0.002;
/// A capture start's cylinder must lie this far in front of the line x = `EE_X_MIN` (m), where
/// an episode ends.
const DONE_LINE_MARGIN: f64 = 0.05;

/// Where training episodes start the cylinder relative to the gripper; the default, all 0, is
/// the paper's starts.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CaptureStarts {
    /// The fraction of episodes (in [0, 1]) that start with the cylinder near the pocket.
    pub fraction: f64,
    /// Such a start puts the cylinder `POCKET_OFFSET + u * reach` in front of the end effector
    /// on the gripper's axis, u ~ U(0, 1) (m, at most `MAX_CAPTURE_START_REACH`): with a reach
    /// the last stretch of the approach is left to the policy. 0 is the pocket itself.
    pub reach: f64,
    /// And `v * across` across that axis, v ~ U(-1, 1) (m, at most `MAX_CAPTURE_START_REACH`),
    /// so that the approach must steer. 0 is on the axis.
    pub across: f64,
    /// Over the env's first `ramp` training episodes (`Env::set_training_episode`) the starts
    /// move out from the pocket and thin out: at episode e, with l = min(1, e / ramp), the
    /// fraction is `fraction * (1 - l)` and the reach and spread `l * reach`, `l * across`, so
    /// from episode `ramp` on every start is the paper's. 0 keeps them fixed.
    pub ramp: u64,
}

impl CaptureStarts {
    /// Refuses a fraction outside [0, 1] or a distance outside [0, `MAX_CAPTURE_START_REACH`].
    pub fn check(&self) -> Result<(), EnvError> {
        if !(0.0..=1.0).contains(&self.fraction) {
            return Err(EnvError::CaptureStarts(self.fraction.to_string()));
        }
        for (key, value) in [
            ("capture_start_reach", self.reach),
            ("capture_start_across", self.across),
        ] {
            if !(0.0..=MAX_CAPTURE_START_REACH).contains(&value) {
                return Err(EnvError::CaptureStartDistance(key, value.to_string()));
            }
        }
        Ok(())
    }

    /// Whether any option differs from the paper's starts.
    pub fn is_set(&self) -> bool {
        *self != CaptureStarts::default()
    }

    /// The starts of training episode `episode`, after the ramp's share of it.
    fn at_episode(&self, episode: u64) -> CaptureStarts {
        if self.ramp == 0 {
            return *self;
        }
        let out = (episode as f64 / self.ramp as f64).min(1.0);
        CaptureStarts {
            fraction: self.fraction * (1.0 - out),
            reach: self.reach * out,
            across: self.across * out,
            ramp: 0,
        }
    }
}

impl Pusher {
    /// Starts training episodes as `starts` says (`CaptureStarts`), each near the pocket of the
    /// drawn arm pose (`in_gripper_frame`) where that pose leaves the cylinder clear of the arm
    /// and in front of the done line (`capture_start`); other episodes, and those poses, start
    /// as usual. With the default the env's draws are the paper's, bit for bit. Panics on
    /// values `CaptureStarts::check` refuses.
    pub fn with_capture_starts(mut self, starts: CaptureStarts) -> Self {
        if let Err(e) = starts.check() {
            panic!("capture starts: {e}");
        }
        self.capture_starts = starts;
        self
    }

    /// The point `ahead` (m) in front of the end effector of the arm at joint angles `q`
    /// along the gripper's axis (at angle q_0 + q_1 + q_2) and `across` to its left; at
    /// (`POCKET_OFFSET`, 0), the cylinder centre between the fingers.
    pub fn in_gripper_frame(q: [f64; 3], ahead: f64, across: f64) -> [f64; 2] {
        let ee = PlanarArm::forward_kinematics(&SEGMENTS, &q);
        let (sin, cos) = q.iter().sum::<f64>().sin_cos();
        [
            ee[0] + ahead * cos - across * sin,
            ee[1] + ahead * sin + across * cos,
        ]
    }

    /// Where the cylinder of the arm (built at `q`) starts, if the current training episode
    /// draws a capture start and that pose allows one: one draw decides, then the distances
    /// past the pocket and across the axis are drawn from `rng`.
    pub(super) fn capture_start(&self, q: [f64; 3], rng: &mut Rng) -> Option<[f64; 2]> {
        let starts = self.capture_starts.at_episode(self.training_episode);
        if starts.fraction == 0.0 || rng.uniform() >= starts.fraction {
            return None;
        }
        let ahead = POCKET_OFFSET + rng.uniform() * starts.reach;
        let across = (2.0 * rng.uniform() - 1.0) * starts.across;
        let obj = Self::in_gripper_frame(q, ahead, across);
        let clear = obj[0] - CYLINDER_RADIUS > EE_X_MIN + DONE_LINE_MARGIN
            && !self.arm_within(obj, POCKET_CLEARANCE);
        clear.then_some(obj)
    }
}
