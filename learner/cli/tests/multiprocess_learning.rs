//! Training with Rust actor processes over iceoryx2: two actors learn Navigation2D, random
//! actions carry no policy lag, free-running actors share the work, and two trainings at once
//! keep to their own actors and shared memory.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::{actor_runs, nav2d_runs, run_tables};

use std::process::Child;
use std::time::Duration;

use actor_runs::{assert_clean_and_remove, finish, transport_of, MACHINE};
use common::{temp_dir, workspace_root};
use hiu_shared::wire::Transport;
use nav2d_runs::{actors, progress, start_training, start_training_with};
use run_tables::{assert_navigation2d_learned, num};

#[test]
fn two_actors_learn_navigation2d_within_12000_env_steps() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("learn");
    let transport = transport_of(&run);
    let child = start_training(&run, &["--actors", "2", "--utd", "1", "--steps", "12000"]);
    finish(child, Duration::from_secs(600));
    let last = assert_navigation2d_learned(&run);
    assert!(num(&last, "policy_lag_max") >= 0.0);
    let a = actors(&run);
    assert_eq!(a.len(), 2);
    let received: f64 = a.iter().map(|r| num(r, "batches_received")).sum();
    assert!(received >= 12000.0 / 32.0);
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn batches_of_random_actions_say_no_policy_chose_them() {
    // They carried the weights version the actor held, so a run's random start counted as
    // policy lag.
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("random-steps");
    let transport = transport_of(&run);
    let base = std::fs::read_to_string(workspace_root().join("configs/nav2d.toml")).unwrap();
    assert!(base.contains("\nrandom_steps = 1000 "));
    let config = run.with_extension("toml");
    let all_random = base.replace("\nrandom_steps = 1000 ", "\nrandom_steps = 1000000 ");
    std::fs::write(&config, all_random).unwrap();
    let child = start_training_with(&config, &run, &["--actors", "2", "--steps", "2000"]);
    finish(child, Duration::from_secs(300));
    let rows = progress(&run);
    let last = &rows[rows.len() - 1];
    assert_eq!(num(last, "env_steps"), 2000.0);
    assert!(num(last, "batches_received") >= 2000.0 / 32.0);
    assert_eq!(num(last, "policy_lag_max"), 0.0);
    assert_eq!(num(last, "policy_lag_mean"), 0.0);
    std::fs::remove_file(&config).unwrap();
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn free_running_actors_each_deliver_at_least_half_their_fair_share() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("fair");
    let transport = transport_of(&run);
    let child = start_training(&run, &["--actors", "2", "--utd", "0", "--steps", "20000"]);
    finish(child, Duration::from_secs(180));
    let a = actors(&run);
    let received: Vec<f64> = a.iter().map(|r| num(r, "batches_received")).collect();
    let total: f64 = received.iter().sum();
    println!("batches per actor: {received:?}");
    assert_eq!(a.len(), 2, "{a:?}");
    for r in &received {
        assert!(*r >= 0.5 * total / 2.0, "{received:?}");
    }
    // Nor does their flood starve the learner: each loop turn takes at most 64 batches (of 32
    // transitions here), iterations closed or not, then up to 8 gradient steps, so at least
    // 8 per 2048 env steps once the replay holds a batch; half that is the floor asserted.
    let last = progress(&run).pop().unwrap();
    let (env, grad) = (num(&last, "env_steps"), num(&last, "grad_steps"));
    assert!(
        grad >= 0.5 * 8.0 * (env - 64.0) / 2048.0,
        "{grad} gradient steps, {env} env steps"
    );
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn two_trainings_at_once_do_not_interfere() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let runs = [temp_dir("twin-a"), temp_dir("twin-b")];
    let transports: Vec<Transport> = runs.iter().map(|r| transport_of(r)).collect();
    assert_ne!(transports[0].prefix(), transports[1].prefix());
    let children: Vec<Child> = runs
        .iter()
        .map(|r| start_training(r, &["--actors", "1", "--steps", "2000"]))
        .collect();
    for child in children {
        finish(child, Duration::from_secs(300));
    }
    for (run, transport) in runs.iter().zip(&transports) {
        let last = progress(run).pop().unwrap();
        assert_eq!(num(&last, "env_steps"), 2000.0);
        assert_eq!(num(&last, "batches_rejected"), 0.0);
        assert_eq!(num(&last, "batches_missing"), 0.0);
        // Only its own actor fed it.
        let a = actors(run);
        assert_eq!(a.len(), 1, "{a:?}");
        assert_clean_and_remove(transport, run);
    }
}
