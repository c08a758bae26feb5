//! One learner at a time in a run folder. A second `hiu train --resume` beside a live run
//! used to cut the live progress.csv back to its checkpoint's rows before it found the other
//! learner, and the live one went on writing at its old offset (NUL bytes in the file). So
//! `hiu train` takes this lock before it opens anything in the folder for writing, and holds
//! it until the process ends.

use std::path::Path;

use hiu_shared::pid_lock::PidLock;

use super::error::TrainError;

/// The lock file in the run folder (its content: the holder's pid).
pub const RUN_LOCK_FILE: &str = ".run.lock";

/// Takes the run folder's lock (creating the folder if need be), or says which learner has it.
pub fn lock_run(run_dir: &Path) -> Result<PidLock, TrainError> {
    let path = run_dir.join(RUN_LOCK_FILE);
    match PidLock::try_acquire(&path) {
        Ok(Ok(lock)) => Ok(lock),
        Ok(Err(holder)) => Err(TrainError::Io(format!(
            "another learner{holder} is training in {}: stop it, or wait for it to end",
            run_dir.display()
        ))),
        Err(e) => Err(TrainError::Io(format!(
            "cannot lock the run folder ({}): {e}",
            path.display()
        ))),
    }
}
