//! Pusher's capture starts (`Pusher::with_capture_starts`, a training option beyond the paper):
//! the cylinder starts between the fingers, at rest, with the goal term paying, or with a reach
//! anywhere from there to that far ahead on the gripper's axis; without them the resets are the
//! paper's. Starts anchored at the cylinder (the arm moved) are in `pusher_capture_anchor.rs`.

use hiu_envs::pusher::{
    pusher_rewards, CaptureStarts, INSIDE_RADIUS, MAX_CAPTURE_START_REACH, POCKET_OFFSET,
};
use hiu_envs::{build_env, Env, EnvOptions, Pusher};

const OBS: usize = 10;

/// Capture starts of `fraction` in the pocket itself.
fn in_pocket(fraction: f64) -> CaptureStarts {
    CaptureStarts {
        fraction,
        ..CaptureStarts::default()
    }
}

/// Seeds 1..=n reset with capture starts of `fraction`: for each, the observation and whether
/// the cylinder starts in the pocket (the relative layout's obj - ee at 6..8).
fn resets(fraction: f64, n: u64) -> Vec<([f32; OBS], bool)> {
    let mut env = Pusher::new(Pusher::HORIZON).with_capture_starts(in_pocket(fraction));
    (1..=n)
        .map(|seed| {
            let mut obs = [0.0f32; OBS];
            env.reset(seed, &mut obs);
            let reach = (obs[6] as f64).hypot(obs[7] as f64);
            (obs, reach < INSIDE_RADIUS)
        })
        .collect()
}

#[test]
fn capture_starts_put_the_cylinder_at_rest_in_the_pocket_where_the_goal_term_pays() {
    let mut env = Pusher::new(Pusher::HORIZON).with_capture_starts(in_pocket(1.0));
    let (mut obs, mut reward, mut done) = ([0.0f32; OBS], [0.0f32; 3], [false; 3]);
    let mut captured = 0;
    for seed in 1..=200 {
        env.reset(seed, &mut obs);
        let (ee, obj) = (env.end_effector(), env.cylinder_position());
        let reach = (obj[0] - ee[0]).hypot(obj[1] - ee[1]);
        if reach > INSIDE_RADIUS {
            // A pose that leaves no room for a capture start keeps the paper's cylinder.
            assert!(reach > 0.1, "seed {seed}: {reach}");
            continue;
        }
        captured += 1;
        assert!((reach - POCKET_OFFSET).abs() < 1e-6, "seed {seed}: {reach}");
        assert!(
            env.arm_clearance() > 0.009,
            "seed {seed}: {}",
            env.arm_clearance()
        );
        assert!(env.gate_open(&obs) == Some(true), "seed {seed}");
        // Untouched by zero torques, it stays where it started, and G pays from the first step.
        for _ in 0..20 {
            env.step(&[0.0; 3], &mut obs, &mut reward, &mut done);
        }
        let later = env.cylinder_position();
        let moved = (later[0] - obj[0]).hypot(later[1] - obj[1]);
        assert!(moved < 1e-3, "seed {seed}: moved {moved}");
        let (ee, obj) = (env.end_effector(), env.cylinder_position());
        let expected = pusher_rewards(ee, [obj[0], obj[1]], env.goal(), [0.0; 3]);
        let reach = (obj[0] - ee[0]).hypot(obj[1] - ee[1]);
        let goal_term = 8.0 * (-(env.goal()[0] - obj[0]).abs() / 0.1).exp();
        let approach_term = 0.5 * (-reach / 0.6).exp();
        assert!(
            (expected[0] - approach_term - goal_term).abs() < 1e-9,
            "seed {seed}: {expected:?}"
        );
        assert!((reward[0] as f64 - expected[0]).abs() < 1e-5, "seed {seed}");
        assert!(!done[0], "seed {seed}");
    }
    assert!(
        captured >= 180,
        "{captured} of 200 poses allow a capture start"
    );
}

#[test]
fn a_fraction_of_capture_starts_changes_only_those_resets_and_none_changes_none() {
    let paper = resets(0.0, 400);
    assert_eq!(paper.iter().filter(|r| r.1).count(), 0);
    let default: Vec<_> = {
        let mut env = Pusher::new(Pusher::HORIZON);
        (1..=400)
            .map(|seed| {
                let mut obs = [0.0f32; OBS];
                env.reset(seed, &mut obs);
                obs
            })
            .collect()
    };
    assert!(paper.iter().zip(&default).all(|(p, d)| p.0 == *d));

    let quarter = resets(0.25, 400);
    let captured = quarter.iter().filter(|r| r.1).count();
    assert!((60..=140).contains(&captured), "{captured} of 400");
    for ((obs, in_pocket), paper) in quarter.iter().zip(&paper) {
        // Arm, goal and joint velocities are the paper's draws; only the cylinder moves.
        assert_eq!(obs[..6], paper.0[..6]);
        if !in_pocket {
            assert_eq!(*obs, paper.0);
        }
    }
}

/// Seeds 1..=200 reset with every episode a capture start of `reach` and `across`: where the
/// cylinder did not keep the paper's place, its (ahead, across) in the gripper's frame, each
/// checked at rest and clear of the arm, the gate open exactly inside 3 cm.
fn spread_starts(reach: f64, across: f64) -> Vec<(f64, f64)> {
    let mut env = Pusher::new(Pusher::HORIZON).with_capture_starts(CaptureStarts {
        reach,
        across,
        ..in_pocket(1.0)
    });
    let mut paper = Pusher::new(Pusher::HORIZON);
    let (mut obs, mut reward, mut done) = ([0.0f32; OBS], [0.0f32; 3], [false; 3]);
    let mut starts = Vec::new();
    for seed in 1..=200 {
        env.reset(seed, &mut obs);
        paper.reset(seed, &mut [0.0f32; OBS]);
        let (ee, obj) = (env.end_effector(), env.cylinder_position());
        if obj == paper.cylinder_position() {
            continue;
        }
        let (sin, cos) = obs[..3].iter().map(|&q| q as f64).sum::<f64>().sin_cos();
        let (dx, dy) = (obj[0] - ee[0], obj[1] - ee[1]);
        let start = (dx * cos + dy * sin, -dx * sin + dy * cos);
        assert!(env.arm_clearance() > 0.002, "seed {seed}");
        let inside = dx.hypot(dy) < INSIDE_RADIUS;
        assert_eq!(env.gate_open(&obs), Some(inside), "seed {seed}");
        for _ in 0..20 {
            env.step(&[0.0; 3], &mut obs, &mut reward, &mut done);
        }
        let later = env.cylinder_position();
        assert!(
            (later[0] - obj[0]).hypot(later[1] - obj[1]) < 1e-3,
            "seed {seed}"
        );
        starts.push(start);
    }
    starts
}

#[test]
fn a_reach_spreads_capture_starts_along_the_gripper_axis_in_front_of_the_pocket() {
    let reach = 0.15;
    let starts = spread_starts(reach, 0.0);
    assert!(starts.len() >= 180, "{} of 200 poses", starts.len());
    for &(ahead, across) in &starts {
        assert!(across.abs() < 1e-5, "{across}");
        assert!((POCKET_OFFSET - 1e-6..=POCKET_OFFSET + reach + 1e-6).contains(&ahead));
    }
    // Uniform over [POCKET_OFFSET, POCKET_OFFSET + reach]: about a tenth inside the gate.
    let inside = starts.iter().filter(|s| s.0 < INSIDE_RADIUS).count();
    assert!((5..=40).contains(&inside), "{inside} of {}", starts.len());
    let mean = starts.iter().map(|s| s.0).sum::<f64>() / starts.len() as f64;
    assert!(
        (mean - (POCKET_OFFSET + reach / 2.0)).abs() < 0.015,
        "{mean}"
    );
}

#[test]
fn a_spread_across_the_axis_puts_capture_starts_beside_it_but_never_against_a_finger() {
    let (reach, across) = (0.2, 0.15);
    let starts = spread_starts(reach, across);
    for &(ahead, side) in &starts {
        assert!((POCKET_OFFSET - 1e-6..=POCKET_OFFSET + reach + 1e-6).contains(&ahead));
        assert!(side.abs() <= across + 1e-6, "{side}");
    }
    // Both sides, and far off the axis; the draws against a finger (beside the pocket, within
    // reach of the fingertips) kept the paper's cylinder, so the starts are fewer.
    let left = starts.iter().filter(|s| s.1 > 0.06).count();
    let right = starts.iter().filter(|s| s.1 < -0.06).count();
    assert!(left >= 30 && right >= 30, "{left} left, {right} right");
    assert!(
        (100..190).contains(&starts.len()),
        "{} of 200",
        starts.len()
    );
}

/// The first observations of seeds 1..=200 reset as training episode `episode` of an env with
/// `starts`.
fn resets_at(starts: CaptureStarts, episode: u64) -> Vec<[f32; OBS]> {
    let mut env = Pusher::new(Pusher::HORIZON).with_capture_starts(starts);
    env.set_training_episode(episode);
    (1..=200)
        .map(|seed| {
            let mut obs = [0.0f32; OBS];
            env.reset(seed, &mut obs);
            obs
        })
        .collect()
}

#[test]
fn a_ramp_moves_capture_starts_out_from_the_pocket_and_thins_them_until_they_are_the_papers() {
    let ramped = CaptureStarts {
        fraction: 1.0,
        reach: 0.3,
        across: 0.2,
        ramp: 100,
        ..CaptureStarts::default()
    };
    let paper = resets_at(CaptureStarts::default(), 0);
    // The first episode starts in the pocket itself, wherever the pose allows.
    let first = resets_at(ramped, 0);
    assert_eq!(first, resets_at(in_pocket(1.0), 0));
    // Halfway: half the fraction, half the reach and spread.
    let halfway = resets_at(ramped, 50);
    let half = CaptureStarts {
        fraction: 0.5,
        reach: 0.15,
        across: 0.1,
        ..CaptureStarts::default()
    };
    assert_eq!(halfway, resets_at(half, 7));
    let moved =
        |a: &[[f32; OBS]], b: &[[f32; OBS]]| a.iter().zip(b).filter(|(x, y)| x != y).count();
    // Every pose that allows it takes the first episode's start; about half of them halfway,
    // and fewer still of the draws spread off the axis miss the fingers and the arm.
    assert!(moved(&first, &paper) >= 180, "{}", moved(&first, &paper));
    let halfway_moved = moved(&halfway, &paper);
    assert!((30..=120).contains(&halfway_moved), "{halfway_moved}");
    // From episode `ramp` on, the paper's starts bit for bit.
    for episode in [100, 101, 10_000] {
        assert_eq!(resets_at(ramped, episode), paper, "episode {episode}");
    }
    // Without a ramp the episode's number changes nothing.
    assert_eq!(resets_at(half, 10_000), resets_at(half, 7));
}

#[test]
#[should_panic(expected = "capture_start_reach = 0.6: must be a distance in [0, 0.5] m")]
fn a_capture_start_reach_outside_0_to_its_maximum_is_refused() {
    let _ = Pusher::new(Pusher::HORIZON).with_capture_starts(CaptureStarts {
        reach: MAX_CAPTURE_START_REACH + 0.1,
        ..in_pocket(0.5)
    });
}

#[test]
#[should_panic(
    expected = "capture_starts = 1.5: must be a fraction of training episodes, in [0, 1]"
)]
fn a_capture_start_fraction_outside_0_1_is_refused() {
    let _ = Pusher::new(Pusher::HORIZON).with_capture_starts(in_pocket(1.5));
}

#[test]
fn build_env_refuses_capture_starts_for_other_envs_and_outside_0_1() {
    let options = |fraction| EnvOptions {
        capture_starts: in_pocket(fraction),
        ..EnvOptions::default()
    };
    let reach = |reach| EnvOptions {
        capture_starts: CaptureStarts {
            reach,
            ..in_pocket(0.5)
        },
        ..EnvOptions::default()
    };
    assert!(build_env("pusher", &reach(0.15)).is_ok());
    let reach_err = |name, reach_m| build_env(name, &reach(reach_m)).err().unwrap().to_string();
    assert_eq!(
        reach_err("pusher", -0.01),
        "capture_start_reach = -0.01: must be a distance in [0, 0.5] m"
    );
    assert_eq!(
        reach_err("pusher", f64::INFINITY),
        "capture_start_reach = inf: must be a distance in [0, 0.5] m"
    );
    assert!(reach_err("reacher", 0.15).starts_with("environment 'reacher' has one"));
    let mut across = reach(0.15);
    across.capture_starts.across = 0.7;
    assert_eq!(
        build_env("pusher", &across).err().unwrap().to_string(),
        "capture_start_across = 0.7: must be a distance in [0, 0.5] m"
    );
    let pusher = build_env("pusher", &options(0.25)).unwrap();
    assert_eq!(pusher.spec().obs_dim, OBS);
    let err = |name, fraction| {
        build_env(name, &options(fraction))
            .err()
            .unwrap()
            .to_string()
    };
    assert_eq!(
        err("tray", 0.25),
        "environment 'tray' has one observation layout and no capture starts; obs_layout and \
         capture_starts (with capture_start_anchor, capture_start_heading, \
         capture_start_curriculum, capture_start_reach, capture_start_across and \
         capture_start_ramp) apply to pusher only"
    );
    assert_eq!(
        err("pusher", 1.5),
        "capture_starts = 1.5: must be a fraction of training episodes, in [0, 1]"
    );
    assert_eq!(
        err("pusher", f64::NAN),
        "capture_starts = NaN: must be a fraction of training episodes, in [0, 1]"
    );
}
