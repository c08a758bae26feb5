//! Pusher against its definition (docs/environments.md): rewards, dones, resets, success, every
//! observation layout. Contact and friction are in `pusher_contacts.rs`, the scripted pusher
//! that shows the task can be done in `pusher_scripted.rs`.

mod common;
#[path = "common/pusher_script.rs"]
// Only the script's control step serves these tests.
#[allow(dead_code)]
mod pusher_script;

use common::close;
use hiu_envs::planar_arm::{SEGMENTS, TAU_MAX};
use hiu_envs::pusher::{pusher_dones, pusher_rewards, ObsLayout, MIN_PUSH};
use hiu_envs::{build_env, make_env, Env, EnvOptions, PlanarArm, Pusher};
use hiu_shared::Rng;
use pusher_script::scripted_push_torques;

/// Observation size of the default (relative) layout.
const OBS: usize = 10;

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

#[test]
fn dones_on_end_effector_or_cylinder_behind_the_base() {
    assert_eq!(pusher_dones([-0.10, 0.3], [0.5, 0.2]), [true; 3]);
    assert_eq!(pusher_dones([0.5, 0.3], [-0.2, 0.2]), [true; 3]);
    assert_eq!(pusher_dones([-0.09, 0.3], [-0.09, 0.2]), [false; 3]);
}

#[test]
fn observation_layouts_on_a_hand_built_state() {
    // Stretched arm: the end effector at (0.8, 0), the cylinder at (0.5, 0.25), the goal at
    // (0.52, 0.15).
    let observe = |layout: ObsLayout| {
        let mut env = Pusher::with_layout(Pusher::HORIZON, layout);
        env.set_state([0.0; 3], [0.5, 0.25], [0.52, 0.15]);
        let mut obs = vec![0.0f32; layout.obs_dim()];
        env.write_obs(&mut obs);
        (obs, env)
    };
    let q_qdot = [0.0; 6];
    for (layout, tail) in [
        // obj - ee, then goal - obj.
        (ObsLayout::Relative, &[-0.3, 0.25, 0.02, -0.1][..]),
        (ObsLayout::RelativeDecimetres, &[-3.0, 2.5, 0.2, -1.0]),
        // ee, obj, goal.
        (ObsLayout::Absolute, &[0.8, 0.0, 0.5, 0.25, 0.52, 0.15]),
    ] {
        let (obs, env) = observe(layout);
        let expected: Vec<f64> = q_qdot.iter().chain(tail).copied().collect();
        assert_eq!(obs.len(), expected.len());
        for (o, e) in obs.iter().zip(&expected) {
            assert!(
                close(*o as f64, *e, 1e-6 * e.abs().max(1.0)),
                "{layout:?}: {obs:?}"
            );
        }
        // The cylinder rests on the table top, 3 cm below the arm's plane: its centre 2 cm
        // above it.
        assert!(close(env.cylinder_position()[2], 0.02, 1e-6));
    }
}

/// Every layout shows the same episode (the physics does not depend on the layout) and reads
/// the same gate from its observation, over an episode where the gate opens (the scripted
/// pusher's reset 2, captured for hundreds of steps: random torques would hardly ever open it,
/// and a gate that stays shut compares nothing).
#[test]
fn every_layout_steps_the_same_episode_and_reads_the_same_gate_and_success() {
    let options = |layout| EnvOptions {
        obs_layout: Some(layout),
        ..EnvOptions::default()
    };
    let layouts = [
        ObsLayout::Relative,
        ObsLayout::Absolute,
        ObsLayout::RelativeDecimetres,
    ];
    let dims = layouts.map(|l| build_env("pusher", &options(l)).unwrap().spec().obs_dim);
    assert_eq!(dims, [10, 12, 10]);
    let [mut rel, mut abs, mut dm] = layouts.map(|l| Pusher::with_layout(Pusher::HORIZON, l));
    let (mut o_rel, mut o_abs, mut o_dm) = ([0.0f32; 10], [0.0f32; 12], [0.0f32; 10]);
    let (mut r_rel, mut r_abs, mut r_dm) = ([0.0f32; 3], [0.0f32; 3], [0.0f32; 3]);
    let mut done = [false; 3];
    rel.reset(2, &mut o_rel);
    abs.reset(2, &mut o_abs);
    dm.reset(2, &mut o_dm);
    let (mut open, mut arrived) = (0, 0);
    for _ in 0..Pusher::HORIZON {
        let a = scripted_push_torques(&rel);
        rel.step(&a, &mut o_rel, &mut r_rel, &mut done);
        abs.step(&a, &mut o_abs, &mut r_abs, &mut done);
        dm.step(&a, &mut o_dm, &mut r_dm, &mut done);
        assert_eq!(r_rel, r_abs);
        assert_eq!(r_rel, r_dm);
        assert_eq!(o_rel[..6], o_abs[..6]);
        assert_eq!(o_rel[..6], o_dm[..6]);
        let obj_minus_ee = [o_abs[8] - o_abs[6], o_abs[9] - o_abs[7]];
        assert!(close(o_rel[6] as f64, obj_minus_ee[0] as f64, 1e-6));
        assert!(close(o_rel[7] as f64, obj_minus_ee[1] as f64, 1e-6));
        for i in 6..10 {
            assert!(close(o_dm[i] as f64, 10.0 * o_rel[i] as f64, 1e-5));
        }
        let gate = rel.gate_open(&o_rel);
        assert_eq!(gate, abs.gate_open(&o_abs));
        assert_eq!(gate, dm.gate_open(&o_dm));
        open += gate.unwrap() as usize;
        // The goal half of success read off each layout's observation is the state's.
        for task in 0..3 {
            let success = Some(rel.at_goal(task));
            assert_eq!(rel.success_in(&o_rel, false, task), success, "task {task}");
            assert_eq!(abs.success_in(&o_abs, false, task), success, "task {task}");
            assert_eq!(dm.success_in(&o_dm, false, task), success, "task {task}");
        }
        arrived += rel.success(2).unwrap() as usize;
    }
    assert!(open > 300, "the gate opened in {open} steps");
    assert!(arrived > 100, "at the goal in {arrived} steps");
    assert_eq!(
        make_env("reacher", None).unwrap().gate_open(&[0.0; 8]),
        None
    );
    let err = build_env("reacher", &options(ObsLayout::Absolute))
        .err()
        .unwrap();
    assert_eq!(
        err.to_string(),
        "environment 'reacher' has one observation layout and no capture starts; obs_layout and \
         capture_starts (with capture_start_anchor, capture_start_heading, \
         capture_start_curriculum, capture_start_reach, capture_start_across and \
         capture_start_ramp) apply to pusher only"
    );
}

#[test]
fn resets_stay_in_the_spec_ranges_over_1000_seeds() {
    let mut env = Pusher::new(Pusher::HORIZON);
    let mut obs = [0.0f32; OBS];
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
        let ee = env.end_effector();
        let expected = [p[0] - ee[0], p[1] - ee[1], g[0] - p[0], g[1] - p[1]];
        for i in 0..4 {
            assert!(close(obs[6 + i] as f64, expected[i], 1e-6), "seed {seed}");
        }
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
        let mut obs = [0.0f32; OBS];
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
        (10, 3, 1000)
    );
}

/// Success needs the cylinder pushed: under zero torques none of 200 starts succeeds, although
/// the cylinder already stands within 5 cm of the goal on x in many; set down 5 cm from where
/// it started and 1 cm from the goal, it does.
#[test]
fn success_needs_the_cylinder_moved_2_cm_from_its_start() {
    let mut env = Pusher::new(Pusher::HORIZON);
    let (mut obs, mut next, mut reward, mut done) =
        ([0.0f32; OBS], [0.0f32; OBS], [0.0f32; 3], [false; 3]);
    let mut at_goal = [0; 3];
    for seed in 0..200 {
        env.reset(seed, &mut obs);
        for _ in 0..20 {
            env.step(&[0.0; 3], &mut next, &mut reward, &mut done);
        }
        assert!(
            env.cylinder_moved() < 1e-3,
            "seed {seed}: {}",
            env.cylinder_moved()
        );
        for (task, count) in at_goal.iter_mut().enumerate() {
            *count += env.at_goal(task) as usize;
            assert_eq!(env.success(task), Some(false), "seed {seed} task {task}");
        }
    }
    // The do-nothing floor the rule removes: x, y and compound at the goal from the start on
    // 38%, 22% and 8% of the starts.
    assert_eq!(at_goal, [75, 45, 15]);

    // Set down 2 cm from the goal: there, but not pushed there.
    env.set_state([0.0; 3], [0.52, 0.17], [0.52, 0.15]);
    assert!(env.at_goal(1));
    assert_eq!(env.success(1), Some(false));
    // Slid towards the goal from 7 cm away: success once it has moved 2 cm and stops within
    // 5 cm of the goal (speeds 1.0-1.4 m/s: 4.6-9.3 cm of sliding).
    let mut pushed = 0;
    for speed in [0.6, 1.0, 1.2, 1.4, 1.6, 2.0] {
        env.set_state([0.0; 3], [0.52, 0.22], [0.52, 0.15]);
        assert_eq!(env.success(1), Some(false), "not moved yet");
        env.set_cylinder_velocity([0.0, -speed]);
        for _ in 0..100 {
            env.step(&[0.0; 3], &mut next, &mut reward, &mut done);
        }
        let moved = env.cylinder_moved();
        let expected = env.at_goal(1) && moved >= MIN_PUSH;
        assert_eq!(
            env.success(1),
            Some(expected),
            "speed {speed}: moved {moved}"
        );
        pushed += expected as usize;
    }
    assert_eq!(pushed, 3, "slides that ended at the goal");
}
