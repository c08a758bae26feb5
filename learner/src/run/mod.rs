//! A run on disk and in memory: its folder, the learner's session, checkpoints, progress.csv,
//! the log, the policy file and the final evaluation.

pub mod board;
pub mod checkpoint;
pub mod error;
pub mod final_eval;
pub mod iteration_stats;
pub mod memory_check;
mod pending;
pub mod policy_file;
pub mod progress;
pub mod progress_file;
mod resume;
mod reuse;
pub mod run_lock;
pub mod run_log;
pub mod saved;
pub mod session;
pub mod state;
mod state_file;
pub mod stop_signal;
