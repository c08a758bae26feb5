//! The success measure shared by the planar tasks: a point within `SUCCESS_RADIUS` of its goal at
//! the episode's end, per task on the task's own coordinate (x, y), or in the plane (compound).

/// How close (m) counts as arrived.
pub const SUCCESS_RADIUS: f64 = 0.05;

/// Whether `point` has arrived at `goal` for task `task` of [x, y, compound]: |dx|, |dy| or the
/// planar distance at most `SUCCESS_RADIUS`.
pub fn planar_success(point: [f64; 2], goal: [f64; 2], task: usize) -> bool {
    let (dx, dy) = (goal[0] - point[0], goal[1] - point[1]);
    let distance = match task {
        0 => dx.abs(),
        1 => dy.abs(),
        _ => dx.hypot(dy),
    };
    distance <= SUCCESS_RADIUS
}
