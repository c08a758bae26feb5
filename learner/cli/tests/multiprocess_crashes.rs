//! Rust actor processes and their learner killed or stopped: a killed actor is restarted and
//! nothing is lost, SIGTERM stops the actors at a checkpoint and a resume finishes the run, a
//! second learner on a live run is refused, and a resume right after `kill -9` of the learner
//! sees its actors off.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::{actor_runs, nav2d_runs, run_tables, waiting};

use std::process::{Command, Stdio};
use std::time::Duration;

use actor_runs::{assert_clean_and_remove, finish, sent_batches, transport_of, MACHINE};
use common::{temp_dir, workspace_root};
use nav2d_runs::{
    actors, contiguous_rows, number_after, progress, signal, start_training, wait_for_log_line,
    wait_for_path,
};
use run_tables::{num, wait_for_env_steps, wait_for_live_actors, wait_for_successor};
use waiting::wait_until;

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
        let (sent, acknowledged) = sent_batches(&logs, &row["pid"]);
        assert!(acknowledged, "{logs}");
        assert_eq!(
            num(row, "batches_received") + num(row, "batches_rejected"),
            sent,
            "{logs}"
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
