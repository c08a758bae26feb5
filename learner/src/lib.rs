//! The learner: replay buffer, Q networks, the HIU-SAC update and the training loops. The
//! crates and folders, and which file owns each hop of the data, are drawn in
//! docs/ARCHITECTURE.md.

pub mod algo;
pub mod config;
pub mod distributed;
pub mod eval;
pub mod plots;
pub mod run;
pub mod sweep;
pub mod train;

pub use algo::batch::Batch;
pub use algo::hiusac::{HiuSac, UpdateStats};
pub use algo::replay::ReplayBuffer;
pub use config::Hyper;
