//! `hiu train` on Navigation2D with Rust actor processes (the `multiprocess_*` tests, and the
//! external env of `external.rs`): started in the background, and what its run folder says
//! while it runs.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use super::run_tables::{num, table};
use super::waiting::wait_until;
use super::workspace_root;

/// `hiu train` on Navigation2D into `run` with `args`, in the background.
pub fn start_training(run: &Path, args: &[&str]) -> Child {
    start_training_with(&workspace_root().join("configs/nav2d.toml"), run, args)
}

/// `configs/nav2d.toml` with `extra` TOML tables appended, written next to `run`.
pub fn nav2d_config_with(run: &Path, extra: &str) -> PathBuf {
    let base = std::fs::read_to_string(workspace_root().join("configs/nav2d.toml")).unwrap();
    let path = run.with_extension("toml");
    std::fs::write(&path, format!("{base}\n{extra}\n")).unwrap();
    path
}

/// `hiu train --config CONFIG` into `run` with `args`, in the background.
pub fn start_training_with(config: &Path, run: &Path, args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_hiu"))
        .args(["train", "--quiet", "--config"])
        .arg(config)
        .arg("--run-dir")
        .arg(run)
        .args(args)
        .current_dir(workspace_root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("hiu runs")
}

/// The progress.csv columns by name.
pub fn progress(run: &Path) -> Vec<HashMap<String, String>> {
    table(&run.join("progress.csv"))
}

/// The progress.csv rows, asserted to be one per iteration from 0, none duplicated.
pub fn contiguous_rows(run: &Path) -> Vec<HashMap<String, String>> {
    let rows = progress(run);
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(
            num(row, "iteration"),
            i as f64,
            "one row per iteration, none duplicated"
        );
    }
    rows
}

/// The number that follows the first `marker` in `text` (up to the next space).
pub fn number_after(text: &str, marker: &str) -> f64 {
    let after = text
        .split_once(marker)
        .unwrap_or_else(|| panic!("{text}"))
        .1;
    after.split(' ').next().unwrap().parse().unwrap()
}

/// The actors.csv columns by name.
pub fn actors(run: &Path) -> Vec<HashMap<String, String>> {
    table(&run.join("actors.csv"))
}

/// `kill SIGNAL PID` (`signal` as `kill` takes it: `-TERM`, `-9`), which must succeed.
pub fn signal(pid: &str, signal: &str) {
    assert!(Command::new("kill")
        .args([signal, pid])
        .status()
        .unwrap()
        .success());
}

/// Waits until `path` exists.
pub fn wait_for_path(path: &Path, timeout: Duration) {
    wait_until(
        timeout,
        || path.exists().then_some(()),
        || format!("no {}", path.display()),
    )
}

/// Waits until the run's train.log has a line containing `text`; returns the line.
pub fn wait_for_log_line(run: &Path, text: &str, timeout: Duration) -> String {
    let log = || std::fs::read_to_string(run.join("train.log")).unwrap_or_default();
    wait_until(
        timeout,
        || log().lines().find(|l| l.contains(text)).map(String::from),
        || format!("no {text:?} in\n{}", log()),
    )
}
