//! A scripted pusher that only applies torques within the env's bounds
//! (`common/pusher_script.rs`) does the task: from the env's own resets, over resets 1-100 (the
//! figures docs/reproduction/pusher.md quotes), and from the capture poses of capture starts.

mod common;
#[path = "common/pusher_script.rs"]
// Only the script's control step serves these tests.
#[allow(dead_code)]
mod pusher_script;

use common::close;
use hiu_envs::pusher::{CaptureAnchor, CaptureStarts};
use hiu_envs::{Env, Pusher};
use pusher_script::scripted_push_torques;

/// Observation size of the default (relative) layout.
const OBS: usize = 10;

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
