//! A user's own Gymnasium env as docs/usage.md ("Your own env") brings one in: the worked
//! example `configs/gym_pusher.toml` (Gymnasium's Pusher-v5, its tasks file beside the config),
//! started from a folder outside the repository, and `hiu eval` of the finished run by its
//! Python evaluator.

use std::path::Path;

use common::{hiu_in, python, temp_dir, workspace_root};
use run_tables::{table, table_returns};

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::run_tables;

#[test]
fn the_pusher_example_trains_from_outside_the_repository_and_hiu_eval_repeats_its_last_row() {
    // The config's actors run the repository's .venv, which the test set-up makes.
    python();
    let outside = temp_dir("own-env");
    std::fs::create_dir_all(&outside).unwrap();
    let config = workspace_root().join("configs/gym_pusher.toml");
    let config = config.to_str().unwrap();
    let args = [
        "train",
        "--quiet",
        "--steps",
        "1000",
        "--run-dir",
        "run",
        "--config",
        config,
    ];
    let out = hiu_in(&outside, &args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let run = outside.join("run");
    // The actors ran in the config's folder, which the run's config records for a resume.
    let resolved = std::fs::read_to_string(run.join("config.toml")).unwrap();
    let configs = workspace_root().join("configs");
    let workdir = format!("workdir = {:?}", configs.to_str().unwrap());
    assert!(resolved.contains(&workdir), "{resolved}");
    let rows = table(&run.join("progress.csv"));
    assert_eq!(rows.len(), 2, "iterations 0 and 1");
    let final_csv = std::fs::read_to_string(run.join("final_eval_episodes.csv")).unwrap();
    assert_eq!(
        final_csv.lines().count(),
        301,
        "a header and 3 x 100 episodes"
    );

    // The last iteration's checkpoint on the default 10 episodes per task, by a new
    // evaluator: the last row's scores, which the run's evaluator measured on the same starts.
    let checkpoint = "run/checkpoints/iter-000001";
    let out = hiu_in(&outside, &["eval", "run", "--checkpoint", checkpoint]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("evaluating on the run's evaluator (pid "),
        "{stderr}"
    );
    let by_row: Vec<String> = ["return_compound", "return_reach", "return_push"]
        .iter()
        .map(|c| format!("{:.3}", rows[1][*c].parse::<f64>().unwrap()))
        .collect();
    assert_eq!(table_returns(&String::from_utf8_lossy(&out.stdout)), by_row);
    std::fs::remove_dir_all(&outside).unwrap();
}

/// `configs/gym_pusher.toml` with `edits` (from, to) applied, written to `dir`/`name`, its
/// command run where the example's files are (`actors.workdir`).
fn edited_example(dir: &Path, name: &str, edits: &[(&str, &str)]) -> String {
    let example =
        std::fs::read_to_string(workspace_root().join("configs/gym_pusher.toml")).unwrap();
    let configs = workspace_root().join("configs");
    let workdir = format!("[actors]\nworkdir = {:?}\n", configs.to_str().unwrap());
    let mut text = example.replace("[actors]\n", &workdir);
    for (from, to) in edits {
        assert!(text.contains(from), "{from}");
        text = text.replace(from, to);
    }
    std::fs::write(dir.join(name), text).unwrap();
    name.to_string()
}

/// `hiu train` of config `name` in `dir` into `dir/run`, which must fail: its stderr, and the
/// seconds it took.
fn failed_training(dir: &Path, name: &str, more: &[&str]) -> (String, f64) {
    let start = std::time::Instant::now();
    let args = [
        &["train", "--quiet", "--run-dir", "run", "--config", name][..],
        more,
    ]
    .concat();
    let out = hiu_in(dir, &args);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "{stderr}");
    (stderr, start.elapsed().as_secs_f64())
}

#[test]
fn an_env_whose_action_box_or_task_names_are_not_the_configs_stops_the_run_at_once() {
    python();
    let outside = temp_dir("own-env-mismatch");
    std::fs::create_dir_all(&outside).unwrap();
    // A narrower box than Pusher-v5's: the actors and the evaluator refuse to start.
    let high = "action_high = [2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0]";
    let narrow = "action_high = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]";
    let config = edited_example(&outside, "narrow.toml", &[(high, narrow)]);
    let (stderr, seconds) = failed_training(&outside, &config, &["--no-respawn"]);
    let said = "env gymnasium:Pusher-v5 has action_high [2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0], the \
                run's config says [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]";
    assert!(stderr.contains(said), "{stderr}");
    // Training to its end would take minutes (3e4 env steps); the refusal, seconds (10 s
    // quiet, 40 s beside other runs).
    assert!(seconds < 120.0, "took {seconds} s");
    // Task names other than the tasks file's: the actors' batches fit the learner, but the
    // evaluator refuses to start; after the same failure twice it is not restarted, and the
    // run stops then, not at the end of its training.
    let tasks = "tasks = [\"reach\", \"push\", \"compound\"]";
    let renamed = "tasks = [\"near\", \"push\", \"compound\"]";
    let config = edited_example(&outside, "renamed.toml", &[(tasks, renamed)]);
    std::fs::remove_dir_all(outside.join("run")).unwrap();
    let (stderr, seconds) = failed_training(&outside, &config, &[]);
    let stops = "the evaluator is not running and cannot be restarted (actors.max_restarts): \
                 the evaluator (pid ";
    assert!(
        stderr.contains(stops) && stderr.contains("tasks reach push compound"),
        "{stderr}"
    );
    let hint = "a restart cannot mend a start-up fault: correct [actors] or [env] in";
    assert!(stderr.contains(hint), "{stderr}");
    assert!(
        stderr.lines().count() == 1 && seconds < 120.0,
        "{seconds} s: {stderr}"
    );
    let log = std::fs::read_to_string(outside.join("run/train.log")).unwrap();
    assert!(
        log.contains("not restarted (it failed the same way at its last start"),
        "{log}"
    );
    std::fs::remove_dir_all(&outside).unwrap();
}

#[test]
fn a_config_whose_command_cannot_be_found_is_refused_before_a_run_folder_is_made() {
    let outside = temp_dir("own-env-moved");
    std::fs::create_dir_all(&outside).unwrap();
    // The example copied away from the repository: its ../.venv is not there.
    let example = workspace_root().join("configs/gym_pusher.toml");
    std::fs::copy(example, outside.join("moved.toml")).unwrap();
    let (stderr, _) = failed_training(&outside, "moved.toml", &[]);
    let program = outside.join("../.venv/bin/python");
    let said = format!(
        "error: actors.command = [\"../.venv/bin/python\", ...]: no program {} (a relative path",
        program.display()
    );
    assert!(
        stderr.starts_with(&said) && stderr.lines().count() == 1,
        "{stderr}"
    );
    let config = edited_example(&outside, "nowhere.toml", &[("/configs\"", "/nowhere\"")]);
    let (stderr, _) = failed_training(&outside, &config, &[]);
    assert!(stderr.contains("actors.workdir = ") && stderr.contains("nowhere\": no such folder"));
    assert!(!outside.join("run").exists(), "no run folder");
    std::fs::remove_dir_all(&outside).unwrap();
}
