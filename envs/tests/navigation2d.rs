//! Navigation2D against hand-computed rewards, dones and dynamics (docs/environments.md).

mod common;

use common::close;
use hiu_envs::{build_env, make_env, Env, EnvOptions, NavTasks, Navigation2D};

fn rewards(tasks: &NavTasks, position: [f64; 2], action: [f64; 2]) -> Vec<f64> {
    tasks.rewards(position, action).collect()
}

fn dones(tasks: &NavTasks, position: [f64; 2]) -> Vec<bool> {
    tasks.dones(position).collect()
}

#[test]
fn rewards_match_hand_computed_values() {
    // From (4, 4) with action (0.5, -1): d_x = d_y = 6, d = 6 sqrt 2, |a|^2 = 1.25.
    let paper = NavTasks::paper();
    let r = rewards(&paper, [4.0, 4.0], [0.5, -1.0]);
    let d = 72f64.sqrt();
    let task = -6.0 - 2.0 * 61f64.ln() - 2.5 * 1.25;
    assert!(close(r[0], task, 1e-12), "{r:?}");
    assert!(close(r[1], task, 1e-12), "{r:?}");
    assert!(
        close(r[2], -d - 2.0 * (1.0 + 10.0 * d).ln() - 5.0 * 1.25, 1e-12),
        "{r:?}"
    );
    // Numerically: -6 - 8.2218 - 3.125 = -17.3468 per task.
    assert!(close(r[0], -17.346_748, 1e-5));

    // At the goal with no action every reward is zero.
    assert_eq!(rewards(&paper, [-2.0, -2.0], [0.0, 0.0]), [0.0, 0.0, 0.0]);
    // On the line x = -2 only task x is at its optimum.
    let r = rewards(&paper, [-2.0, 1.0], [0.0, 0.0]);
    assert_eq!(r[0], 0.0);
    assert!(close(r[1], -3.0 - 2.0 * 31f64.ln(), 1e-12));
    assert!(close(r[2], r[1], 1e-12));
}

#[test]
fn dones_use_the_goal_tolerance_per_task() {
    let paper = NavTasks::paper();
    assert_eq!(dones(&paper, [-2.05, 3.0]), [true, false, false]);
    assert_eq!(dones(&paper, [3.0, -1.95]), [false, true, false]);
    assert_eq!(dones(&paper, [-2.06, -2.06]), [true, true, true]);
    // 0.08^2 + 0.08^2 = 0.0128 > 0.01: both axes done, the compound not.
    assert_eq!(dones(&paper, [-2.08, -1.92]), [true, true, false]);
}

#[test]
fn step_rewards_the_state_before_the_action_and_moves_with_small_noise() {
    let mut env = Navigation2D::new(30);
    let mut obs = [0.0f32; 2];
    env.reset(5, &mut obs);
    let p0 = env.position();
    assert!(close(p0[0], 4.0, 0.5) && close(p0[1], 4.0, 0.5), "{p0:?}");
    assert_eq!(obs, [p0[0] as f32, p0[1] as f32]);

    let (mut next, mut reward, mut done) = ([0.0f32; 2], [0.0f32; 3], [false; 3]);
    // The action is clipped to [-1, 1] before both the reward and the move.
    let truncated = env.step(&[-3.0, 0.25], &mut next, &mut reward, &mut done);
    assert!(!truncated);
    let expected = rewards(&NavTasks::paper(), p0, [-1.0, 0.25]);
    for j in 0..3 {
        assert!(
            close(reward[j] as f64, expected[j], 1e-5),
            "{reward:?} vs {expected:?}"
        );
    }
    let p1 = env.position();
    // Noise is 0.1 N(0, 1) per axis: within 0.5 of the noiseless move.
    assert!(
        close(p1[0], p0[0] - 1.0, 0.5) && close(p1[1], p0[1] + 0.25, 0.5),
        "{p1:?}"
    );
    assert_eq!(done, [false; 3]);
}

#[test]
fn noise_has_the_specified_spread() {
    let mut env = Navigation2D::new(usize::MAX);
    let mut obs = [0.0f32; 2];
    let (mut next, mut reward, mut done) = ([0.0f32; 2], [0.0f32; 3], [false; 3]);
    let (mut sum, mut sum_sq, n) = (0.0, 0.0, 20_000);
    env.reset(11, &mut obs);
    for _ in 0..n {
        env.set_position([0.0, 0.0]);
        env.step(&[0.0, 0.0], &mut next, &mut reward, &mut done);
        let x = env.position()[0];
        sum += x;
        sum_sq += x * x;
    }
    let std = (sum_sq / n as f64 - (sum / n as f64).powi(2)).sqrt();
    assert!(close(std, 0.1, 0.003), "step noise std {std}");
}

#[test]
fn positions_are_clipped_to_the_box() {
    let mut env = Navigation2D::new(30);
    let mut obs = [0.0f32; 2];
    let (mut next, mut reward, mut done) = ([0.0f32; 2], [0.0f32; 3], [false; 3]);
    env.reset(1, &mut obs);
    for _ in 0..20 {
        env.step(&[1.0, 1.0], &mut next, &mut reward, &mut done);
    }
    assert_eq!(env.position(), [7.0, 7.0]);
    assert_eq!(next, [7.0, 7.0]);
}

#[test]
fn episode_truncates_at_its_limit_and_reset_restarts_the_count() {
    let mut env = make_env("navigation2d", Some(31)).unwrap();
    let mut obs = [0.0f32; 2];
    let (mut next, mut reward, mut done) = ([0.0f32; 2], [0.0f32; 3], [false; 3]);
    env.reset(2, &mut obs);
    let truncations: Vec<bool> = (0..31)
        .map(|_| env.step(&[0.0, 0.0], &mut next, &mut reward, &mut done))
        .collect();
    assert!(truncations[..30].iter().all(|&t| !t));
    assert!(truncations[30]);
    env.reset(2, &mut obs);
    assert!(!env.step(&[0.0, 0.0], &mut next, &mut reward, &mut done));
}

#[test]
fn same_seed_gives_the_same_episode() {
    let run = |seed| {
        let mut env = Navigation2D::new(30);
        let mut obs = [0.0f32; 2];
        let (mut next, mut reward, mut done) = ([0.0f32; 2], [0.0f32; 3], [false; 3]);
        env.reset(seed, &mut obs);
        let mut trace = vec![obs];
        for t in 0..30 {
            env.step(
                &[-0.5, (t as f32 * 0.1).sin()],
                &mut next,
                &mut reward,
                &mut done,
            );
            trace.push(next);
        }
        trace
    };
    assert_eq!(run(9), run(9));
    assert_ne!(run(9), run(10));
}

#[test]
fn unknown_env_name_is_a_clear_error() {
    let err = make_env("navigation3d", None).err().unwrap();
    assert_eq!(
        err.to_string(),
        "unknown environment 'navigation3d' (known: navigation2d, navigation2d-4, reacher, pusher, tray)"
    );
}

#[test]
fn uniform_start_covers_the_box_and_the_default_start_stays_near_4_4() {
    let starts = |mut env: Navigation2D| -> Vec<[f32; 2]> {
        let mut obs = [0.0f32; 2];
        (0..4000)
            .map(|seed| {
                env.reset(seed, &mut obs);
                obs
            })
            .collect()
    };
    let uniform = starts(Navigation2D::new(31).with_uniform_start());
    let n = uniform.len() as f64;
    for axis in 0..2 {
        let xs: Vec<f64> = uniform.iter().map(|p| p[axis] as f64).collect();
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        assert!(xs.iter().all(|x| x.abs() <= 7.0));
        // U(-7, 7): mean 0, variance 14^2 / 12 = 16.33; standard errors 0.06 and 0.3.
        assert!(mean.abs() < 0.3, "axis {axis}: mean {mean}");
        assert!(
            (var - 196.0 / 12.0).abs() < 1.5,
            "axis {axis}: variance {var}"
        );
    }
    // Off the diagonal the compound policy's path from (4, 4) follows: x - y > 2 is a triangle
    // with legs 12 in the 14 x 14 box.
    let off_diagonal = uniform.iter().filter(|p| p[0] - p[1] > 2.0).count() as f64 / n;
    assert!((off_diagonal - 72.0 / 196.0).abs() < 0.03, "{off_diagonal}");
    for p in starts(Navigation2D::new(31)) {
        assert!(
            (p[0] - 4.0).abs() < 0.6 && (p[1] - 4.0).abs() < 0.6,
            "{p:?}"
        );
    }
}

/// K = 4: one task per direction, each with the paper's per-axis reward, and the compound task
/// at the configured corner, started from the mirror of the paper's start.
#[test]
fn four_directions_reward_each_line_and_the_corner_by_hand() {
    let shaped = |d: f64| -d - 2.0 * (1.0 + 10.0 * d).ln();
    let tasks = NavTasks::four_directions([2.0, -2.0]).unwrap();
    assert_eq!(tasks.names(), ["left", "right", "down", "up", "compound"]);
    // At (1, 3) with action (0.6, 0.8): |a|^2 = 1; distances 3, 1, 5, 1 to the lines and
    // sqrt(1 + 25) to the corner (2, -2).
    let r = rewards(&tasks, [1.0, 3.0], [0.6, 0.8]);
    let expected = [
        shaped(3.0) - 2.5,
        shaped(1.0) - 2.5,
        shaped(5.0) - 2.5,
        shaped(1.0) - 2.5,
        shaped(26f64.sqrt()) - 5.0,
    ];
    for (got, want) in r.iter().zip(expected) {
        assert!(close(*got, want, 1e-12), "{r:?} vs {expected:?}");
    }
    // Numerically, right: -1 - 2 ln 11 - 2.5 = -8.2958.
    assert!(close(r[1], -8.295_791, 1e-5), "{r:?}");
    assert_eq!(
        dones(&tasks, [2.05, 1.93]),
        [false, true, false, true, false]
    );
    assert_eq!(
        dones(&tasks, [1.95, -2.05]),
        [false, true, true, false, true]
    );
    assert!(NavTasks::four_directions([2.0, 0.0]).is_err());

    let options = EnvOptions {
        compound_goal: Some([2.0, -2.0]),
        ..EnvOptions::default()
    };
    let mut env = build_env(Navigation2D::FOUR_ID, &options).unwrap();
    assert_eq!(env.spec().n_tasks(), 5);
    assert_eq!(env.spec().id, "navigation2d-4");
    let mut obs = [0.0f32; 2];
    env.reset(3, &mut obs);
    assert!(
        close(obs[0] as f64, -4.0, 0.5) && close(obs[1] as f64, 4.0, 0.5),
        "{obs:?}"
    );
    let (mut next, mut reward, mut done) = ([0.0f32; 2], [0.0f32; 5], [false; 5]);
    env.step(&[0.0, 0.0], &mut next, &mut reward, &mut done);
    let p = [obs[0] as f64, obs[1] as f64];
    for (got, want) in reward.iter().zip(rewards(&tasks, p, [0.0, 0.0])) {
        assert!(close(*got as f64, want, 1e-4), "{reward:?}");
    }
    let wrong = build_env(
        Navigation2D::ID,
        &EnvOptions {
            compound_goal: Some([2.0, 2.0]),
            ..EnvOptions::default()
        },
    );
    assert_eq!(
        wrong.err().unwrap().to_string(),
        "environment 'navigation2d' has its own compound task; compound_goal applies to \
         navigation2d-4 only"
    );
}
