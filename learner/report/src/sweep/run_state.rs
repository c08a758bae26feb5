//! What a sweep finds in a run folder, and the locks that keep two processes off one folder.

use std::fs::{File, OpenOptions};
use std::os::fd::AsRawFd;
use std::path::Path;

use hiu_config::Config;
use hiu_run::checkpoint::{self, CHECKPOINTS_DIR};
use hiu_run::progress::ProgressTable;
use hiu_run::progress_file::PROGRESS_FILE;

/// The line `hiu train` logs last, after the final policy file and plots.
const DONE_LINE: &str = "done: results in ";

/// Where a run of the sweep stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunState {
    /// Nothing to keep: start it (again) from the beginning.
    Fresh,
    /// Started, with a checkpoint: `hiu train --resume`.
    Resume,
    /// Its last iteration's row is in progress.csv and the process that wrote it ended
    /// normally (train.log's last line is the `done:` line written after the policy file).
    Finished,
}

/// The state of run folder `dir`, which must hold `config`'s run if it holds one at all, or
/// a shorter one (the sweep's `steps` were raised since): that run goes on to the new length.
pub fn inspect(dir: &Path, config: &Config) -> Result<RunState, String> {
    let config_path = dir.join("config.toml");
    if !config_path.exists() {
        return Ok(RunState::Fresh);
    }
    // Compared as the run records them: a run folder holds its resolved config.
    let resolve = |c: &Config| {
        let mut c = c.resolved().map_err(|e| e.to_string())?;
        c.run.version = None;
        Ok::<Config, String>(c)
    };
    let mut there = resolve(&Config::load(&config_path).map_err(|e| e.to_string())?)?;
    let here = resolve(config)?;
    let there_iterations = std::mem::replace(&mut there.train.iterations, here.train.iterations);
    if let Some(diff) = first_difference(&there, &here) {
        return Err(format!(
            "{} holds another run than the sweep file asks for ({diff}): move it away or choose another --out",
            dir.display()
        ));
    }
    if there_iterations > here.train.iterations {
        return Err(format!(
            "{} holds a longer run ({there_iterations} iterations) than the sweep file asks for \
             ({}): a sweep lengthens its runs, never shortens them; move it away or choose \
             another --out",
            dir.display(),
            here.train.iterations
        ));
    }
    let progress = dir.join(PROGRESS_FILE);
    if !progress.exists() {
        return Ok(RunState::Fresh);
    }
    if is_finished(dir, config)? {
        return Ok(RunState::Finished);
    }
    Ok(
        match checkpoint::list(&dir.join(CHECKPOINTS_DIR)).is_empty() {
            true => RunState::Fresh,
            false => RunState::Resume,
        },
    )
}

fn is_finished(dir: &Path, config: &Config) -> Result<bool, String> {
    let table = ProgressTable::read(&dir.join(PROGRESS_FILE))?;
    let iterations = table.column("iteration").unwrap_or_default();
    let last = iterations.last().copied().flatten();
    if last != Some(config.train.iterations as f64) {
        return Ok(false);
    }
    let log = std::fs::read_to_string(dir.join("train.log")).unwrap_or_default();
    Ok(log
        .lines()
        .next_back()
        .is_some_and(|l| l.starts_with(DONE_LINE)))
}

/// The first line in which the two configs' files differ, as `there: LINE, here: LINE`.
fn first_difference(there: &Config, here: &Config) -> Option<String> {
    let (a, b) = (there.to_toml(), here.to_toml());
    let mut lines = a.lines().zip(b.lines());
    match lines.find(|(x, y)| x != y) {
        Some((x, y)) => Some(format!("there `{x}`, here `{y}`")),
        None => (a.lines().count() != b.lines().count()).then(|| "different keys".to_string()),
    }
}

/// An exclusive `flock` on `path` (created if need be), or `None` if another process holds it.
/// The lock lasts as long as any process holds the file open: a child given the descriptor
/// keeps it after its parent died.
pub fn try_lock(path: &Path) -> Result<Option<File>, String> {
    let file = OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(path)
        .map_err(|e| format!("cannot open {}: {e}", path.display()))?;
    // SAFETY: flock on a descriptor this function owns.
    let got = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if got == 0 {
        return Ok(Some(file));
    }
    let e = std::io::Error::last_os_error();
    match e.raw_os_error() {
        Some(libc::EWOULDBLOCK) => Ok(None),
        _ => Err(format!("cannot lock {}: {e}", path.display())),
    }
}
