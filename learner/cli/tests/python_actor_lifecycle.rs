//! Python actor processes of a run and their learner, as processes: one joins by hand, hands in
//! its batches on SIGTERM and one of a wrong spec is refused; a killed one is restarted and
//! nothing is lost; one exits when its learner is killed; and one takes weights and a stop only
//! from the learner's node.
//!
//! The Python side lives in a virtual environment: `HIU_PYTHON` names its interpreter, else
//! `<workspace>/.venv/bin/python`, which `bash .ci/setup-python` creates.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::{actor_runs, python_actors, run_tables, squatted};

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use actor_runs::{assert_clean_and_remove, finish, sent_batches, transport_of, MACHINE};
use common::{python, temp_dir, workspace_root};
use python_actors::{start_training, NAV2D_PORT};
use run_tables::{num, table, wait_for_env_steps, wait_for_live_actors, wait_for_successor};

/// `python -m hiu_actor --run RUN ARGS` joined by hand, in the background (stdout and stderr
/// piped).
fn join(run: &Path, args: &[&str]) -> Child {
    Command::new(python())
        .args(["-m", "hiu_actor", "--run"])
        .arg(run)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// `kill -TERM`, which must succeed.
fn sigterm(c: &Child) {
    assert!(Command::new("kill")
        .args(["-TERM", &c.id().to_string()])
        .status()
        .unwrap()
        .success())
}

/// Waits until both joined actors are streaming: the learner has counted batches of actor 7
/// received and of actor 8 rejected.
fn wait_until_7_and_8_stream(run: &Path) {
    let start = Instant::now();
    loop {
        let actors = table(&run.join("actors.csv"));
        let counted = |id: &str, column: &str| {
            actors
                .iter()
                .any(|r| r["actor_id"] == id && num(r, column) > 0.0)
        };
        if counted("7", "batches_received") && counted("8", "batches_rejected") {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the joined actors never streamed: {actors:?}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// After the run: actor 7 had every batch it `sent` received, actor 8 was refused for its
/// spec, in one log line naming both.
fn assert_7_delivered_and_8_was_refused(run: &Path, sent: f64) {
    let actors = table(&run.join("actors.csv"));
    let seven = actors
        .iter()
        .find(|r| r["actor_id"] == "7")
        .expect("actor 7 counted");
    // Everything it sent before SIGTERM arrived: none lost, none rejected.
    assert_eq!(num(seven, "batches_received"), sent, "{seven:?}");
    assert_eq!(num(seven, "batches_missing"), 0.0);
    assert_eq!(num(seven, "batches_rejected"), 0.0);
    let eight = actors
        .iter()
        .find(|r| r["actor_id"] == "8")
        .expect("actor 8 counted");
    assert_eq!(eight["spec_mismatch"], "true");
    assert_eq!(num(eight, "batches_received"), 0.0);
    assert!(num(eight, "batches_rejected") > 0.0);
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    let mismatches: Vec<&str> = log.lines().filter(|l| l.contains("differs")).collect();
    assert_eq!(mismatches.len(), 1, "{log}");
    assert!(mismatches[0].contains("actor 8"), "{}", mismatches[0]);
    assert!(
        mismatches[0].contains("gymnasium:Reacher-v5 (obs 10, actions 2, tasks 3)"),
        "{}",
        mismatches[0]
    );
    assert!(
        mismatches[0].contains("navigation2d (obs 2, actions 2, tasks 3)"),
        "{}",
        mismatches[0]
    );
}

#[test]
fn a_python_actor_joins_by_hand_hands_in_its_batches_on_sigterm_and_a_wrong_spec_is_rejected() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-join");
    let transport = transport_of(&run);
    // A budget no machine finishes before the joined actors are done: the test stops the run
    // itself (SIGTERM).
    let child = start_training(&run, 1, &["--steps", "1000000"]);
    wait_for_env_steps(&run, 500.0, Duration::from_secs(120));
    let joined = join(&run, &["--env", NAV2D_PORT, "--id", "7", "--seed", "5"]);
    // Gymnasium's MuJoCo Reacher through the built-in tasks: 10 observations, not the run's 2.
    let foreign = join(&run, &["--env", "gymnasium:Reacher-v5", "--id", "8"]);
    // Both are streaming (the learner has counted batches of each) before they are stopped.
    wait_until_7_and_8_stream(&run);
    sigterm(&joined);
    let joined_pid = joined.id().to_string();
    let out = joined.wait_with_output().unwrap();
    let joined_log = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{joined_log}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        joined_log.contains("stopped (termination signal)"),
        "{joined_log}"
    );
    let (sent, acknowledged) = sent_batches(&joined_log, &joined_pid);
    assert!(acknowledged, "{joined_log}");
    assert!(sent > 0.0, "{joined_log}");
    // Told by its ack, the actor of another env exits by itself with the learner's reason.
    let out = foreign.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("actor 8: the learner refuses this actor's batches"),
        "{err}"
    );
    sigterm(&child);
    finish(child, Duration::from_secs(60));
    assert_7_delivered_and_8_was_refused(&run, sent);
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn a_killed_python_actor_is_restarted_and_nothing_is_lost() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-kill");
    let transport = transport_of(&run);
    // Enough steps after the kill for a Python successor to start on a fast machine.
    let child = start_training(&run, 2, &["--steps", "12000"]);
    wait_for_env_steps(&run, 1000.0, Duration::from_secs(120));
    let victim = wait_for_live_actors(&run, 2, Duration::from_secs(60))
        .into_iter()
        .find(|r| r["actor_id"] == "0")
        .expect("actor 0 has sent batches");
    let pid = victim["pid"].clone();
    assert!(Command::new("kill")
        .args(["-9", &pid])
        .status()
        .unwrap()
        .success());
    wait_for_successor(&run, "0", &pid, Duration::from_secs(60));
    finish(child, Duration::from_secs(300));

    let rows = table(&run.join("progress.csv"));
    let last = rows.last().unwrap();
    assert_eq!(num(last, "env_steps"), 12000.0);
    assert!(num(last, "actor_restarts") >= 1.0);
    assert_eq!(num(last, "batches_missing"), 0.0);
    let actors = table(&run.join("actors.csv"));
    let killed = actors.iter().find(|r| r["pid"] == pid).unwrap();
    assert_eq!(killed["state"], "died");
    assert!(
        actors
            .iter()
            .any(|r| r["actor_id"] == "0" && r["pid"] != pid && num(r, "batches_received") > 0.0),
        "actor 0 was not restarted: {actors:?}"
    );
    // Every actor that stopped cleanly had all its batches received.
    let logs = std::fs::read_to_string(run.join("actors/actor-0.log")).unwrap()
        + &std::fs::read_to_string(run.join("actors/actor-1.log")).unwrap();
    for row in actors.iter().filter(|r| r["state"] == "stopped") {
        let (sent, acknowledged) = sent_batches(&logs, &row["pid"]);
        assert!(acknowledged, "{logs}");
        assert_eq!(
            num(row, "batches_received") + num(row, "batches_rejected"),
            sent
        );
        assert_eq!(num(row, "batches_missing"), 0.0);
    }
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn a_python_actor_exits_when_the_learner_is_killed() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-orphan");
    let transport = transport_of(&run);
    let mut child = start_training(&run, 1, &["--steps", "20000"]);
    wait_for_env_steps(&run, 500.0, Duration::from_secs(120));
    // Its row, read before the learner dies: the learner lists an actor within 100 ms of its
    // first batch, and killed sooner it leaves a table without it (the CI failure this pins).
    let pid = wait_for_live_actors(&run, 1, Duration::from_secs(60))[0]["pid"].clone();
    child.kill().unwrap();
    child.wait().unwrap();
    let log_path = run.join("actors/actor-0.log");
    let start = Instant::now();
    let log = loop {
        let log = std::fs::read_to_string(&log_path).unwrap();
        if log.contains("stopped (the learner is gone)") {
            break log;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the actor did not notice: {log}"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    // And the process is gone (or a zombie waiting for whoever adopted it).
    let stat = Path::new("/proc").join(&pid).join("stat");
    let start = Instant::now();
    while std::fs::read_to_string(&stat).is_ok_and(|s| !s.contains(") Z ")) {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "actor {pid} still runs after: {log}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // What the killed learner left is removed as the next run on the folder would.
    std::thread::sleep(Duration::from_millis(500));
    transport.remove_dead_nodes();
    transport.remove_files();
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn a_python_actor_takes_weights_and_a_stop_only_from_the_learners_node() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-fake-learner");
    let transport = transport_of(&run);
    std::fs::copy(
        workspace_root().join("configs/nav2d.toml"),
        run.join("config.toml"),
    )
    .unwrap();
    let mut actor = Command::new(python());
    actor
        .args(["-m", "hiu_actor", "--run"])
        .arg(&run)
        .args(["--env", NAV2D_PORT, "--id", "5", "--seed", "1"]);
    squatted::an_actor_heeds_only_the_learners_node(&run, actor);
    assert_clean_and_remove(&transport, &run);
}
