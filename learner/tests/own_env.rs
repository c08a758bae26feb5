//! A user's own Gymnasium env as docs/usage.md ("Your own env") brings one in: the worked
//! example `configs/gym_pusher.toml` (Gymnasium's Pusher-v5, its tasks file beside the config),
//! started from a folder outside the repository, and `hiu eval` of the finished run by its
//! Python evaluator.

use std::process::{Command, Output};

use common::{python, temp_dir, workspace_root};
use run_tables::{table, table_returns};

#[allow(dead_code)]
mod common;
#[allow(dead_code)]
#[path = "common/run_tables.rs"]
mod run_tables;
#[allow(dead_code)]
#[path = "common/waiting.rs"]
mod waiting;

/// `hiu args` run in `dir`.
fn hiu_in(dir: &std::path::Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hiu"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("hiu runs")
}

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

#[test]
fn an_env_whose_action_box_is_not_the_configs_stops_the_run_at_once_saying_why() {
    python();
    let outside = temp_dir("own-env-box");
    std::fs::create_dir_all(&outside).unwrap();
    // The example with a narrower box than Pusher-v5's, run where the example's files are.
    let example =
        std::fs::read_to_string(workspace_root().join("configs/gym_pusher.toml")).unwrap();
    let configs = workspace_root().join("configs");
    let narrow = example
        .replace(
            "action_high = [2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0]",
            "action_high = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]",
        )
        .replace(
            "[actors]\n",
            &format!("[actors]\nworkdir = {:?}\n", configs.to_str().unwrap()),
        );
    assert_ne!(narrow, example);
    std::fs::write(outside.join("narrow.toml"), narrow).unwrap();
    let start = std::time::Instant::now();
    let args = [
        "train",
        "--quiet",
        "--no-respawn",
        "--run-dir",
        "run",
        "--config",
        "narrow.toml",
    ];
    let out = hiu_in(&outside, &args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    let said = "env gymnasium:Pusher-v5 has action_high [2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0], the \
                run's config says [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]";
    assert!(stderr.contains(said), "{stderr}");
    assert!(start.elapsed().as_secs() < 30, "took {:?}", start.elapsed());
    std::fs::remove_dir_all(&outside).unwrap();
}
