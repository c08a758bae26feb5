//! What counts as a push: the cylinder at the goal, and moved there from where it started.

use super::scene::Pusher;
use crate::success::planar_success;

/// A success must have moved the cylinder this far (m): starts leave it a median 14 cm from the
/// goal, and one that started near the goal would otherwise count for a policy that never
/// touched it (a zero-action policy "succeeded" on 8%, 38% and 20% of the compound, x and y
/// starts).
pub const MIN_PUSH: f64 = 0.02;

impl Pusher {
    /// What a Pusher success is, as reports state it, and since which build it is counted so.
    pub const SUCCESS_NOTE: &'static str = "Success: the cylinder within 5 cm of the goal at \
        the episode's end (x: |dx|, y: |dy|) and at least 2 cm from where it started. The \
        zero-action rows apply the 2 cm rule; the runs' success columns are as their build \
        counted, and builds up to commit da33789 counted a cylinder left where it started near \
        the goal as a success.\n\n";

    /// Success for task `task`: at the goal, at least `MIN_PUSH` from the cylinder's start.
    pub fn pushed_to_goal(&self, task: usize) -> bool {
        self.at_goal(task) && self.cylinder_moved() >= MIN_PUSH
    }

    /// Whether the cylinder's centre is within `SUCCESS_RADIUS` of the goal for task `task`
    /// (x: |dx|, y: |dy|, compound: the distance), whether or not it was pushed there.
    pub fn at_goal(&self, task: usize) -> bool {
        let obj = self.cylinder_position();
        planar_success([obj[0], obj[1]], self.goal, task)
    }

    /// How far (m) the cylinder's centre is from where it stood at the reset, in the plane.
    pub fn cylinder_moved(&self) -> f64 {
        let obj = self.cylinder_position();
        (obj[0] - self.cylinder_start[0]).hypot(obj[1] - self.cylinder_start[1])
    }
}
