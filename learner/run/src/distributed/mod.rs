//! The multi-process mode: actor processes feed the learner through iceoryx2 shared memory.

mod claim;
mod clean;
mod eval_link;
mod evaluate_external;
mod evaluator;
mod external_eval;
mod feed;
mod ingress;
mod launcher;
mod learner_loop;
mod quarantine;
mod roster;
mod turns;

pub use clean::clean_leftovers;
pub use eval_link::Scoring;
pub use evaluate_external::evaluate_external;
pub use evaluator::run_evaluator;
pub use ingress::{Ingress, Rejection, Stream, StreamState};
pub use launcher::{ActorExit, Launcher};
pub use learner_loop::run_with_actors;
