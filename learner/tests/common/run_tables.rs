//! A running training's CSV files, read while another process writes them (the tests with
//! actor processes).

use std::collections::HashMap;
use std::path::Path;
use std::time::{Duration, Instant};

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
