//! `hiu eval` and `hiu rollout` of a finished run: the evaluation reproduces its last row and
//! its final evaluation, episode by episode; a rollout records an episode and draws it.

// Not every helper of the shared test module serves these tests.
// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::train_nav;

use std::path::Path;

use common::{hiu, temp_dir};
use train_nav::train_nav;

#[test]
fn rollout_records_an_episode_and_draws_it() {
    let dir = temp_dir("rollout");
    let run = dir.join("run");
    train_nav(&run, &["--steps", "200"]);
    let (csv, png) = (dir.join("episode.csv"), dir.join("episode.png"));
    let out = hiu(&[
        "rollout",
        "--config",
        "configs/nav2d.toml",
        "--policy",
        run.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with(
        "step,effector_x,effector_y,object_x,object_y,goal_x,goal_y,action_0,action_1,reward_x"
    ));
    assert_eq!(lines.len(), 1 + 30, "the evaluation horizon, done ignored");
    // The recorded compound rewards are the env's for the recorded states and actions.
    let cells: Vec<f64> = lines[1]
        .split(',')
        .map(|c| c.parse().unwrap_or(f64::NAN))
        .collect();
    let tasks = hiu_envs::NavTasks::paper();
    let expected: Vec<f64> = tasks
        .rewards([cells[1], cells[2]], [cells[7], cells[8]])
        .collect();
    assert!(
        (cells[11] - expected[2]).abs() < 1e-4,
        "{} vs {}",
        cells[11],
        expected[2]
    );
    let picture = image::open(&png).unwrap().to_rgb8();
    assert_eq!(picture.dimensions(), (800, 800));
    let drawn = picture.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(
        drawn > 500,
        "only {drawn} non-white pixels: the picture is (nearly) blank"
    );
    assert!(
        picture.pixels().any(|p| p.0 == [0, 255, 0]),
        "the goal (green) is missing"
    );
    assert!(
        picture.pixels().any(|p| p.0 == [0, 0, 255]),
        "the trajectory (blue) is missing"
    );

    // A run of another env is refused by name.
    let out = hiu(&[
        "rollout",
        "--config",
        "configs/reacher.toml",
        "--policy",
        run.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&out.stderr)
        .contains("trained on navigation2d, the config is for reacher"));
    // Random actions need no run, and work on the robot envs too.
    let out = hiu(&[
        "rollout",
        "--config",
        "configs/pusher.toml",
        "--seed",
        "3",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(&csv).unwrap().lines().count(),
        1 + 1000
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The returns per task of the run's last progress.csv row.
fn last_returns(run: &Path) -> [(&'static str, f64); 3] {
    let csv = std::fs::read_to_string(run.join("progress.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let last: Vec<f64> = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|c| c.parse().unwrap_or(f64::NAN))
        .collect();
    let column = |name: &str| last[header.iter().position(|&c| c == name).unwrap()];
    [
        ("compound", column("return_compound")),
        ("x", column("return_x")),
        ("y", column("return_y")),
    ]
}

/// `hiu eval RUN` prints the run's last evaluation row (run `algo`), and beside it what doing
/// nothing scores; returns the table.
fn assert_eval_prints_the_last_row(run: &Path, algo: &str) -> String {
    let expected = last_returns(run);
    let out = hiu(&["eval", run.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout).to_string();
    for (task, value) in expected {
        let row = table
            .lines()
            .find(|l| l.starts_with(&format!("| {task} |")))
            .unwrap_or_else(|| panic!("{table}"));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let mean: f64 = cells[3].parse().unwrap();
        assert!(
            (mean - value).abs() < 1e-3,
            "{algo} {task}: eval {mean} vs progress.csv {value}\n{table}"
        );
        // | task | policy | mean return | std | mean length | success | capture | captured
        // | episodes |: Navigation2D runs its whole horizon.
        assert_eq!((cells[5], cells[9]), ("30.0", "3"), "{table}");
        // Beside it, what doing nothing scores on the same three starts.
        let zero = format!("| {task} | zero action |");
        let zero_row = table.lines().find(|l| l.starts_with(&zero));
        assert!(zero_row.is_some_and(|l| l.ends_with("| 3 |")), "{table}");
    }
    table
}

/// More episodes are a different (larger) sample, and each one is a row of the CSV whose
/// returns average to the table's.
fn assert_more_episodes_are_the_csvs_rows(run: &Path) {
    let rows = run.join("episodes.csv");
    let out = hiu(&[
        "eval",
        run.to_str().unwrap(),
        "--episodes",
        "5",
        "--episodes-csv",
        rows.to_str().unwrap(),
    ]);
    let five = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(five.contains("| 5 |"), "{five}");
    let rows = std::fs::read_to_string(&rows).unwrap();
    let mut lines = rows.lines();
    assert_eq!(
        lines.next(),
        Some(
            "task,episode,seed,steps,return,success,gate_open_steps,first_gate_open_step,\
             object_moved_m,object_to_effector_m,object_to_arm_m,object_to_goal_m,outcome"
        )
    );
    let cells: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(cells.len(), 3 * 5);
    for task in ["compound", "x", "y"] {
        let returns: Vec<f64> = cells
            .iter()
            .filter(|c| c[0] == task)
            .map(|c| c[4].parse().unwrap())
            .collect();
        assert_eq!(returns.len(), 5);
        let mean = returns.iter().sum::<f64>() / 5.0;
        let row = five
            .lines()
            .find(|l| l.starts_with(&format!("| {task} |")))
            .unwrap();
        let table_mean: f64 = row
            .split('|')
            .map(str::trim)
            .nth(3)
            .unwrap()
            .parse()
            .unwrap();
        assert!((mean - table_mean).abs() < 1e-3, "{task}: {mean} vs {row}");
    }
    // Navigation2D runs the full horizon and has neither gate nor object: empty cells, and
    // no outcome table.
    for c in &cells {
        assert_eq!(c[3], "30", "{c:?}");
        assert_eq!(c[6..], ["", "", "", "", "", "", ""], "{c:?}");
    }
    assert!(!five.contains("never touched"), "{five}");
}

/// Sampled actions: other returns than the deterministic ones (`table`), the same ones again.
fn assert_sampled_actions_score_otherwise(run: &Path, table: &str) {
    let sampled = || {
        let out = hiu(&["eval", run.to_str().unwrap(), "--sampled"]);
        assert!(out.status.success());
        String::from_utf8_lossy(&out.stdout).to_string()
    };
    let first = sampled();
    assert!(
        first.contains(", actions sampled from the policies"),
        "{first}"
    );
    assert_eq!(first, sampled());
    let compound_mean = |t: &str| {
        let row = t.lines().find(|l| l.starts_with("| compound |")).unwrap();
        row.split('|')
            .map(str::trim)
            .nth(3)
            .unwrap()
            .parse::<f64>()
            .unwrap()
    };
    assert_ne!(compound_mean(&first), compound_mean(table), "{first}");
}

#[test]
fn eval_of_a_finished_run_reproduces_its_last_evaluation_row() {
    for algo in ["hiusac-1", "sac"] {
        let run = temp_dir(&format!("eval-{algo}"));
        train_nav(&run, &["--algo", algo, "--steps", "800"]);
        let table = assert_eval_prints_the_last_row(&run, algo);
        assert_more_episodes_are_the_csvs_rows(&run);
        // An unwritable CSV is refused before the evaluation runs.
        let out = hiu(&[
            "eval",
            run.to_str().unwrap(),
            "--episodes-csv",
            run.join("no-such-dir/episodes.csv").to_str().unwrap(),
        ]);
        assert_eq!(out.status.code(), Some(1));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains("no-such-dir/episodes.csv"), "{stderr}");
        assert_sampled_actions_score_otherwise(&run, &table);
        // configs/nav2d.toml's final evaluation: what hiu eval prints over 100 episodes.
        let out = hiu(&["eval", run.to_str().unwrap(), "--episodes", "100"]);
        assert_eq!(
            std::fs::read_to_string(run.join("final_eval.txt")).unwrap(),
            String::from_utf8_lossy(&out.stdout)
        );
        // A damaged weights file is refused by name.
        let weights = run.join("policy.safetensors");
        let bytes = std::fs::read(&weights).unwrap();
        std::fs::write(&weights, &bytes[..bytes.len() / 2]).unwrap();
        let out = hiu(&["eval", run.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(1));
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("policy.safetensors"),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::remove_dir_all(&run).unwrap();
    }
}
