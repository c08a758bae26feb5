//! An actor process's hold on its slot of a run. The slot names the actor's training-starts
//! file (`TrainingStartsFile`), which one process at a time may own: two running actors on
//! one slot would overwrite each other's curriculum every few seconds. So an actor holds an
//! exclusive lock on `actors/actor-N.lock` for its whole life; the kernel releases it when the
//! process ends, however it ends, so a crashed actor never leaves its slot taken.

use std::path::Path;

use hiu_shared::pid_lock::{Holder, PidLock};
use hiu_shared::run_folder::slot_file;

/// Where hand-started actors' slots begin (the launcher numbers its actors 0..N).
pub const FIRST_HAND_STARTED_SLOT: u32 = 1000;

/// A slot this process holds until the value is dropped.
#[derive(Debug)]
pub struct SlotClaim {
    id: u32,
    /// Held for as long as the claim lives.
    _lock: PidLock,
}

impl SlotClaim {
    /// Claims slot `id`, or says which process holds it.
    pub fn claim(run_dir: &Path, id: u32) -> Result<SlotClaim, String> {
        match try_claim(run_dir, id)? {
            Ok(claim) => Ok(claim),
            Err(holder) => Err(format!(
                "actor slot {id} of {} is taken by a running actor{holder}; give another --id, \
                 or none to take the first free slot from {FIRST_HAND_STARTED_SLOT}",
                run_dir.display()
            )),
        }
    }

    /// Claims the lowest free slot from `first` on.
    pub fn first_free(run_dir: &Path, first: u32) -> Result<SlotClaim, String> {
        for id in first..=u32::MAX {
            if let Ok(claim) = try_claim(run_dir, id)? {
                return Ok(claim);
            }
        }
        Err(format!(
            "every actor slot from {first} of {} is taken",
            run_dir.display()
        ))
    }

    pub fn id(&self) -> u32 {
        self.id
    }
}

/// The claim, or (as the inner error) who holds the slot; the outer error is a file that
/// cannot be opened or locked at all.
fn try_claim(run_dir: &Path, id: u32) -> Result<Result<SlotClaim, Holder>, String> {
    let path = slot_file(run_dir, id, "lock");
    match PidLock::try_acquire(&path) {
        Ok(Ok(lock)) => Ok(Ok(SlotClaim { id, _lock: lock })),
        Ok(Err(holder)) => Ok(Err(holder)),
        Err(e) => Err(format!(
            "cannot claim actor slot {id} ({}): {e}",
            path.display()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slot_is_held_once_and_freed_when_its_claim_ends() {
        let dir = std::env::temp_dir().join(format!("hiu-slots-{}", std::process::id()));
        let first = SlotClaim::claim(&dir, 7).unwrap();
        assert_eq!(first.id(), 7);
        // Locks of separate opens exclude each other within one process too.
        let why = SlotClaim::claim(&dir, 7).unwrap_err();
        let pid = std::process::id();
        assert!(
            why.contains(&format!("actor slot 7 of {}", dir.display()))
                && why.contains(&format!("taken by a running actor (pid {pid})")),
            "{why}"
        );
        let next = SlotClaim::first_free(&dir, 6).unwrap();
        assert_eq!(next.id(), 6);
        let after = SlotClaim::first_free(&dir, 6).unwrap();
        assert_eq!(after.id(), 8, "6 and 7 are held");
        drop(first);
        assert_eq!(SlotClaim::first_free(&dir, 6).unwrap().id(), 7);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
