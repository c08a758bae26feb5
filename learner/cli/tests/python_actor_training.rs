//! Python actor processes feeding a Rust learner over shared memory: two learn Navigation2D,
//! one feeds navigation2d-4, free-running ones stop cleanly at the run's end, and Python actors
//! and a Python evaluator train an external env (a killed evaluator loses no row, one that
//! fails the final evaluation costs only that).
//!
//! The Python side lives in a virtual environment: `HIU_PYTHON` names its interpreter, else
//! `<workspace>/.venv/bin/python`, which `bash .ci/setup-python` creates.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::{actor_runs, python_actors, run_tables};

use std::time::Duration;

use actor_runs::{assert_clean_and_remove, finish, sent_batches, transport_of, MACHINE};
use common::temp_dir;
use python_actors::{start_training, start_training_on, training, TrainedOn};
use run_tables::{
    assert_navigation2d_learned, assert_nothing_refused, kill_evaluator_after, num, table,
};

#[test]
fn two_python_actors_learn_navigation2d_within_12000_env_steps() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-learn");
    let transport = transport_of(&run);
    finish(
        start_training(&run, 2, &["--utd", "1", "--steps", "12000"]),
        Duration::from_secs(600),
    );
    // The checks of tests/multiprocess_learning.rs (Rust actors).
    assert_navigation2d_learned(&run);
    let actors = table(&run.join("actors.csv"));
    assert_eq!(actors.len(), 2, "{actors:?}");
    for row in &actors {
        assert_eq!(row["env"], "navigation2d");
        assert_eq!(row["state"], "stopped", "{row:?}");
        // Every batch was taken with weights at most a few broadcasts old.
        assert!(num(row, "policy_lag_max") <= 10.0, "{row:?}");
        let log =
            std::fs::read_to_string(run.join(format!("actors/actor-{}.log", row["actor_id"])))
                .unwrap();
        let (sent, acknowledged) = sent_batches(&log, &row["pid"]);
        assert!(acknowledged, "{log}");
        assert_eq!(num(row, "batches_received"), sent, "{log}");
    }
    assert_clean_and_remove(&transport, &run);
}

/// K = 4 from Python: the port of navigation2d-4 at the run's compound goal feeds five
/// rewards and done flags per transition, none refused.
#[test]
fn a_python_actor_feeds_navigation2d_4() {
    let run = temp_dir("python-nav4");
    let on = TrainedOn {
        port: "hiu_actor.envs:Navigation2D4",
        base: "nav2d_4.toml",
        env_lines: "",
        final_eval_lines: "final_episodes = 0",
        python_path: None,
    };
    let child = training(&run, &on, 1, &["--steps", "300"]).spawn().unwrap();
    finish(child, Duration::from_secs(120));
    let rows = table(&run.join("progress.csv"));
    assert_eq!(rows.len(), 4);
    let last = &rows[3];
    assert_nothing_refused(last);
    let actors = table(&run.join("actors.csv"));
    assert!(
        actors.iter().all(|a| a["env"] == "navigation2d-4"),
        "{actors:?}"
    );
    std::fs::remove_dir_all(&run).unwrap();
}

/// Free-running Python actors (`--utd 0`) stream until the very end: a batch sent as the
/// learner's subscriber goes away ends the actor's run like the Rust actor's (no `SendError`
/// traceback), and every actor is counted as stopped, not died.
#[test]
fn free_running_python_actors_stop_cleanly_at_the_end_of_a_run() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-free");
    let transport = transport_of(&run);
    finish(
        start_training(&run, 2, &["--utd", "0", "--steps", "3000"]),
        Duration::from_secs(300),
    );
    let actors = table(&run.join("actors.csv"));
    assert_eq!(actors.len(), 2, "{actors:?}");
    for row in &actors {
        assert_eq!(row["state"], "stopped", "{row:?}");
        let log =
            std::fs::read_to_string(run.join(format!("actors/actor-{}.log", row["actor_id"])))
                .unwrap();
        assert!(
            !log.contains("Traceback") && !log.contains("SendError"),
            "{log}"
        );
        assert!(log.contains(") stopped ("), "{log}");
    }
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn python_actors_and_a_python_evaluator_train_an_external_env_and_a_killed_evaluator_loses_no_row()
{
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-external");
    let transport = transport_of(&run);
    let spec =
        "external = true\nobs_dim = 2\naction_low = [-1.0, -1.0]\naction_high = [1.0, 1.0]\n\
                tasks = [\"x\", \"y\", \"compound\"]\nhorizon = 30\n";
    let child = start_training_on(&run, spec, 2, &["--steps", "4000"]);
    let victim = kill_evaluator_after(&run, 3, Duration::from_secs(120));
    finish(child, Duration::from_secs(300));
    let rows = table(&run.join("progress.csv"));
    let iterations: Vec<f64> = rows.iter().map(|r| num(r, "iteration")).collect();
    assert_eq!(iterations, (0..=40).map(f64::from).collect::<Vec<_>>());
    for row in &rows {
        // Navigation2D's returns over 30 steps lie in [-30 * 20, 0].
        for task in ["return_compound", "return_x", "return_y"] {
            assert!((-600.0..=0.0).contains(&num(row, task)), "{row:?}");
        }
    }
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    assert!(
        log.contains(&format!(
            "the evaluator (pid {victim}) was killed by signal 9: restarting"
        )),
        "{log}"
    );
    let evaluator = std::fs::read_to_string(run.join("actors/evaluator.log")).unwrap();
    assert!(
        evaluator.contains("iteration 40, 3 episodes per task: "),
        "{evaluator}"
    );
    // The final evaluation (100 episodes per task in configs/nav2d.toml), by the evaluator too.
    assert!(
        evaluator.contains("iteration 40, 100 episodes per task: "),
        "{evaluator}"
    );
    let episodes = table(&run.join("final_eval_episodes.csv"));
    assert_eq!(episodes.len(), 300, "3 tasks x 100 episodes");
    for row in &episodes {
        assert_eq!(num(row, "steps"), 30.0, "{row:?}");
        assert!((-600.0..=0.0).contains(&num(row, "return")), "{row:?}");
    }
    let final_table = std::fs::read_to_string(run.join("final_eval.txt")).unwrap();
    assert!(final_table.contains("| 100 |"), "{final_table}");
    assert_clean_and_remove(&transport, &run);
}

/// A test double for an evaluator whose env fails: Navigation2D that, in the evaluator, raises
/// on any start beyond the first three of an evaluation (the per-iteration evaluations run
/// three, the final one six), so that the evaluator fails on every final request.
const FAILS_ON_THE_FINAL_EVALUATION: &str = r#"
import sys

from hiu_actor.envs import Navigation2D


class FailsOnTheFinalEvaluation(Navigation2D):
    first_seed = None

    def reset(self, seed):
        if "--evaluate" in sys.argv:
            first = FailsOnTheFinalEvaluation.first_seed
            if first is None:
                FailsOnTheFinalEvaluation.first_seed = first = seed
            if (seed - first) % (1 << 64) >= 3:
                raise RuntimeError("this test's env has no start beyond the third")
        return super().reset(seed)
"#;

#[test]
fn an_evaluator_that_fails_the_final_evaluation_costs_only_the_final_evaluation() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-final-fails");
    let transport = transport_of(&run);
    let module_dir = run.with_extension("python");
    std::fs::create_dir_all(&module_dir).unwrap();
    std::fs::write(
        module_dir.join("failing_final.py"),
        FAILS_ON_THE_FINAL_EVALUATION,
    )
    .unwrap();
    let on = TrainedOn {
        port: "failing_final:FailsOnTheFinalEvaluation",
        base: "nav2d.toml",
        env_lines: "external = true\nobs_dim = 2\naction_low = [-1.0, -1.0]\n\
                    action_high = [1.0, 1.0]\ntasks = [\"x\", \"y\", \"compound\"]\nhorizon = 30\n",
        // Six episodes: the learner waits 4 s per 3 (eval.episodes), 8 s in all. The same 4 s
        // bound the wait for the run's last rows, which a slow evaluator start takes from.
        final_eval_lines: "final_episodes = 6\ntimeout_s = 4.0",
        python_path: Some(&module_dir),
    };
    let child = training(&run, &on, 1, &["--steps", "1000"])
        .spawn()
        .expect("hiu runs");
    finish(child, Duration::from_secs(300));
    let rows = table(&run.join("progress.csv"));
    let iterations: Vec<f64> = rows.iter().map(|r| num(r, "iteration")).collect();
    assert_eq!(iterations, (0..=10).map(f64::from).collect::<Vec<_>>());
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    assert!(
        log.contains("final evaluation: asked the evaluator for 6 episodes per task"),
        "{log}"
    );
    // The restart fails the request again, the same way: not restarted once more, and the
    // wait ends then (or at its 8 s, on a machine slow enough to start the evaluator late).
    assert!(
        log.contains(") exited with code 1: restarting in 250 ms (1 of 5 restarts)"),
        "{log}"
    );
    assert!(
        log.contains("no final evaluation: the evaluator is not running and cannot be restarted")
            || log.contains("no final evaluation: the evaluator sent none within 8 s"),
        "{log}"
    );
    let evaluator = std::fs::read_to_string(run.join("actors/evaluator.log")).unwrap();
    assert!(
        evaluator.contains("no start beyond the third"),
        "{evaluator}"
    );
    assert!(!run.join("final_eval.txt").exists());
    assert!(!run.join("final_eval_episodes.csv").exists());
    std::fs::remove_dir_all(&module_dir).unwrap();
    assert_clean_and_remove(&transport, &run);
}
