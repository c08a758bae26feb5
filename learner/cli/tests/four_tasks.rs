//! K = 4 (navigation2d-4) through every path a run takes: the K + 1 policies, critics and
//! temperatures, progress.csv, checkpoints and resume, the pictures, `hiu eval`, the report,
//! TensorBoard, and the wire's reward and done vectors with an actor process.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::{checkpoints, run_tables};

use std::fs;
use std::path::Path;

use checkpoints::progress;
use common::{hiu_ok, temp_dir, workspace_root};
use run_tables::{assert_nothing_refused, num, table};

const TASKS: [&str; 5] = ["left", "right", "down", "up", "compound"];

/// configs/nav2d_4.toml with the compound goal at (2, -2), `iterations` of 100 env steps, on
/// one learner thread, a checkpoint after each iteration.
fn config(dir: &Path, iterations: usize) -> String {
    let text = fs::read_to_string(workspace_root().join("configs/nav2d_4.toml")).unwrap();
    let text = text
        .replace(
            "compound_goal = [-2.0, -2.0]",
            "compound_goal = [2.0, -2.0]",
        )
        .replace("iterations = 100", &format!("iterations = {iterations}"))
        .replace("learner_threads = 2", "learner_threads = 1")
        .replace("final_episodes = 100", "final_episodes = 5")
        .replace("every_iterations = 10", "every_iterations = 1");
    fs::create_dir_all(dir).unwrap();
    let path = dir.join(format!("nav4-{iterations}.toml"));
    fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

fn train(config: &str, run: &Path, actors: &str) {
    let run = run.to_str().unwrap();
    hiu_ok(&[
        "train",
        "--config",
        config,
        "--actors",
        actors,
        "--quiet",
        "--run-dir",
        run,
    ]);
}

/// The run in `whole` (6 iterations) has every task's columns in progress.csv, and each head
/// its own temperature, moved from its start of 1.
fn assert_every_task_has_its_columns_and_temperature(whole: &Path) {
    let csv = fs::read_to_string(whole.join("progress.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for task in TASKS {
        for column in ["return", "length", "alpha", "entropy"] {
            assert!(
                header.contains(&format!("{column}_{task}")),
                "{column}_{task}: {header}"
            );
        }
    }
    let rows = table(&whole.join("progress.csv"));
    assert_eq!(rows.len(), 7);
    assert_eq!(num(&rows[6], "env_steps"), 600.0);
    // Each head has its own temperature, and every one moved from its start of 1.
    for task in TASKS {
        let alpha = num(&rows[6], &format!("alpha_{task}"));
        assert!(alpha < 1.0 && alpha > 0.0, "alpha_{task} = {alpha}");
    }
}

/// `hiu eval` of `whole`: a row per task, by name, the final evaluation's numbers; and the
/// report of `runs`: one section, a row per task, the untrained and zero-action floors.
fn assert_eval_and_report_show_every_task(dir: &Path, runs: &Path, whole: &Path) {
    let out = hiu_ok(&["eval", whole.to_str().unwrap(), "--episodes", "5"]);
    let text = String::from_utf8(out.stdout).unwrap();
    let final_eval = fs::read_to_string(whole.join("final_eval.txt")).unwrap();
    for task in TASKS {
        let row = |t: &str| {
            t.lines()
                .find(|l| l.trim_start_matches('|').trim_start().starts_with(task))
                .map(str::to_string)
        };
        assert!(row(&text).is_some(), "{task}: {text}");
        assert_eq!(row(&text), row(&final_eval), "{task}");
    }

    // The report: one section, a row per task, the untrained and zero-action floors.
    let report = dir.join("report.md");
    hiu_ok(&[
        "report",
        runs.to_str().unwrap(),
        "--out",
        report.to_str().unwrap(),
    ]);
    let report = fs::read_to_string(report).unwrap();
    assert!(
        report.contains("## navigation2d-4 (600 env steps)"),
        "{report}"
    );
    for task in TASKS {
        assert!(
            report.contains(&format!("| {task} | hiusac-2 | 2 |")),
            "{task}: {report}"
        );
        assert!(
            report.contains(&format!("| {task} | zero action |")),
            "{task}: {report}"
        );
    }
}

#[test]
fn a_k_4_run_trains_resumes_evaluates_and_reports_every_task() {
    let dir = temp_dir("four-tasks");
    let runs = dir.join("runs");
    let whole = runs.join("whole");
    train(&config(&dir, 6), &whole, "0");
    assert_every_task_has_its_columns_and_temperature(&whole);
    let resolved = fs::read_to_string(whole.join("config.toml")).unwrap();
    assert!(
        resolved.contains("compound_goal = [2.0, -2.0]"),
        "{resolved}"
    );
    assert!(whole.join("plots/learning_curves.png").is_file());

    // Stopped after 3 iterations, resumed to 6: the run done in one go.
    let part = runs.join("part");
    train(&config(&dir, 3), &part, "0");
    hiu_ok(&[
        "train",
        "--resume",
        part.to_str().unwrap(),
        "--steps",
        "600",
        "--quiet",
    ]);
    assert_eq!(progress(&part), progress(&whole));

    assert_eval_and_report_show_every_task(&dir, &runs, &whole);

    // TensorBoard: every task's curve.
    let events: Vec<u8> = fs::read_dir(whole.join("tb"))
        .unwrap()
        .flat_map(|e| fs::read(e.unwrap().path()).unwrap())
        .collect();
    for task in TASKS {
        let tag = format!("return/{task}");
        assert!(
            events.windows(tag.len()).any(|w| w == tag.as_bytes()),
            "{tag}"
        );
    }

    // An actor process: five rewards and five done flags per transition, none refused.
    let actors = runs.join("actors");
    train(&config(&dir, 2), &actors, "1");
    let rows = table(&actors.join("progress.csv"));
    let last = &rows[2];
    assert_eq!(num(last, "env_steps"), 200.0);
    assert_nothing_refused(last);
    fs::remove_dir_all(&dir).unwrap();
}
