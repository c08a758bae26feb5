//! Training with real actor processes over iceoryx2: learning, crashes, joining, malformed
//! input, isolation, foreign processes (observers, spoofers, squatters), watchdogs, and clean
//! shared memory afterwards.

use std::collections::HashMap;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::{hiu, temp_dir, workspace_root};
use hiu_shared::wire::{
    env_id_bytes, ActorPorts, TransitionBatchHeader, Transport, TRANSITION_QUEUE, WIRE_FORMAT,
};
use iceoryx2::prelude::*;
use run_tables::{
    assert_navigation2d_learned, num, table, wait_for_env_steps, wait_for_live_actors,
    wait_for_successor,
};
use waiting::{output_within, wait_until};

#[path = "common/waiting.rs"]
mod waiting;
// Not every helper of the shared test module serves these tests.
#[allow(dead_code)]
mod common;
#[allow(dead_code)]
#[path = "common/run_tables.rs"]
mod run_tables;
#[path = "common/squatted.rs"]
mod squatted;

/// The machine has few cores: these tests take turns (the isolation test runs two trainings).
static MACHINE: Mutex<()> = Mutex::new(());

/// `hiu train` on Navigation2D into `run` with `args`, in the background.
fn start_training(run: &Path, args: &[&str]) -> Child {
    start_training_with(&workspace_root().join("configs/nav2d.toml"), run, args)
}

/// `configs/nav2d.toml` with `extra` TOML tables appended, written next to `run`.
fn nav2d_config_with(run: &Path, extra: &str) -> std::path::PathBuf {
    let base = std::fs::read_to_string(workspace_root().join("configs/nav2d.toml")).unwrap();
    let path = run.with_extension("toml");
    std::fs::write(&path, format!("{base}\n{extra}\n")).unwrap();
    path
}

/// `hiu train --config CONFIG` into `run` with `args`, in the background.
fn start_training_with(config: &Path, run: &Path, args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_hiu"))
        .args(["train", "--quiet", "--config"])
        .arg(config)
        .arg("--run-dir")
        .arg(run)
        .args(args)
        .current_dir(workspace_root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("hiu runs")
}

fn finish(child: Child, timeout: Duration) -> String {
    let (success, stderr) = wait_for(child, timeout);
    assert!(success, "hiu train failed: {stderr}");
    stderr
}

/// Waits for a run that must fail; returns its stderr.
fn finish_failing(child: Child, timeout: Duration) -> String {
    let (success, stderr) = wait_for(child, timeout);
    assert!(!success, "hiu train succeeded: {stderr}");
    stderr
}

/// Whether the process exited with success, and its stderr.
fn wait_for(child: Child, timeout: Duration) -> (bool, String) {
    let start = Instant::now();
    let out = output_within(child, timeout, "hiu train");
    println!(
        "hiu train ended after {:.1} s",
        start.elapsed().as_secs_f64()
    );
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// The progress.csv columns by name.
fn progress(run: &Path) -> Vec<HashMap<String, String>> {
    table(&run.join("progress.csv"))
}

/// The progress.csv rows, asserted to be one per iteration from 0, none duplicated.
fn contiguous_rows(run: &Path) -> Vec<HashMap<String, String>> {
    let rows = progress(run);
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(
            num(row, "iteration"),
            i as f64,
            "one row per iteration, none duplicated"
        );
    }
    rows
}

/// The number that follows the first `marker` in `text` (up to the next space).
fn number_after(text: &str, marker: &str) -> f64 {
    let after = text
        .split_once(marker)
        .unwrap_or_else(|| panic!("{text}"))
        .1;
    after.split(' ').next().unwrap().parse().unwrap()
}

fn actors(run: &Path) -> Vec<HashMap<String, String>> {
    table(&run.join("actors.csv"))
}

/// Nothing of the run's prefix is left in /dev/shm or iceoryx2's folder; removes the run
/// (and its config).
fn assert_clean_and_remove(transport: &Transport, run: &Path) {
    assert!(
        !transport.has_files(),
        "iceoryx2 files of prefix {} remain",
        transport.prefix()
    );
    std::fs::remove_dir_all(run).unwrap();
    // A config written by `nav2d_config_with`.
    let _ = std::fs::remove_file(run.with_extension("toml"));
}

fn transport_of(run: &Path) -> Transport {
    std::fs::create_dir_all(run).unwrap();
    Transport::create_for_run(run).unwrap()
}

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
fn a_killed_actor_is_restarted_and_nothing_is_lost() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("kill");
    let transport = transport_of(&run);
    // Enough steps after the kill for the successor to start on a fast machine.
    let child = start_training(&run, &["--actors", "2", "--steps", "10000"]);
    wait_for_env_steps(&run, 1000.0, Duration::from_secs(120));
    let victim = wait_for_live_actors(&run, 2, Duration::from_secs(60))
        .into_iter()
        .find(|r| r["actor_id"] == "0")
        .expect("actor 0 has sent batches");
    let pid: i32 = victim["pid"].parse().unwrap();
    // It keeps its training starts after its first batch, then every 5 s.
    let starts = run.join("actors/actor-0.training_starts");
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    while !starts.exists() {
        assert!(
            std::time::Instant::now() < deadline,
            "no {}",
            starts.display()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let kept = std::fs::read_to_string(&starts).unwrap();
    let kept: u64 = kept.lines().next().unwrap()["episodes_finished ".len()..]
        .parse()
        .unwrap();
    assert!(Command::new("kill")
        .args(["-9", &pid.to_string()])
        .status()
        .unwrap()
        .success());
    wait_for_successor(&run, "0", &pid.to_string(), Duration::from_secs(60));
    finish(child, Duration::from_secs(300));

    let rows = progress(&run);
    let last = rows.last().unwrap();
    assert_eq!(num(last, "env_steps"), 10000.0);
    assert!(num(last, "actor_restarts") >= 1.0);
    assert_eq!(num(last, "batches_missing"), 0.0);
    let a = actors(&run);
    let killed = a.iter().find(|r| r["pid"] == pid.to_string()).unwrap();
    assert_eq!(killed["state"], "died");
    let restarted: Vec<_> = a
        .iter()
        .filter(|r| r["actor_id"] == "0" && r["pid"] != pid.to_string())
        .collect();
    assert!(!restarted.is_empty(), "actor 0 was not restarted: {a:?}");
    // Its successor went on from the episodes it had finished (what Pusher's ramp counts):
    // those it had kept when it was seen, or more if it wrote again before the kill.
    let log0 = std::fs::read_to_string(run.join("actors/actor-0.log")).unwrap();
    let went_on = log0
        .lines()
        .find_map(|l| l.split_once("training starts: going on from "))
        .unwrap_or_else(|| panic!("{log0}"))
        .1;
    let episodes = number_after(went_on, " (");
    assert!(
        episodes >= kept as f64,
        "kept {kept}, went on from {went_on}"
    );
    // Every batch an actor that stopped cleanly sent was received: its own count (in its log)
    // equals the learner's, and none is missing.
    let logs = std::fs::read_to_string(run.join("actors/actor-0.log")).unwrap()
        + &std::fs::read_to_string(run.join("actors/actor-1.log")).unwrap();
    for row in a.iter().filter(|r| r["state"] == "stopped") {
        let sent = logs
            .lines()
            .find(|l| l.contains(&format!("(pid {}) stopped", row["pid"])))
            .unwrap_or_else(|| panic!("no stop line for pid {}: {logs}", row["pid"]));
        let n = number_after(sent, "sent ");
        assert!(sent.contains("all acknowledged"), "{sent}");
        assert_eq!(
            num(row, "batches_received") + num(row, "batches_rejected"),
            n,
            "{sent}"
        );
        assert_eq!(num(row, "batches_missing"), 0.0);
    }
    // actors.csv also counts the batches that arrived while the actors stopped, after the
    // last progress row: at most the credit (2 x utd_tolerance = 8 batches) and one per actor.
    let received: f64 = a.iter().map(|r| num(r, "batches_received")).sum();
    let in_progress = num(last, "batches_received");
    assert!(
        (in_progress..=in_progress + 12.0).contains(&received),
        "actors.csv {received}, progress.csv {in_progress}"
    );
    assert_clean_and_remove(&transport, &run);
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
    let hiu_actor = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_hiu"))
            .args(["actor", "--run"])
            .arg(&run)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let joined = hiu_actor(&["--id", "7", "--seed", "5"]);
    let foreign = hiu_actor(&["--id", "8", "--env", "reacher"]);
    let unnamed = hiu_actor(&["--seed", "6"]);
    // Until the learner counts all three (a loaded machine starts them late): a twin started
    // before actor 7 held its slot would take it and run on.
    let train_log = || std::fs::read_to_string(run.join("train.log")).unwrap_or_default();
    let start = Instant::now();
    let all_counted = |rows: Vec<HashMap<String, String>>| {
        let row = |id: &str| rows.iter().find(|r| r["actor_id"] == id);
        row("7").is_some_and(|r| r["state"] == "live")
            && row("1000").is_some()
            && row("8").is_some_and(|r| num(r, "batches_rejected") > 0.0)
    };
    while !all_counted(actors(&run)) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "actors 7, 8 and 1000 not all counted after 60 s; train.log:\n{}",
            train_log()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // Slot 7 (its training-starts file) is the joined actor's while it runs.
    let twin = hiu_actor(&["--id", "7"]).wait_with_output().unwrap();
    let twin_err = String::from_utf8_lossy(&twin.stderr);
    assert!(!twin.status.success(), "{twin_err}");
    assert!(
        twin_err.contains(&format!(
            "actor slot 7 of {} is taken by a running actor (pid {})",
            run.display(),
            joined.id()
        )),
        "{twin_err}\ntrain.log:\n{}",
        train_log()
    );
    // Stopped by hand (SIGTERM): it hands in its last batches before it exits.
    let sigterm = |c: &Child| {
        Command::new("kill")
            .args(["-TERM", &c.id().to_string()])
            .status()
            .unwrap()
    };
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

    let a = actors(&run);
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
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn malformed_batches_are_rejected_and_counted_while_training_goes_on() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("malformed");
    let transport = transport_of(&run);
    // Budgets here leave a fast machine seconds for the test's own steps before the run ends.
    let child = start_training(&run, &["--actors", "1", "--steps", "10000"]);
    wait_for_env_steps(&run, 200.0, Duration::from_secs(120));
    {
        // A foreign publisher that follows the handshake, then misbehaves.
        let node = transport.node("hiu-actor-99-1").unwrap();
        let ports = transport.actor_ports(&node, 4 * 13).unwrap();
        let start = Instant::now();
        while ports.weights.receive().unwrap().is_none() {
            assert!(start.elapsed() < Duration::from_secs(10), "no weights");
            std::thread::sleep(Duration::from_millis(5));
        }
        let good = TransitionBatchHeader {
            format: WIRE_FORMAT,
            actor_id: 99,
            incarnation: 1,
            obs_dim: 2,
            action_dim: 2,
            n_tasks: 3,
            record_len: 13,
            count: 4,
            policy_version: 1,
            sequence: 0,
            env_id: env_id_bytes("navigation2d"),
        };
        let record = [
            0.1f32, 0.2, 0.3, -0.3, -1.0, -1.0, -1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.0,
        ];
        let send = |header: TransitionBatchHeader, floats: usize, nan_at: Option<usize>| {
            let mut sample = ports.transitions.loan_slice(floats).unwrap();
            for (i, x) in sample.payload_mut().iter_mut().enumerate() {
                *x = if Some(i) == nan_at {
                    f32::NAN
                } else {
                    record[i % 13]
                };
            }
            *sample.user_header_mut() = header;
            sample.send().unwrap();
        };
        send(TransitionBatchHeader { format: 7, ..good }, 52, None);
        send(
            TransitionBatchHeader {
                sequence: 1,
                ..good
            },
            52,
            Some(13 + 4),
        );
        send(
            TransitionBatchHeader {
                sequence: 2,
                ..good
            },
            39,
            None,
        );
        send(
            TransitionBatchHeader {
                sequence: 3,
                ..good
            },
            52,
            None,
        );
        // Linger until the learner has taken all four (docs/multiprocess.md, section 7: a dropped
        // publisher discards).
        let start = Instant::now();
        loop {
            let acked = ports.status.receive().unwrap().is_some_and(|s| {
                s.payload()
                    .iter()
                    .any(|a| a.actor_id == 99 && a.next_sequence == 4)
            });
            if acked {
                break;
            }
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "never acknowledged"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    finish(child, Duration::from_secs(300));
    let rows = progress(&run);
    let last = rows.last().unwrap();
    assert_eq!(num(last, "env_steps"), 10000.0, "training went on");
    assert_eq!(num(last, "batches_rejected"), 3.0);
    assert_eq!(num(last, "transitions_rejected"), 12.0);
    let a = actors(&run);
    let foreign = a.iter().find(|r| r["actor_id"] == "99").unwrap();
    assert_eq!(num(foreign, "batches_received"), 1.0);
    assert_eq!(num(foreign, "batches_rejected"), 3.0);
    assert_eq!(num(foreign, "batches_missing"), 0.0);
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    for expected in [
        format!("rejected batch 0 of actor 99 (pid 1): wire format 7, expected {WIRE_FORMAT}"),
        "rejected batch 1 of actor 99 (pid 1): record 1: reward[0] is NaN or infinite".to_string(),
        "rejected batch 2 of actor 99 (pid 1): header says 4 records of 13 values, the payload has 39 values".to_string(),
    ] {
        assert!(log.contains(&expected), "missing {expected:?} in\n{log}");
    }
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

#[test]
fn sigterm_stops_the_actors_checkpoints_and_resume_finishes_the_run() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("sigterm");
    let transport = transport_of(&run);
    let child = start_training(&run, &["--actors", "2", "--steps", "4000"]);
    wait_for_env_steps(&run, 1000.0, Duration::from_secs(120));
    let term = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(term.success());
    finish(child, Duration::from_secs(60));
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    assert!(log.contains("stopped by a signal"), "{log}");
    // A stopped run is not finished: its final evaluation waits for the resume.
    assert!(!run.join("final_eval.txt").exists());
    let stopped_at = progress(&run).last().map(|r| num(r, "env_steps")).unwrap();
    assert!(stopped_at < 4000.0);
    // Every actor handed in its batches and left; nothing of the run is left in shared memory.
    for row in actors(&run) {
        assert_eq!(row["state"], "stopped", "{row:?}");
        assert_eq!(num(&row, "batches_missing"), 0.0);
    }
    assert!(!transport.has_files());
    assert!(std::fs::read_dir(run.join("checkpoints")).unwrap().count() > 0);

    let out = Command::new(env!("CARGO_BIN_EXE_hiu"))
        .args(["train", "--quiet", "--resume"])
        .arg(&run)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = contiguous_rows(&run);
    assert_eq!(rows.len(), 41);
    assert_eq!(num(&rows[40], "env_steps"), 4000.0);
    // The resumed run's actors went on from the training starts the stopped ones kept.
    for id in [0, 1] {
        let log = std::fs::read_to_string(run.join(format!("actors/actor-{id}.log"))).unwrap();
        assert!(log.contains("training starts: going on from"), "{log}");
    }
    let final_eval = std::fs::read_to_string(run.join("final_eval.txt")).unwrap();
    assert!(final_eval.contains("| 100 |"), "{final_eval}");
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn a_second_learner_on_a_live_run_is_refused_before_it_writes_anything() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("second-learner");
    let transport = transport_of(&run);
    let child = start_training(&run, &["--actors", "1", "--steps", "1000000"]);
    // A checkpoint behind the live rows: a resume would cut progress.csv back to it.
    wait_for_path(
        &run.join("checkpoints/iter-000010"),
        Duration::from_secs(120),
    );
    wait_until(
        Duration::from_secs(60),
        || (progress(&run).len() >= 14).then_some(()),
        || "no rows past the checkpoint".to_string(),
    );
    let before = std::fs::read(run.join("progress.csv")).unwrap();
    let log_before = std::fs::read(run.join("train.log")).unwrap();
    let refused = format!(
        "error: another learner (pid {}) is training in {}: stop it, or wait for it to end",
        child.id(),
        run.display()
    );
    let config = workspace_root().join("configs/nav2d.toml");
    let attempts: [Vec<&std::ffi::OsStr>; 2] = [
        vec!["train".as_ref(), "--resume".as_ref(), run.as_os_str()],
        vec![
            "train".as_ref(),
            "--config".as_ref(),
            config.as_os_str(),
            "--run-dir".as_ref(),
            run.as_os_str(),
        ],
    ];
    for args in attempts {
        let out = Command::new(env!("CARGO_BIN_EXE_hiu"))
            .args(&args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert_eq!(stderr.trim_end(), refused, "{args:?}");
    }
    // The live run's files only grew: nothing cut, nothing written by the refused learners.
    let after = std::fs::read(run.join("progress.csv")).unwrap();
    assert!(
        after.starts_with(&before) && !after.contains(&0),
        "progress.csv changed"
    );
    let log_after = std::fs::read(run.join("train.log")).unwrap();
    assert!(log_after.starts_with(&log_before));
    assert!(!String::from_utf8_lossy(&log_after).contains("resumed from"));
    signal(&child.id().to_string(), "-TERM");
    finish(child, Duration::from_secs(60));
    contiguous_rows(&run);
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn a_resume_right_after_kill_9_of_the_learner_sees_its_actors_off_and_finishes() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("kill9-resume");
    let transport = transport_of(&run);
    let mut child = start_training(&run, &["--actors", "2", "--steps", "1000000"]);
    wait_for_path(
        &run.join("checkpoints/iter-000010"),
        Duration::from_secs(120),
    );
    let old: Vec<String> = wait_for_live_actors(&run, 2, Duration::from_secs(60))
        .iter()
        .map(|r| r["pid"].clone())
        .collect();
    // The actors are held (SIGSTOP) until the resumed learner has found them, so that they
    // are still there on any machine's timing; then they go on and must notice by themselves
    // that their learner is dead.
    for pid in &old {
        signal(pid, "-STOP");
    }
    child.kill().unwrap();
    child.wait().unwrap();
    // The resume goes a few iterations past the newest checkpoint.
    let newest = std::fs::read_dir(run.join("checkpoints"))
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().into_string().unwrap();
            name.strip_prefix("iter-")?.parse::<u64>().ok()
        })
        .max()
        .unwrap();
    let steps = ((newest + 5) * 100).to_string();
    let resumed = Command::new(env!("CARGO_BIN_EXE_hiu"))
        .args(["train", "--quiet", "--steps", &steps, "--resume"])
        .arg(&run)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let waited = wait_for_log_line(
        &run,
        "actor(s) of a learner that is gone to leave",
        Duration::from_secs(60),
    );
    for pid in &old {
        signal(pid, "-CONT");
        assert!(waited.contains(&format!("-{pid}")), "{waited}");
    }
    finish(resumed, Duration::from_secs(120));
    // They left on their own, having noticed their learner's death.
    let left = wait_for_log_line(&run, "they left after", Duration::from_secs(1));
    println!("{waited}\n{left}");
    for id in [0, 1] {
        let actor_log =
            std::fs::read_to_string(run.join(format!("actors/actor-{id}.log"))).unwrap();
        let own = actor_log
            .lines()
            .find(|l| {
                old.iter()
                    .any(|pid| l.contains(&format!("(pid {pid}) stopped")))
            })
            .unwrap_or_else(|| panic!("{actor_log}"));
        assert!(own.contains("(the learner is gone)"), "{own}");
    }
    let rows = contiguous_rows(&run);
    assert_eq!(
        num(rows.last().unwrap(), "env_steps"),
        (newest + 5) as f64 * 100.0
    );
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

/// Not a test: the body of a foreign process that other tests start from this test binary
/// (with `HIU_FOREIGN_RUN` set), so that they can `kill -9` it. It creates a node and, with
/// `HIU_FOREIGN_SUBSCRIBE`, subscribes to the run's tap and weights; then it says "ready" and
/// never reads.
#[test]
fn foreign_observer_process() {
    let Ok(run) = std::env::var("HIU_FOREIGN_RUN") else {
        return;
    };
    let transport = Transport::create_for_run(Path::new(&run)).unwrap();
    let node = transport.node("hiu-observer").unwrap();
    let ports = std::env::var("HIU_FOREIGN_SUBSCRIBE").is_ok().then(|| {
        (
            transport.tap_subscriber(&node).unwrap(),
            transport.actor_ports(&node, 1).unwrap(),
        )
    });
    println!("ready");
    std::thread::sleep(Duration::from_secs(600));
    drop(ports);
}

/// Starts `foreign_observer_process` on `run` and waits until it is ready.
fn start_observer(run: &Path, subscribe: bool) -> Child {
    let mut command = Command::new(std::env::current_exe().unwrap());
    command
        .args(["foreign_observer_process", "--exact", "--nocapture"])
        .env("HIU_FOREIGN_RUN", run)
        .stdout(Stdio::piped());
    if subscribe {
        command.env("HIU_FOREIGN_SUBSCRIBE", "1");
    }
    let mut observer = command.spawn().unwrap();
    let mut out = std::io::BufReader::new(observer.stdout.take().unwrap());
    let mut line = String::new();
    while !line.contains("ready") {
        line.clear();
        let read = std::io::BufRead::read_line(&mut out, &mut line).unwrap();
        assert!(read > 0, "the observer process ended");
    }
    observer
}

fn signal(pid: &str, signal: &str) {
    assert!(Command::new("kill")
        .args([signal, pid])
        .status()
        .unwrap()
        .success());
}

/// A foreign publisher's handshake: its ports once the learner's first weights arrived.
fn foreign_ports(transport: &Transport, node: &Node<ipc::Service>) -> ActorPorts {
    let ports = transport.actor_ports(node, 16 * 13).unwrap();
    let start = Instant::now();
    while ports.weights.receive().unwrap().is_none() {
        assert!(start.elapsed() < Duration::from_secs(10), "no weights");
        std::thread::sleep(Duration::from_millis(5));
    }
    ports
}

/// A well-formed Navigation2D record: obs | action | reward (3) | done (3) | next_obs | truncated.
const NAV2D_RECORD: [f32; 13] = [
    0.1, 0.2, 0.3, -0.3, -1.0, -1.0, -1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.0,
];

/// Sends `count` copies of `record` with `header` (count and record length filled in).
fn send_batch(ports: &ActorPorts, header: TransitionBatchHeader, record: &[f32], count: usize) {
    let mut sample = ports.transitions.loan_slice(count * record.len()).unwrap();
    for (x, v) in sample.payload_mut().iter_mut().zip(record.iter().cycle()) {
        *x = *v;
    }
    *sample.user_header_mut() = TransitionBatchHeader {
        count: count as u32,
        record_len: record.len() as u32,
        ..header
    };
    sample.send().unwrap();
}

/// Waits until the learner acknowledges `next_sequence` for `ports`' publisher (a dropped
/// publisher discards what the learner has not taken yet).
fn wait_for_ack(ports: &ActorPorts, next_sequence: u64) {
    let publisher = ports.transitions.id().value();
    let start = Instant::now();
    loop {
        let acked = ports.status.receive().unwrap().is_some_and(|s| {
            s.payload()
                .iter()
                .any(|a| a.is_for(publisher) && a.next_sequence >= next_sequence)
        });
        if acked {
            return;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "never acknowledged"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn nav2d_header(actor_id: u32, pid: u32, sequence: u64) -> TransitionBatchHeader {
    TransitionBatchHeader {
        format: WIRE_FORMAT,
        actor_id,
        incarnation: pid,
        obs_dim: 2,
        action_dim: 2,
        n_tasks: 3,
        record_len: 13,
        count: 1,
        policy_version: 1,
        sequence,
        env_id: env_id_bytes("navigation2d"),
    }
}

#[test]
fn an_observer_reads_the_tap_and_neither_a_stuck_nor_a_killed_one_stalls_the_run() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("observer");
    let transport = transport_of(&run);
    let config = nav2d_config_with(&run, "[ingress]\ntap = true");
    let child = start_training_with(&config, &run, &["--actors", "2", "--steps", "10000"]);
    wait_for_env_steps(&run, 300.0, Duration::from_secs(120));
    let node = transport.node("hiu-watcher").unwrap();
    // The learner is the only subscriber of the transitions: an observer is refused.
    let transitions = node
        .service_builder(&ServiceName::new("hiu/transitions").unwrap())
        .publish_subscribe::<[f32]>()
        .user_header::<TransitionBatchHeader>()
        .open()
        .unwrap();
    let refused = transitions.subscriber_builder().create().unwrap_err();
    assert!(
        format!("{refused:?}").contains("ExceedsMaxSupportedSubscribers"),
        "{refused:?}"
    );
    // The tap shows admitted batches; this observer reads one, then never again.
    let tap = transport.tap_subscriber(&node).unwrap();
    let start = Instant::now();
    let sample = loop {
        if let Some(sample) = tap.receive().unwrap() {
            break sample;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "nothing on the tap"
        );
        std::thread::sleep(Duration::from_millis(1));
    };
    let header = *sample.user_header();
    assert_eq!(header.record_len, 13);
    assert_eq!(sample.payload().len(), 13 * header.count as usize);
    drop(sample);
    // A second observer, in its own process, holds the tap and the weights and is killed.
    let mut observer = start_observer(&run, true);
    observer.kill().unwrap();
    observer.wait().unwrap();
    wait_for_env_steps(&run, 2000.0, Duration::from_secs(120));
    drop(tap);
    drop(transitions);
    drop(node);
    finish(child, Duration::from_secs(180));

    let last = progress(&run).pop().unwrap();
    assert_eq!(num(&last, "env_steps"), 10000.0);
    assert_eq!(num(&last, "batches_rejected"), 0.0);
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    assert!(
        log.lines()
            .any(|l| l.contains("removed stale iceoryx2 resources") && l.contains("hiu-observer")),
        "{log}"
    );
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn extreme_values_and_spoofed_sequences_are_rejected_and_lock_no_actor_out() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("spoof");
    let transport = transport_of(&run);
    let child = start_training(&run, &["--actors", "1", "--steps", "10000"]);
    wait_for_env_steps(&run, 300.0, Duration::from_secs(120));
    let victim: u32 = wait_for_live_actors(&run, 1, Duration::from_secs(60))[0]["pid"]
        .parse()
        .unwrap();
    {
        // Another process claiming actor 0's id and pid.
        let node = transport.node("spoofer").unwrap();
        let ports = foreign_ports(&transport, &node);
        let h = |sequence| nav2d_header(0, victim, sequence);
        let with = |i: usize, v: f32| {
            let mut r = NAV2D_RECORD;
            r[i] = v;
            r
        };
        send_batch(&ports, h(u64::MAX - 1), &NAV2D_RECORD, 4);
        // Inside the wire's old 1e6 bounds, far beyond Navigation2D's own (obs 10, reward 100).
        send_batch(&ports, h(0), &with(4, -9.9e5), 4);
        send_batch(&ports, h(1), &with(0, 9.9e5), 4);
        send_batch(&ports, h(2), &with(2, 5.0), 4);
        send_batch(&ports, h(3), &with(3, -1.5), 4);
        // In order after four rejections: nothing missing.
        send_batch(&ports, h(4), &NAV2D_RECORD, 4);
        // Ten skipped: missing, within what a queue could lose.
        send_batch(&ports, h(15), &NAV2D_RECORD, 4);
        wait_for_ack(&ports, 16);
        // A record one value longer than the run's: the message names the record length.
        let odd = foreign_ports(&transport, &node);
        let mut long = NAV2D_RECORD.to_vec();
        long.push(0.0);
        send_batch(&odd, h(0), &long, 1);
        let start = Instant::now();
        while !std::fs::read_to_string(run.join("train.log"))
            .unwrap()
            .contains("record length 14")
        {
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "no mismatch line"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    finish(child, Duration::from_secs(180));

    let last = progress(&run).pop().unwrap();
    assert_eq!(num(&last, "env_steps"), 10000.0, "the real actor went on");
    assert_eq!(num(&last, "batches_rejected"), 6.0);
    assert_eq!(num(&last, "batches_missing"), 10.0);
    let a = actors(&run);
    let claiming: Vec<_> = a
        .iter()
        .filter(|r| r["pid"] == victim.to_string())
        .collect();
    assert_eq!(claiming.len(), 3, "three publishers, three streams: {a:?}");
    let real = claiming
        .iter()
        .find(|r| num(r, "batches_rejected") == 0.0)
        .expect("the real actor's stream");
    assert_eq!(num(real, "batches_missing"), 0.0);
    assert!(num(real, "batches_received") >= 2500.0 / 32.0);
    let spoof = claiming
        .iter()
        .find(|r| num(r, "batches_rejected") == 5.0)
        .expect("the spoofer's stream");
    assert_eq!(num(spoof, "batches_received"), 2.0);
    assert_eq!(num(spoof, "batches_missing"), 10.0);
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    let max = u64::MAX - 1;
    for expected in [
        format!(
            "rejected batch {max} of actor 0 (pid {victim}): sequence {max}, expected 0: a jump \
             past the {TRANSITION_QUEUE} batches a publisher queues"
        ),
        format!("rejected batch 0 of actor 0 (pid {victim}): record 0: reward[0] = -9.9e5, beyond the bound 1e2"),
        format!("rejected batch 1 of actor 0 (pid {victim}): record 0: obs[0] = 9.9e5, beyond the bound 1e1"),
        format!("rejected batch 2 of actor 0 (pid {victim}): record 0: action[0] = 5e0, beyond the bound 1.0001e0"),
        format!("rejected batch 3 of actor 0 (pid {victim}): record 0: action[1] = -1.5e0, beyond the bound 1.0001e0"),
        "differs from the run's navigation2d (obs 2, actions 2, tasks 3) in record length 14 (the run's 13)".to_string(),
    ] {
        assert!(log.contains(&expected), "missing {expected:?} in\n{log}");
    }
    assert_clean_and_remove(&transport, &run);
}

/// Sends one batch of 16 records whose rewards are 3e38 (finite, and admitted by a config that
/// allows them): the Q loss overflows. One: the rollback restores a replay without it, where a
/// second batch drained after the rollback would poison the run again.
/// Sends one batch whose rewards overflow the losses, and waits until the learner has taken
/// it; returns the poisoner's node and ports, which stay live until dropped.
fn poison(transport: &Transport) -> (ActorPorts, Node<ipc::Service>) {
    let node = transport.node("poisoner").unwrap();
    let ports = foreign_ports(transport, &node);
    let mut record = NAV2D_RECORD;
    record[4..7].fill(3e38);
    send_batch(&ports, nav2d_header(77, 1, 0), &record, 16);
    wait_for_ack(&ports, 1);
    (ports, node)
}

const ADMIT_ANYTHING_FINITE: &str = "[ingress]\nmax_abs_obs = 3.4e38\nmax_abs_reward = 3.4e38";

#[test]
fn non_finite_losses_roll_back_to_the_newest_checkpoint_or_stop_the_run() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    // After the first checkpoint (iteration 10): rolled back, and the run goes on. The budget is
    // one no machine finishes before the poison arrives (a fast one ran past a 2500-step budget
    // first); the test stops the run itself once it has gone on past the rollback.
    let run = temp_dir("poison");
    let transport = transport_of(&run);
    let config = nav2d_config_with(&run, ADMIT_ANYTHING_FINITE);
    let child = start_training_with(&config, &run, &["--actors", "1", "--steps", "1000000"]);
    wait_for_path(
        &run.join("checkpoints/iter-000010"),
        Duration::from_secs(120),
    );
    let (ports, node) = poison(&transport);
    let line = wait_for_log_line(&run, "rollback 1 to checkpoint", Duration::from_secs(60));
    assert!(line.contains("network"), "{line}");
    // The poisoner's stream stands out in what came since the checkpoint: quarantined, its
    // next batch rejected and counted, the real actor's not.
    let quarantined = wait_for_log_line(&run, "quarantined actor", Duration::from_secs(5));
    assert!(
        quarantined.contains("quarantined actor 77 (pid 1, publisher")
            && quarantined.contains("its rewards since the checkpoint reached |3e38|"),
        "{quarantined}"
    );
    let mut record = NAV2D_RECORD;
    record[4..7].fill(3e38);
    send_batch(&ports, nav2d_header(77, 1, 1), &record, 16);
    let rejected =
        "rejected batch 1 of actor 77 (pid 1): its stream is quarantined since a rollback";
    wait_for_log_line(&run, rejected, Duration::from_secs(20));
    drop((ports, node));
    // The iteration it failed in, redone and passed: 3 rows beyond it.
    let failed_in = number_after(&line, "iteration ") as usize;
    wait_until(
        Duration::from_secs(60),
        || (progress(&run).len() >= failed_in + 3).then_some(()),
        || format!("the run did not go on after {line}"),
    );
    signal(&child.id().to_string(), "-TERM");
    finish(child, Duration::from_secs(60));
    for row in contiguous_rows(&run) {
        assert!(num(&row, "return_compound").is_finite(), "{row:?}");
    }
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    assert!(
        log.contains("1 rollback(s) after non-finite values"),
        "{log}"
    );
    let summary = |actor: &str| {
        let start = format!("actor {actor} (pid ");
        log.lines()
            .find(|l| l.starts_with(&start))
            .unwrap_or_else(|| panic!("{log}"))
            .to_string()
    };
    let poisoner = summary("77");
    assert!(
        poisoner.contains(", quarantined): 1 batches received, 1 rejected"),
        "{poisoner}"
    );
    let actor = summary("0");
    assert!(
        actor.contains(" 0 rejected, 0 missing") && !actor.contains("quarantined"),
        "{actor}"
    );
    assert_clean_and_remove(&transport, &run);

    // Before any checkpoint (none until the run's end): the run stops with an error, and saves
    // nothing poisoned.
    let run = temp_dir("poison-early");
    let transport = transport_of(&run);
    let config = nav2d_config_with(&run, ADMIT_ANYTHING_FINITE);
    let text = std::fs::read_to_string(&config).unwrap();
    let without = text.replace("every_iterations = 10 ", "every_iterations = 0 ");
    assert_ne!(
        without, text,
        "configs/nav2d.toml checkpoints every 10 iterations"
    );
    std::fs::write(&config, without).unwrap();
    let child = start_training_with(&config, &run, &["--actors", "1", "--steps", "1000000"]);
    wait_for_env_steps(&run, 300.0, Duration::from_secs(120));
    // The learner fails within moments of taking the batch: the poisoner is kept live until
    // the run has ended (so the learner always finds it there, on any machine's timing).
    let poisoner = poison(&transport);
    let stderr = finish_failing(child, Duration::from_secs(60));
    assert!(
        stderr.contains("network")
            && stderr.contains("no checkpoint to roll back to: stopping the run"),
        "{stderr}"
    );
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        !run.join("checkpoints").exists()
            || std::fs::read_dir(run.join("checkpoints")).unwrap().count() == 0
    );
    // What a live foreign node holds stays, said so; `hiu clean` removes it once it has gone.
    wait_for_log_line(&run, "left the run's shared memory", Duration::from_secs(1));
    drop(poisoner);
    let out = hiu(&["clean"]);
    assert!(out.status.success());
    assert_clean_and_remove(&transport, &run);
}

/// Waits until `path` exists.
fn wait_for_path(path: &Path, timeout: Duration) {
    wait_until(
        timeout,
        || path.exists().then_some(()),
        || format!("no {}", path.display()),
    )
}

/// Waits until the run's train.log has a line containing `text`; returns the line.
fn wait_for_log_line(run: &Path, text: &str, timeout: Duration) -> String {
    let log = || std::fs::read_to_string(run.join("train.log")).unwrap_or_default();
    wait_until(
        timeout,
        || log().lines().find(|l| l.contains(text)).map(String::from),
        || format!("no {text:?} in\n{}", log()),
    )
}

#[test]
fn a_stalled_run_and_a_run_without_actors_stop_with_an_error() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    // Both actors frozen (SIGSTOP), and only refused batches arriving (an actor of another
    // env, streaming at full speed): no batch admitted for stall_timeout_s.
    let run = temp_dir("stall");
    let transport = transport_of(&run);
    let config = nav2d_config_with(&run, "[actors]\nstall_timeout_s = 3");
    let child = start_training_with(&config, &run, &["--actors", "2", "--steps", "20000"]);
    wait_for_env_steps(&run, 500.0, Duration::from_secs(120));
    let frozen = wait_for_live_actors(&run, 2, Duration::from_secs(60));
    let foreign = Command::new(env!("CARGO_BIN_EXE_hiu"))
        .args(["actor", "--id", "8", "--env", "reacher", "--run"])
        .arg(&run)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for_log_line(
        &run,
        "none of its batches will enter the replay",
        Duration::from_secs(60),
    );
    for row in frozen {
        signal(&row["pid"], "-STOP");
    }
    let stderr = finish_failing(child, Duration::from_secs(60));
    assert!(
        stderr.contains(
            "no batch was admitted for 3 s while the learner waited for data \
             (actors.stall_timeout_s; refused batches do not count"
        ),
        "{stderr}"
    );
    output_within(foreign, Duration::from_secs(30), "the foreign actor");
    assert!(
        stderr.contains("continue with hiu train --resume"),
        "{stderr}"
    );
    assert!(std::fs::read_dir(run.join("checkpoints")).unwrap().count() > 0);
    assert_clean_and_remove(&transport, &run);

    // The only actor killed, and no restarts allowed.
    let run = temp_dir("orphan");
    let transport = transport_of(&run);
    let child = start_training(&run, &["--actors", "1", "--steps", "20000", "--no-respawn"]);
    wait_for_env_steps(&run, 300.0, Duration::from_secs(120));
    signal(
        &wait_for_live_actors(&run, 1, Duration::from_secs(60))[0]["pid"],
        "-9",
    );
    let stderr = finish_failing(child, Duration::from_secs(60));
    assert!(
        stderr.contains("no actor is alive and none can be restarted"),
        "{stderr}"
    );
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn an_actor_that_cannot_start_shows_why_and_the_run_stops() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("no-start");
    let transport = transport_of(&run);
    // An actor program that fails as a Python actor whose tasks module is missing does.
    let why = "ModuleNotFoundError: No module named 'pusher_tasks'";
    let extra = format!(
        "[actors]\ncommand = [\"sh\", \"-c\", \"echo starting; echo \\\"{why}\\\" >&2; exit 3\"]\n\
         max_restarts = 3"
    );
    let config = nav2d_config_with(&run, &extra);
    let child = start_training_with(&config, &run, &["--actors", "1", "--steps", "20000"]);
    let stderr = finish_failing(child, Duration::from_secs(60));
    assert!(
        stderr.contains("no actor is alive and none can be restarted"),
        "{stderr}"
    );
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    let actor_log = run.join("actors/actor-0.log");
    // The third start fails as the second did (the same end of its log): a fault that a
    // restart cannot mend, so the third restart is not tried.
    let again = "not restarted (it failed the same way at its last start, within 10 s";
    for (line, end) in [
        ("restarting in 250 ms (1 of 3 restarts)", 0),
        ("restarting in 500 ms (2 of 3 restarts)", 1),
        (again, 1),
    ] {
        let found = log
            .lines()
            .find(|l| l.contains(line))
            .unwrap_or_else(|| panic!("no {line:?} in\n{log}"));
        // The log's last lines; from the second start on, those of two attempts.
        let tail = match end {
            0 => format!("starting / {why}"),
            _ => format!("{why} / starting / {why}"),
        };
        assert!(
            found.contains("exited with code 3")
                && found.ends_with(&format!("its log {} ends: {tail}", actor_log.display())),
            "{found}"
        );
    }
    assert_clean_and_remove(&transport, &run);
}

/// A process that knows only the run folder polls for the transitions service to take the
/// learner's one subscriber slot before the learner subscribes: the services are named with the
/// run's secret key (written mode 0600), so it never finds them and the run finishes.
#[test]
fn a_racer_that_knows_only_the_run_folder_never_finds_the_learners_services() {
    use std::os::unix::fs::PermissionsExt;
    use std::sync::atomic::{AtomicBool, Ordering};
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("race");
    std::fs::create_dir_all(&run).unwrap();
    // The prefix that the folder alone named before the key: FNV-1a of its canonical path.
    let canonical = std::fs::canonicalize(&run).unwrap();
    let hash = canonical
        .to_string_lossy()
        .bytes()
        .fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
        });
    let guess = Transport::with_prefix(&format!("hiu_{hash:016x}_")).unwrap();
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    let racer = {
        let (guess, stop) = (guess.clone(), stop.clone());
        std::thread::spawn(move || {
            let node = guess.node("racer").unwrap();
            let name = ServiceName::new("hiu/transitions").unwrap();
            let mut tries = 0u64;
            while !stop.load(Ordering::Relaxed) {
                tries += 1;
                let service = node
                    .service_builder(&name)
                    .publish_subscribe::<[f32]>()
                    .user_header::<TransitionBatchHeader>()
                    .open();
                if let Ok(service) = service {
                    if service.subscriber_builder().create().is_ok() {
                        return Err(tries);
                    }
                }
                std::thread::sleep(Duration::from_micros(200));
            }
            Ok(tries)
        })
    };
    let child = start_training(&run, &["--actors", "1", "--steps", "2000"]);
    finish(child, Duration::from_secs(120));
    stop.store(true, Ordering::Relaxed);
    let tries = racer
        .join()
        .unwrap()
        .expect("the racer took the learner's slot");
    assert!(tries > 100, "the racer polled only {tries} times");
    let key = run.join(hiu_shared::wire::RUN_KEY_FILE);
    let mode = std::fs::metadata(&key).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600, "{}", key.display());
    let transport = transport_of(&run);
    assert_ne!(transport.prefix(), guess.prefix());
    guess.remove_files();
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn a_squatted_service_refuses_the_start_and_hiu_clean_removes_a_killed_runs_files() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("squat");
    let transport = transport_of(&run);
    {
        // A live process that created the run's weights service with room for a second
        // publisher.
        let node = transport.node("squatter").unwrap();
        let _weights = node
            .service_builder(&ServiceName::new("hiu/weights").unwrap())
            .publish_subscribe::<[f32]>()
            .user_header::<hiu_shared::wire::PolicyWeightsHeader>()
            .max_publishers(2)
            .create()
            .unwrap();
        let child = start_training(&run, &["--actors", "1", "--steps", "2000"]);
        let stderr = finish_failing(child, Duration::from_secs(60));
        let line = format!(
            "service hiu/weights of this run (iceoryx2 prefix {}) already exists and live \
             node(s) squatter (pid {}) hold it",
            transport.prefix(),
            std::process::id()
        );
        assert!(stderr.contains(&line), "{stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
    }
    // What a killed process leaves: removed by `hiu clean`, which says so.
    let mut observer = start_observer(&run, false);
    observer.kill().unwrap();
    observer.wait().unwrap();
    assert!(transport.has_files());
    let out = hiu(&["clean"]);
    assert!(out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .find(|l| l.contains(transport.prefix()))
        .unwrap_or_else(|| panic!("{stdout}"));
    assert!(
        line.starts_with("removed ") && line.contains("hiu-observer"),
        "{line}"
    );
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
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn an_actor_takes_weights_and_a_stop_only_from_the_learners_node() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("fake-learner");
    let transport = transport_of(&run);
    std::fs::copy(
        workspace_root().join("configs/nav2d.toml"),
        run.join("config.toml"),
    )
    .unwrap();
    let mut actor = Command::new(env!("CARGO_BIN_EXE_hiu"));
    actor
        .args(["actor", "--run"])
        .arg(&run)
        .args(["--id", "5", "--seed", "1"]);
    squatted::an_actor_heeds_only_the_learners_node(&run, actor);
    assert_clean_and_remove(&transport, &run);
}
