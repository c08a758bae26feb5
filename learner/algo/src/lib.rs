//! The algorithm: HIU-SAC's update and what it is made of, and the task map of a policy. No
//! files and no processes: the run (`hiu-run`) owns those.

pub mod adam;
pub mod batch;
pub mod hiusac;
pub mod lanes;
pub mod losses;
pub mod packing;
pub mod prefix;
pub mod qnet;
pub mod replay;
pub mod reuse;
pub mod tasks;
pub mod valid_record;

pub use batch::Batch;
pub use hiusac::{HiuSac, UpdateStats};
pub use replay::ReplayBuffer;
