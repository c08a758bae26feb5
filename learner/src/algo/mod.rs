//! The algorithm: HIU-SAC's update and what it is made of, and the task map of a policy.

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
