//! TrayBalance and its Franka Panda against docs/environments.md: kinematics, gravity compensation,
//! balance as an active skill, the reach weld, rewards, dones, observation layout, resets and
//! determinism.

mod common;

use common::close;
use hiu_envs::franka::{Franka, BASE_HEIGHT, DOF, FLANGE_OFFSET};
use hiu_envs::tray_balance::{
    orientation_error, tray_dones, tray_rewards, tray_success, CONTROL_DT, CYLINDER_LIFT, HOME,
    REACH, SUBSTEPS, TARGET_BOX, TARGET_DISTANCE, TARGET_YAW, TRAY_REACH,
};
use hiu_envs::{make_env, Env, TrayBalance};
use hiu_shared::Rng;
use rapier3d::prelude::{Pose, Rotation, Vector};

fn dist(a: Vector, b: Vector) -> f64 {
    (a - b).length() as f64
}

#[test]
fn panda_forward_kinematics_match_the_published_parameters() {
    let mut arm = Franka::new(CONTROL_DT, SUBSTEPS, 0.0);
    // q = 0: the arm stands straight up; the flange is a7 = 0.088 m ahead and
    // d1 + d3 + d5 - d_flange = 0.333 + 0.316 + 0.384 - 0.107 = 0.926 m above the base,
    // pointing down.
    let flange = arm.flange_pose();
    let expect = Vector::new(0.088, 0.0, (BASE_HEIGHT + 0.926) as f32);
    assert!(dist(flange.translation, expect) < 1e-5, "{flange:?}");
    let down = flange.rotation * Vector::Z;
    assert!(dist(down, -Vector::Z) < 1e-5, "{down:?}");
    // Joint 1's frame is d1 = 0.333 m above the base.
    let j1 = arm.link_pose(1).translation;
    assert!(dist(j1, Vector::new(0.0, 0.0, (BASE_HEIGHT + 0.333) as f32)) < 1e-6);

    // Franka's "ready" pose (0, -pi/4, 0, -3 pi/4, 0, pi/2, pi/4): the flange is the familiar
    // (0.30689, 0, 0.59028) above the base (libfranka's O_T_EE of that pose minus the hand's
    // 0.1034 m), pointing down.
    let quarter_pi = std::f64::consts::FRAC_PI_4;
    let ready = [
        0.0,
        -quarter_pi,
        0.0,
        -3.0 * quarter_pi,
        0.0,
        2.0 * quarter_pi,
        quarter_pi,
    ];
    arm.set_state(&ready, &[0.0; DOF]);
    let mut q = [0.0; DOF];
    arm.positions(&mut q);
    assert!((0..DOF).all(|i| close(q[i], ready[i], 1e-6)), "{q:?}");
    let flange = arm.flange_pose();
    let expect = Vector::new(0.306_89, 0.0, (BASE_HEIGHT + 0.590_28) as f32);
    assert!(dist(flange.translation, expect) < 1e-5, "{flange:?}");
    assert!(dist(flange.rotation * Vector::Z, -Vector::Z) < 1e-5);

    // The env's home pose turns joint 6 a further pi/2: the flange points forward (+x),
    // d_flange = 0.107 m from joint 7 along it.
    arm.set_state(&HOME, &[0.0; DOF]);
    let flange = arm.flange_pose();
    assert!(dist(flange.rotation * Vector::Z, Vector::X) < 1e-5);
    let j7 = arm.link_pose(DOF).translation;
    assert!(close(dist(flange.translation, j7), FLANGE_OFFSET, 1e-6));
}

/// Runs one episode of `policy` (observation to torques) from seed 3 for at most the horizon:
/// the steps it lasted and its return per task.
fn episode(
    env: &mut TrayBalance,
    mut policy: impl FnMut(&[f32]) -> [f32; DOF],
) -> (usize, [f64; 3]) {
    let mut obs = [0.0f32; TrayBalance::OBS_DIM];
    env.reset(3, &mut obs);
    let (mut reward, mut done, mut total) = ([0.0f32; 3], [false; 3], [0.0; 3]);
    for t in 0..TrayBalance::HORIZON {
        let a = policy(&obs);
        env.step(&a, &mut obs, &mut reward, &mut done);
        for j in 0..3 {
            total[j] += reward[j] as f64;
        }
        if done[2] {
            return (t + 1, total);
        }
    }
    (TrayBalance::HORIZON, total)
}

/// A PD law holding the home pose, and with it the tray's attitude: a = 20 (q_home - q) - 2 qdot.
fn hold(obs: &[f32]) -> [f32; DOF] {
    std::array::from_fn(|i| {
        (20.0 * (HOME[i] - obs[i] as f64) - 2.0 * obs[DOF + i] as f64).clamp(-5.0, 5.0) as f32
    })
}

#[test]
fn the_scene_starts_level_with_the_cylinder_at_its_nominal_pose() {
    let mut env = TrayBalance::new(TrayBalance::HORIZON);
    let mut obs = [0.0f32; 38];
    env.reset(0, &mut obs);
    let tray = env.tray_pose();
    assert!(dist(tray.rotation * Vector::Z, Vector::Z) < 1e-5);
    let flange = env.arm().flange_pose();
    assert!(close(
        dist(tray.translation, flange.translation),
        TRAY_REACH,
        1e-5
    ));
    let lift = env.cylinder_pose().translation - tray.translation;
    assert!(
        dist(lift, Vector::new(0.0, 0.0, CYLINDER_LIFT as f32)) < 1e-5,
        "{lift:?}"
    );
    assert!(!env.cylinder_welded());
}

/// Nothing compensates the cylinder and the joints have no damping: under zero torque its
/// 0.49 N collapses the wrist, the cylinder rides the tray down and the episode ends on its
/// height within 2 s (1.45 s measured); the reference's ends within one.
#[test]
fn zero_torque_lets_the_cylinder_fall_within_two_seconds() {
    let mut env = TrayBalance::new(TrayBalance::HORIZON);
    let (steps, total) = episode(&mut env, |_| [0.0; DOF]);
    println!(
        "zero torque: done after {steps} steps, balance return {:.1}",
        total[0]
    );
    assert!(steps <= 200, "{steps} steps");
    assert!(total[0] < 150.0, "{total:?}");
}

/// Balance is an achievable active skill: a PD law on the home pose keeps the cylinder level
/// on the tray for the whole horizon and earns over 8 times the balance return of doing nothing.
#[test]
fn a_pd_hold_keeps_the_cylinder_on_the_tray_for_1000_steps() {
    let mut env = TrayBalance::new(TrayBalance::HORIZON);
    let mut fastest: f32 = 0.0;
    let (steps, total) = episode(&mut env, |obs| {
        fastest = obs[DOF..2 * DOF]
            .iter()
            .fold(fastest, |f, v| f.max(v.abs()));
        hold(obs)
    });
    let rp = env.cylinder_roll_pitch();
    let (_, nothing) = episode(&mut env, |_| [0.0; DOF]);
    println!(
        "PD hold: {steps} steps, balance return {:.1} (zero torque {:.1})",
        total[0], nothing[0]
    );
    assert_eq!(steps, TrayBalance::HORIZON);
    assert!(
        total[0] > 8.0 * nothing[0] && total[0] > 700.0,
        "{total:?} vs {nothing:?}"
    );
    assert!(rp[0].abs() < 0.05 && rp[1].abs() < 0.05, "{rp:?}");
    // Slow enough that the uncompensated Coriolis forces are second order.
    assert!(fastest < 0.1, "a joint reached {fastest} rad/s");
}

/// While reach is the active task the cylinder is welded at its nominal pose, whatever the arm
/// does, and its weight still loads the arm (zero torque still collapses it); any other
/// active task, or none, leaves it loose.
#[test]
fn the_reach_weld_holds_the_cylinder_whenever_reach_is_active() {
    let mut env = TrayBalance::new(TrayBalance::HORIZON);
    env.set_active_task(Some(REACH));
    let mut rng = Rng::new(9);
    let mut worst: f64 = 0.0;
    let mut seen = 0;
    let (steps, _) = episode(&mut env, |_| {
        std::array::from_fn(|_| rng.uniform_in(-5.0, 5.0) as f32)
    });
    assert!(env.cylinder_welded());
    let mut obs = [0.0f32; 38];
    env.reset(5, &mut obs);
    let (mut reward, mut done) = ([0.0f32; 3], [false; 3]);
    while !done[2] && seen < 1000 {
        let a: [f32; DOF] = std::array::from_fn(|_| rng.uniform_in(-5.0, 5.0) as f32);
        env.step(&a, &mut obs, &mut reward, &mut done);
        let nominal = env.cylinder_nominal();
        worst = worst.max(dist(env.cylinder_pose().translation, nominal.translation));
        worst = worst.max(
            obs[26..32]
                .iter()
                .map(|&x| x.abs() as f64)
                .fold(0.0, f64::max),
        );
        seen += 1;
    }
    assert!(
        worst < 1e-6 && steps > 0,
        "the welded cylinder moved {worst} m"
    );
    let (welded_zero, _) = episode(&mut env, |_| [0.0; DOF]);
    assert!(
        welded_zero <= 200,
        "{welded_zero} steps: the weld hid the cylinder's weight"
    );
    for task in [Some(0), Some(2), None] {
        env.set_active_task(task);
        env.reset(5, &mut obs);
        assert!(!env.cylinder_welded(), "{task:?}");
    }
}

#[test]
fn without_compensation_the_arm_would_sag() {
    // The same arm with gravity on its links: a reference that the compensation does work.
    let mut arm = Franka::new(CONTROL_DT, SUBSTEPS, 1.0);
    arm.set_state(&HOME, &[0.0; DOF]);
    let start = arm.flange_pose().translation;
    for _ in 0..20 {
        arm.step(&[0.0; DOF]);
    }
    let drop = start.z - arm.flange_pose().translation.z;
    assert!(drop > 0.01, "the flange dropped only {drop} m in 0.2 s");
}

#[test]
fn rewards_match_hand_computed_values_at_three_states() {
    // 1. e_tgt = (0.1, -0.2, 0.2 | 0.1, 0, 0.2): |(0.1, -0.2, 0.3)| = sqrt 0.14,
    // |(0.1, 0, 1.0)| = sqrt 1.01; cylinder 2 mm off, tilted (0.03, 0.04): |.| = 0.05;
    // a = (1, 2, 0, ..): ctrl = 0.005 * 5 = 0.025.
    let e_tgt = [0.1, -0.2, 0.2, 0.1, 0.0, 0.2];
    let a = [1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let r = tray_rewards(e_tgt, -0.002, [0.03, 0.04], &a);
    let bal = 0.3 * (-5.0f64 * 0.05 / 0.8).exp();
    let fall = 0.6 * (-0.1f64).exp();
    let tgt = 15.0 * ((-(0.14f64).sqrt() / 0.4).exp() + 0.01 * (-(1.01f64).sqrt() / 0.8).exp());
    assert!(close(r[0], bal + fall - 0.025, 1e-12), "{r:?}");
    assert!(close(r[1], tgt - 0.025, 1e-12), "{r:?}");
    assert!(close(r[2], bal + fall + tgt - 0.025, 1e-12), "{r:?}");
    // Numerically: bal 0.219485, fall 0.542902, tgt 5.929057.
    assert!(close(bal, 0.219_485, 1e-6) && close(fall, 0.542_902, 1e-6));
    assert!(close(tgt, 5.929_057, 1e-6), "{tgt}");
    // 2. Perfect state, no torque: 0.3 + 0.6, 15.15 and their sum.
    let r = tray_rewards([0.0; 6], 0.0, [0.0; 2], &[0.0; DOF]);
    assert!(close(r[0], 0.9, 1e-12) && close(r[1], 15.15, 1e-12) && close(r[2], 16.05, 1e-12));
    // 3. A fresh episode's state: the level cylinder at its nominal pose (bal 0.3, fall 0.6),
    // the target 0.3 m ahead and 0.4 m left at the tray's height, turned 0.5 rad about z:
    // e_tgt,ori = (0, 0, sin 0.25), |(1, 1, 5) e_ori| = 5 sin 0.25 = 1.237, so tgt =
    // 15 (exp(-0.5 / 0.4) + 0.01 exp(-1.237 / 0.8)) = 4.3295; all torques 5: ctrl = 0.875.
    let mut env = TrayBalance::new(TrayBalance::HORIZON);
    let mut obs = [0.0f32; 38];
    env.reset(0, &mut obs);
    let tray = env.tray_pose();
    let turn = Rotation::from_rotation_z(0.5);
    env.set_target(Pose::from_parts(
        tray.translation + Vector::new(0.3, 0.4, 0.0),
        turn,
    ));
    let e = env.target_error();
    assert!(
        close(e[5], 0.25f64.sin(), 1e-6) && close(e[0], 0.3, 1e-6),
        "{e:?}"
    );
    let tgt = 15.0 * ((-0.5f64 / 0.4).exp() + 0.01 * (-5.0 * 0.25f64.sin() / 0.8).exp());
    assert!(close(tgt, 4.3295, 1e-4), "{tgt}");
    let r = tray_rewards(
        e,
        env.cylinder_error()[2],
        env.cylinder_roll_pitch(),
        &[5.0; DOF],
    );
    assert!(close(r[0], 0.9 - 0.875, 1e-4), "{r:?}");
    assert!(close(r[1], tgt - 0.875, 1e-4), "{r:?}");
}

#[test]
fn orientation_errors_are_the_quaternion_vector_part_desired_over_current() {
    // Turning 0.8 rad about x from the current to the desired: (sin 0.4, 0, 0).
    let current = Rotation::from_rotation_z(0.3);
    let desired = Rotation::from_rotation_x(0.8) * current;
    let e = orientation_error(desired, current);
    assert!(close(e[0], 0.4f64.sin(), 1e-6), "{e:?}");
    assert!(e[1].abs() < 1e-6 && e[2].abs() < 1e-6, "{e:?}");
    // The other sign for the other way, and the short way round past pi (w kept >= 0).
    let e = orientation_error(current, desired);
    assert!(close(e[0], -(0.4f64.sin()), 1e-6), "{e:?}");
    let e = orientation_error(Rotation::from_rotation_z(3.5), Rotation::IDENTITY);
    let short = (2.0 * std::f64::consts::PI - 3.5) / 2.0;
    assert!(close(e[2], -short.sin(), 1e-6), "{e:?}");
}

/// Absolute geometry in the base frame: the cylinder's height in [0.43, 1.10] m and within
/// 0.2 m of the tray's centre; the tray's x at least 0.36 m (no upper wall), y in
/// [-0.29, 0.50] m, z in [0.38, 1.40] m.
#[test]
fn dones_on_cylinder_height_distance_and_workspace() {
    let home = [0.72, 0.0, 0.82];
    assert_eq!(tray_dones(0.88, 0.06, home), [false; 3]);
    assert_eq!(tray_dones(0.429, 0.06, home), [true; 3]);
    assert_eq!(tray_dones(0.431, 0.06, home), [false; 3]);
    assert_eq!(tray_dones(1.101, 0.06, home), [true; 3]);
    assert_eq!(tray_dones(0.88, 0.199, home), [false; 3]);
    assert_eq!(tray_dones(0.88, 0.201, home), [true; 3]);
    assert_eq!(tray_dones(0.88, 0.06, [0.35, 0.0, 0.82]), [true; 3]);
    assert_eq!(tray_dones(0.88, 0.06, [5.0, 0.0, 0.82]), [false; 3]);
    assert_eq!(tray_dones(0.88, 0.06, [0.72, -0.3, 0.82]), [true; 3]);
    assert_eq!(tray_dones(0.88, 0.06, [0.72, 0.51, 0.82]), [true; 3]);
    assert_eq!(tray_dones(0.88, 0.06, [0.72, 0.0, 0.37]), [true; 3]);
    assert_eq!(tray_dones(0.88, 0.06, [0.72, 0.0, 1.41]), [true; 3]);
}

#[test]
fn observation_layout_after_reset_and_a_step() {
    let mut env = TrayBalance::new(TrayBalance::HORIZON);
    let mut obs = [0.0f32; 38];
    env.reset(4, &mut obs);
    for i in 0..DOF {
        assert!(close(obs[i] as f64, HOME[i], 1e-6), "{obs:?}");
        assert_eq!(obs[DOF + i], 0.0);
    }
    // e_tgt: the target's offset and yaw from the level home tray.
    let tray = env.tray_pose();
    let target = env.target();
    let dp = target.translation - tray.translation;
    let (axis, yaw) = target.rotation.to_axis_angle();
    assert!(dist(axis, Vector::Z) < 1e-6 || yaw.abs() < 1e-6);
    let expected = [dp.x, dp.y, dp.z, 0.0, 0.0, (yaw / 2.0).sin()];
    for i in 0..6 {
        assert!(
            close(obs[14 + i] as f64, expected[i] as f64, 1e-5),
            "{obs:?}"
        );
    }
    // Deltas are zero after a reset; the cylinder sits at its nominal pose.
    assert!(obs[20..26].iter().all(|&x| x == 0.0));
    assert!(
        obs[26..32].iter().all(|&x| x.abs() < 1e-5),
        "{:?}",
        &obs[26..32]
    );
    assert!(obs[32..38].iter().all(|&x| x == 0.0));

    // A step with a torque on joint 1 turns the tray about z: the deltas are the change of the
    // errors, the yaw error shrinks (the target lies at positive yaw).
    let before = env.target_error();
    let (mut next, mut reward, mut done) = ([0.0f32; 38], [0.0f32; 3], [false; 3]);
    let mut a = [0.0f32; DOF];
    a[0] = 5.0;
    env.step(&a, &mut next, &mut reward, &mut done);
    let after = env.target_error();
    for i in 0..6 {
        assert!(close(next[20 + i] as f64, after[i] - before[i], 1e-6));
    }
    let e_obj = env.cylinder_error();
    for i in 0..6 {
        assert!(close(next[26 + i] as f64, e_obj[i], 1e-6));
    }
    assert!(next[7] > 0.0, "joint 1 speed {}", next[7]);
    assert!(
        after[5] < before[5],
        "yaw error {} -> {}",
        before[5],
        after[5]
    );
    // The reward is the formula's on the new state with a clipped to the bound.
    let mut a64 = [0.0; DOF];
    a64[0] = 5.0;
    let r = tray_rewards(after, e_obj[2], env.cylinder_roll_pitch(), &a64);
    for j in 0..3 {
        assert!(close(reward[j] as f64, r[j], 1e-5), "{reward:?} vs {r:?}");
    }
}

#[test]
fn resets_stay_in_the_spec_ranges_over_1000_seeds() {
    let mut env = TrayBalance::new(TrayBalance::HORIZON);
    let mut obs = [0.0f32; 38];
    let tray0 = env.tray_pose().translation;
    for seed in 0..1000 {
        env.reset(seed, &mut obs);
        assert!(dist(env.tray_pose().translation, tray0) < 1e-6);
        let target = env.target();
        let p = target.translation - Vector::new(0.0, 0.0, BASE_HEIGHT as f32);
        for (i, v) in [p.x, p.y, p.z].iter().enumerate() {
            let v = *v as f64;
            assert!(
                v >= TARGET_BOX[i][0] - 1e-6 && v <= TARGET_BOX[i][1] + 1e-6,
                "{p:?}"
            );
        }
        let d = dist(target.translation, tray0);
        assert!(
            (TARGET_DISTANCE[0] - 1e-6..=TARGET_DISTANCE[1]).contains(&d),
            "{d}"
        );
        let yaw = (target.rotation * Vector::X)
            .y
            .atan2((target.rotation * Vector::X).x) as f64;
        assert!(
            (TARGET_YAW[0] - 1e-6..=TARGET_YAW[1] + 1e-6).contains(&yaw),
            "{yaw}"
        );
        assert!(obs.iter().all(|x| x.is_finite()));
    }
}

#[test]
fn halving_the_physics_step_changes_one_second_angles_by_under_one_percent() {
    let rollout = |substeps: usize| {
        let mut arm = Franka::new(CONTROL_DT, substeps, 0.0);
        arm.set_state(&HOME, &[0.0; DOF]);
        let tau = [0.5, -0.5, 0.3, 0.5, -0.2, 0.2, 0.1];
        for _ in 0..(1.0 / CONTROL_DT) as usize {
            arm.step(&tau);
        }
        let mut q = [0.0; DOF];
        arm.positions(&mut q);
        q
    };
    let coarse = rollout(SUBSTEPS);
    let fine = rollout(2 * SUBSTEPS);
    // Relative to the motion of the whole arm: a joint whose torques nearly cancel barely moves.
    let motion: f64 = (0..DOF)
        .map(|i| (fine[i] - HOME[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    let change: f64 = (0..DOF)
        .map(|i| (coarse[i] - fine[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    println!(
        "arm moved {motion:.4} rad; halving the step changes it by {:.2e}",
        change / motion
    );
    assert!(motion > 0.2, "{motion}");
    assert!(change < 0.01 * motion, "{coarse:?} vs {fine:?}");
    for i in 0..DOF {
        assert!((coarse[i] - fine[i]).abs() < 0.01 * motion, "joint {i}");
    }
}

#[test]
fn the_same_seed_gives_bit_identical_episodes() {
    let run = |env: &mut dyn Env, seed: u64| -> Vec<u32> {
        let mut obs = [0.0f32; 38];
        env.reset(seed, &mut obs);
        let mut out: Vec<u32> = obs.iter().map(|x| x.to_bits()).collect();
        let mut rng = Rng::new(seed);
        let (mut reward, mut done) = ([0.0f32; 3], [false; 3]);
        for _ in 0..150 {
            let a = [0; DOF].map(|_| rng.uniform_in(-1.0, 1.0) as f32);
            env.step(&a, &mut obs, &mut reward, &mut done);
            out.extend(obs.iter().chain(&reward).map(|x| x.to_bits()));
        }
        out
    };
    let mut a = make_env("tray", None).unwrap();
    let mut b = make_env("tray", None).unwrap();
    let first = run(a.as_mut(), 3);
    run(b.as_mut(), 8);
    assert_eq!(first, run(b.as_mut(), 3));
    assert_eq!(first, run(a.as_mut(), 3));
    assert_ne!(first, run(a.as_mut(), 4));
    let spec = a.spec();
    assert_eq!(
        (spec.obs_dim, spec.action_dim(), spec.horizon),
        (38, 7, 1000)
    );
    assert_eq!(spec.task_names, ["balance", "reach", "compound"]);
}

/// Success at an episode's end: none for a terminated episode; otherwise balance, and reach
/// and the compound task with the tray within 5 cm of the target.
#[test]
fn success_needs_a_whole_episode_and_the_tray_within_5_cm() {
    let near = [0.03, -0.02, 0.03, 0.5, 0.0, 0.0]; // 4.7 cm; orientation does not count
    let far = [0.03, -0.02, 0.04, 0.0, 0.0, 0.0]; // 5.4 cm
    assert_eq!(tray_success(near, false), [true, true, true]);
    assert_eq!(tray_success(far, false), [true, false, false]);
    assert_eq!(tray_success(near, true), [false, false, false]);
    // A fresh episode: the cylinder on the tray, the target 0.2-0.6 m away.
    let mut env = TrayBalance::new(TrayBalance::HORIZON);
    let mut obs = [0.0f32; TrayBalance::OBS_DIM];
    env.reset(4, &mut obs);
    assert_eq!(
        [0, 1, 2].map(|t| env.success(t)),
        [Some(true), Some(false), Some(false)]
    );
}

/// What a learner reads off a training episode's last observation and done flag agrees with
/// the env's own success, over episodes that end both ways (random torques terminate, a hold
/// is truncated), some of them holding the tray at its target.
#[test]
fn success_read_off_the_last_observation_and_done_matches_the_env() {
    let mut env = TrayBalance::new(300);
    let spec = env.spec().clone();
    let (mut obs, mut reward, mut done) = ([0.0f32; TrayBalance::OBS_DIM], [0.0f32; 3], [false; 3]);
    let (mut terminated, mut truncated, mut reached) = (0, 0, 0);
    for seed in 0..24u64 {
        env.reset(seed, &mut obs);
        if seed % 3 == 1 {
            let tray = env.tray_pose();
            env.set_target(tray);
        }
        let mut rng = Rng::new(100 + seed);
        loop {
            let a: Vec<f32> = match seed % 3 {
                0 => (0..DOF)
                    .map(|i| rng.uniform_in(-1.0, 1.0) as f32 * spec.action_high[i])
                    .collect(),
                _ => hold(&obs).to_vec(),
            };
            let cut = env.step(&a, &mut obs, &mut reward, &mut done);
            if done[2] || cut {
                break;
            }
        }
        match done[2] {
            true => terminated += 1,
            false => truncated += 1,
        }
        reached += (env.success(1) == Some(true)) as usize;
        for task in 0..3 {
            let seen = env.success_in(&obs, done[2], task);
            assert_eq!(seen, env.success(task), "seed {seed} task {task}");
        }
    }
    let counts = (terminated, truncated, reached);
    assert!(
        terminated >= 6 && truncated >= 6 && reached >= 6,
        "{counts:?}"
    );
}

/// An actor tells its env the behaviour task: a single-task actor on reach steps a welded
/// cylinder (e_obj stays 0 under random torques), a compound one a loose cylinder.
#[test]
fn an_actor_on_reach_steps_the_welded_cylinder() {
    use hiu_envs::acting::Actor;
    use hiu_shared::policy::PolicyNet;
    let largest_e_obj = |done_column: usize| {
        let env = make_env("tray", None).unwrap();
        let policy = PolicyNet::new(38, DOF, 16, 0, None).unwrap();
        let mut actor = Actor::new(env, policy, done_column, 7);
        let layout = actor.layout();
        let mut record = vec![0.0f32; layout.record_len()];
        let mut worst: f32 = 0.0;
        for _ in 0..300 {
            actor.step_random(&mut record);
            let obs = &record[layout.next_obs()];
            worst = obs[26..32].iter().fold(worst, |w, x| w.max(x.abs()));
        }
        worst
    };
    let welded = largest_e_obj(REACH);
    let loose = largest_e_obj(2);
    assert!(welded < 1e-6, "{welded}");
    assert!(loose > 1e-3, "{loose}");
}
