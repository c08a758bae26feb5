//! The actor side: stepping an environment with the behaviour policy, and evaluating policies.

mod actor;
mod evaluate;
mod remote;
mod rollout;

pub use actor::{Actor, ActorState, EpisodeEnd};
pub use evaluate::{evaluate, EvalResult, EvalSpec};
pub use remote::{
    actor_node_name, parse_actor_node_name, run_remote_actor, RemoteActorOptions,
    RemoteActorReport, LEARNER_NODE,
};
pub use rollout::{rollout, Driver, RecordedStep};
