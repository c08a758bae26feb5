//! Pusher against SPEC §7.2: contact and friction, no pass-through, rewards, dones, resets.

use hiu_envs::planar_arm::{SEGMENTS, TAU_MAX};
use hiu_envs::pusher::{pusher_dones, pusher_rewards, CONTACT_MARGIN, CYLINDER_RADIUS, WALL_X};
use hiu_envs::{make_env, Env, PlanarArm, Pusher};
use hiu_shared::Rng;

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
    let (mut obs, mut reward, mut done) = ([0.0f32; 12], [0.0f32; 3], [false; 3]);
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
fn observation_layout_on_a_hand_built_state() {
    let mut env = Pusher::new(Pusher::HORIZON);
    env.set_state([0.0; 3], [0.5, 0.25], [0.52, 0.15]);
    let mut obs = [0.0f32; 12];
    env.write_obs(&mut obs);
    let expected = [
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.8, 0.0, 0.5, 0.25, 0.52, 0.15,
    ];
    for i in 0..12 {
        assert!(close(obs[i] as f64, expected[i], 1e-6), "{obs:?}");
    }
    // The cylinder rests on the table with its centre in the arm's plane.
    assert!(close(env.cylinder_position()[2], 0.0, 1e-6));
}

#[test]
fn a_resting_cylinder_stays_put() {
    let mut env = Pusher::new(Pusher::HORIZON);
    env.set_state([0.0; 3], [0.45, 0.25], [0.52, 0.15]);
    let (mut obs, mut reward, mut done) = ([0.0f32; 12], [0.0f32; 3], [false; 3]);
    for _ in 0..20 {
        env.step(&[0.0; 3], &mut obs, &mut reward, &mut done);
    }
    // Settling into the soft contact moves it by micrometres within the first second...
    let p = env.cylinder_position();
    assert!(close(p[0], 0.45, 1e-4) && close(p[1], 0.25, 1e-4), "{p:?}");
    assert!(close(p[2], 0.0, 1e-4), "{p:?}");
    // ...and then not at all over a whole episode.
    for _ in 0..980 {
        env.step(&[0.0; 3], &mut obs, &mut reward, &mut done);
    }
    let later = env.cylinder_position();
    for i in 0..3 {
        assert!(close(later[i], p[i], 1e-6), "{p:?} -> {later:?}");
    }
}

/// How far a cylinder launched at 0.5 m/s along +y (away from the arm) slides on the table
/// with friction `mu`, and where it is after 0.45 s and 0.5 s.
fn slide(mu: f64) -> (f64, [f64; 3], [f64; 3]) {
    let mut env = Pusher::with_friction(Pusher::HORIZON, mu);
    env.set_state([0.0; 3], [0.45, 0.25], [0.52, 0.15]);
    env.set_cylinder_velocity([0.0, 0.5]);
    let (mut obs, mut reward, mut done) = ([0.0f32; 12], [0.0f32; 3], [false; 3]);
    for _ in 0..9 {
        env.step(&[0.0; 3], &mut obs, &mut reward, &mut done);
    }
    let before = env.cylinder_position();
    env.step(&[0.0; 3], &mut obs, &mut reward, &mut done);
    let p = env.cylinder_position();
    (p[1] - 0.25, before, p)
}

#[test]
fn table_friction_stops_a_sliding_cylinder() {
    // Coulomb friction: the slide is v^2 / (2 mu g) = 0.25 / (2 * 0.25 * 9.81) = 51.0 mm.
    let (slid, before, p) = slide(0.25);
    assert!(
        (p[1] - before[1]).abs() < 1e-5,
        "still moving: {before:?} -> {p:?}"
    );
    println!("mu 0.25: slid {slid:.4} m (v^2 / 2 mu g = 0.0510 m)");
    assert!((slid - 0.050_97).abs() < 0.1 * 0.050_97, "slid {slid} m");
    assert!(close(p[0], 0.45, 1e-3) && close(p[2], 0.0, 1e-3), "{p:?}");

    // SPEC's mu = 1 on a cylinder as tall as it is wide is the tipping threshold of sliding
    // friction (mu h / 2 = r): the cylinder trips and rocks, so it stops sooner than the
    // v^2 / (2 mu g) = 12.7 mm of pure sliding (it tips forward onto its edge and rocks back),
    // but it does stop, upright on the table.
    let (slid, before, p) = slide(1.0);
    println!("mu 1: slid {slid:.4} m (pure sliding would be 0.0127 m)");
    assert!(slid > 0.001 && slid < 0.012_74, "slid {slid} m");
    assert!(
        (p[1] - before[1]).abs() < 1e-5,
        "still moving: {before:?} -> {p:?}"
    );
    assert!(close(p[0], 0.45, 1e-3) && close(p[2], 0.0, 1e-3), "{p:?}");
}

#[test]
fn the_sweeping_arm_pushes_the_cylinder_without_passing_through_it() {
    let mut env = Pusher::new(Pusher::HORIZON);
    // Stretched arm along x; the cylinder 0.1 m to its left, over link 2 (0.025 m clearance).
    env.set_state([0.0; 3], [0.47, 0.1], [0.52, 0.15]);
    let (mut obs, mut reward, mut done) = ([0.0f32; 12], [0.0f32; 3], [false; 3]);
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
            close(env.cylinder_position()[2], 0.0, 0.005),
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
    let (mut obs, mut reward, mut done) = ([0.0f32; 12], [0.0f32; 3], [false; 3]);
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
    let (mut obs, mut reward, mut done) = ([0.0f32; 12], [0.0f32; 3], [false; 3]);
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
    let mut obs = [0.0f32; 12];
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
        assert_eq!(
            &obs[8..12],
            &[p[0] as f32, p[1] as f32, g[0] as f32, g[1] as f32]
        );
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
        let mut obs = [0.0f32; 12];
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
        (12, 3, 1000)
    );
}
