//! An actor's state as a checkpoint holds it: restored into another actor it replays every env
//! (and Pushers with capture starts) to a bit-identical continuation, a successor process goes
//! on from the training starts it kept, and a state the replay does not reach is refused.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::checkpoints;

use hiu_algo::tasks::build_policy;
use hiu_envs::acting::{Actor, ActorState};
use hiu_envs::pusher::{CaptureAnchor, CaptureCurriculum, CaptureStarts};
use hiu_envs::{build_env, EnvOptions, ENV_NAMES};
use hiu_shared::Rng;

use checkpoints::config;

/// Pushers with `short`'s episodes and capture starts: one whose starts still change at the
/// third episode, which the replay must start; one whose starts move the arm; and one whose
/// starts follow what its ended episodes captured, a state of its own.
fn capture_start_pushers(short: EnvOptions) -> [EnvOptions; 3] {
    let ramped = EnvOptions {
        capture_starts: CaptureStarts {
            fraction: 1.0,
            reach: 0.3,
            across: 0.2,
            ramp: 4,
            ..CaptureStarts::default()
        },
        ..short
    };
    let anchored = EnvOptions {
        capture_starts: CaptureStarts {
            fraction: 1.0,
            anchor: CaptureAnchor::Cylinder,
            ramp: 4,
            ..CaptureStarts::default()
        },
        ..short
    };
    let frontier = EnvOptions {
        capture_starts: CaptureStarts {
            fraction: 1.0,
            anchor: CaptureAnchor::Cylinder,
            curriculum: CaptureCurriculum::Frontier,
            ..CaptureStarts::default()
        },
        ..short
    };
    [ramped, anchored, frontier]
}

/// The state of an actor on env `name` built with `options`, its draws correlated over
/// `correlation` steps, taken after 100 steps, replays; `curriculum`: the env keeps learned
/// training starts; `ramped`: its starts change with the episode's number.
fn assert_the_state_replays(
    name: &str,
    options: &EnvOptions,
    correlation: f64,
    curriculum: bool,
    ramped: bool,
) {
    let env = || build_env(name, options).unwrap();
    let spec = env().spec().clone();
    let mut run_config = config("nav2d.toml");
    run_config.network.hidden = 16;
    let (policy, _) = build_policy(&run_config, &spec).unwrap();
    let params: Vec<f32> = policy.init(&mut Rng::new(3));
    let done = spec.compound_index();
    let new_actor =
        |seed| Actor::new(env(), policy.clone(), done, seed).with_correlated_noise(correlation);
    let mut actor = new_actor(11);
    let mut record = vec![0.0f32; actor.layout().record_len()];
    for _ in 0..100 {
        actor.step(&params, &mut record);
    }
    let state = actor.state();
    assert!(state.episodes_finished >= 2, "{name}: {state:?}");
    assert_eq!(!state.training_starts.is_empty(), curriculum, "{name}");
    assert!(!state.episode_actions.is_empty(), "{name}: {state:?}");

    // Another actor (another seed, fresh env) put into that state continues identically.
    let mut copy = new_actor(99);
    copy.restore(&state).unwrap();
    assert_eq!(copy.state(), state);
    let mut copy_record = record.clone();
    for step in 0..60 {
        actor.step(&params, &mut record);
        copy.step(&params, &mut copy_record);
        let bits = |r: &[f32]| r.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&record), bits(&copy_record), "{name}, step {step}");
    }

    // A successor process of the slot goes on from what this actor kept (its episodes, the
    // ramp's count, and its learned starts): its first episode starts as an env holding
    // them starts the successor's episode seed; once stepped it takes no more.
    let mut successor = new_actor(99);
    successor
        .continue_training_starts(state.episodes_finished, &state.training_starts)
        .unwrap();
    let kept = successor.state();
    assert_eq!(kept.episodes_finished, state.episodes_finished, "{name}");
    assert_eq!(kept.training_starts, state.training_starts, "{name}");
    let mut holding = env();
    holding
        .restore_training_starts(&state.training_starts)
        .unwrap();
    holding.set_training_episode(state.episodes_finished);
    let mut first = vec![0.0f32; spec.obs_dim];
    holding.reset(kept.episode_seed, &mut first);
    assert_eq!(kept.obs, first, "{name}");
    let mut successor_record = record.clone();
    successor.step(&params, &mut successor_record);
    assert!(successor.continue_training_starts(0, &[]).is_err());

    // A state whose observation the replay does not reach is refused.
    let mut wrong = state.clone();
    wrong.obs[0] += 1e-3;
    let err = new_actor(5).restore(&wrong).unwrap_err();
    assert!(
        err.contains("does not reach the recorded observation"),
        "{err}"
    );
    if ramped {
        // So is one whose episode the env would start otherwise.
        let earlier = ActorState {
            episodes_finished: 0,
            ..state.clone()
        };
        let err = new_actor(5).restore(&earlier).unwrap_err();
        assert!(err.contains("does not reach"), "{err}");
    }
}

#[test]
fn actor_state_replays_every_env_to_a_bit_identical_continuation() {
    // Short episodes, so that the state is taken mid-episode after several resets.
    let short = EnvOptions {
        max_episode_steps: Some(37),
        ..EnvOptions::default()
    };
    let [ramped, anchored, frontier] = capture_start_pushers(short);
    let envs = ENV_NAMES.iter().map(|&name| (name, short));
    let pushers = [ramped, anchored, frontier].map(|options| ("pusher", options));
    // Each env with independent draws, and with draws correlated over 8 steps, whose stream the
    // restored actor must regenerate from the episode's seed.
    let cases = envs
        .chain(pushers)
        .flat_map(|case| [(case, 0.0), (case, 8.0)]);
    for ((name, options), correlation) in cases {
        let (curriculum, is_ramped) = (options == frontier, options == ramped);
        assert_the_state_replays(name, &options, correlation, curriculum, is_ramped);
    }
}
