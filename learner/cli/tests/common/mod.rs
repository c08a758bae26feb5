//! Helpers of the tests that run the `hiu` command.

pub mod actor_runs;
pub mod checkpoints;
pub mod nav2d_runs;
pub mod pusher_config;
pub mod python_actors;
pub mod run_tables;
pub mod squatted;
pub mod sweeps;
pub mod train_nav;
pub mod waiting;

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
        .ancestors()
        .nth(2)
        .unwrap()
        .to_path_buf()
}

/// The interpreter of the venv that holds `hiu_actor` (not every test file runs Python):
/// `HIU_PYTHON`, else `<workspace>/.venv`, which the first call of each test process makes or
/// brings up to date with `.ci/setup-python` (under its lock; quick when nothing changed).
#[allow(dead_code)]
pub fn python() -> PathBuf {
    if let Some(path) = std::env::var_os("HIU_PYTHON") {
        let path = PathBuf::from(path);
        assert!(path.exists(), "HIU_PYTHON={}: no such file", path.display());
        return path;
    }
    static SET_UP: std::sync::OnceLock<Result<PathBuf, String>> = std::sync::OnceLock::new();
    SET_UP
        .get_or_init(set_up_venv)
        .clone()
        .unwrap_or_else(|e| panic!("{e}"))
}

/// Runs `.ci/setup-python`, which says in one line (on stderr, not captured) when it
/// installs; refuses in one line without a `python3`.
fn set_up_venv() -> Result<PathBuf, String> {
    let missing = Command::new("python3").arg("--version").output().is_err();
    if missing {
        return Err(
            "python tests: no python3 on PATH: install Python 3.11 or newer with its \
                    venv module (e.g. apt install python3 python3-venv), or set HIU_PYTHON to \
                    an interpreter that has hiu_actor installed"
                .into(),
        );
    }
    let root = workspace_root();
    let status = Command::new("bash")
        .arg(root.join(".ci/setup-python"))
        .stdout(std::process::Stdio::null())
        .status()
        .map_err(|e| format!("python tests: cannot run bash .ci/setup-python: {e}"))?;
    if !status.success() {
        return Err(format!(
            "python tests: bash .ci/setup-python failed ({status}; its output above)"
        ));
    }
    Ok(root.join(".venv/bin/python"))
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
