//! Capture starts: training episodes that begin with the cylinder already between the fingers
//! (`Pusher::with_capture_starts`). Not the paper's set-up, and off by default: the learned
//! policies hold a captured cylinder but reach the pocket from few start states
//! (docs/reproduction/pusher.md), and starting some episodes at the capture is the classic
//! remedy (a start-state curriculum) for a sparse reward that exploration seldom reaches.
//! Evaluations keep the paper's starts. With a reach (`Pusher::with_capture_start_reach`)
//! the cylinder starts anywhere from the pocket to that far ahead of it on the gripper's axis,
//! so that the data also holds the last approach: driving straight onto a cylinder in front;
//! with a spread across the axis (`Pusher::with_capture_start_across`) also off it, so that
//! the approach must steer.

use super::scene::Pusher;
use super::CYLINDER_RADIUS;
use crate::planar_arm::{PlanarArm, SEGMENTS};
use crate::reacher::EE_X_MIN;
use hiu_shared::Rng;

/// How far in front of the end effector a capture start puts the cylinder's centre (m): the
/// crossbar's face is 4.5 cm behind the end effector and the fingers' inner faces 6 cm to
/// either side, so the cylinder (radius 5 cm) has 1 cm all round, its centre inside the 3 cm
/// gate.
pub const POCKET_OFFSET: f64 = 0.015;
/// The largest capture-start reach or spread (m) `with_capture_start_reach` and
/// `with_capture_start_across` take: a capture start is meant to lie near the pocket, and
/// 0.5 m is most of the arm's 0.8 m reach.
pub const MAX_CAPTURE_START_REACH: f64 = 0.5;
/// The least clearance (m) between a capture start's cylinder and every arm shape.
const POCKET_CLEARANCE: f64 = 0.002;
/// A capture start's cylinder must lie this far in front of the line x = `EE_X_MIN` (m), where
/// an episode ends.
const DONE_LINE_MARGIN: f64 = 0.05;

impl Pusher {
    /// Starts each episode with probability `fraction` (in [0, 1]) with the cylinder in the
    /// pocket of the drawn arm pose (`in_gripper_frame`), where that pose leaves it clear of the
    /// arm and in front of the done line (`capture_start`); other episodes, and those poses,
    /// start as usual. With 0 the env's draws are the paper's, bit for bit.
    pub fn with_capture_starts(mut self, fraction: f64) -> Self {
        assert!(
            (0.0..=1.0).contains(&fraction),
            "capture starts: a fraction in [0, 1], not {fraction}"
        );
        self.capture_starts = fraction;
        self
    }

    /// Capture starts put the cylinder `POCKET_OFFSET + u * reach` in front of the end
    /// effector on the gripper's axis, u ~ U(0, 1) drawn after the capture-start draw: with
    /// `reach` > 0 (at most `MAX_CAPTURE_START_REACH`, m) a start may leave the last stretch
    /// of the approach to the policy. 0 (the default) is the pocket itself.
    pub fn with_capture_start_reach(mut self, reach: f64) -> Self {
        self.capture_start_reach = capture_start_distance("reach", reach);
        self
    }

    /// Capture starts also move the cylinder `v * across` (m, at most
    /// `MAX_CAPTURE_START_REACH`) across the gripper's axis, v ~ U(-1, 1) drawn after the
    /// reach's draw, so that the approach must steer to the pocket. Where that puts it
    /// against a finger the episode keeps the paper's cylinder. 0 (the default) is on the
    /// axis.
    pub fn with_capture_start_across(mut self, across: f64) -> Self {
        self.capture_start_across = capture_start_distance("spread", across);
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

    /// Where a capture start of the arm (built at `q`) puts the cylinder, if that pose allows
    /// one; draws the distances past the pocket and across the axis from `rng`.
    pub(super) fn capture_start(&self, q: [f64; 3], rng: &mut Rng) -> Option<[f64; 2]> {
        let ahead = POCKET_OFFSET + rng.uniform() * self.capture_start_reach;
        let across = (2.0 * rng.uniform() - 1.0) * self.capture_start_across;
        let obj = Self::in_gripper_frame(q, ahead, across);
        let clear = obj[0] - CYLINDER_RADIUS > EE_X_MIN + DONE_LINE_MARGIN
            && !self.arm_within(obj, POCKET_CLEARANCE);
        clear.then_some(obj)
    }
}

/// `value`, a capture start's reach or spread (m), if it lies in [0, `MAX_CAPTURE_START_REACH`].
fn capture_start_distance(what: &str, value: f64) -> f64 {
    assert!(
        (0.0..=MAX_CAPTURE_START_REACH).contains(&value),
        "capture start {what}: a distance in [0, {MAX_CAPTURE_START_REACH}] m, not {value}"
    );
    value
}
