//! A file that one process at a time holds: an exclusive `flock` for as long as the value
//! lives, with the holder's pid written inside for the message another claimant prints. The
//! kernel releases the lock when the process ends, however it ends, so a killed holder never
//! leaves it taken.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::path::Path;

/// The lock on one file, held until dropped.
#[derive(Debug)]
pub struct PidLock {
    _file: File,
}

/// Who holds a lock another process has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Holder {
    /// The pid the holder wrote, if it could be read.
    pub pid: Option<u32>,
}

impl std::fmt::Display for Holder {
    /// " (pid N)", or nothing when the pid is unknown.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.pid {
            Some(pid) => write!(f, " (pid {pid})"),
            None => Ok(()),
        }
    }
}

impl PidLock {
    /// Takes the lock on `path` (created, with its folder, if need be), or names who holds
    /// it; the outer error is a file that cannot be opened, locked or written at all.
    pub fn try_acquire(path: &Path) -> io::Result<Result<PidLock, Holder>> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                let pid = text.trim().parse().ok();
                return Ok(Err(Holder { pid }));
            }
            Err(TryLockError::Error(e)) => return Err(e),
        }
        file.set_len(0)?;
        file.seek(SeekFrom::Start(0))?;
        write!(file, "{}", std::process::id())?;
        Ok(Ok(PidLock { _file: file }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lock_is_held_once_names_its_holder_and_is_freed_on_drop() {
        let dir = std::env::temp_dir().join(format!("hiu-pid-lock-{}", std::process::id()));
        let path = dir.join("sub").join("run.lock");
        let held = PidLock::try_acquire(&path).unwrap().unwrap();
        // Locks of separate opens exclude each other within one process too.
        let holder = PidLock::try_acquire(&path).unwrap().unwrap_err();
        let pid = std::process::id();
        assert_eq!(holder, Holder { pid: Some(pid) });
        assert_eq!(holder.to_string(), format!(" (pid {pid})"));
        drop(held);
        let again = PidLock::try_acquire(&path).unwrap();
        assert!(again.is_ok());
        drop(again);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
