//! The actor process: steps its env with the newest policy weights the learner broadcast and
//! publishes batches of transitions through shared memory. What steps the env
//! (`hiu_envs::acting::Actor`) is shared with the learner's in-process mode.

mod remote;
mod slot_claim;
mod training_starts_file;

pub use remote::{run_remote_actor, RemoteActorOptions, RemoteActorReport};
pub use slot_claim::{SlotClaim, FIRST_HAND_STARTED_SLOT};
pub use training_starts_file::{TrainingStarts, TrainingStartsFile};
