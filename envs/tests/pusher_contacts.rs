//! Pusher's contacts (docs/environments.md): friction on the table, capture between the
//! fingers, no pass-through of the arm, the wall, and full-resolution steps wherever a contact
//! may begin.

mod common;
#[path = "common/pusher_script.rs"]
// Only the inverse kinematics serve these tests.
#[allow(dead_code)]
mod pusher_script;

use common::close;
use hiu_envs::planar_arm::TAU_MAX;
use hiu_envs::pusher::{
    pusher_rewards, Friction, ObsLayout, CONTACT_MARGIN, CYLINDER_HALF_HEIGHT, CYLINDER_RADIUS,
    INSIDE_RADIUS, TABLE_TOP, WALL_X,
};
use hiu_envs::{Env, Pusher};
use pusher_script::inverse_kinematics;

/// Observation size of the default (relative) layout.
const OBS: usize = 10;
/// Height of the resting cylinder's centre (m).
const REST_Z: f64 = TABLE_TOP + CYLINDER_HALF_HEIGHT;

/// Contact tolerance: rapier lets shapes overlap by up to a few millimetres.
const PENETRATION_TOL: f64 = 0.005;

/// The goal term G pays only with the cylinder's centre within 3 cm of the end effector, so the
/// cylinder must fit between the gripper's fingers; a trained policy that never gets there
/// (100k steps of hiusac-2 stayed 13 cm away) must not be the geometry's fault.
#[test]
fn a_cylinder_between_the_fingers_touches_no_arm_shape_and_earns_the_goal_term() {
    let (q, goal) = ([0.3, 0.5, 0.4], [0.52, 0.15]);
    let mut env = Pusher::new(Pusher::HORIZON);
    env.set_state(q, [0.5, 0.25], goal);
    let ee = env.end_effector();
    assert!(ee[0] > 0.3, "{ee:?}");
    // The crossbar's face is 4.5 cm behind the end effector and the fingers' inner faces 6 cm
    // to either side: a cylinder 1.5 cm out along the gripper's axis has 1 cm all round.
    let axis = q.iter().sum::<f64>();
    let obj = [ee[0] + 0.015 * axis.cos(), ee[1] + 0.015 * axis.sin()];
    env.set_state(q, obj, goal);
    assert!(!env.arm_touches(obj), "5 mm of clearance all round");
    assert!(
        close(env.arm_clearance(), 0.01, 1e-4),
        "{}",
        env.arm_clearance()
    );
    let (mut obs, mut reward, mut done) = ([0.0f32; OBS], [0.0f32; 3], [false; 3]);
    for _ in 0..20 {
        env.step(&[0.0; 3], &mut obs, &mut reward, &mut done);
    }
    let (ee, obj) = (env.end_effector(), env.cylinder_position());
    let reach = (obj[0] - ee[0]).hypot(obj[1] - ee[1]);
    assert!(
        close(reach, 0.015, 1e-3),
        "still between the fingers after 1 s: {reach}"
    );
    let expected = pusher_rewards(ee, [obj[0], obj[1]], goal, [0.0; 3]);
    assert!(expected[0] > 1.0, "G is paid: {expected:?}");
    assert!(
        close(reward[0] as f64, expected[0], 1e-5),
        "{reward:?} {expected:?}"
    );
}

#[test]
fn a_resting_cylinder_stays_put() {
    let mut env = Pusher::new(Pusher::HORIZON);
    env.set_state([0.0; 3], [0.45, 0.25], [0.52, 0.15]);
    let (mut obs, mut reward, mut done) = ([0.0f32; OBS], [0.0f32; 3], [false; 3]);
    for _ in 0..20 {
        env.step(&[0.0; 3], &mut obs, &mut reward, &mut done);
    }
    // Settling into the soft contact moves it by micrometres within the first second...
    let p = env.cylinder_position();
    assert!(close(p[0], 0.45, 1e-4) && close(p[1], 0.25, 1e-4), "{p:?}");
    assert!(close(p[2], REST_Z, 1e-4), "{p:?}");
    // ...and then not at all over a whole episode.
    for _ in 0..980 {
        env.step(&[0.0; 3], &mut obs, &mut reward, &mut done);
    }
    let later = env.cylinder_position();
    for i in 0..3 {
        assert!(close(later[i], p[i], 1e-6), "{p:?} -> {later:?}");
    }
}

/// How far a cylinder launched at 0.5 m/s along +y (away from the arm) slides on a table of
/// friction `mu` (the cylinder's is 1, and pairs multiply), where it is after 0.45 s and 0.5 s,
/// and its largest tilt.
fn slide(mu: f64) -> (f64, [f64; 3], [f64; 3], f64) {
    let friction = Friction {
        table: mu,
        ..Friction::REFERENCE
    };
    let mut env = Pusher::with_friction(Pusher::HORIZON, ObsLayout::Relative, friction);
    env.set_state([0.0; 3], [0.45, 0.25], [0.52, 0.15]);
    env.set_cylinder_velocity([0.0, 0.5]);
    let (mut obs, mut reward, mut done) = ([0.0f32; OBS], [0.0f32; 3], [false; 3]);
    let mut tilt: f64 = 0.0;
    for _ in 0..9 {
        env.step(&[0.0; 3], &mut obs, &mut reward, &mut done);
        tilt = tilt.max(env.cylinder_tilt());
    }
    let before = env.cylinder_position();
    env.step(&[0.0; 3], &mut obs, &mut reward, &mut done);
    let p = env.cylinder_position();
    (p[1] - 0.25, before, p, tilt)
}

#[test]
fn table_friction_stops_a_sliding_cylinder_that_never_tips() {
    // Coulomb friction: the slide is v^2 / (2 mu g) = 0.25 / (2 * 0.25 * 9.81) = 51.0 mm (10 ms
    // steps of semi-implicit Euler stop it v dt / 2 = 2.5 mm sooner).
    let (slid, before, p, tilt) = slide(0.25);
    assert!(
        (p[1] - before[1]).abs() < 1e-5,
        "still moving: {before:?} -> {p:?}"
    );
    println!("mu 0.25: slid {slid:.4} m (v^2 / 2 mu g = 0.0510 m)");
    assert!((slid - 0.050_97).abs() < 0.1 * 0.050_97, "slid {slid} m");
    assert!(
        close(p[0], 0.45, 1e-3) && close(p[2], REST_Z, 1e-3),
        "{p:?}"
    );
    assert_eq!(tilt, 0.0);

    // The reference's mu = 1 (cylinder 1 x table 1): the locked cylinder slides like a puck
    // (12.7 mm, less the 2.5 mm of the discretisation) where a free one would trip on its edge.
    let (slid, before, p, tilt) = slide(1.0);
    println!("mu 1: slid {slid:.4} m (v^2 / 2 mu g = 0.0127 m)");
    assert!(
        (slid - (0.012_74 - 0.0025)).abs() < 0.15 * 0.012_74,
        "slid {slid} m"
    );
    assert!(
        (p[1] - before[1]).abs() < 1e-5,
        "still moving: {before:?} -> {p:?}"
    );
    assert!(
        close(p[0], 0.45, 1e-3) && close(p[2], REST_Z, 1e-3),
        "{p:?}"
    );
    assert_eq!(tilt, 0.0);
}

/// Drives the gripper in a straight line along its axis: from `ee` at `heading`, `travel` m at
/// `speed` m/s, then holds it still for 0.5 s. Each control step sets the joint velocities that
/// reach the path's next point (resolved rates on exact inverse kinematics), so the physics
/// resolves the contacts while the path stays straight. Returns the largest tilt of the cylinder.
fn approach(env: &mut Pusher, ee: [f64; 2], heading: f64, travel: f64, speed: f64) -> f64 {
    let dt = hiu_envs::planar_arm::CONTROL_DT;
    let steps = (travel / speed / dt).round() as usize;
    let (mut obs, mut reward, mut done) = ([0.0f32; OBS], [0.0f32; 3], [false; 3]);
    let mut tilt: f64 = 0.0;
    for k in 1..=steps + 10 {
        let s = speed * dt * k.min(steps) as f64;
        let target = inverse_kinematics(
            [ee[0] + s * heading.cos(), ee[1] + s * heading.sin()],
            heading,
        );
        let mut q = [0.0; 3];
        env.arm().positions(&mut q);
        let qdot = if k <= steps {
            [0, 1, 2].map(|i| (target[i] - q[i]) / dt)
        } else {
            [0.0; 3]
        };
        env.set_joint_velocities(qdot);
        env.step(&[0.0; 3], &mut obs, &mut reward, &mut done);
        tilt = tilt.max(env.cylinder_tilt());
    }
    tilt
}

/// Where the pocket lets a cylinder in: the fingers' inner faces are 6 cm either side of the
/// gripper's axis, so a cylinder of radius 5 cm enters untouched up to 1 cm off the axis. From
/// there to 6 cm a fingertip's inner corner meets the cylinder on its outer side and pushes it
/// towards the axis, along the contact normal at asin((6 - offset) / 5) from the axis: the corner
/// slides around it and funnels it in, until it rests against the finger's inner face 1 cm off the
/// axis. (Coulomb friction of 0.5 at that corner would hold the cylinder on the fingertip once
/// the normal is within atan(0.5) of the axis, beyond 3.76 cm; rapier's contact of a multibody
/// link resolves that friction too weakly to: measured, the arm's friction from 0 to 10 moves the
/// boundary only between 5 and 6 cm. `docs/environments.md` notes it.) Past 6 cm the fingertip
/// meets the cylinder head on or on its inner side and pushes it along outside the pocket.
#[test]
fn a_straight_approach_captures_the_cylinder_up_to_4_cm_off_the_axis_but_not_past_the_finger() {
    let heading: f64 = 0.4;
    let start = [0.40, 0.05];
    let axis = [heading.cos(), heading.sin()];
    let normal = [-axis[1], axis[0]];
    let goal = [0.6, 0.3];
    for (offset, captured) in [
        (0.0, true),
        (0.005, true),
        (0.01, true),
        (0.02, true),
        (0.03, true),
        (0.04, true),
        (0.07, false),
    ] {
        let mut env = Pusher::new(Pusher::HORIZON);
        // The cylinder 12 cm ahead of the end effector: 3 cm beyond the fingertips.
        let obj = [0, 1].map(|i| start[i] + 0.12 * axis[i] + offset * normal[i]);
        env.set_state(inverse_kinematics(start, heading), obj, goal);
        let ee = env.end_effector();
        assert!(close(ee[0], start[0], 1e-5) && close(ee[1], start[1], 1e-5));
        let tilt = approach(&mut env, start, heading, 0.15, 0.1);
        let (ee, p) = (env.end_effector(), env.cylinder_position());
        let reach = (p[0] - ee[0]).hypot(p[1] - ee[1]);
        let lateral = (p[0] - ee[0]) * normal[0] + (p[1] - ee[1]) * normal[1];
        println!(
            "offset {:.1} cm: cylinder {:.2} cm from the end effector ({:.2} cm off the axis)",
            offset * 100.0,
            reach * 100.0,
            lateral * 100.0
        );
        assert_eq!(reach < INSIDE_RADIUS, captured, "offset {offset}: {reach}");
        assert!(tilt < 1f64.to_radians(), "tilted {tilt} rad");
        // The gate read from the observation and the goal term agree with the geometry.
        let mut obs = [0.0f32; OBS];
        env.write_obs(&mut obs);
        assert_eq!(env.gate_open(&obs), Some(captured));
        let r = pusher_rewards(ee, [p[0], p[1]], goal, [0.0; 3]);
        let approach_term = 0.5 * (-reach / 0.6).exp();
        assert_eq!(r[2] > approach_term + 0.1, captured, "{r:?}");
    }
}

/// After a palm push the cylinder slides on alone and Coulomb friction decelerates it at
/// mu g = 1.0 x 9.81 m/s^2 (cylinder 1 x table 1).
#[test]
fn a_palm_push_slides_the_cylinder_at_a_deceleration_of_mu_g() {
    let heading = 0.0;
    let start = [0.45, 0.0];
    let mut env = Pusher::new(Pusher::HORIZON);
    // The cylinder in the pocket, 1 cm in front of the palm (the palm is 4.5 cm behind the end
    // effector, the cylinder's centre 5 cm in front of its face when they touch).
    env.set_state(
        inverse_kinematics(start, 0.0),
        [start[0] + 0.015, 0.0],
        [0.7, 0.0],
    );
    let dt = hiu_envs::planar_arm::CONTROL_DT;
    let (mut obs, mut reward, mut done) = ([0.0f32; OBS], [0.0f32; 3], [false; 3]);
    // Push at 0.8 m/s for 3 control steps (12 cm), then stop the arm dead.
    let speed = 0.8;
    for k in 1..=3 {
        let target = inverse_kinematics([start[0] + speed * dt * k as f64, 0.0], heading);
        let mut q = [0.0; 3];
        env.arm().positions(&mut q);
        env.set_joint_velocities([0, 1, 2].map(|i| (target[i] - q[i]) / dt));
        env.step(&[0.0; 3], &mut obs, &mut reward, &mut done);
    }
    env.set_joint_velocities([0.0; 3]);
    let v0 = env.cylinder_velocity();
    env.step(&[0.0; 3], &mut obs, &mut reward, &mut done);
    let v1 = env.cylinder_velocity();
    let speed = |v: [f64; 3]| v[0].hypot(v[1]);
    let deceleration = (speed(v0) - speed(v1)) / dt;
    println!("cylinder at {v0:.3?} m/s, then {v1:.3?} m/s: deceleration {deceleration:.3} m/s^2");
    assert!(v0[0] > 0.6 && v1[0] > 0.1, "{v0:?} {v1:?}");
    // Friction acts against the motion: the direction holds.
    let turn = (v0[1].atan2(v0[0]) - v1[1].atan2(v1[0])).abs();
    assert!(turn < 0.01, "turned by {turn} rad");
    assert!(
        (deceleration - 9.81).abs() < 0.03 * 9.81,
        "{deceleration} m/s^2"
    );
    // Nothing touched it during that step: it left the palm, between the fingers.
    assert!(env.arm_clearance() > 0.001, "{}", env.arm_clearance());
}

#[test]
fn the_sweeping_arm_pushes_the_cylinder_without_passing_through_it() {
    let mut env = Pusher::new(Pusher::HORIZON);
    // Stretched arm along x; the cylinder 0.1 m to its left, over link 2 (0.025 m clearance).
    env.set_state([0.0; 3], [0.47, 0.1], [0.52, 0.15]);
    let (mut obs, mut reward, mut done) = ([0.0f32; OBS], [0.0f32; 3], [false; 3]);
    let mut worst: f64 = f64::INFINITY;
    let mut touched = false;
    for _ in 0..100 {
        env.step(
            &[TAU_MAX as f32, 0.0, 0.0],
            &mut obs,
            &mut reward,
            &mut done,
        );
        let clearance = env.arm_clearance();
        worst = worst.min(clearance);
        touched |= clearance < 0.002;
        assert!(
            close(env.cylinder_position()[2], REST_Z, 0.005),
            "the cylinder left the table"
        );
    }
    let p = env.cylinder_position();
    let moved = ((p[0] - 0.47).powi(2) + (p[1] - 0.1).powi(2)).sqrt();
    println!("pushed cylinder to {p:?} (moved {moved:.3} m), worst clearance {worst:.4} m");
    assert!(touched, "the arm never reached the cylinder");
    assert!(moved > 0.05, "the cylinder moved only {moved} m");
    // Pushed ahead of the sweeping arm: away from it, counter-clockwise about the base.
    assert!(
        p[1] > 0.15 && p[1].atan2(p[0]) > 0.1f64.atan2(0.47),
        "{p:?}"
    );
    assert!(
        worst > -PENETRATION_TOL,
        "arm and cylinder interpenetrated by {}",
        -worst
    );
}

#[test]
fn the_wall_stops_the_arm_and_the_cylinder() {
    // Stretched arm pointing almost along +y, turning counter-clockwise into the wall at
    // x = -0.3, which it would cross at a base angle of acos(-0.3 / 0.8) = 1.955 rad.
    let mut env = Pusher::new(Pusher::HORIZON);
    env.set_state([1.6, 0.0, 0.0], [0.6, 0.0], [0.52, 0.15]);
    let (mut obs, mut reward, mut done) = ([0.0f32; OBS], [0.0f32; 3], [false; 3]);
    let mut min_x = f64::INFINITY;
    for _ in 0..160 {
        env.step(
            &[TAU_MAX as f32, 0.0, 0.0],
            &mut obs,
            &mut reward,
            &mut done,
        );
        min_x = min_x.min(env.arm_min_x());
    }
    println!("arm's lowest x against the wall: {min_x:.4}");
    assert!(
        min_x > WALL_X - PENETRATION_TOL,
        "the arm entered the wall: {min_x}"
    );
    assert!(
        min_x < WALL_X + 0.01,
        "the arm never reached the wall: {min_x}"
    );

    // The cylinder between the sweeping arm and the wall is pressed against the wall.
    let start = [-0.2, 0.62];
    env.set_state([1.6, 0.0, 0.0], start, [0.52, 0.15]);
    let mut min_cyl_x = f64::INFINITY;
    let mut worst: f64 = f64::INFINITY;
    for _ in 0..160 {
        env.step(
            &[TAU_MAX as f32, 0.0, 0.0],
            &mut obs,
            &mut reward,
            &mut done,
        );
        min_cyl_x = min_cyl_x.min(env.cylinder_position()[0]);
        worst = worst.min(env.arm_clearance());
    }
    println!("cylinder's lowest x: {min_cyl_x:.4}, worst arm clearance {worst:.4}");
    assert!(
        min_cyl_x - CYLINDER_RADIUS > WALL_X - PENETRATION_TOL,
        "the cylinder entered the wall: {min_cyl_x}"
    );
    assert!(
        min_cyl_x < start[0] - 0.03,
        "the cylinder was not pushed: {min_cyl_x}"
    );
    assert!(
        worst > -PENETRATION_TOL,
        "arm and cylinder interpenetrated by {}",
        -worst
    );
}

#[test]
fn contacts_that_may_begin_within_a_step_get_full_resolution_steps() {
    let mut env = Pusher::new(Pusher::HORIZON);
    let (mut obs, mut reward, mut done) = ([0.0f32; OBS], [0.0f32; 3], [false; 3]);
    // Stretched arm along x at rest, the cylinder 0.3 m to its side: nothing can touch.
    env.set_state([0.0; 3], [0.5, 0.35], [0.52, 0.15]);
    assert!(!env.contact_possible());
    // The cylinder 5 mm from link 2's rod (radius 0.025 m).
    env.set_state([0.0; 3], [0.47, 0.08], [0.52, 0.15]);
    assert!(env.contact_possible());
    // The arm turned to within 1 cm of the wall.
    env.set_state([1.83, 0.0, 0.0], [0.5, 0.0], [0.52, 0.15]);
    let gap = env.arm_min_x() - WALL_X;
    assert!(gap > 0.0 && gap < CONTACT_MARGIN, "{gap}");
    assert!(env.contact_possible());
    // A sliding cylinder far from the arm.
    env.set_state([0.0; 3], [0.5, 0.35], [0.52, 0.15]);
    env.set_cylinder_velocity([0.0, 0.5]);
    assert!(env.contact_possible());
    // The arm sweeping into the cylinder: the margin grows with the joint speeds, so full
    // resolution starts while the clearance still exceeds the fixed margin.
    env.set_state([0.0; 3], [0.47, 0.25], [0.52, 0.15]);
    let clearance_at_switch = (0..100)
        .find_map(|_| {
            let switch = env.contact_possible().then(|| env.arm_clearance());
            env.step(
                &[TAU_MAX as f32, 0.0, 0.0],
                &mut obs,
                &mut reward,
                &mut done,
            );
            switch
        })
        .expect("the arm reaches the cylinder");
    println!("full resolution from a clearance of {clearance_at_switch:.4} m");
    assert!(
        clearance_at_switch > CONTACT_MARGIN,
        "{clearance_at_switch}"
    );
}
