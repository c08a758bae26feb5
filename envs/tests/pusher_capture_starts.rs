//! Pusher's capture starts (`Pusher::with_capture_starts`, a training option beyond the paper):
//! the cylinder starts between the fingers, at rest, with the goal term paying, or with a reach
//! anywhere from there to that far ahead on the gripper's axis; without them the resets are the
//! paper's.

use hiu_envs::planar_arm::{PlanarArm, JOINT_LIMIT, SEGMENTS};
use hiu_envs::pusher::{
    pusher_rewards, CaptureAnchor, CaptureHeading, CaptureStarts, INSIDE_RADIUS,
    MAX_CAPTURE_START_REACH, POCKET_OFFSET,
};
use hiu_envs::{build_env, Env, EnvOptions, Named, Pusher};

const OBS: usize = 10;
/// Where an episode ends: the end effector behind x = -0.10.
const EE_X_MIN: f64 = -0.10;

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

/// Capture starts of `fraction` anchored at the cylinder, with a ramp of `ramp` episodes.
fn at_cylinder(fraction: f64, ramp: u64) -> CaptureStarts {
    CaptureStarts {
        fraction,
        anchor: CaptureAnchor::Cylinder,
        ramp,
        ..CaptureStarts::default()
    }
}

/// Seeds 1..=200 reset as training episode `episode` with `starts`: each reset's joint angles,
/// cylinder and goal.
fn poses_at(starts: CaptureStarts, episode: u64) -> Vec<([f64; 3], [f64; 2], [f64; 2])> {
    let mut env = Pusher::new(Pusher::HORIZON).with_capture_starts(starts);
    env.set_training_episode(episode);
    let mut obs = [0.0f32; OBS];
    (1..=200)
        .map(|seed| {
            env.reset(seed, &mut obs);
            let mut q = [0.0; 3];
            env.arm().positions(&mut q);
            let obj = env.cylinder_position();
            (q, [obj[0], obj[1]], env.goal())
        })
        .collect()
}

/// Joint angles equal to the arm's f32 state.
fn close(a: &[f64; 3], b: &[f64; 3]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5)
}

#[test]
fn the_capture_pose_puts_the_cylinder_in_the_pocket_with_the_gripper_pointing_at_the_goal() {
    // A cylinder the gripper can come at from the side away from the goal.
    let (obj, goal) = ([0.45, 0.2], [0.52, 0.15]);
    for near in [[0.0; 3], [1.0, -0.8, 1.2], [-1.2, 0.9, -1.4]] {
        let q = Pusher::capture_pose(obj, goal, near).unwrap();
        assert!(q.iter().all(|a| a.abs() <= JOINT_LIMIT), "{q:?}");
        let ee = PlanarArm::forward_kinematics(&SEGMENTS, &q);
        let heading = q.iter().sum::<f64>();
        let toward_goal = (goal[1] - obj[1]).atan2(goal[0] - obj[0]);
        let off = heading - toward_goal;
        assert!(off.sin().abs() < 1e-9 && off.cos() > 0.0, "{q:?}");
        let pocket = Pusher::in_gripper_frame(q, POCKET_OFFSET, 0.0);
        assert!((pocket[0] - obj[0]).abs() < 1e-9 && (pocket[1] - obj[1]).abs() < 1e-9);
        assert!(((obj[0] - ee[0]).hypot(obj[1] - ee[1]) - POCKET_OFFSET).abs() < 1e-9);
    }
    // The paper's mean cylinder and goal: pointing at the goal puts the wrist out of reach,
    // so the gripper turns away from it, by as little as the arm allows.
    let (obj, goal) = ([0.5, 0.25], [0.525, 0.15]);
    let q = Pusher::capture_pose(obj, goal, [0.0; 3]).unwrap();
    let pocket = Pusher::in_gripper_frame(q, POCKET_OFFSET, 0.0);
    assert!((pocket[0] - obj[0]).abs() < 1e-9 && (pocket[1] - obj[1]).abs() < 1e-9);
    let turned = (q.iter().sum::<f64>() - (goal[1] - obj[1]).atan2(goal[0] - obj[0])).sin();
    assert!((0.05..0.8).contains(&turned.abs()), "{turned}");
    // Out of the arm's reach there is none.
    assert_eq!(Pusher::capture_pose([1.2, 0.0], [1.3, 0.0], [0.0; 3]), None);
}

#[test]
fn capture_starts_anchored_at_the_cylinder_keep_the_papers_cylinder_and_goal_and_move_the_arm() {
    let paper = poses_at(CaptureStarts::default(), 0);
    // The ramp's first episode: the arm in the capture pose wherever one is clear of the
    // cylinder, the paper's pose elsewhere.
    let first = poses_at(at_cylinder(1.0, 100), 0);
    let mut captured = 0;
    let mut env = Pusher::new(Pusher::HORIZON).with_capture_starts(at_cylinder(1.0, 100));
    let mut obs = [0.0f32; OBS];
    for (seed, ((q, obj, goal), (q_paper, obj_paper, goal_paper))) in
        (1..).zip(first.iter().zip(&paper))
    {
        assert_eq!((obj, goal), (obj_paper, goal_paper), "seed {seed}");
        if q == q_paper {
            continue;
        }
        captured += 1;
        let capture = Pusher::capture_pose(*obj, *goal, *q_paper).unwrap();
        assert!(close(q, &capture), "seed {seed}: {q:?} {capture:?}");
        env.reset(seed, &mut obs);
        assert_eq!(env.gate_open(&obs), Some(true), "seed {seed}");
        assert!(
            env.arm_clearance() > 0.002,
            "seed {seed}: {}",
            env.arm_clearance()
        );
    }
    assert!(captured >= 150, "{captured} of 200");
    // Later in the ramp the arm has come some way back: with the cylinder straight ahead on
    // the gripper's axis, up to 15 cm past the pocket, or on the joint-space line from there
    // to the paper's pose.
    let later = poses_at(at_cylinder(1.0, 100), 60);
    let (mut ahead, mut swung, mut off_pocket) = (0, 0, 0);
    for ((q, obj, goal), (q_paper, obj_paper, _)) in later.iter().zip(&paper) {
        assert_eq!(obj, obj_paper);
        if q == q_paper {
            continue;
        }
        let heading = Pusher::capture_heading(*obj, *goal, *q_paper).unwrap();
        let capture = Pusher::pose_behind(*obj, heading, POCKET_OFFSET, *q_paper).unwrap();
        let retreat = Pusher::pose_behind(*obj, heading, POCKET_OFFSET + 0.15, capture).unwrap();
        let ee = PlanarArm::forward_kinematics(&SEGMENTS, q);
        let (sin, cos) = q.iter().sum::<f64>().sin_cos();
        let (dx, dy) = (obj[0] - ee[0], obj[1] - ee[1]);
        let (along, across) = (dx * cos + dy * sin, dy * cos - dx * sin);
        if across.abs() < 1e-5 && (q.iter().sum::<f64>() - heading).sin().abs() < 1e-5 {
            assert!(
                (POCKET_OFFSET - 1e-5..=POCKET_OFFSET + 0.15 + 1e-5).contains(&along),
                "{along}"
            );
            ahead += 1;
        } else {
            let t = (0..3)
                .map(|i| (q[i] - retreat[i]) / (q_paper[i] - retreat[i]))
                .find(|t| t.is_finite())
                .unwrap();
            let expected: [f64; 3] =
                std::array::from_fn(|i| retreat[i] + t * (q_paper[i] - retreat[i]));
            assert!(close(q, &expected), "{q:?} {expected:?}");
            assert!((-1e-5..=1.0).contains(&t), "{t}");
            swung += 1;
        }
        off_pocket += (dx.hypot(dy) > INSIDE_RADIUS) as usize;
        assert!(PlanarArm::forward_kinematics(&SEGMENTS, q)[0] > EE_X_MIN);
    }
    // About 40% of the draws start so at episode 60 (the rest as the paper's); most of them
    // with the cylinder out of the gate, some with the arm swung towards the paper's pose.
    eprintln!("{ahead} ahead on the axis, {swung} swung, {off_pocket} off the pocket");
    assert!((40..=120).contains(&(ahead + swung)), "{ahead} + {swung}");
    assert!(
        off_pocket * 2 >= ahead + swung,
        "{off_pocket} of {}",
        ahead + swung
    );
    assert!(swung >= 5, "{swung}");
    // From episode `ramp` on, the paper's resets bit for bit.
    for episode in [100, 5_000] {
        assert_eq!(poses_at(at_cylinder(1.0, 100), episode), paper);
    }
}

#[test]
fn a_capture_start_reach_or_spread_with_the_cylinder_anchor_is_refused() {
    let reach = CaptureStarts {
        reach: 0.1,
        ..at_cylinder(0.5, 0)
    };
    assert_eq!(
        reach.check().unwrap_err().to_string(),
        "capture_start_reach must be 0 with capture_start_anchor = \"cylinder\": such starts \
         place the arm between a capture pose and the paper's pose, not the cylinder"
    );
    let across = CaptureStarts {
        across: 0.1,
        ..at_cylinder(0.5, 0)
    };
    assert!(across
        .check()
        .unwrap_err()
        .to_string()
        .starts_with("capture_start_across must be 0"));
    assert_eq!(
        CaptureAnchor::from_name("cylinder"),
        Some(CaptureAnchor::Cylinder)
    );
    assert_eq!(CaptureAnchor::from_name("table"), None);
}

/// How often the capture heading must turn away from the goal over the paper's draws of seeds
/// 1-200 (the figures docs/environments.md and docs/reproduction/pusher.md quote): the pocket
/// pose pointing at the goal is out of reach for 78 of them, and with the retreat 15 cm
/// further back also required, 137 turn; none is left without a heading. Turned, a straight
/// push along the heading passes the goal at |goal - obj| sin(turn) (turned by less than 90
/// degrees; by more it only moves away from it): within the 5 cm
/// of success for 126 of the 185 draws whose cylinder starts farther from the goal; the other
/// 59 need the held cylinder steered.
#[test]
fn the_capture_heading_turns_from_the_goal_where_the_arm_cannot_reach_it() {
    let paper = poses_at(CaptureStarts::default(), 0);
    let (mut turned, mut pocket_out_of_reach) = (0, 0);
    let (mut far, mut straight_push_arrives) = (0, 0);
    for (q, obj, goal) in &paper {
        let toward_goal = (goal[1] - obj[1]).atan2(goal[0] - obj[0]);
        let heading = Pusher::capture_heading(*obj, *goal, *q).unwrap();
        turned += ((heading - toward_goal).abs() > 1e-9) as usize;
        pocket_out_of_reach +=
            Pusher::pose_behind(*obj, toward_goal, POCKET_OFFSET, *q).is_none() as usize;
        let to_goal = (goal[0] - obj[0]).hypot(goal[1] - obj[1]);
        if to_goal > 0.05 {
            far += 1;
            let (sin, cos) = (heading - toward_goal).sin_cos();
            // Pushed away from the goal, the nearest it comes is where it started.
            let miss = if cos > 0.0 {
                to_goal * sin.abs()
            } else {
                to_goal
            };
            straight_push_arrives += (miss <= 0.05) as usize;
        }
    }
    assert_eq!((pocket_out_of_reach, turned), (78, 137));
    assert_eq!((far, straight_push_arrives), (185, 126));
}

/// Held starts (every episode in its capture pose) whose heading is drawn: each keeps the
/// paper's cylinder and goal, holds the cylinder in the pocket clear of the arm, points the
/// gripper where the arm reaches, and over the paper's draws of seeds 1-200 the headings spread
/// round the goal's direction instead of pointing at it.
#[test]
fn a_drawn_capture_heading_holds_the_cylinder_in_the_pocket_pointing_every_way() {
    let held = |heading| CaptureStarts {
        heading,
        ..at_cylinder(1.0, 1_000_000)
    };
    let paper = poses_at(CaptureStarts::default(), 0);
    let at_goal = poses_at(held(CaptureHeading::Goal), 0);
    let drawn = poses_at(held(CaptureHeading::Any), 0);
    let mut env = Pusher::new(Pusher::HORIZON).with_capture_starts(held(CaptureHeading::Any));
    let mut obs = [0.0f32; OBS];
    let (mut captured, mut behind_half) = (0, 0);
    let mut quadrants = [0usize; 4];
    for (seed, ((q, obj, goal), (q_paper, obj_paper, goal_paper))) in
        (1..).zip(drawn.iter().zip(&paper))
    {
        assert_eq!((obj, goal), (obj_paper, goal_paper), "seed {seed}");
        if q == q_paper {
            continue;
        }
        captured += 1;
        let heading = q.iter().sum::<f64>();
        let pocket = Pusher::in_gripper_frame(*q, POCKET_OFFSET, 0.0);
        assert!(
            (pocket[0] - obj[0]).abs() < 1e-5 && (pocket[1] - obj[1]).abs() < 1e-5,
            "seed {seed}: {pocket:?} {obj:?}"
        );
        assert!(q.iter().all(|a| a.abs() <= JOINT_LIMIT), "seed {seed}");
        env.reset(seed, &mut obs);
        assert_eq!(env.gate_open(&obs), Some(true), "seed {seed}");
        assert!(env.arm_clearance() > 0.002, "seed {seed}");
        let off = heading - (goal[1] - obj[1]).atan2(goal[0] - obj[0]);
        let (sin, cos) = off.sin_cos();
        quadrants[(cos < 0.0) as usize * 2 + (sin < 0.0) as usize] += 1;
        behind_half += (cos < 0.0) as usize;
    }
    eprintln!("{captured} captured, off the goal's heading by quadrant: {quadrants:?}");
    assert!(captured >= 150, "{captured} of 200");
    // The goal's heading points away from the goal (by more than 90 degrees) only where the
    // arm reaches nothing nearer; the drawn ones do so far more often, and fall into each
    // quadrant round the goal's direction.
    let goal_behind = at_goal
        .iter()
        .zip(&paper)
        .filter(|((q, obj, goal), (q_paper, _, _))| {
            let off = q.iter().sum::<f64>() - (goal[1] - obj[1]).atan2(goal[0] - obj[0]);
            q != q_paper && off.cos() < 0.0
        })
        .count();
    eprintln!("pointing away from the goal: drawn {behind_half}, the goal's {goal_behind}");
    assert!(
        behind_half >= goal_behind + 30,
        "{behind_half} against {goal_behind}"
    );
    assert!(
        quadrants.iter().all(|&n| n * 10 >= captured),
        "{quadrants:?}"
    );
    // The goal's heading (the default) is the capture pose's, as before the option existed.
    for ((q, obj, goal), (q_paper, _, _)) in at_goal.iter().zip(&paper) {
        if q != q_paper {
            let capture = Pusher::capture_pose(*obj, *goal, *q_paper).unwrap();
            assert!(close(q, &capture), "{q:?} {capture:?}");
        }
    }
}

#[test]
fn a_drawn_capture_heading_without_the_cylinder_anchor_is_refused() {
    let starts = CaptureStarts {
        fraction: 0.5,
        heading: CaptureHeading::Any,
        ..CaptureStarts::default()
    };
    assert_eq!(
        starts.check().unwrap_err().to_string(),
        "capture_start_heading = \"any\" needs capture_start_anchor = \"cylinder\": only \
         starts that place the arm choose its heading and its way back"
    );
    assert_eq!(CaptureHeading::from_name("any"), Some(CaptureHeading::Any));
    assert_eq!(CaptureHeading::from_name("north"), None);
}
