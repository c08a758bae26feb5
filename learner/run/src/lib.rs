//! A training run: on disk and in memory (its folder, the learner's session, checkpoints,
//! progress.csv, the log, the policy file and the final evaluation), the loops that train it
//! (`train`: in process; `distributed`: with actor processes, their ingress and the evaluator),
//! evaluation, and TensorBoard event files.

/// This `hiu`: its crate version and the git commit it was built from (`build.rs`), as each
/// run's config.toml and train.log record it.
pub const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (commit ",
    env!("HIU_COMMIT"),
    ")"
);

pub mod board;
pub mod checkpoint;
pub mod checkpointer;
pub mod console;
pub mod distributed;
pub mod error;
pub mod eval;
pub mod final_eval;
pub mod iteration_stats;
pub mod memory_check;
mod pending;
pub mod policy_file;
pub mod progress;
pub mod progress_file;
pub mod recorder;
mod resume;
mod reuse;
pub mod run_lock;
pub mod run_log;
pub mod saved;
pub mod session;
pub mod state;
mod state_file;
pub mod stop_signal;
pub mod tensorboard;
pub mod train;
pub mod trainer;
