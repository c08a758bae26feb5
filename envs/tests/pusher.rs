//! Pusher against its definition (docs/environments.md): contact and friction, capture between
//! the fingers, no pass-through, rewards, dones, resets, both observation layouts.

use hiu_envs::planar_arm::{SEGMENTS, TAU_MAX};
use hiu_envs::pusher::{
    pusher_dones, pusher_rewards, CaptureAnchor, CaptureStarts, Friction, ObsLayout,
    CONTACT_MARGIN, CYLINDER_HALF_HEIGHT, CYLINDER_RADIUS, INSIDE_RADIUS, MIN_PUSH, TABLE_TOP,
    WALL_X,
};
use hiu_envs::{build_env, make_env, Env, EnvOptions, PlanarArm, Pusher};
use hiu_shared::Rng;
use std::f64::consts::PI;

/// Observation size of the default (relative) layout.
const OBS: usize = 10;
/// Height of the resting cylinder's centre (m).
const REST_Z: f64 = TABLE_TOP + CYLINDER_HALF_HEIGHT;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// Contact tolerance: rapier lets shapes overlap by up to a few millimetres.
const PENETRATION_TOL: f64 = 0.005;

#[test]
fn rewards_match_hand_computed_values() {
    // Cylinder 0.0141 m from the end effector (inside), goal offset (0.04, -0.06);
    // torques (1, 0, -0.5) of the bound: ctrl = 0.4 * 1.25 = 0.5.
    let tau = [TAU_MAX, 0.0, -0.5 * TAU_MAX];
    let r = pusher_rewards([0.5, 0.2], [0.51, 0.21], [0.55, 0.15], tau);
    let e = 0.5 * (-(0.0002f64).sqrt() / 0.6).exp();
    assert!(close(r[0], e + 8.0 * (-0.4f64).exp() - 0.5, 1e-12), "{r:?}");
    assert!(close(r[0], 5.350_913_059, 1e-8), "{r:?}");
    assert!(close(r[1], 4.378_845_780, 1e-8), "{r:?}");
    assert!(close(r[2], 3.878_049_784, 1e-8), "{r:?}");
    // 0.1 m away the cylinder is not inside: only the approach term and the cost remain.
    let r = pusher_rewards([0.4, 0.2], [0.5, 0.2], [0.5, 0.2], tau);
    assert_eq!(r[0], r[2]);
    assert!(close(r[0], -0.076_759_138, 1e-8), "{r:?}");
    // 0.03 m exactly is outside (strict inequality).
    let r = pusher_rewards([0.47, 0.2], [0.5, 0.2], [0.5, 0.2], [0.0; 3]);
    assert!(close(r[2], 0.5 * (-0.05f64).exp(), 1e-9), "{r:?}");
}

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
fn dones_on_end_effector_or_cylinder_behind_the_base() {
    assert_eq!(pusher_dones([-0.10, 0.3], [0.5, 0.2]), [true; 3]);
    assert_eq!(pusher_dones([0.5, 0.3], [-0.2, 0.2]), [true; 3]);
    assert_eq!(pusher_dones([-0.09, 0.3], [-0.09, 0.2]), [false; 3]);
}

#[test]
fn observation_layouts_on_a_hand_built_state() {
    // Stretched arm: the end effector at (0.8, 0), the cylinder at (0.5, 0.25), the goal at
    // (0.52, 0.15).
    let observe = |layout: ObsLayout| {
        let mut env = Pusher::with_layout(Pusher::HORIZON, layout);
        env.set_state([0.0; 3], [0.5, 0.25], [0.52, 0.15]);
        let mut obs = vec![0.0f32; layout.obs_dim()];
        env.write_obs(&mut obs);
        (obs, env)
    };
    let q_qdot = [0.0; 6];
    for (layout, tail) in [
        // obj - ee, then goal - obj.
        (ObsLayout::Relative, &[-0.3, 0.25, 0.02, -0.1][..]),
        (ObsLayout::RelativeDecimetres, &[-3.0, 2.5, 0.2, -1.0]),
        // ee, obj, goal.
        (ObsLayout::Absolute, &[0.8, 0.0, 0.5, 0.25, 0.52, 0.15]),
    ] {
        let (obs, env) = observe(layout);
        let expected: Vec<f64> = q_qdot.iter().chain(tail).copied().collect();
        assert_eq!(obs.len(), expected.len());
        for (o, e) in obs.iter().zip(&expected) {
            assert!(
                close(*o as f64, *e, 1e-6 * e.abs().max(1.0)),
                "{layout:?}: {obs:?}"
            );
        }
        // The cylinder rests on the table top, 3 cm below the arm's plane: its centre 2 cm
        // above it.
        assert!(close(env.cylinder_position()[2], 0.02, 1e-6));
    }
}

/// Every layout shows the same episode (the physics does not depend on the layout) and reads
/// the same gate from its observation, over an episode where the gate opens (the scripted
/// pusher's reset 2, captured for hundreds of steps: random torques would hardly ever open it,
/// and a gate that stays shut compares nothing).
#[test]
fn every_layout_steps_the_same_episode_and_reads_the_same_gate_and_success() {
    let options = |layout| EnvOptions {
        obs_layout: Some(layout),
        ..EnvOptions::default()
    };
    let layouts = [
        ObsLayout::Relative,
        ObsLayout::Absolute,
        ObsLayout::RelativeDecimetres,
    ];
    let dims = layouts.map(|l| build_env("pusher", &options(l)).unwrap().spec().obs_dim);
    assert_eq!(dims, [10, 12, 10]);
    let [mut rel, mut abs, mut dm] = layouts.map(|l| Pusher::with_layout(Pusher::HORIZON, l));
    let (mut o_rel, mut o_abs, mut o_dm) = ([0.0f32; 10], [0.0f32; 12], [0.0f32; 10]);
    let (mut r_rel, mut r_abs, mut r_dm) = ([0.0f32; 3], [0.0f32; 3], [0.0f32; 3]);
    let mut done = [false; 3];
    rel.reset(2, &mut o_rel);
    abs.reset(2, &mut o_abs);
    dm.reset(2, &mut o_dm);
    let (mut open, mut arrived) = (0, 0);
    for _ in 0..Pusher::HORIZON {
        let a = scripted_push_torques(&rel);
        rel.step(&a, &mut o_rel, &mut r_rel, &mut done);
        abs.step(&a, &mut o_abs, &mut r_abs, &mut done);
        dm.step(&a, &mut o_dm, &mut r_dm, &mut done);
        assert_eq!(r_rel, r_abs);
        assert_eq!(r_rel, r_dm);
        assert_eq!(o_rel[..6], o_abs[..6]);
        assert_eq!(o_rel[..6], o_dm[..6]);
        let obj_minus_ee = [o_abs[8] - o_abs[6], o_abs[9] - o_abs[7]];
        assert!(close(o_rel[6] as f64, obj_minus_ee[0] as f64, 1e-6));
        assert!(close(o_rel[7] as f64, obj_minus_ee[1] as f64, 1e-6));
        for i in 6..10 {
            assert!(close(o_dm[i] as f64, 10.0 * o_rel[i] as f64, 1e-5));
        }
        let gate = rel.gate_open(&o_rel);
        assert_eq!(gate, abs.gate_open(&o_abs));
        assert_eq!(gate, dm.gate_open(&o_dm));
        open += gate.unwrap() as usize;
        // The goal half of success read off each layout's observation is the state's.
        for task in 0..3 {
            let success = Some(rel.at_goal(task));
            assert_eq!(rel.success_in(&o_rel, false, task), success, "task {task}");
            assert_eq!(abs.success_in(&o_abs, false, task), success, "task {task}");
            assert_eq!(dm.success_in(&o_dm, false, task), success, "task {task}");
        }
        arrived += rel.success(2).unwrap() as usize;
    }
    assert!(open > 300, "the gate opened in {open} steps");
    assert!(arrived > 100, "at the goal in {arrived} steps");
    assert_eq!(
        make_env("reacher", None).unwrap().gate_open(&[0.0; 8]),
        None
    );
    let err = build_env("reacher", &options(ObsLayout::Absolute))
        .err()
        .unwrap();
    assert_eq!(
        err.to_string(),
        "environment 'reacher' has one observation layout and no capture starts; obs_layout and \
         capture_starts (with capture_start_anchor, capture_start_heading, \
         capture_start_curriculum, capture_start_reach, capture_start_across and \
         capture_start_ramp) apply to pusher only"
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

/// Joint angles of the planar arm with its end effector at `ee` and the gripper's axis along
/// `heading` (rad), elbow down.
fn inverse_kinematics(ee: [f64; 2], heading: f64) -> [f64; 3] {
    inverse_kinematics_branch(ee, heading, 1.0).0
}

/// The joint angles of elbow branch `elbow` (1 down, -1 up) for `ee` at `heading`, and whether
/// the point is in reach (out of reach: the arm stretched towards it).
fn inverse_kinematics_branch(ee: [f64; 2], heading: f64, elbow: f64) -> ([f64; 3], bool) {
    let [l1, l2, l3] = SEGMENTS;
    let wrist = [ee[0] - l3 * heading.cos(), ee[1] - l3 * heading.sin()];
    let d2 = wrist[0] * wrist[0] + wrist[1] * wrist[1];
    let c = (d2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    let q2 = elbow * c.clamp(-1.0, 1.0).acos();
    let q1 = wrist[1].atan2(wrist[0]) - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
    ([q1, q2, heading - q1 - q2], c.abs() <= 1.0)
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

/// Joint angles putting the end effector at `ee` with the gripper along `heading`, on the elbow
/// branch nearer `q`, angles wrapped to [-pi, pi); `None` out of reach.
fn inverse_kinematics_near(q: [f64; 3], ee: [f64; 2], heading: f64) -> Option<[f64; 3]> {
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
fn scripted_push_torques(env: &Pusher) -> [f32; 3] {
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

/// What one scripted episode from reset `seed` did: compound return, steps with the gate open,
/// whether it ended early (done), and the env at its end.
fn scripted_episode(seed: u64) -> (f64, usize, bool, Pusher) {
    let mut env = Pusher::new(Pusher::HORIZON);
    let (mut obs, mut reward, mut done) = ([0.0f32; OBS], [0.0f32; 3], [false; 3]);
    env.reset(seed, &mut obs);
    let (mut ret, mut captured) = (0.0, 0);
    for _ in 0..Pusher::HORIZON {
        let tau = scripted_push_torques(&env);
        env.step(&tau, &mut obs, &mut reward, &mut done);
        ret += reward[2] as f64;
        captured += env.gate_open(&obs).unwrap() as usize;
        if done[2] {
            return (ret, captured, true, env);
        }
    }
    (ret, captured, false, env)
}

/// The task can be done within the env's torque bounds: a scripted pusher captures the cylinder
/// from the env's own resets, carries it to the goal and holds it there, and the goal term pays
/// for it: the compound return is over three times what the approach term alone could earn in an
/// episode (0.5 per step). A learned policy that ends near 350 has not found this, whatever the
/// physics allows (docs/reproduction/pusher.md). The script is crude and fails on most resets
/// (it does not plan around the arm's reach); these three seeds are ones it solves.
#[test]
fn a_scripted_torque_limited_pusher_carries_the_cylinder_to_the_goal() {
    for seed in [2, 7, 19] {
        let (ret, captured, ended_early, env) = scripted_episode(seed);
        assert!(!ended_early, "seed {seed}: done");
        let (p, goal) = (env.cylinder_position(), env.goal());
        let off = (p[0] - goal[0]).hypot(p[1] - goal[1]);
        println!(
            "seed {seed}: compound return {ret:.0}, gate open in {captured} of 1000 steps, \
             cylinder {:.1} cm from the goal",
            off * 100.0
        );
        assert!(ret > 1500.0, "seed {seed}: {ret}");
        assert!(captured > 300, "seed {seed}: {captured}");
        assert_eq!(env.success(2), Some(true), "seed {seed}: {off}");
        assert_eq!(env.cylinder_tilt(), 0.0);
    }
}

/// The scripted pusher over resets 1-100, the figures docs/reproduction/pusher.md quotes: it
/// captures on 9 resets (returns 1,588-4,335, the gate open in 416-793 steps), 7 episodes end
/// in success (5 of them captured; 9 before success asked for a 2 cm push), and the mean
/// compound return is 370.5.
#[test]
fn the_scripted_pusher_over_100_resets() {
    let episodes: Vec<(f64, usize, bool)> = (1..=100)
        .map(|seed| {
            let (ret, captured, _, env) = scripted_episode(seed);
            (ret, captured, env.success(2).unwrap())
        })
        .collect();
    let mean = episodes.iter().map(|e| e.0).sum::<f64>() / 100.0;
    let captures: Vec<&(f64, usize, bool)> = episodes.iter().filter(|e| e.1 > 0).collect();
    let (lowest, highest) = captures.iter().fold((f64::MAX, f64::MIN), |(lo, hi), e| {
        (lo.min(e.0), hi.max(e.0))
    });
    let steps: Vec<usize> = captures.iter().map(|e| e.1).collect();
    println!(
        "mean {mean:.1}, {} captures, returns {lowest:.1}-{highest:.1}, gate {steps:?}",
        captures.len()
    );
    assert!(close(mean, 370.5, 0.05), "{mean}");
    assert_eq!(captures.len(), 9);
    assert!(
        close(lowest, 1588.6, 0.1) && close(highest, 4335.0, 0.1),
        "{lowest} {highest}"
    );
    assert_eq!(
        steps.iter().min().zip(steps.iter().max()),
        Some((&416, &793))
    );
    assert_eq!(episodes.iter().filter(|e| e.2).count(), 7);
    assert_eq!(captures.iter().filter(|e| e.2).count(), 5);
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

#[test]
fn resets_stay_in_the_spec_ranges_over_1000_seeds() {
    let mut env = Pusher::new(Pusher::HORIZON);
    let mut obs = [0.0f32; OBS];
    for seed in 0..1000 {
        env.reset(seed, &mut obs);
        let mut q = [0.0; 3];
        env.arm().positions(&mut q);
        let limits = [1.35, 0.9, 1.5];
        assert!((0..3).all(|i| q[i].abs() <= limits[i] + 1e-6), "{q:?}");
        assert!(PlanarArm::forward_kinematics(&SEGMENTS, &q)[0] > -0.10);
        let g = env.goal();
        assert!(
            (0.50..=0.55).contains(&g[0]) && (0.10..=0.20).contains(&g[1]),
            "{g:?}"
        );
        let p = env.cylinder_position();
        // Positions are f32 in the simulator.
        assert!(p[0] >= 0.40 - 1e-6 && p[0] <= 0.65 + 1e-6, "{p:?}");
        assert!(p[1] >= -1e-6 && p[1] <= 0.30 + 1e-6, "{p:?}");
        assert!(
            !env.arm_touches([p[0], p[1]]),
            "seed {seed}: arm touches the cylinder"
        );
        assert!(env.arm_clearance() > 0.004, "seed {seed}");
        let ee = env.end_effector();
        let expected = [p[0] - ee[0], p[1] - ee[1], g[0] - p[0], g[1] - p[1]];
        for i in 0..4 {
            assert!(close(obs[6 + i] as f64, expected[i], 1e-6), "seed {seed}");
        }
    }
}

#[test]
fn cylinder_draws_follow_the_clipped_normal() {
    let mut rng = Rng::new(5);
    let (mut sum_x, mut sum_y, n) = (0.0, 0.0, 2000);
    for _ in 0..n {
        let p = Pusher::sample_cylinder(&mut rng, |_| false);
        assert!((0.40..=0.65).contains(&p[0]) && (0.0..=0.30).contains(&p[1]));
        sum_x += p[0];
        sum_y += p[1];
    }
    // Clipping and the norm window pull the means inside the box; they stay near (0.5, 0.2).
    let (mx, my) = (sum_x / n as f64, sum_y / n as f64);
    assert!(
        (0.45..0.55).contains(&mx) && (0.13..0.25).contains(&my),
        "{mx} {my}"
    );
    // A draw that always touches falls back to the centre after the redraw budget.
    assert_eq!(Pusher::sample_cylinder(&mut rng, |_| true), [0.5, 0.25]);
}

#[test]
fn the_same_seed_gives_bit_identical_episodes() {
    let run = |env: &mut dyn Env, seed: u64| -> Vec<u32> {
        let mut obs = [0.0f32; OBS];
        env.reset(seed, &mut obs);
        let mut out: Vec<u32> = obs.iter().map(|x| x.to_bits()).collect();
        let mut rng = Rng::new(seed);
        let (mut reward, mut done) = ([0.0f32; 3], [false; 3]);
        for _ in 0..200 {
            let a = [0; 3].map(|_| rng.uniform_in(-0.4, 0.4) as f32);
            env.step(&a, &mut obs, &mut reward, &mut done);
            out.extend(obs.iter().chain(&reward).map(|x| x.to_bits()));
        }
        out
    };
    let mut a = make_env("pusher", None).unwrap();
    let mut b = make_env("pusher", None).unwrap();
    let first = run(a.as_mut(), 9);
    run(b.as_mut(), 1);
    assert_eq!(first, run(b.as_mut(), 9));
    assert_eq!(first, run(a.as_mut(), 9));
    assert_ne!(first, run(a.as_mut(), 10));
    let spec = a.spec();
    assert_eq!(
        (spec.obs_dim, spec.action_dim(), spec.horizon),
        (10, 3, 1000)
    );
}

/// The starts of a capture-start ramp anchored at the cylinder can be solved: from the ramp's
/// first starts (the capture pose: the cylinder in the pocket, the gripper pointing at the goal
/// as near as the arm reaches) the scripted pusher carries the cylinder to the goal on 26 of
/// resets 1-50 (27 before success asked for a 2 cm push) (the rest overshoot or lose it on the way; a turned heading pushes it off the
/// line). Learned policies trained on these starts held the cylinder but carried none of it
/// to the goal in training (docs/reproduction/pusher.md), so what they lack is learning.
#[test]
fn the_scripted_pusher_carries_the_cylinder_to_the_goal_from_half_the_capture_poses() {
    let starts = CaptureStarts {
        fraction: 1.0,
        anchor: CaptureAnchor::Cylinder,
        ramp: 100,
        ..CaptureStarts::default()
    };
    let (mut succeeded, mut captured) = (0, 0);
    for seed in 1..=50 {
        let mut env = Pusher::new(Pusher::HORIZON).with_capture_starts(starts);
        let (mut obs, mut reward, mut done) = ([0.0f32; OBS], [0.0f32; 3], [false; 3]);
        env.reset(seed, &mut obs);
        captured += env.gate_open(&obs).unwrap() as usize;
        let mut ended_early = false;
        for _ in 0..Pusher::HORIZON {
            let tau = scripted_push_torques(&env);
            env.step(&tau, &mut obs, &mut reward, &mut done);
            if done[2] {
                ended_early = true;
                break;
            }
        }
        succeeded += (!ended_early && env.success(2) == Some(true)) as usize;
    }
    assert_eq!(captured, 50);
    assert_eq!(succeeded, 26);
}

/// Success needs the cylinder pushed: under zero torques none of 200 starts succeeds, although
/// the cylinder already stands within 5 cm of the goal on x in many; set down 5 cm from where
/// it started and 1 cm from the goal, it does.
#[test]
fn success_needs_the_cylinder_moved_2_cm_from_its_start() {
    let mut env = Pusher::new(Pusher::HORIZON);
    let (mut obs, mut next, mut reward, mut done) =
        ([0.0f32; OBS], [0.0f32; OBS], [0.0f32; 3], [false; 3]);
    let mut at_goal = [0; 3];
    for seed in 0..200 {
        env.reset(seed, &mut obs);
        for _ in 0..20 {
            env.step(&[0.0; 3], &mut next, &mut reward, &mut done);
        }
        assert!(
            env.cylinder_moved() < 1e-3,
            "seed {seed}: {}",
            env.cylinder_moved()
        );
        for (task, count) in at_goal.iter_mut().enumerate() {
            *count += env.at_goal(task) as usize;
            assert_eq!(env.success(task), Some(false), "seed {seed} task {task}");
        }
    }
    // The do-nothing floor the rule removes: x, y and compound at the goal from the start on
    // 38%, 22% and 8% of the starts.
    assert_eq!(at_goal, [75, 45, 15]);

    // Set down 2 cm from the goal: there, but not pushed there.
    env.set_state([0.0; 3], [0.52, 0.17], [0.52, 0.15]);
    assert!(env.at_goal(1));
    assert_eq!(env.success(1), Some(false));
    // Slid towards the goal from 7 cm away: success once it has moved 2 cm and stops within
    // 5 cm of the goal (speeds 1.0-1.4 m/s: 4.6-9.3 cm of sliding).
    let mut pushed = 0;
    for speed in [0.6, 1.0, 1.2, 1.4, 1.6, 2.0] {
        env.set_state([0.0; 3], [0.52, 0.22], [0.52, 0.15]);
        assert_eq!(env.success(1), Some(false), "not moved yet");
        env.set_cylinder_velocity([0.0, -speed]);
        for _ in 0..100 {
            env.step(&[0.0; 3], &mut next, &mut reward, &mut done);
        }
        let moved = env.cylinder_moved();
        let expected = env.at_goal(1) && moved >= MIN_PUSH;
        assert_eq!(
            env.success(1),
            Some(expected),
            "speed {speed}: moved {moved}"
        );
        pushed += expected as usize;
    }
    assert_eq!(pushed, 3, "slides that ended at the goal");
}
