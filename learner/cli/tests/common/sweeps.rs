//! `hiu sweep` and `hiu report` as the sweep tests run them: a sweep file over the workspace's
//! Navigation2D config, the sweep into a folder, and the report of a folder of runs.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Output;

use super::{hiu, workspace_root};

/// A sweep file in `dir` over Navigation2D (the workspace's config): `body` after the
/// `configs` line, or with it in place of each `CONFIGS`, or alone if it has its own.
pub fn sweep_file(dir: &Path, body: &str) -> PathBuf {
    fs::create_dir_all(dir).unwrap();
    let nav = workspace_root().join("configs/nav2d.toml");
    let file = dir.join("sweep.toml");
    let configs = format!("configs = [\"{}\"]", nav.display());
    let text = if body.contains("CONFIGS") {
        body.replace("CONFIGS", &configs)
    } else if body.contains("configs =") {
        body.to_string()
    } else {
        format!("{configs}\n{body}")
    };
    fs::write(&file, text).unwrap();
    file
}

/// `hiu sweep FILE --jobs 2 --out OUT`.
pub fn sweep(file: &Path, out: &Path) -> Output {
    hiu(&[
        "sweep",
        // A development tree is dirty; the refusal itself is the runner's unit test.
        "--allow-dirty",
        file.to_str().unwrap(),
        "--jobs",
        "2",
        "--out",
        out.to_str().unwrap(),
    ])
}

/// The stdout of `out`, which must have succeeded.
pub fn stdout(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `hiu report RUNS --out OUT`, which must succeed; the markdown it wrote.
pub fn report(runs: &Path, out: &Path) -> String {
    stdout(&hiu(&[
        "report",
        runs.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    fs::read_to_string(out).unwrap()
}
