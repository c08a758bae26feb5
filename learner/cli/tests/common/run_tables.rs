//! A running training's CSV files, read while another process writes them (the tests with
//! actor processes).

use std::collections::HashMap;
use std::path::Path;
use std::time::{Duration, Instant};

use super::waiting::wait_until;

/// The rows of a CSV file another process may be writing, by column name: a partial last line
/// is skipped, a file not there yet has no rows.
pub fn table(path: &Path) -> Vec<HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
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

/// A cell of `table` as a number.
pub fn num(row: &HashMap<String, String>, key: &str) -> f64 {
    row[key]
        .parse()
        .unwrap_or_else(|_| panic!("{key} = {:?}", row[key]))
}

/// Checks that a run with actor processes refused nothing up to progress.csv row `row`, and
/// took batches.
pub fn assert_nothing_refused(row: &HashMap<String, String>) {
    assert!(num(row, "batches_received") > 0.0);
    for column in [
        "transitions_rejected",
        "batches_rejected",
        "batches_missing",
    ] {
        assert_eq!(num(row, column), 0.0, "{column}");
    }
}

/// Checks a finished 12,000-step Navigation2D run with actor processes at utd 1 (Rust or
/// Python ones): 121 rows, returns above the learning thresholds in some 10 consecutive
/// evaluations (the actors make the run non-deterministic, and composable returns oscillate
/// between evaluations), gradient steps within the tolerance of the inserted transitions, no
/// batch missing or rejected. Returns the last row.
pub fn assert_navigation2d_learned(run: &Path) -> HashMap<String, String> {
    let rows = table(&run.join("progress.csv"));
    assert_eq!(rows.len(), 121);
    let last = rows[120].clone();
    assert_eq!(num(&last, "env_steps"), 12000.0);
    let best_mean_of_10 = |key: &str| {
        let v: Vec<f64> = rows.iter().map(|r| num(r, key)).collect();
        v.windows(10)
            .map(|w| w.iter().sum::<f64>() / 10.0)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let (compound, x, y) = (
        best_mean_of_10("return_compound"),
        best_mean_of_10("return_x"),
        best_mean_of_10("return_y"),
    );
    println!("best mean of 10 evaluations: compound {compound:.1}, x {x:.1}, y {y:.1}");
    assert!(compound >= -195.0, "compound {compound}");
    assert!(x >= -140.0 && y >= -140.0, "x {x}, y {y}");
    // At utd 1 the learner may run `utd_tolerance` steps ahead of its learnable data (every
    // env step past the first batch), no further.
    let config: toml::Table = std::fs::read_to_string(run.join("config.toml"))
        .unwrap()
        .parse()
        .unwrap();
    let setting = |section: &str, key: &str| config[section][key].as_integer().unwrap() as f64;
    let ahead = setting("actors", "utd_tolerance") - setting("train", "batch_size");
    let grad = num(&last, "grad_steps");
    assert!(
        (11000.0..=12000.0 + ahead).contains(&grad),
        "grad steps {grad} (at most {ahead} ahead of 12000)"
    );
    assert_eq!(num(&last, "batches_missing"), 0.0);
    assert_eq!(num(&last, "batches_rejected"), 0.0);
    last
}

/// Waits until the run has inserted `steps` env steps (per its latest progress row) and written
/// actors.csv.
pub fn wait_for_env_steps(run: &Path, steps: f64, timeout: Duration) {
    let start = Instant::now();
    while start.elapsed() < timeout {
        let reached = table(&run.join("progress.csv"))
            .last()
            .and_then(|r| r["env_steps"].parse::<f64>().ok())
            .is_some_and(|s| s >= steps);
        if reached && run.join("actors.csv").exists() {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("the run never reached {steps} env steps");
}

/// Waits until actors.csv lists `n` live actors (an actor is listed from its first batch on, so
/// right after the run starts a slower one may be missing); returns their rows.
pub fn wait_for_live_actors(
    run: &Path,
    n: usize,
    timeout: Duration,
) -> Vec<HashMap<String, String>> {
    let start = Instant::now();
    loop {
        let live: Vec<_> = table(&run.join("actors.csv"))
            .into_iter()
            .filter(|r| r["state"] == "live")
            .collect();
        if live.len() >= n {
            return live;
        }
        assert!(
            start.elapsed() < timeout,
            "{} of {n} actors live after {timeout:?}",
            live.len()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits until actors.csv lists a successor of actor `actor_id`'s incarnation `pid` (the
/// launcher restarted it) that has had batches received; returns its row.
pub fn wait_for_successor(
    run: &Path,
    actor_id: &str,
    pid: &str,
    timeout: Duration,
) -> HashMap<String, String> {
    wait_until(
        timeout,
        || {
            table(&run.join("actors.csv")).into_iter().find(|r| {
                r["actor_id"] == actor_id && r["pid"] != pid && num(r, "batches_received") > 0.0
            })
        },
        || format!("actor {actor_id} (pid {pid}) not restarted"),
    )
}

/// Waits until the run's evaluator (named by the first line of `actors/evaluator.log`) has
/// answered `answers` requests, then `kill -9`s it; returns its pid.
pub fn kill_evaluator_after(run: &Path, answers: usize, timeout: Duration) -> String {
    let start = Instant::now();
    let pid = loop {
        assert!(
            start.elapsed() < timeout,
            "no {answers} answers within {timeout:?}"
        );
        let log = std::fs::read_to_string(run.join("actors/evaluator.log")).unwrap_or_default();
        let pid = log
            .lines()
            .find_map(|l| l.strip_prefix("evaluator (pid "))
            .and_then(|rest| rest.split(')').next());
        let answered = log.lines().filter(|l| l.starts_with("iteration ")).count();
        match pid {
            Some(pid) if answered >= answers => break pid.to_string(),
            _ => std::thread::sleep(Duration::from_millis(5)),
        }
    };
    let killed = std::process::Command::new("kill")
        .args(["-9", &pid])
        .status();
    assert!(killed.unwrap().success(), "kill -9 {pid}");
    pid
}

/// The mean return per task (compound first) of `hiu eval`'s table `text`.
pub fn table_returns(text: &str) -> Vec<String> {
    text.lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| task"))
        // The policies' rows, not what doing nothing scores beside them.
        .filter(|l| !l.contains("| zero action |"))
        .map(|l| l.split('|').nth(3).unwrap().trim().to_string())
        .collect()
}
