//! A scripted pusher that only applies torques within Pusher's bounds, for the tests that need
//! the cylinder captured and carried (random torques hardly ever do): exact inverse kinematics
//! of the planar arm and one control step of the script.

use hiu_envs::planar_arm::{SEGMENTS, TAU_MAX};
use hiu_envs::pusher::INSIDE_RADIUS;
use hiu_envs::Pusher;
use std::f64::consts::PI;

/// Joint angles of the planar arm with its end effector at `ee` and the gripper's axis along
/// `heading` (rad), elbow down.
pub fn inverse_kinematics(ee: [f64; 2], heading: f64) -> [f64; 3] {
    inverse_kinematics_branch(ee, heading, 1.0).0
}

/// The joint angles of elbow branch `elbow` (1 down, -1 up) for `ee` at `heading`, and whether
/// the point is in reach (out of reach: the arm stretched towards it).
pub fn inverse_kinematics_branch(ee: [f64; 2], heading: f64, elbow: f64) -> ([f64; 3], bool) {
    let [l1, l2, l3] = SEGMENTS;
    let wrist = [ee[0] - l3 * heading.cos(), ee[1] - l3 * heading.sin()];
    let d2 = wrist[0] * wrist[0] + wrist[1] * wrist[1];
    let c = (d2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    let q2 = elbow * c.clamp(-1.0, 1.0).acos();
    let q1 = wrist[1].atan2(wrist[0]) - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
    ([q1, q2, heading - q1 - q2], c.abs() <= 1.0)
}

/// Joint angles putting the end effector at `ee` with the gripper along `heading`, on the elbow
/// branch nearer `q`, angles wrapped to [-pi, pi); `None` out of reach.
pub fn inverse_kinematics_near(q: [f64; 3], ee: [f64; 2], heading: f64) -> Option<[f64; 3]> {
    let wrap = |a: f64| (a + PI).rem_euclid(2.0 * PI) - PI;
    let branch = |elbow: f64| {
        let ([q1, q2, q3], reachable) = inverse_kinematics_branch(ee, heading, elbow);
        reachable.then_some([wrap(q1), q2, wrap(q3)])
    };
    let gap = |t: &[f64; 3]| (0..3).map(|i| (t[i] - q[i]).powi(2)).sum::<f64>();
    let (down, up) = (branch(1.0)?, branch(-1.0)?);
    Some(if gap(&down) <= gap(&up) { down } else { up })
}

/// One control step of a scripted pusher that only applies torques within the env's bounds:
/// get 15 cm behind the cylinder on its line to the goal (backing off sideways first if the
/// gripper is beside or ahead of it), drive through it with the gripper along that line, carry it
/// in the pocket towards the goal, and hold still once it is within 3 cm. Each step aims the
/// gripper at most 3 cm and 0.2 rad from where it is, and a joint PD law (10 N m/rad, 6 N m s/rad)
/// tracks the inverse kinematics of that aim, clamped to +-TAU_MAX.
pub fn scripted_push_torques(env: &Pusher) -> [f32; 3] {
    let (mut q, mut qdot) = ([0.0; 3], [0.0; 3]);
    env.arm().positions(&mut q);
    env.arm().velocities(&mut qdot);
    let (ee, p, goal) = (env.end_effector(), env.cylinder_position(), env.goal());
    let obj = [p[0], p[1]];
    let dist = (goal[0] - obj[0]).hypot(goal[1] - obj[1]);
    let u = [(goal[0] - obj[0]) / dist, (goal[1] - obj[1]) / dist];
    let inside = (obj[0] - ee[0]).hypot(obj[1] - ee[1]) < INSIDE_RADIUS;
    let arrived = inside && dist < 0.03;
    let heading: f64 = q.iter().sum();
    let along = (ee[0] - obj[0]) * u[0] + (ee[1] - obj[1]) * u[1];
    let lateral = (ee[1] - obj[1]) * u[0] - (ee[0] - obj[0]) * u[1];
    let line = u[1].atan2(u[0]);
    // Points at `back` times u behind the cylinder and `side` times u's normal beside it.
    let at = |back: f64, side: f64| [0, 1].map(|i| obj[i] - back * u[i] + side * [-u[1], u[0]][i]);
    let (target, aim_heading) = if arrived {
        (ee, heading)
    } else if inside || (along < -0.05 && lateral.abs() < 0.015) {
        ([goal[0] - 0.01 * u[0], goal[1] - 0.01 * u[1]], line)
    } else if along > -0.10 && lateral.abs() < 0.12 {
        (at(0.15, 0.12 * lateral.signum()), line)
    } else {
        (at(0.15, 0.0), line)
    };
    let d = [target[0] - ee[0], target[1] - ee[1]];
    let n = d[0].hypot(d[1]).max(1e-12);
    let step = n.min(0.03);
    let aim = [ee[0] + d[0] / n * step, ee[1] + d[1] / n * step];
    let turn = ((aim_heading - heading + PI).rem_euclid(2.0 * PI) - PI).clamp(-0.2, 0.2);
    match inverse_kinematics_near(q, aim, heading + turn) {
        Some(qt) => [0, 1, 2].map(|i| {
            let tau = 10.0 * (qt[i].clamp(-2.1, 2.1) - q[i]) - 6.0 * qdot[i];
            tau.clamp(-TAU_MAX, TAU_MAX) as f32
        }),
        None => [0.0; 3],
    }
}
