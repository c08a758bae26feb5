//! Rust actor processes that join a run by hand: one of the run's env is counted, its slot
//! refused to a twin, and it hands in its batches on SIGTERM; one of another env is refused
//! with the reason; one without `--id` takes the first free slot; and an actor started before
//! the learner waits for it.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::{actor_runs, nav2d_runs, run_tables, waiting};

use std::collections::HashMap;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use actor_runs::{assert_clean_and_remove, finish, transport_of, MACHINE};
use common::{temp_dir, workspace_root};
use nav2d_runs::{actors, start_training};
use run_tables::{num, wait_for_env_steps};
use waiting::{output_within, wait_until};

/// `hiu actor --run RUN ARGS` joined by hand, in the background (stdout and stderr piped).
fn hiu_actor(run: &Path, args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_hiu"))
        .args(["actor", "--run"])
        .arg(run)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The run's train.log so far (empty before it exists).
fn train_log(run: &Path) -> String {
    std::fs::read_to_string(run.join("train.log")).unwrap_or_default()
}

/// Stopped by hand: `kill -TERM`.
fn sigterm(c: &Child) {
    Command::new("kill")
        .args(["-TERM", &c.id().to_string()])
        .status()
        .unwrap();
}

/// Waits until the learner counts actor 7 live, actor 1000 and actor 8's refused batches (a
/// loaded machine starts them late): a twin started before actor 7 held its slot would take it
/// and run on.
fn wait_until_7_8_and_1000_are_counted(run: &Path) {
    let start = Instant::now();
    let all_counted = |rows: Vec<HashMap<String, String>>| {
        let row = |id: &str| rows.iter().find(|r| r["actor_id"] == id);
        row("7").is_some_and(|r| r["state"] == "live")
            && row("1000").is_some()
            && row("8").is_some_and(|r| num(r, "batches_rejected") > 0.0)
    };
    while !all_counted(actors(run)) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "actors 7, 8 and 1000 not all counted after 60 s; train.log:\n{}",
            train_log(run)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Slot 7 (its training-starts file) is the joined actor's (`joined`) while it runs.
fn assert_a_twin_of_7_is_refused(run: &Path, joined: &Child) {
    let twin = hiu_actor(run, &["--id", "7"]).wait_with_output().unwrap();
    let twin_err = String::from_utf8_lossy(&twin.stderr);
    assert!(!twin.status.success(), "{twin_err}");
    assert!(
        twin_err.contains(&format!(
            "actor slot 7 of {} is taken by a running actor (pid {})",
            run.display(),
            joined.id()
        )),
        "{twin_err}\ntrain.log:\n{}",
        train_log(run)
    );
}

/// After the run: actor 7 delivered everything, actor 8 was refused for its env, in one log
/// line naming both specs.
fn assert_7_delivered_and_8_was_refused(run: &Path) {
    let a = actors(run);
    let seven = a
        .iter()
        .find(|r| r["actor_id"] == "7")
        .expect("actor 7 counted");
    assert!(num(seven, "batches_received") > 0.0);
    assert_eq!(num(seven, "batches_missing"), 0.0);
    let eight = a
        .iter()
        .find(|r| r["actor_id"] == "8")
        .expect("actor 8 counted");
    assert_eq!(eight["spec_mismatch"], "true");
    assert_eq!(num(eight, "batches_received"), 0.0);
    assert!(num(eight, "batches_rejected") > 0.0);
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    let line = log
        .lines()
        .find(|l| l.contains("actor 8") && l.contains("differs"))
        .expect("one log line for the mismatch");
    assert!(
        line.contains("reacher (obs 8, actions 3, tasks 3)"),
        "{line}"
    );
    assert!(
        line.contains("navigation2d (obs 2, actions 2, tasks 3)"),
        "{line}"
    );
    assert_eq!(log.lines().filter(|l| l.contains("differs")).count(), 1);
}

#[test]
fn an_actor_joins_by_hand_and_a_mismatched_env_is_rejected() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("join");
    let transport = transport_of(&run);
    // A budget no machine finishes before the test stops the run (SIGTERM) itself: with
    // 8000 steps a fast machine ended the training while the joined actors were starting.
    let child = start_training(&run, &["--actors", "1", "--steps", "1000000"]);
    wait_for_env_steps(&run, 500.0, Duration::from_secs(120));
    let joined = hiu_actor(&run, &["--id", "7", "--seed", "5"]);
    let foreign = hiu_actor(&run, &["--id", "8", "--env", "reacher"]);
    let unnamed = hiu_actor(&run, &["--seed", "6"]);
    wait_until_7_8_and_1000_are_counted(&run);
    assert_a_twin_of_7_is_refused(&run, &joined);
    // Stopped by hand (SIGTERM): it hands in its last batches before it exits.
    sigterm(&joined);
    let joined_out = joined.wait_with_output().unwrap();
    let joined_log = String::from_utf8_lossy(&joined_out.stdout).to_string();
    assert!(joined_out.status.success(), "{joined_log}");
    assert!(joined_log.contains("all acknowledged"), "{joined_log}");
    // The actor of another env is told by its ack and exits by itself with the reason.
    let foreign_out = output_within(foreign, Duration::from_secs(30), "the refused actor");
    let foreign_err = String::from_utf8_lossy(&foreign_out.stderr);
    assert!(!foreign_out.status.success(), "{foreign_err}");
    assert!(
        foreign_err.contains(
            "actor 8: the learner refuses this actor's batches: its env spec \
                              differs from the run's"
        ),
        "{foreign_err}"
    );
    // Without --id: the first free slot from 1000.
    let unnamed_pid = unnamed.id();
    sigterm(&unnamed);
    let unnamed_out = unnamed.wait_with_output().unwrap();
    let unnamed_log = String::from_utf8_lossy(&unnamed_out.stdout).to_string();
    assert!(unnamed_out.status.success(), "{unnamed_log}");
    assert!(
        unnamed_log.starts_with(&format!("actor 1000 (pid {unnamed_pid})")),
        "{unnamed_log}"
    );
    sigterm(&child);
    finish(child, Duration::from_secs(300));
    assert_7_delivered_and_8_was_refused(&run);
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn an_actor_started_before_the_learner_waits_for_it_and_is_not_taken_for_a_stale_one() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("early-actor");
    let transport = transport_of(&run);
    // Run's config first: the actor reads it; then the actor; then the learner.
    std::fs::copy(
        workspace_root().join("configs/nav2d.toml"),
        run.join("config.toml"),
    )
    .unwrap();
    let early = Command::new(env!("CARGO_BIN_EXE_hiu"))
        .args(["actor", "--run"])
        .arg(&run)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_until(
        Duration::from_secs(30),
        || (!transport.live_node_names().is_empty()).then_some(()),
        || "the early actor made no node".to_string(),
    );
    std::fs::remove_file(run.join("config.toml")).unwrap();
    let child = start_training(&run, &["--actors", "1", "--steps", "3000"]);
    finish(child, Duration::from_secs(120));
    let out = output_within(early, Duration::from_secs(30), "the early actor");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(
        stdout.contains("(the learner finished the run)"),
        "{stdout}"
    );
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    assert!(!log.contains("of a learner that is gone"), "{log}");
    // It fed the run: two streams, its own among them.
    assert_eq!(actors(&run).len(), 2, "{:?}", actors(&run));
    assert_clean_and_remove(&transport, &run);
}
