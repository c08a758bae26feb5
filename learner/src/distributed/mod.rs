//! The multi-process mode: actor processes feed the learner through iceoryx2 shared memory.

mod actor_command;
mod clean;
mod ingress;
mod launcher;
mod learner_loop;

pub use actor_command::{run_actor, ActorCommand};
pub use clean::clean_leftovers;
pub use ingress::{Ingress, Rejection, Stream, StreamState};
pub use launcher::{ActorExit, Launcher};
pub use learner_loop::{run_with_actors, train_with_actors};
