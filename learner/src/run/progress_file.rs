//! progress.csv on disk: created with its header, appended a row at a time, and cut back to a
//! checkpoint's rows on resume or rollback.

use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::error::{io_error, TrainError};

/// The file's name in a run folder.
pub const PROGRESS_FILE: &str = "progress.csv";

pub struct ProgressFile {
    file: BufWriter<File>,
    path: PathBuf,
}

impl ProgressFile {
    /// A new, empty progress.csv in `run_dir`.
    pub fn create(run_dir: &Path) -> Result<Self, TrainError> {
        let path = run_dir.join(PROGRESS_FILE);
        let file = File::create(&path).map_err(|e| io_error("create", &path, e))?;
        Ok(ProgressFile {
            file: BufWriter::new(file),
            path,
        })
    }

    /// The progress.csv of the run in `run_dir`, to go on writing.
    pub fn open(run_dir: &Path) -> Result<Self, TrainError> {
        let path = run_dir.join(PROGRESS_FILE);
        let file = OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|e| io_error("open", &path, e))?;
        Ok(ProgressFile {
            file: BufWriter::new(file),
            path,
        })
    }

    /// Writes one line, at once: a reader sees every row as soon as it is closed.
    pub fn append(&mut self, line: &str) -> Result<(), TrainError> {
        writeln!(self.file, "{line}")
            .and_then(|_| self.file.flush())
            .map_err(|e| io_error("write", &self.path, e))
    }

    /// Cuts the file back to `header` and `rows` rows (rows written after a checkpoint are
    /// redone), and goes on writing where it then ends. A header other than `header` is
    /// another run's file, an error.
    pub fn truncate(&mut self, header: &str, rows: usize) -> Result<(), TrainError> {
        let path = &self.path;
        self.file.flush().map_err(|e| io_error("write", path, e))?;
        let text = fs::read_to_string(path).map_err(|e| io_error("read", path, e))?;
        if text.lines().next() != Some(header) {
            return Err(TrainError::Io(format!(
                "{}: the header is not the one this run's config writes",
                path.display()
            )));
        }
        let kept: Vec<&str> = text
            .split_inclusive('\n')
            .take(rows + 1)
            .filter(|l| l.ends_with('\n'))
            .collect();
        if kept.len() < rows + 1 {
            return Err(TrainError::Io(format!(
                "{} has {} complete rows, the checkpoint was taken after {rows}",
                path.display(),
                kept.len().saturating_sub(1)
            )));
        }
        let bytes: usize = kept.iter().map(|l| l.len()).sum();
        OpenOptions::new()
            .write(true)
            .open(path)
            .and_then(|f| f.set_len(bytes as u64))
            .map_err(|e| io_error("truncate", path, e))?;
        // A created file is not in append mode: rows go on where the file now ends.
        self.file
            .get_mut()
            .seek(SeekFrom::End(0))
            .map(|_| ())
            .map_err(|e| io_error("seek", path, e))
    }
}
