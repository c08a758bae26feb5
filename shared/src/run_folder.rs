//! Where a run folder keeps its actors' files. The learner, which launches and reads them, and
//! the actors, which write them, both name them here.

use std::path::{Path, PathBuf};

/// The run folder's folder of actor files: their locks, training starts and logs, and the
/// evaluator's log.
pub const ACTORS_DIR: &str = "actors";

/// The file of actor slot `id` with extension `ext` in the run folder's `actors/`: its lock,
/// its training starts, its log.
pub fn slot_file(run_dir: &Path, id: u32, ext: &str) -> PathBuf {
    run_dir.join(ACTORS_DIR).join(format!("actor-{id}.{ext}"))
}
