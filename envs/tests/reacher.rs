//! Reacher against docs/environments.md: rewards, dones, observation layout, resets, determinism.

mod common;

use common::close;
use hiu_envs::planar_arm::{JOINT_LIMIT, SEGMENTS, TAU_MAX};
use hiu_envs::{distance_reward, make_env, Env, PlanarArm, Reacher};
use hiu_shared::Rng;

#[test]
fn rewards_match_hand_computed_values() {
    assert!(close(distance_reward(0.0), 3.0, 1e-15));
    assert!(close(
        distance_reward(0.4),
        3.0 / std::f64::consts::E,
        1e-15
    ));
    // ee (0.5, 0.2), goal (0.6, 0.5): d_x = 0.1, d_y = 0.3, d = sqrt 0.1; torques (0.4, -0.2, 0)
    // are (1, -0.5, 0) of the bound, so ctrl = 0.25 (1 + 0.25) = 0.3125.
    let r = Reacher::rewards([0.5, 0.2], [0.6, 0.5], [TAU_MAX, -0.5 * TAU_MAX, 0.0]);
    assert!(close(r[0], 3.0 * (-0.25f64).exp() - 0.3125, 1e-12), "{r:?}");
    assert!(close(r[0], 2.023_902_349, 1e-8), "{r:?}");
    assert!(close(r[1], 1.104_599_658, 1e-8), "{r:?}");
    assert!(close(r[2], 1.048_259_328, 1e-8), "{r:?}");
    // At the goal without torque every task earns the full 3.
    assert_eq!(Reacher::rewards([0.6, 0.5], [0.6, 0.5], [0.0; 3]), [3.0; 3]);
}

#[test]
fn done_when_the_end_effector_crosses_behind_the_base() {
    assert_eq!(Reacher::dones([-0.10, 0.3]), [true; 3]);
    assert_eq!(Reacher::dones([-0.5, -0.3]), [true; 3]);
    assert_eq!(Reacher::dones([-0.0999, 0.3]), [false; 3]);
    assert_eq!(Reacher::dones([0.8, 0.0]), [false; 3]);
}

#[test]
fn observation_layout_on_a_hand_built_state() {
    let mut env = Reacher::new(Reacher::HORIZON);
    env.set_state([0.0; 3], [0.0; 3], [0.6, 0.5]);
    let mut obs = [0.0f32; 8];
    env.write_obs(&mut obs);
    // Stretched along x: ee = (0.8, 0), so goal - ee = (-0.2, 0.5).
    let expected = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.2, 0.5];
    for i in 0..8 {
        assert!(close(obs[i] as f64, expected[i], 1e-6), "{obs:?}");
    }

    let q = [0.3, -0.5, 0.8];
    let qdot = [0.1, -0.2, 0.3];
    env.set_state(q, qdot, [0.4, 0.6]);
    env.write_obs(&mut obs);
    let ee = PlanarArm::forward_kinematics(&SEGMENTS, &q);
    let expected = [0.3, -0.5, 0.8, 0.1, -0.2, 0.3, 0.4 - ee[0], 0.6 - ee[1]];
    for i in 0..8 {
        assert!(close(obs[i] as f64, expected[i], 1e-6), "{obs:?}");
    }
}

#[test]
fn a_step_rewards_the_new_state_with_the_clipped_torque() {
    let mut env = Reacher::new(Reacher::HORIZON);
    let mut obs = [0.0f32; 8];
    env.reset(3, &mut obs);
    let (mut next, mut reward, mut done) = ([0.0f32; 8], [0.0f32; 3], [false; 3]);
    // 1.0 and -5.0 clip to the bound; NaN counts as no torque: ctrl = 0.25 * 2 = 0.5.
    let truncated = env.step(&[1.0, -5.0, f32::NAN], &mut next, &mut reward, &mut done);
    assert!(!truncated);
    let ee = env.end_effector();
    let expected = Reacher::rewards(ee, env.goal(), [TAU_MAX, -TAU_MAX, 0.0]);
    for j in 0..3 {
        assert!(close(reward[j] as f64, expected[j], 1e-6), "{reward:?}");
    }
    let r_no_ctrl = Reacher::rewards(ee, env.goal(), [0.0; 3]);
    assert!(close(r_no_ctrl[2] - expected[2], 0.5, 1e-12));
    assert_eq!(done, Reacher::dones(ee));
    let mut direct = [0.0f32; 8];
    env.write_obs(&mut direct);
    assert_eq!(next, direct);
    assert!(next.iter().all(|x| x.is_finite()));

    // A folded-back arm (cumulative angles 2, 2.5, 3 rad: ee_x = -0.549 m) ends the episode.
    env.set_state([2.0, 0.5, 0.5], [0.0; 3], [0.6, 0.3]);
    assert!(close(env.end_effector()[0], -0.548_767, 1e-5));
    env.step(&[0.0; 3], &mut next, &mut reward, &mut done);
    assert_eq!(done, [true; 3]);
}

#[test]
fn resets_stay_in_the_spec_ranges_over_1000_seeds() {
    let mut env = Reacher::new(Reacher::HORIZON);
    let mut obs = [0.0f32; 8];
    let (mut gx_lo, mut gx_hi, mut gy_lo, mut gy_hi) = (1.0f64, -1.0f64, 1.0f64, -1.0f64);
    for seed in 0..1000 {
        env.reset(seed, &mut obs);
        let (mut q, mut qdot) = ([0.0; 3], [0.0; 3]);
        env.arm().positions(&mut q);
        env.arm().velocities(&mut qdot);
        assert!(q.iter().all(|x| x.abs() <= JOINT_LIMIT + 1e-6), "{q:?}");
        assert_eq!(qdot, [0.0; 3]);
        assert!(env.end_effector()[0] > -0.10, "seed {seed}");
        let g = env.goal();
        assert!(
            (0.40..=0.70).contains(&g[0]) && (-0.20..=0.70).contains(&g[1]),
            "{g:?}"
        );
        let norm = (g[0] * g[0] + g[1] * g[1]).sqrt();
        assert!((0.5..=0.8).contains(&norm), "{g:?}");
        gx_lo = gx_lo.min(g[0]);
        gx_hi = gx_hi.max(g[0]);
        gy_lo = gy_lo.min(g[1]);
        gy_hi = gy_hi.max(g[1]);
    }
    // The draws cover the ranges (y below about -0.2 needs x > 0.46 for |g| >= 0.5, fine).
    assert!(gx_lo < 0.42 && gx_hi > 0.68 && gy_lo < -0.15 && gy_hi > 0.6);
}

#[test]
fn arm_draws_redraw_until_the_end_effector_is_in_front() {
    let mut rng = Rng::new(11);
    let mut in_front = 0;
    for _ in 0..1000 {
        let q = Reacher::sample_arm(&mut rng);
        assert!(PlanarArm::forward_kinematics(&SEGMENTS, &q)[0] > -0.10);
        in_front += (q[0].abs() > 1.6) as usize;
    }
    // Large base angles are still drawn (the distal joints fold the arm back in front).
    assert!(in_front > 50, "{in_front}");
}

/// One episode of `steps` pseudo-random actions; every float of it.
fn episode(env: &mut dyn Env, seed: u64, steps: usize) -> Vec<u32> {
    let spec = env.spec().clone();
    let mut obs = vec![0.0f32; spec.obs_dim];
    let mut out = Vec::new();
    env.reset(seed, &mut obs);
    out.extend(obs.iter().map(|x| x.to_bits()));
    let mut rng = Rng::new(seed ^ 0xABCD);
    let mut reward = vec![0.0f32; spec.n_tasks()];
    let mut done = vec![false; spec.n_tasks()];
    let mut action = vec![0.0f32; spec.action_dim()];
    for _ in 0..steps {
        let squashed: Vec<f32> = (0..spec.action_dim())
            .map(|_| rng.uniform_in(-1.0, 1.0) as f32)
            .collect();
        spec.scale_action(&squashed, &mut action);
        env.step(&action, &mut obs, &mut reward, &mut done);
        out.extend(obs.iter().chain(reward.iter()).map(|x| x.to_bits()));
        out.extend(done.iter().map(|&d| d as u32));
    }
    out
}

#[test]
fn the_same_seed_gives_bit_identical_episodes() {
    let mut a = make_env("reacher", None).unwrap();
    let mut b = make_env("reacher", None).unwrap();
    let first = episode(a.as_mut(), 42, 300);
    // Another episode in between must leave no trace.
    episode(b.as_mut(), 7, 100);
    assert_eq!(first, episode(b.as_mut(), 42, 300));
    assert_eq!(first, episode(a.as_mut(), 42, 300));
    assert_ne!(first, episode(a.as_mut(), 43, 300));
}

#[test]
fn the_registry_builds_reacher_with_its_spec() {
    let mut env = make_env("reacher", Some(3)).unwrap();
    let spec = env.spec().clone();
    assert_eq!(spec.obs_dim, 8);
    assert_eq!(spec.action_dim(), 3);
    assert_eq!(spec.task_names, ["x", "y", "compound"]);
    assert_eq!(spec.horizon, 750);
    assert_eq!(spec.action_high, vec![0.4f32; 3]);
    let mut obs = [0.0f32; 8];
    env.reset(1, &mut obs);
    let (mut reward, mut done) = ([0.0f32; 3], [false; 3]);
    let truncated: Vec<bool> = (0..3)
        .map(|_| env.step(&[0.0; 3], &mut obs, &mut reward, &mut done))
        .collect();
    assert_eq!(truncated, [false, false, true]);
}

/// Success: the end effector within 5 cm of the goal at the episode's end, per task on its own
/// coordinate (x, y) or in the plane (compound).
#[test]
fn success_is_the_end_effector_within_5_cm_on_each_task_s_coordinate() {
    let mut env = Reacher::new(Reacher::HORIZON);
    // Stretched arm: the end effector at (0.8, 0).
    for (goal, expected) in [
        ([0.8, 0.0], [true, true, true]),
        ([0.83, 0.03], [true, true, true]),
        ([0.86, 0.0], [false, true, false]),
        ([0.8, -0.049], [true, true, true]),
        ([0.8, 0.051], [true, false, false]),
        ([0.84, 0.04], [true, true, false]),
    ] {
        env.set_state([0.0; 3], [0.0; 3], goal);
        let got = [0, 1, 2].map(|task| env.success(task));
        assert_eq!(got, expected.map(Some), "goal {goal:?}");
        // The same read off the observation, as a learner counts training episodes.
        let mut obs = [0.0f32; Reacher::OBS_DIM];
        env.write_obs(&mut obs);
        let seen = [0, 1, 2].map(|task| env.success_in(&obs, false, task));
        assert_eq!(seen, expected.map(Some), "goal {goal:?}");
    }
    let navigation = make_env("navigation2d", None).unwrap();
    assert_eq!(navigation.success(2), None);
    assert_eq!(navigation.success_in(&[0.0; 2], false, 2), None);
}
