//! The actor side: stepping an environment with the behaviour policy, and evaluating policies.

mod actor;
mod evaluate;

pub use actor::{Actor, EpisodeEnd};
pub use evaluate::{evaluate, EvalResult, EvalSpec};
