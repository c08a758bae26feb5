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
//!
//! Anchored at the cylinder (`CaptureAnchor::Cylinder`) the roles swap: the cylinder and the
//! goal are the paper's draws and the arm is placed, a reverse curriculum over the very states
//! evaluations start from: a fraction l ~ U(0, 1) (U(0, ramp progress) with a ramp) of the way
//! from a capture pose (the cylinder in the pocket, the gripper pointing at the goal as near as
//! the arm can reach, `capture_heading`) back to the paper's drawn pose: first straight back
//! along the gripper's axis, then on the joint-space line to the paper's pose
//! (`arm_near_cylinder`). With `CaptureHeading::Any` the capture pose's heading is drawn
//! instead, so that the data also holds a held cylinder the gripper must steer to the goal:
//! from the paper's starts the policy reaches the pocket with whatever heading its approach
//! ends in. With `CaptureCurriculum::Frontier` l is drawn by `StartCurriculum` instead, most
//! often from where recent episodes captured about half the time.

use super::capture_starts::{CaptureAnchor, CaptureCurriculum, CaptureHeading, CaptureStarts};
use super::scene::Pusher;
use super::CYLINDER_RADIUS;
use crate::planar_arm::{PlanarArm, JOINT_LIMIT, SEGMENTS};
use crate::reacher::EE_X_MIN;
use hiu_shared::Rng;
use std::f64::consts::PI;

/// How far in front of the end effector a capture start puts the cylinder's centre (m): the
/// crossbar's face is 4.5 cm behind the end effector and the fingers' inner faces 6 cm to
/// either side, so the cylinder (radius 5 cm) has 1 cm all round, its centre inside the 3 cm
/// gate.
pub const POCKET_OFFSET: f64 = 0.015;
/// The steps (rad, 5 degrees) in which a capture pose turns the gripper away from the goal's
/// direction where the arm cannot reach it.
const HEADING_STEP: f64 = PI / 36.0;
/// How far (m) a start anchored at the cylinder pulls the gripper straight back from the
/// capture, past the pocket: the fingers' tips lie 4 cm ahead of the end effector, so at 15 cm
/// they clear the cylinder by 7.5 cm.
const RETREAT: f64 = 0.15;
/// The share of a start's way back (`CaptureStarts::ramp`) spent on that straight retreat.
const RETREAT_SHARE: f64 = 0.3;
/// How often a start anchored at the cylinder halves its way back before it falls back to the
/// capture pose itself.
const BACK_HALVINGS: i32 = 4;
/// The least clearance (m) between a capture start's cylinder and every arm shape.
const POCKET_CLEARANCE: f64 = 0.002;
/// How many uniform headings `CaptureHeading::Any` draws before it falls back to the goal's.
const HEADING_DRAWS: usize = 16;
/// A capture start's cylinder must lie this far in front of the line x = `EE_X_MIN` (m), where
/// an episode ends.
const DONE_LINE_MARGIN: f64 = 0.05;

impl Pusher {
    /// Starts training episodes as `starts` says (`CaptureStarts`), each near the pocket of the
    /// drawn arm pose (`in_gripper_frame`) where that pose leaves the cylinder clear of the arm
    /// and in front of the done line (`cylinder_near_pocket`); other episodes, and those poses, start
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

    /// The arm's pose and the cylinder's position a reset starts from, given the paper's draws
    /// `q` and `obj` (the arm built at `q`): a capture start if the current training episode
    /// draws one and the draws allow it (one draw decides, then its distances are drawn from
    /// `rng`), the paper's draws otherwise.
    pub(super) fn start_pose(
        &mut self,
        q: [f64; 3],
        obj: [f64; 2],
        rng: &mut Rng,
    ) -> ([f64; 3], [f64; 2]) {
        let starts = self.capture_starts.at_episode(self.training_episode);
        if starts.fraction == 0.0 || rng.uniform() >= starts.fraction {
            return (q, obj);
        }
        match starts.anchor {
            CaptureAnchor::Arm => self
                .cylinder_near_pocket(q, starts, rng)
                .map_or((q, obj), |obj| (q, obj)),
            CaptureAnchor::Cylinder => {
                let back = match starts.curriculum {
                    CaptureCurriculum::Uniform => {
                        rng.uniform() * self.capture_starts.ramp_progress(self.training_episode)
                    }
                    CaptureCurriculum::Frontier => self.start_curriculum.draw(rng),
                };
                let heading = match starts.heading {
                    CaptureHeading::Goal => Self::capture_heading(obj, self.goal(), q),
                    CaptureHeading::Any => Self::drawn_heading(obj, self.goal(), q, rng),
                };
                let start =
                    heading.and_then(|heading| self.arm_near_cylinder(q, obj, heading, back));
                // Scored where it starts: nearer than drawn where the way back halved, at the
                // paper's pose (all the way back) where no capture pose fits.
                if starts.curriculum == CaptureCurriculum::Frontier {
                    let started = start.map_or(1.0, |(_, back)| back);
                    self.start_curriculum.started_at(started);
                }
                start.map_or((q, obj), |(q, _)| (q, obj))
            }
        }
    }

    /// Where the cylinder of the arm (built at `q`) starts near its pocket, if that pose allows:
    /// the distances past the pocket and across the axis are drawn from `rng`.
    fn cylinder_near_pocket(
        &self,
        q: [f64; 3],
        starts: CaptureStarts,
        rng: &mut Rng,
    ) -> Option<[f64; 2]> {
        let ahead = POCKET_OFFSET + rng.uniform() * starts.reach;
        let across = (2.0 * rng.uniform() - 1.0) * starts.across;
        let obj = Self::in_gripper_frame(q, ahead, across);
        let clear = obj[0] - CYLINDER_RADIUS > EE_X_MIN + DONE_LINE_MARGIN
            && !self.arm_within(obj, POCKET_CLEARANCE);
        clear.then_some(obj)
    }

    /// The arm's pose a fraction `back` of the way from the capture pose of the cylinder at
    /// `obj` with the gripper at `heading` back to the paper's pose `paper`. The first
    /// `RETREAT_SHARE` of the way pulls the gripper straight back along its axis until the
    /// cylinder lies `RETREAT` ahead of the pocket (the last stretch of an approach, on which the fingers
    /// never touch it); the rest runs on the joint-space line from there to `paper`. Where a
    /// pose would overlap the cylinder, put the end effector behind the done line or is out of
    /// reach, `back` halves (`BACK_HALVINGS` times, then the capture pose itself). Returns the
    /// pose and the way back it lies at; None where even the capture pose overlaps. The arm is
    /// rebuilt at each pose tried.
    fn arm_near_cylinder(
        &mut self,
        paper: [f64; 3],
        obj: [f64; 2],
        heading: f64,
        back: f64,
    ) -> Option<([f64; 3], f64)> {
        let behind = |ahead: f64, near: [f64; 3]| Self::pose_behind(obj, heading, ahead, near);
        let capture = behind(POCKET_OFFSET, paper)?;
        let retreat = behind(POCKET_OFFSET + RETREAT, capture)?;
        (0..=BACK_HALVINGS).find_map(|halvings| {
            let back = if halvings == BACK_HALVINGS {
                0.0
            } else {
                back * 0.5f64.powi(halvings)
            };
            let q = if back <= RETREAT_SHARE {
                behind(POCKET_OFFSET + RETREAT * back / RETREAT_SHARE, capture)?
            } else {
                let t = (back - RETREAT_SHARE) / (1.0 - RETREAT_SHARE);
                std::array::from_fn(|i| retreat[i] + t * (paper[i] - retreat[i]))
            };
            if PlanarArm::forward_kinematics(&SEGMENTS, &q)[0] <= EE_X_MIN {
                return None;
            }
            self.rebuild(q, obj);
            (!self.arm_within(obj, POCKET_CLEARANCE)).then_some((q, back))
        })
    }

    /// Joint angles (within the limits) that put the cylinder at `obj` in the pocket with the
    /// gripper's heading from `capture_heading`: the first of a capture start's way back.
    pub fn capture_pose(obj: [f64; 2], goal: [f64; 2], near: [f64; 3]) -> Option<[f64; 3]> {
        let heading = Self::capture_heading(obj, goal, near)?;
        Self::pose_behind(obj, heading, POCKET_OFFSET, near)
    }

    /// The gripper's heading for a capture of the cylinder at `obj`: pointing from it at
    /// `goal`, so that driving forward pushes it there, or where the arm cannot reach that
    /// as near that heading as it can, in steps of `HEADING_STEP`; reachable both with the
    /// cylinder in the pocket and `RETREAT` further ahead (`pose_behind`). Over the paper's
    /// draws of seeds 1-200 the pocket pose pointing at the goal is out of reach for 78, and
    /// 137 turn once the retreat is required too (tested). None where no heading is.
    pub fn capture_heading(obj: [f64; 2], goal: [f64; 2], near: [f64; 3]) -> Option<f64> {
        let toward_goal = (goal[1] - obj[1]).atan2(goal[0] - obj[0]);
        let steps = (PI / HEADING_STEP).round() as i32;
        (0..=steps)
            .flat_map(|k| [k, -k])
            .map(|k| toward_goal + k as f64 * HEADING_STEP)
            .find(|&heading| Self::heading_reachable(obj, heading, near))
    }

    /// A capture heading for the cylinder at `obj` drawn from `rng` (`CaptureHeading::Any`):
    /// the first of up to `HEADING_DRAWS` uniform headings the arm reaches, else
    /// `capture_heading`'s.
    pub fn drawn_heading(
        obj: [f64; 2],
        goal: [f64; 2],
        near: [f64; 3],
        rng: &mut Rng,
    ) -> Option<f64> {
        (0..HEADING_DRAWS)
            .map(|_| (2.0 * rng.uniform() - 1.0) * PI)
            .find(|&heading| Self::heading_reachable(obj, heading, near))
            .or_else(|| Self::capture_heading(obj, goal, near))
    }

    /// Whether the arm reaches the cylinder at `obj` at `heading` both with it in the pocket
    /// and `RETREAT` further ahead (`pose_behind`).
    fn heading_reachable(obj: [f64; 2], heading: f64, near: [f64; 3]) -> bool {
        [POCKET_OFFSET, POCKET_OFFSET + RETREAT]
            .iter()
            .all(|&ahead| Self::pose_behind(obj, heading, ahead, near).is_some())
    }

    /// Joint angles (within the limits) that put the cylinder at `obj` `ahead` in front of the
    /// end effector on the gripper's axis, at angle `heading`: of the two elbow solutions, the
    /// one nearer `near` in joint space. None where the wrist is out of reach or neither
    /// solution keeps every joint within its limit.
    pub fn pose_behind(
        obj: [f64; 2],
        heading: f64,
        ahead: f64,
        near: [f64; 3],
    ) -> Option<[f64; 3]> {
        let [l0, l1, l2] = SEGMENTS;
        let (sin, cos) = heading.sin_cos();
        let back = ahead + l2;
        let wrist = [obj[0] - back * cos, obj[1] - back * sin];
        let reach2 = wrist[0] * wrist[0] + wrist[1] * wrist[1];
        let cos_elbow = (reach2 - l0 * l0 - l1 * l1) / (2.0 * l0 * l1);
        if !(-1.0..=1.0).contains(&cos_elbow) {
            return None;
        }
        let wrap = |a: f64| (a + PI).rem_euclid(2.0 * PI) - PI;
        let solution = |elbow: f64| {
            let shoulder =
                wrist[1].atan2(wrist[0]) - (l1 * elbow.sin()).atan2(l0 + l1 * elbow.cos());
            let q = [wrap(shoulder), elbow, wrap(heading - shoulder - elbow)];
            q.iter().all(|a| a.abs() <= JOINT_LIMIT).then_some(q)
        };
        let distance =
            |q: &[f64; 3]| -> f64 { q.iter().zip(&near).map(|(a, b)| (a - b).powi(2)).sum() };
        let elbow = cos_elbow.acos();
        [solution(elbow), solution(-elbow)]
            .into_iter()
            .flatten()
            .min_by(|a, b| distance(a).total_cmp(&distance(b)))
    }
}
