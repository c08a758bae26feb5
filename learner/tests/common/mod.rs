//! Helpers of the tests that run the `hiu` command.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn hiu(args: &[&str]) -> Output {
    hiu_in(&workspace_root(), args)
}

/// `hiu args` in the workspace, which must succeed (its stderr shown if not).
#[allow(dead_code)]
pub fn hiu_ok(args: &[&str]) -> Output {
    let out = hiu(args);
    assert!(
        out.status.success(),
        "hiu {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `hiu args` run in `dir`.
pub fn hiu_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hiu"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("hiu runs")
}

pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// The interpreter of the venv that holds `hiu_actor` (not every test file runs Python).
#[allow(dead_code)]
pub fn python() -> PathBuf {
    let path = match std::env::var_os("HIU_PYTHON") {
        Some(p) => PathBuf::from(p),
        None => workspace_root().join(".venv/bin/python"),
    };
    assert!(
        path.exists(),
        "no Python for the Python actor at {} (HIU_PYTHON or <workspace>/.venv): run `bash .ci/setup-python` first",
        path.display()
    );
    path
}

pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hiu-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Every CSV line with its `wall_s` column (the only one that may differ) removed.
pub fn without_wall_time(csv: &str) -> Vec<String> {
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let wall = header
        .iter()
        .position(|&c| c == "wall_s")
        .expect("wall_s column");
    csv.lines()
        .map(|line| {
            let mut cells: Vec<&str> = line.split(',').collect();
            cells.remove(wall);
            cells.join(",")
        })
        .collect()
}
