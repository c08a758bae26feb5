//! The watchdogs of a run with Rust actor processes: a stalled run and a run left without
//! actors stop with an error, and an actor program that cannot start shows why and stops the
//! run instead of being restarted forever.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::{actor_runs, nav2d_runs, run_tables, waiting};

use std::process::{Command, Stdio};
use std::time::Duration;

use actor_runs::{assert_clean_and_remove, finish_failing, transport_of, MACHINE};
use common::temp_dir;
use nav2d_runs::{
    nav2d_config_with, signal, start_training, start_training_with, wait_for_log_line,
};
use run_tables::{wait_for_env_steps, wait_for_live_actors};
use waiting::output_within;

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
