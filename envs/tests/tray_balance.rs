//! TrayBalance and its Franka Panda against docs/environments.md: kinematics, gravity compensation,
//! rewards, dones, observation layout, resets and determinism.

use hiu_envs::franka::{Franka, BASE_HEIGHT, DOF, FLANGE_OFFSET};
use hiu_envs::tray_balance::{
    cylinder_on_tray, tray_dones, tray_rewards, tray_success, tray_success_in, CONTROL_DT, HOME,
    SUBSTEPS, TARGET_BOX, TARGET_DISTANCE, TARGET_YAW, TRAY_REACH,
};
use hiu_envs::{make_env, Env, TrayBalance};
use hiu_shared::Rng;
use rapier3d::prelude::Vector;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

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

#[test]
fn zero_action_holds_still_and_the_cylinder_stays_on_the_level_tray() {
    let mut env = TrayBalance::new(TrayBalance::HORIZON);
    let mut obs = [0.0f32; 38];
    env.reset(0, &mut obs);
    let tray0 = env.tray_pose();
    // The tray starts level, TRAY_REACH beyond the flange, with the cylinder at its centre.
    assert!(dist(tray0.rotation * Vector::Z, Vector::Z) < 1e-5);
    let flange = env.arm().flange_pose();
    assert!(close(
        dist(tray0.translation, flange.translation),
        TRAY_REACH,
        1e-5
    ));
    let start = dist(env.cylinder_pose().translation, env.cylinder_nominal());
    assert!(start < 1e-5, "{start}");

    let (mut reward, mut done) = ([0.0f32; 3], [false; 3]);
    let one_second = (1.0 / CONTROL_DT) as usize;
    let mut worst_tray: f64 = 0.0;
    let mut worst_cyl: f64 = 0.0;
    for _ in 0..one_second {
        env.step(&[0.0; DOF], &mut obs, &mut reward, &mut done);
        assert_eq!(done, [false; 3]);
        worst_tray = worst_tray.max(dist(env.tray_pose().translation, tray0.translation));
        worst_cyl = worst_cyl.max(dist(
            env.cylinder_pose().translation,
            env.cylinder_nominal(),
        ));
    }
    println!("zero action over 1 s: tray moved {worst_tray:.2e} m, cylinder off nominal {worst_cyl:.2e} m");
    assert!(worst_tray < 1e-3, "the tray moved {worst_tray} m");
    assert!(
        worst_cyl < 1e-3,
        "the cylinder moved {worst_cyl} m on the tray"
    );
    let tilt = env.tray_pose().rotation * Vector::Z;
    assert!(dist(tilt, Vector::Z) < 1e-3, "tray tilted: {tilt:?}");
    let rp = env.cylinder_roll_pitch();
    assert!(rp[0].abs() < 1e-3 && rp[1].abs() < 1e-3, "{rp:?}");
    let mut qdot = [0.0; DOF];
    env.arm().velocities(&mut qdot);
    assert!(qdot.iter().all(|v| v.abs() < 1e-3), "{qdot:?}");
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
fn rewards_match_hand_computed_values() {
    // e_tgt = (0.1, -0.2, 0.2 | 0.1, 0, 0.2): |(0.1, -0.2, 0.3)| = sqrt 0.14,
    // |(0.1, 0, 1.0)| = sqrt 1.01; cylinder 2 mm low, tilted (0.03, 0.04): |.| = 0.05;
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
    // Perfect state, no torque: 0.3 + 0.6, 15.15 and their sum.
    let r = tray_rewards([0.0; 6], 0.0, [0.0; 2], &[0.0; DOF]);
    assert!(close(r[0], 0.9, 1e-12) && close(r[1], 15.15, 1e-12) && close(r[2], 16.05, 1e-12));
}

#[test]
fn dones_on_height_band_distance_and_workspace() {
    let inside = [0.7, 0.0, 0.8];
    assert_eq!(tray_dones(0.0, 0.0, inside), [false; 3]);
    assert_eq!(tray_dones(-0.051, 0.05, inside), [true; 3]);
    assert_eq!(tray_dones(0.049, 0.19, inside), [false; 3]);
    assert_eq!(tray_dones(0.0, 0.21, inside), [true; 3]);
    assert_eq!(tray_dones(0.0, 0.0, [1.0, 0.0, 0.8]), [true; 3]);
    assert_eq!(tray_dones(0.0, 0.0, [0.7, -0.5, 0.8]), [true; 3]);
    assert_eq!(tray_dones(0.0, 0.0, [0.7, 0.0, 0.3]), [true; 3]);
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
    let expected = [dp.x, dp.y, dp.z, 0.0, 0.0, yaw];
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

/// Success at an episode's end: balance keeps the cylinder on the tray, reach brings the tray
/// within 5 cm of the target, the compound task does both.
#[test]
fn success_is_the_cylinder_on_the_tray_and_the_tray_within_5_cm() {
    let near = [0.03, -0.02, 0.03, 0.5, 0.0, 0.0]; // 4.7 cm; orientation does not count
    let far = [0.03, -0.02, 0.04, 0.0, 0.0, 0.0]; // 5.4 cm
    assert_eq!(tray_success(near, true), [true, true, true]);
    assert_eq!(tray_success(far, true), [true, false, false]);
    assert_eq!(tray_success(near, false), [false, true, false]);
    assert!(cylinder_on_tray(0.049, 0.19));
    assert!(!cylinder_on_tray(-0.051, 0.05));
    assert!(!cylinder_on_tray(0.0, 0.21));
    // A fresh episode: the cylinder rests on the tray, the target 0.2-0.6 m away.
    let mut env = TrayBalance::new(TrayBalance::HORIZON);
    let mut obs = [0.0f32; TrayBalance::OBS_DIM];
    env.reset(4, &mut obs);
    assert_eq!(
        [0, 1, 2].map(|t| env.success(t)),
        [Some(true), Some(false), Some(false)]
    );
}

/// What a learner reads off a training episode's last observation and done flag agrees with
/// the env's own success wherever it decides, over episodes of random torques that end both
/// ways (the cylinder falling, the horizon); and the observation-only cases by hand.
#[test]
fn success_read_off_the_last_observation_and_done_matches_the_env() {
    let mut env = TrayBalance::new(300);
    let spec = env.spec().clone();
    let (mut obs, mut reward, mut done) = ([0.0f32; TrayBalance::OBS_DIM], [0.0f32; 3], [false; 3]);
    let (mut terminated, mut truncated, mut decided) = (0, 0, 0);
    for seed in 0..24u64 {
        env.reset(seed, &mut obs);
        let mut rng = Rng::new(100 + seed);
        // Half the episodes shake the arm at full torque (the cylinder falls), half barely.
        let scale = if seed % 2 == 0 { 1.0 } else { 0.02 };
        loop {
            let a: Vec<f32> = (0..DOF)
                .map(|i| (scale * rng.uniform_in(-1.0, 1.0)) as f32 * spec.action_high[i])
                .collect();
            let cut = env.step(&a, &mut obs, &mut reward, &mut done);
            if done[2] || cut {
                break;
            }
        }
        if done[2] {
            terminated += 1;
        } else {
            truncated += 1;
        }
        for task in 0..3 {
            let seen = env.success_in(&obs, done[2], task);
            if let Some(seen) = seen {
                decided += 1;
                assert_eq!(Some(seen), env.success(task), "seed {seed} task {task}");
            }
        }
    }
    assert!(
        terminated >= 6 && truncated >= 6,
        "{terminated} / {truncated}"
    );
    // Undecided only for a terminated balance whose cylinder sits near the 0.20 m limit.
    assert!(decided >= 3 * 24 - 6, "{decided} of 72 decided");

    // By hand: e_tgt at 14..20, e_obj at 26..32.
    let with = |e_tgt: [f32; 3], e_obj: [f32; 3]| {
        let mut o = [0.0f32; TrayBalance::OBS_DIM];
        o[14..17].copy_from_slice(&e_tgt);
        o[26..29].copy_from_slice(&e_obj);
        o
    };
    let near = [0.03, -0.02, 0.03]; // 4.7 cm from the target
    let far = [0.03, -0.02, 0.04]; // 5.4 cm
    let resting = [0.0; 3];
    // Not terminated: the cylinder is on the tray.
    assert_eq!(
        tray_success_in(&with(near, resting), false),
        [Some(true); 3]
    );
    assert_eq!(
        tray_success_in(&with(far, resting), false),
        [Some(true), Some(false), Some(false)]
    );
    // Terminated with the cylinder fallen below the band: off the tray.
    assert_eq!(
        tray_success_in(&with(near, [0.0, 0.0, -0.06]), true),
        [Some(false), Some(true), Some(false)]
    );
    // Terminated with it resting at the tray's centre: the tray left the workspace.
    assert_eq!(tray_success_in(&with(near, resting), true), [Some(true); 3]);
    // Terminated with it at the height but 0.3 m across: off the tray, however the tray tilts.
    assert_eq!(
        tray_success_in(&with(far, [0.3, 0.0, 0.0]), true),
        [Some(false), Some(false), Some(false)]
    );
    // At 0.2 m across the tray's rotation decides, which the observation does not show.
    assert_eq!(
        tray_success_in(&with(near, [0.2, 0.0, 0.0]), true),
        [None, Some(true), None]
    );
    assert_eq!(
        tray_success_in(&with(far, [0.2, 0.0, 0.0]), true),
        [None, Some(false), Some(false)]
    );
}
