//! What both sides of the actor/learner boundary need.
//!
//! The policy network lives here (not in the learner) because actors sample actions from it;
//! the learner adds the backward pass on top of the same forward code.

pub mod env_spec;
pub mod file;
pub mod nn;
pub mod pid_lock;
pub mod policy;
pub mod real;
pub mod rng;
pub mod run_folder;
pub mod transition;
pub mod wire;

pub use env_spec::EnvSpec;
pub use real::Real;
pub use rng::Rng;
