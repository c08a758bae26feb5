//! The Pusher's rewards and dones: functions of the state after a step and of the action.

use crate::planar_arm::TAU_MAX;
use crate::reacher::EE_X_MIN;

/// The cylinder is "inside" the gripper when its centre is this close to the end effector (m).
pub const INSIDE_RADIUS: f64 = 0.03;

/// The end effector's distance to the cylinder's centre in the table plane (m): the goal term's
/// gate is open below `INSIDE_RADIUS`; the start curriculum counts a capture by the same test.
pub fn reach(ee: [f64; 2], obj: [f64; 2]) -> f64 {
    ((obj[0] - ee[0]).powi(2) + (obj[1] - ee[1]).powi(2)).sqrt()
}

/// Rewards of a state with end effector `ee`, cylinder `obj` and goal `goal` under torques `tau`
/// (N m): [task x, task y, compound].
pub fn pusher_rewards(ee: [f64; 2], obj: [f64; 2], goal: [f64; 2], tau: [f64; 3]) -> [f64; 3] {
    let reach = reach(ee, obj);
    let inside = if reach < INSIDE_RADIUS { 1.0 } else { 0.0 };
    let g = |d: f64| 8.0 * (-d / 0.1).exp() * inside;
    let e = 0.5 * (-reach / 0.6).exp();
    // 1e-3 sum tau^2 in the reference's 20 N m units = 0.4 sum (tau / tau_max)^2.
    let ctrl = 0.4 * tau.iter().map(|t| (t / TAU_MAX).powi(2)).sum::<f64>();
    let dx = goal[0] - obj[0];
    let dy = goal[1] - obj[1];
    [
        e + g(dx.abs()) - ctrl,
        e + g(dy.abs()) - ctrl,
        e + g((dx * dx + dy * dy).sqrt()) - ctrl,
    ]
}

/// Done flags: the end effector or the cylinder behind x = -0.10 ends every task.
pub fn pusher_dones(ee: [f64; 2], obj: [f64; 2]) -> [bool; 3] {
    [ee[0] <= EE_X_MIN || obj[0] <= EE_X_MIN; 3]
}
