//! A policy acting in an env: the stepping written once (`Stepper`), the actor that records
//! transitions for training, and recorded episodes for logs and pictures.
//!
//! Below both the learner (which steps an env itself with `--actors 0`) and the actor
//! processes, so that neither depends on the other.

mod actor;
mod exploration;
mod rollout;
mod step;

pub use actor::{Actor, ActorState, EpisodeEnd};
pub use exploration::{CorrelatedNoise, Exploration};
pub use rollout::{rollout, Driver, RecordedStep};
pub use step::Stepper;
