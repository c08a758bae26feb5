//! progress.csv on disk: created with its header, appended a row at a time, and cut back to a
//! checkpoint's rows on resume or rollback.

use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use hiu_shared::file::replace_synced;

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
    /// redone), and goes on writing where it then ends. A file of an earlier build, whose
    /// header lacks columns `header` has since gained, is rewritten with them, empty in its
    /// rows (`widen`); the columns added are returned. Any other header is another run's
    /// file, an error.
    /// `rename` gives an older build's column names as this build writes them.
    pub fn truncate(
        &mut self,
        header: &str,
        rows: usize,
        rename: impl Fn(&str) -> String,
    ) -> Result<Vec<String>, TrainError> {
        let path = &self.path;
        self.file.flush().map_err(|e| io_error("write", path, e))?;
        let text = fs::read_to_string(path).map_err(|e| io_error("read", path, e))?;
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
        let old_header = kept[0].trim_end_matches('\n');
        let renamed: Vec<String> = old_header.split(',').map(&rename).collect();
        let renamed = renamed.join(",");
        let added = if old_header == header {
            let bytes: usize = kept.iter().map(|l| l.len()).sum();
            OpenOptions::new()
                .write(true)
                .open(path)
                .and_then(|f| f.set_len(bytes as u64))
                .map_err(|e| io_error("truncate", path, e))?;
            vec![]
        } else {
            let (text, added) = widen(&renamed, header, &kept[1..])
                .map_err(|e| TrainError::Io(format!("{}: {e}", path.display())))?;
            // A synced copy renamed over the file: a crash leaves the old file or the new one.
            replace_synced(path, text.as_bytes()).map_err(|e| io_error("write", path, e))?;
            let file = OpenOptions::new()
                .append(true)
                .open(path)
                .map_err(|e| io_error("open", path, e))?;
            self.file = BufWriter::new(file);
            added
        };
        // A created file is not in append mode: rows go on where the file now ends.
        self.file
            .get_mut()
            .seek(SeekFrom::End(0))
            .map(|_| added)
            .map_err(|e| io_error("seek", path, e))
    }
}

/// `rows` (each ending in a newline) of a file with header `old` rewritten under `new`, which
/// holds every column of `old` in the same order and more, the new columns' cells empty; and
/// the names of the columns added. An error says what is wrong where `new` is no such widening
/// of `old`, or a row's cells do not match `old`.
fn widen(old: &str, new: &str, rows: &[&str]) -> Result<(String, Vec<String>), String> {
    let old: Vec<&str> = old.split(',').collect();
    let new: Vec<&str> = new.split(',').collect();
    let source: Vec<Option<usize>> = new
        .iter()
        .map(|c| old.iter().position(|o| o == c))
        .collect();
    let kept: Vec<usize> = source.iter().flatten().copied().collect();
    if kept.len() != old.len() || kept.windows(2).any(|w| w[0] >= w[1]) {
        return Err("the header is not the one this run's config writes".into());
    }
    let mut text = new.join(",") + "\n";
    for (i, row) in rows.iter().enumerate() {
        let cells: Vec<&str> = row.trim_end_matches('\n').split(',').collect();
        if cells.len() != old.len() {
            return Err(format!(
                "row {} has {} cells, its header {}",
                i + 1,
                cells.len(),
                old.len()
            ));
        }
        let widened: Vec<&str> = source.iter().map(|s| s.map_or("", |i| cells[i])).collect();
        text += &widened.join(",");
        text.push('\n');
    }
    let added = (new.iter().zip(&source))
        .filter(|(_, s)| s.is_none())
        .map(|(c, _)| c.to_string())
        .collect();
    Ok((text, added))
}

#[cfg(test)]
mod tests {
    use super::widen;

    #[test]
    fn widening_adds_the_new_columns_empty_and_keeps_every_old_cell() {
        let (text, added) = widen("a,b,c", "a,x,b,c,y", &["1,2,3\n", "4,5,6\n"]).unwrap();
        assert_eq!(text, "a,x,b,c,y\n1,,2,3,\n4,,5,6,\n");
        assert_eq!(added, ["x", "y"]);
    }

    #[test]
    fn a_header_that_drops_or_reorders_a_column_is_no_widening() {
        let not_ours = Err("the header is not the one this run's config writes".to_string());
        assert_eq!(widen("a,b,c", "a,c", &[]), not_ours);
        assert_eq!(widen("a,b,c", "a,c,b,x", &[]), not_ours);
    }

    #[test]
    fn a_malformed_row_is_named_not_blamed_on_the_header() {
        assert_eq!(
            widen("a,b", "a,b,x", &["1,2\n", "1,2,3\n"]),
            Err("row 2 has 3 cells, its header 2".to_string())
        );
    }
}
