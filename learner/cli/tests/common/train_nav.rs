//! `hiu train` of configs/nav2d.toml in process (no actor processes), as the tests of the `hiu`
//! command run it.

use std::path::Path;
use std::process::Output;

use super::hiu;

/// `hiu train` on Navigation2D into `run`, quietly, with `args` added; asserts it succeeded.
pub fn train_nav(run: &Path, args: &[&str]) -> Output {
    let mut all = vec![
        "train",
        "--config",
        "configs/nav2d.toml",
        "--actors",
        "0",
        "--quiet",
        "--run-dir",
        run.to_str().unwrap(),
    ];
    all.extend_from_slice(args);
    let out = hiu(&all);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}
