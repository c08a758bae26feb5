//! TensorBoard event files: what `tensorboard --logdir` reads, written while a run trains.

mod event_file;
mod proto;
mod record;

pub use event_file::{EventFile, Scalar, TB_DIR};
