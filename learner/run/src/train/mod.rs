//! `hiu train`: a run in process (the paper's loop) or with actor processes, new or resumed.

mod in_process;
mod start;

pub use crate::run_log::Display;
pub use crate::session::{no_pictures, RunPictures};
pub use in_process::{in_process_actor, make_train_env, run_in_process};
pub use start::{resume, train};
