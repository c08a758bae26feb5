//! Pusher's capture starts anchored at the cylinder (`capture_start_anchor = "cylinder"`): the
//! paper's cylinder and goal, the arm moved into the capture pose (the cylinder in the pocket,
//! the gripper pointing at the goal as near as the arm reaches), a ramp that brings it back to
//! the paper's pose, and a drawn capture heading.

use hiu_envs::planar_arm::{PlanarArm, JOINT_LIMIT, SEGMENTS};
use hiu_envs::pusher::{
    CaptureAnchor, CaptureHeading, CaptureStarts, INSIDE_RADIUS, POCKET_OFFSET,
};
use hiu_envs::{Env, Named, Pusher};

const OBS: usize = 10;
/// Where an episode ends: the end effector behind x = -0.10.
const EE_X_MIN: f64 = -0.10;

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
