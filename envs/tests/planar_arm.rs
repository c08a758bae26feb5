//! The planar arm's physics against analytic results (docs/environments.md, issue 4 checks).

use hiu_envs::planar_arm::{
    reference_links, LinkPart, PlanarArm, PlanarLink, CONTROL_DT, SEGMENTS, SUBSTEPS, TAU_MAX,
};
use hiu_shared::Rng;

/// One link whose inertia about its joint is `0.01 + m 0.1^2 + extra`.
fn one_link(extra_inertia: f64) -> Vec<PlanarLink> {
    vec![PlanarLink {
        length: 0.2,
        parts: vec![LinkPart {
            mass: 1.0,
            com_x: 0.1,
            inertia: [0.001, 0.01 + extra_inertia, 0.01 + extra_inertia],
        }],
    }]
}

/// Control steps in one second.
const ONE_SECOND: usize = (1.0 / CONTROL_DT) as usize;

#[test]
fn one_link_under_constant_torque_follows_tau_t2_over_2i() {
    let links = one_link(0.0);
    let inertia = links[0].inertia_about_joint();
    assert!((inertia - 0.02).abs() < 1e-12);
    let mut arm = PlanarArm::with_damping(&links, SUBSTEPS, false, 0.0).unwrap();
    let tau = 0.01;
    for _ in 0..ONE_SECOND {
        arm.step(&[tau]);
    }
    let mut q = [0.0];
    arm.positions(&mut q);
    // tau t^2 / (2 I) = 0.01 / 0.04 = 0.25 rad at t = 1 s.
    let expected = tau / (2.0 * inertia);
    assert!((expected - 0.25).abs() < 1e-12);
    let rel = (q[0] - expected).abs() / expected;
    assert!(rel < 0.005, "theta {} vs {expected} (rel {rel})", q[0]);
    // The speed is the integrator's half-step speed tau (t - dt / 2) / I = 0.5 (1 - 0.005) rad/s
    // (see the torque-hold notes of the articulation).
    let mut qdot = [0.0];
    arm.velocities(&mut qdot);
    let dt = CONTROL_DT / SUBSTEPS as f64;
    let half_step = tau * (1.0 - dt / 2.0) / inertia;
    assert!(
        (qdot[0] - half_step).abs() < 1e-4 * half_step,
        "{}",
        qdot[0]
    );
}

#[test]
fn joint_speed_decays_as_exp_minus_b_t_over_i() {
    // I = 0.7 kg m^2 and b = 0.7 N m s: b / I = 1 /s, so qdot(1 s) = exp(-1) qdot(0).
    let links = one_link(0.68);
    let inertia = links[0].inertia_about_joint();
    assert!((inertia - 0.7).abs() < 1e-12);
    let mut arm = PlanarArm::new(&links, SUBSTEPS, false).unwrap();
    arm.set_state(&[0.0], &[1.0]);
    for _ in 0..ONE_SECOND {
        arm.step(&[0.0]);
    }
    let mut qdot = [0.0];
    arm.velocities(&mut qdot);
    let expected = (-1.0f64).exp();
    let rel = (qdot[0] - expected).abs() / expected;
    assert!(rel < 0.01, "qdot {} vs {expected} (rel {rel})", qdot[0]);
    // The angle is the integral: (1 - e^-1) rad.
    let mut q = [0.0];
    arm.positions(&mut q);
    assert!(
        (q[0] - (1.0 - expected)).abs() < 0.01 * (1.0 - expected),
        "{}",
        q[0]
    );
}

#[test]
fn an_arm_needs_links() {
    assert!(PlanarArm::new(&[], SUBSTEPS, true).is_none());
}

#[test]
fn forward_kinematics_match_the_link_lengths() {
    let mut arm = PlanarArm::reference();
    let mut q = [0.0; 3];
    arm.positions(&mut q);
    assert_eq!(q, [0.0; 3]);
    let ee = arm.end_effector();
    assert!((ee[0] - 0.8).abs() < 1e-6 && ee[1].abs() < 1e-6, "{ee:?}");

    arm.set_state(&[std::f64::consts::FRAC_PI_2, 0.0, 0.0], &[0.0; 3]);
    let ee = arm.end_effector();
    assert!(ee[0].abs() < 1e-6 && (ee[1] - 0.8).abs() < 1e-6, "{ee:?}");

    // A bent pose: (0.3, -0.5, 0.8) rad. Hand-computed with cumulative angles 0.3, -0.2, 0.6:
    // x = 0.335 cos 0.3 + 0.27 cos 0.2 + 0.195 cos 0.6 = 0.745596, y = 0.155464.
    let q = [0.3, -0.5, 0.8];
    arm.set_state(&q, &[0.0; 3]);
    let mut read = [0.0; 3];
    arm.positions(&mut read);
    for i in 0..3 {
        assert!((read[i] - q[i]).abs() < 1e-6, "{read:?}");
    }
    let fk = PlanarArm::forward_kinematics(&SEGMENTS, &q);
    let hand = [
        0.335 * 0.3f64.cos() + 0.27 * 0.2f64.cos() + 0.195 * 0.6f64.cos(),
        0.335 * 0.3f64.sin() - 0.27 * 0.2f64.sin() + 0.195 * 0.6f64.sin(),
    ];
    assert!((fk[0] - hand[0]).abs() < 1e-12 && (fk[1] - hand[1]).abs() < 1e-12);
    assert!((hand[0] - 0.745_596).abs() < 1e-6 && (hand[1] - 0.155_464).abs() < 1e-6);
    let ee = arm.end_effector();
    assert!(
        (ee[0] - fk[0]).abs() < 1e-6 && (ee[1] - fk[1]).abs() < 1e-6,
        "{ee:?}"
    );
    // Consecutive joints are one segment apart.
    let mut prev = arm.joint_position(0);
    for (i, &l) in SEGMENTS.iter().enumerate() {
        let next = if i + 1 < 3 {
            arm.joint_position(i + 1)
        } else {
            ee
        };
        let d = ((next[0] - prev[0]).powi(2) + (next[1] - prev[1]).powi(2)).sqrt();
        assert!((d - l).abs() < 1e-6, "segment {i}: {d} vs {l}");
        prev = next;
    }
}

#[test]
fn the_arm_stays_in_its_plane_over_an_episode() {
    let mut arm = PlanarArm::reference();
    let mut drift: f64 = 0.0;
    // 750 steps of a bang-bang torque pattern that sweeps every joint through its range.
    for t in 0..750 {
        let s = |k: usize| {
            if (t / (20 + 7 * k)).is_multiple_of(2) {
                1.0
            } else {
                -1.0
            }
        };
        arm.step(&[s(0) * TAU_MAX, s(1) * TAU_MAX, s(2) * TAU_MAX]);
        for i in 0..3 {
            drift = drift.max(arm.joint_position(i)[2].abs());
        }
        drift = drift.max(arm.end_effector()[2].abs());
    }
    assert!(drift < 1e-6, "out-of-plane drift {drift} m");
}

/// Joint angles after 1 s of fixed torques from a bent pose, with `substeps` per control step,
/// in one rapier step per control step if `single` (`PlanarArm::step_single`).
fn one_second_rollout(substeps: usize, single: bool) -> [f64; 3] {
    let mut arm = PlanarArm::new(&reference_links(), substeps, true).unwrap();
    arm.set_state(&[0.3, -0.5, 0.8], &[0.0; 3]);
    for _ in 0..ONE_SECOND {
        let tau = [TAU_MAX, -0.75 * TAU_MAX, 0.5 * TAU_MAX];
        if single {
            arm.step_single(&tau);
        } else {
            arm.step(&tau);
        }
    }
    let mut q = [0.0; 3];
    arm.positions(&mut q);
    q
}

#[test]
fn halving_the_physics_step_changes_one_second_angles_by_under_one_percent() {
    let start = [0.3, -0.5, 0.8];
    for single in [false, true] {
        let coarse = one_second_rollout(SUBSTEPS, single);
        let fine = one_second_rollout(2 * SUBSTEPS, single);
        for i in 0..3 {
            // Relative to the motion itself (stricter than relative to the angle).
            let moved = (fine[i] - start[i]).abs();
            let rel = (coarse[i] - fine[i]).abs() / moved;
            println!(
                "joint {i} (single rapier step: {single}): moved {moved:.5} rad, dt {} ms vs half: \
                 rel change {rel:.2e}",
                1e3 * CONTROL_DT / SUBSTEPS as f64
            );
            assert!(moved > 0.01, "joint {i} barely moved: {moved}");
            assert!(rel < 0.01, "joint {i}: {coarse:?} vs {fine:?}");
        }
    }
}

#[test]
fn one_rapier_step_per_control_step_integrates_like_one_per_substep() {
    // Random torques, new every control step: each step's first substep gets the average.
    let mut rng = Rng::new(3);
    let mut per_substep = PlanarArm::reference();
    let mut single = PlanarArm::reference();
    let start = [0.3, -0.5, 0.8];
    per_substep.set_state(&start, &[0.0; 3]);
    single.set_state(&start, &[0.0; 3]);
    for _ in 0..ONE_SECOND {
        let tau = [0; 3].map(|_| rng.uniform_in(-TAU_MAX, TAU_MAX));
        per_substep.step(&tau);
        single.step_single(&tau);
    }
    let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
    per_substep.positions(&mut a);
    single.positions(&mut b);
    let worst = (0..3).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max);
    println!("1 s of random torques: one rapier step per control step is {worst:.1e} rad off");
    assert!(worst < 1e-4, "{a:?} vs {b:?}");
}
