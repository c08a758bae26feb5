//! Runs trained in process from the workspace's configs, stopped at a checkpoint and resumed:
//! their configs, checkpoints and the files a resume must reproduce.

use std::fs;
use std::path::{Path, PathBuf};

use hiu_config::Config;
use hiu_run::checkpoint::CHECKPOINTS_DIR;
use hiu_run::policy_file::POLICY_FILE;
use hiu_run::state::{REPLAY_FILE, STATE_FILE};

use super::{without_wall_time, workspace_root};

/// `configs/FILE` for an in-process run, checkpointed after every iteration, every checkpoint
/// kept.
pub fn config(file: &str) -> Config {
    let mut config = Config::load(&workspace_root().join("configs").join(file)).unwrap();
    // The tests of a file run side by side on the machine's cores.
    config.train.learner_threads = 1;
    // Exact resume is the in-process loop's promise.
    config.actors.count = 0;
    config.checkpoint.every_iterations = 1;
    config.checkpoint.keep_last = 100;
    config
}

/// Six Navigation2D iterations of 100 env steps, a checkpoint after each.
pub fn nav_config() -> Config {
    let mut config = config("nav2d.toml");
    config.run.seed = 7;
    config.train.iterations = 6;
    config
}

/// Checkpoint `name` of `run`.
pub fn checkpoint_dir(run: &Path, name: &str) -> PathBuf {
    run.join(CHECKPOINTS_DIR).join(name)
}

/// progress.csv's lines without their `wall_s` cells.
pub fn progress(run: &Path) -> Vec<String> {
    without_wall_time(&fs::read_to_string(run.join("progress.csv")).unwrap())
}

/// The run's final checkpoint, byte for byte: every parameter, optimiser moment, random state,
/// evaluation, the actor and the replay buffer (checkpoint.toml differs by its wall time); and
/// the policy file.
pub fn final_state(run: &Path, iterations: usize) -> [Vec<u8>; 3] {
    let dir = checkpoint_dir(run, &format!("iter-{iterations:06}"));
    [
        dir.join(STATE_FILE),
        dir.join(REPLAY_FILE),
        run.join(POLICY_FILE),
    ]
    .map(|f| fs::read(f).unwrap())
}

/// A copy of run `from` as a run stopped right after checkpoint `name` leaves it: the
/// checkpoints after it gone, progress.csv with rows after it still there, no final files.
pub fn stopped_copy(from: &Path, to: &Path, name: &str) {
    let _ = fs::remove_dir_all(to);
    fs::create_dir_all(to.join(CHECKPOINTS_DIR)).unwrap();
    for file in ["config.toml", "progress.csv", "train.log"] {
        fs::copy(from.join(file), to.join(file)).unwrap();
    }
    let target = checkpoint_dir(to, name);
    fs::create_dir(&target).unwrap();
    for entry in fs::read_dir(checkpoint_dir(from, name)).unwrap() {
        let entry = entry.unwrap();
        fs::copy(entry.path(), target.join(entry.file_name())).unwrap();
    }
}

/// The names of the run's checkpoints as `checkpoint::list` gives them, newest first.
pub fn checkpoint_names(run: &Path) -> Vec<String> {
    hiu_run::checkpoint::list(&run.join(CHECKPOINTS_DIR))
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect()
}
