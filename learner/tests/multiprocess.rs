//! Training with real actor processes over iceoryx2: learning, crashes, joining, malformed
//! input, isolation, and clean shared memory afterwards.

use std::collections::HashMap;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::{temp_dir, workspace_root};
use hiu_shared::wire::{env_id_bytes, TransitionBatchHeader, Transport, WIRE_FORMAT};

// Not every helper of the shared test module serves these tests.
#[allow(dead_code)]
mod common;

/// The machine has few cores: these tests take turns (the isolation test runs two trainings).
static MACHINE: Mutex<()> = Mutex::new(());

/// `hiu train` on Navigation2D into `run` with `args`, in the background.
fn start_training(run: &Path, args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_hiu"))
        .args([
            "train",
            "--config",
            "configs/nav2d.toml",
            "--quiet",
            "--run-dir",
        ])
        .arg(run)
        .args(args)
        .current_dir(workspace_root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("hiu runs")
}

fn finish(child: Child, timeout: Duration) -> String {
    let start = Instant::now();
    let mut child = child;
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let out = child.wait_with_output().unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr).to_string();
            assert!(status.success(), "hiu train failed: {stderr}");
            return stderr;
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            panic!("hiu train did not finish in {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The progress.csv columns by name.
fn progress(run: &Path) -> Vec<HashMap<String, String>> {
    table(&std::fs::read_to_string(run.join("progress.csv")).unwrap())
}

fn actors(run: &Path) -> Vec<HashMap<String, String>> {
    table(&std::fs::read_to_string(run.join("actors.csv")).unwrap())
}

/// The rows of a CSV file another process may be writing: a partial last line is skipped.
fn table(text: &str) -> Vec<HashMap<String, String>> {
    let mut lines = text.lines();
    let Some(first) = lines.next() else {
        return Vec::new();
    };
    let header: Vec<String> = first.split(',').map(String::from).collect();
    lines
        .filter(|l| l.split(',').count() == header.len())
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(String::from))
                .collect()
        })
        .collect()
}

fn num(row: &HashMap<String, String>, key: &str) -> f64 {
    row[key]
        .parse()
        .unwrap_or_else(|_| panic!("{key} = {:?}", row[key]))
}

/// Waits until the run has inserted `steps` env steps (per its latest progress row).
fn wait_for_env_steps(run: &Path, steps: f64, timeout: Duration) {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if let Ok(text) = std::fs::read_to_string(run.join("progress.csv")) {
            let reached = table(&text)
                .last()
                .and_then(|r| r["env_steps"].parse::<f64>().ok())
                .is_some_and(|s| s >= steps);
            if reached && run.join("actors.csv").exists() {
                return;
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("the run never reached {steps} env steps");
}

/// Nothing of the run's prefix is left in /dev/shm or iceoryx2's folder; removes the run.
fn assert_clean_and_remove(transport: &Transport, run: &Path) {
    assert!(
        !transport.has_files(),
        "iceoryx2 files of prefix {} remain",
        transport.prefix()
    );
    std::fs::remove_dir_all(run).unwrap();
}

fn transport_of(run: &Path) -> Transport {
    std::fs::create_dir_all(run).unwrap();
    Transport::for_run(run).unwrap()
}

#[test]
fn two_actors_learn_navigation2d_within_12000_env_steps() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("learn");
    let transport = transport_of(&run);
    let child = start_training(&run, &["--actors", "2", "--utd", "1", "--steps", "12000"]);
    finish(child, Duration::from_secs(600));
    let rows = progress(&run);
    assert_eq!(rows.len(), 121);
    let last = &rows[120];
    assert_eq!(num(last, "env_steps"), 12000.0);
    // Reaching a threshold: some 10 consecutive evaluations average above it (the actors make
    // the run non-deterministic, and composable returns oscillate between evaluations).
    let best_mean_of_10 = |key: &str| {
        let v: Vec<f64> = rows.iter().map(|r| num(r, key)).collect();
        v.windows(10)
            .map(|w| w.iter().sum::<f64>() / 10.0)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let (compound, x, y) = (
        best_mean_of_10("return_compound"),
        best_mean_of_10("return_task_0"),
        best_mean_of_10("return_task_1"),
    );
    println!("best mean of 10 evaluations: compound {compound:.1}, x {x:.1}, y {y:.1}");
    assert!(compound >= -195.0, "compound {compound}");
    assert!(x >= -140.0 && y >= -140.0, "x {x}, y {y}");
    // utd 1: gradient steps track inserted transitions within the tolerance.
    let grad = num(last, "grad_steps");
    assert!((11000.0..=12000.0).contains(&grad), "grad steps {grad}");
    assert_eq!(num(last, "batches_missing"), 0.0);
    assert_eq!(num(last, "batches_rejected"), 0.0);
    assert!(num(last, "policy_lag_max") >= 0.0);
    let a = actors(&run);
    assert_eq!(a.len(), 2);
    let received: f64 = a.iter().map(|r| num(r, "batches_received")).sum();
    assert!(received >= 12000.0 / 32.0);
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn a_killed_actor_is_restarted_and_nothing_is_lost() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("kill");
    let transport = transport_of(&run);
    let child = start_training(&run, &["--actors", "2", "--steps", "6000"]);
    wait_for_env_steps(&run, 1000.0, Duration::from_secs(120));
    let victim = actors(&run)
        .into_iter()
        .find(|r| r["actor_id"] == "0")
        .expect("actor 0 has sent batches");
    let pid: i32 = victim["pid"].parse().unwrap();
    assert!(Command::new("kill")
        .args(["-9", &pid.to_string()])
        .status()
        .unwrap()
        .success());
    finish(child, Duration::from_secs(300));

    let rows = progress(&run);
    let last = rows.last().unwrap();
    assert_eq!(num(last, "env_steps"), 6000.0);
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
    // Every batch an actor that stopped cleanly sent was received: its own count (in its log)
    // equals the learner's, and none is missing.
    let logs = std::fs::read_to_string(run.join("actors/actor-0.log")).unwrap()
        + &std::fs::read_to_string(run.join("actors/actor-1.log")).unwrap();
    for row in a.iter().filter(|r| r["state"] == "stopped") {
        let sent = logs
            .lines()
            .find(|l| l.contains(&format!("(pid {}) stopped", row["pid"])))
            .unwrap_or_else(|| panic!("no stop line for pid {}: {logs}", row["pid"]));
        let n: f64 = sent
            .split("sent ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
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
    let child = start_training(&run, &["--actors", "1", "--steps", "8000"]);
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
    std::thread::sleep(Duration::from_secs(3));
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
    sigterm(&foreign);
    let foreign_out = foreign.wait_with_output().unwrap();
    assert!(foreign_out.status.success());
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
    let child = start_training(&run, &["--actors", "1", "--steps", "4000"]);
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
    assert_eq!(num(last, "env_steps"), 4000.0, "training went on");
    assert_eq!(num(last, "batches_rejected"), 3.0);
    assert_eq!(num(last, "transitions_rejected"), 12.0);
    let a = actors(&run);
    let foreign = a.iter().find(|r| r["actor_id"] == "99").unwrap();
    assert_eq!(num(foreign, "batches_received"), 1.0);
    assert_eq!(num(foreign, "batches_rejected"), 3.0);
    assert_eq!(num(foreign, "batches_missing"), 0.0);
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    for expected in [
        "rejected batch 0 of actor 99 (pid 1): wire format 7, expected 1",
        "rejected batch 1 of actor 99 (pid 1): record 1: reward[0] is NaN or infinite",
        "rejected batch 2 of actor 99 (pid 1): header says 4 records of 13 values, the payload has 39 values",
    ] {
        assert!(log.contains(expected), "missing {expected:?} in\n{log}");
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
    let rows = progress(&run);
    assert_eq!(rows.len(), 41, "one row per iteration, none duplicated");
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(num(row, "iteration"), i as f64);
    }
    assert_eq!(num(&rows[40], "env_steps"), 4000.0);
    assert_clean_and_remove(&transport, &run);
}
