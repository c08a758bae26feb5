//! The actor side: stepping an environment with the behaviour policy, and evaluating policies.

mod actor;
mod evaluate;
mod rollout;

pub use actor::{Actor, ActorState, EpisodeEnd};
pub use evaluate::{evaluate, EvalResult, EvalSpec};
pub use rollout::{rollout, Driver, RecordedStep};
