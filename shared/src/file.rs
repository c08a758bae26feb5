//! Files replaced whole while other processes read them, or while this one may be killed.

use std::ffi::OsString;
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Replaces `path` with `data` so that a reader, or a process killed mid-write, finds the old
/// file or the new one, never a part of either: written beside it, then renamed over it
/// (`std::fs::write` truncates first, and a kill between truncating and writing leaves an
/// empty file).
pub fn replace(path: &Path, data: &[u8]) -> io::Result<()> {
    let partial = partial_path(path);
    fs::write(&partial, data)?;
    fs::rename(&partial, path)
}

/// As [`replace`], and synced to disk before the rename, so that it also outlasts a power loss
/// (weights, a rewritten progress.csv).
pub fn replace_synced(path: &Path, data: &[u8]) -> io::Result<()> {
    let partial = partial_path(path);
    write_synced(&partial, data)?;
    fs::rename(&partial, path)
}

/// Creates (or truncates) `path`, writes `data` and syncs it to disk.
pub fn write_synced(path: &Path, data: &[u8]) -> io::Result<()> {
    let mut file = fs::File::create(path)?;
    file.write_all(data)?;
    file.sync_all()
}

/// `NAME.partial` beside `path`: nothing reads it, and the next replace overwrites a leftover.
fn partial_path(path: &Path) -> PathBuf {
    let mut name = OsString::from(path.file_name().unwrap_or_default());
    name.push(".partial");
    path.with_file_name(name)
}

/// `text` (an env id, a task name) as part of a file or folder name: every character other
/// than a letter, digit, `-`, `_` or `.` becomes `-` (an external env's id holds a `:`, which
/// breaks scp and some shells).
pub fn name_part(text: &str) -> String {
    let keep = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.';
    text.chars()
        .map(|c| if keep(c) { c } else { '-' })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("hiu-file-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn replace_leaves_the_new_bytes_and_no_partial_file() {
        let dir = temp_dir("replace");
        let path = dir.join("actors.csv");
        fs::write(&path, "old\n").unwrap();
        replace(&path, b"new\n").unwrap();
        replace_synced(&path, b"newer\n").unwrap();
        assert_eq!(fs::read_to_string(&path).unwrap(), "newer\n");
        let names: Vec<_> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["actors.csv"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_leftover_partial_file_does_not_stop_the_next_replace() {
        let dir = temp_dir("leftover");
        let path = dir.join("policy.safetensors");
        fs::write(dir.join("policy.safetensors.partial"), "cut off").unwrap();
        replace(&path, b"whole").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"whole");
        assert!(!dir.join("policy.safetensors.partial").exists());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_replace_keeps_the_old_file() {
        let dir = temp_dir("failed");
        let path = dir.join("config.toml");
        fs::write(&path, "kept").unwrap();
        // The partial file's place is taken by a folder: writing it fails before any rename.
        fs::create_dir(dir.join("config.toml.partial")).unwrap();
        assert!(replace(&path, b"lost").is_err());
        assert_eq!(fs::read_to_string(&path).unwrap(), "kept");
        fs::remove_dir_all(&dir).unwrap();
    }
}
