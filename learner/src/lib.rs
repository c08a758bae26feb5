//! The learner: replay buffer, Q networks, the HIU-SAC update and the training loop.

pub mod adam;
pub mod checkpoint;
pub mod config;
pub mod curves;
pub mod distributed;
pub mod hiusac;
pub mod lanes;
pub mod picture;
pub mod policy_file;
pub mod progress;
pub mod q_contours;
pub mod qnet;
pub mod replay;
pub mod report;
pub mod run_log;
pub mod session;
pub mod stop_signal;
pub mod sweep;
pub mod train;

pub use hiusac::{HiuSac, Hyper, UpdateStats};
pub use replay::{Batch, ReplayBuffer};
