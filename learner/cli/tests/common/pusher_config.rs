//! A small Pusher config for the tests that train one, and its in-process run.

use std::path::{Path, PathBuf};

use super::hiu;

/// A small Pusher config: 2 iterations of 300 steps, 3 evaluation episodes of 100 steps (4 in
/// the final evaluation).
pub fn pusher_config(dir: &Path, env_extra: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("pusher-small.toml");
    let text = format!(
        r#"
[run]
seed = 3
algo = "hiusac-2"

[env]
name = "pusher"
train_episode_length = 150
{env_extra}

[network]
hidden = 16

[train]
iterations = 2
steps_per_iteration = 300
batch_size = 32
replay_capacity = 10000
learner_threads = 1

[eval]
episodes = 3
horizon = 100
ignore_done = false
final_episodes = 4
"#
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// Trains the small Pusher config in `dir` in-process into `dir/run`, which it returns.
pub fn train_small_pusher(dir: &Path) -> PathBuf {
    let config = pusher_config(dir, "");
    let run = dir.join("run");
    let out = hiu(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--actors",
        "0",
        "--run-dir",
        run.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    run
}
