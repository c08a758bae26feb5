//! The learner: replay buffer, Q networks, the HIU-SAC update and the training loops. The
//! crates and folders, and which file owns each hop of the data, are drawn in
//! docs/ARCHITECTURE.md.

/// This `hiu`: its crate version and the git commit it was built from (`build.rs`), as each
/// run's config.toml and train.log record it.
pub const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (commit ",
    env!("HIU_COMMIT"),
    ")"
);

pub mod algo;
pub mod config;
pub mod console;
pub mod distributed;
pub mod eval;
pub mod plots;
pub mod run;
pub mod sweep;
pub mod tensorboard;
pub mod train;

pub use algo::batch::Batch;
pub use algo::hiusac::{HiuSac, UpdateStats};
pub use algo::replay::ReplayBuffer;
pub use config::Hyper;
