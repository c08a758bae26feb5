//! `hiu sweep`: runs a grid's runs as child `hiu train` processes, a few at a time, each in its
//! own folder; a second invocation skips what is finished and resumes what was interrupted.

use std::collections::{BTreeSet, VecDeque};
use std::fs::{self, File, OpenOptions};
use std::os::fd::AsRawFd;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use super::display::{duration, SweepDisplay};
use super::grid::{load_grid, select, SweepRun};
use super::run_state::{inspect, try_lock, RunState};
use hiu_run::progress_file::PROGRESS_FILE;

/// A child's stdout and stderr, appended to across attempts, in its run folder.
pub const SWEEP_LOG: &str = "sweep.log";
/// Held by the sweep on its output folder, and by each child (inherited) on its run folder.
const LOCK_FILE: &str = ".sweep.lock";

/// Why a sweep did not end with every run finished.
#[derive(Debug)]
pub enum SweepError {
    /// The sweep file or the output folder does not allow starting (nothing was run).
    Refused(String),
    /// Some runs failed; the others went on.
    Failed(String),
    /// Ctrl-C or SIGTERM: every running run stopped at a checkpoint.
    Stopped(String),
}

impl SweepError {
    /// The exit code of `hiu sweep`: 2 refused, 1 failed runs, 130 stopped (as after SIGINT).
    pub fn exit_code(&self) -> u8 {
        match self {
            SweepError::Refused(_) => 2,
            SweepError::Failed(_) => 1,
            SweepError::Stopped(_) => 130,
        }
    }
}

impl std::fmt::Display for SweepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SweepError::Refused(t) | SweepError::Failed(t) | SweepError::Stopped(t) => {
                f.write_str(t)
            }
        }
    }
}

/// Runs sweep `file` into `out` (default `runs/sweeps/<file stem>`), `jobs` runs at a time
/// (default: as many as the cores hold, given each run's learner threads and actors); with
/// `only`, just the runs whose folder name starts with one of its prefixes.
pub fn run_sweep(
    file: &Path,
    out: Option<&Path>,
    jobs: Option<usize>,
    allow_dirty: bool,
    only: &[String],
) -> Result<String, SweepError> {
    if let Some(why) = dirty_refusal(hiu_run::VERSION, allow_dirty) {
        return Err(SweepError::Refused(why));
    }
    let runs = load_grid(file)
        .and_then(|runs| select(runs, only))
        .map_err(|e| SweepError::Refused(e.to_string()))?;
    let out = out.map_or_else(|| default_out(file), Path::to_path_buf);
    let jobs = match jobs {
        Some(0) => return Err(SweepError::Refused("--jobs 0: must be at least 1".into())),
        Some(n) => n,
        None => default_jobs(&runs),
    };
    let refuse = SweepError::Refused;
    fs::create_dir_all(&out)
        .map_err(|e| refuse(format!("cannot create {}: {e}", out.display())))?;
    let _lock = try_lock(&out.join(LOCK_FILE))
        .map_err(refuse)?
        .ok_or_else(|| refuse(format!("another hiu sweep is running on {}", out.display())))?;
    let states = runs
        .iter()
        .map(|r| inspect(&out.join(&r.name), &r.config))
        .collect::<Result<Vec<_>, _>>()
        .map_err(refuse)?;
    // Every planned run gets its folder and config now, so that a report lists the missing ones.
    for (run, state) in runs.iter().zip(&states) {
        let dir = out.join(&run.name);
        if *state == RunState::Fresh && !dir.join("config.toml").exists() {
            fs::create_dir_all(&dir)
                .and_then(|()| fs::write(dir.join("config.toml"), run.config.to_toml()))
                .map_err(|e| refuse(format!("cannot write {}: {e}", dir.display())))?;
        }
    }
    let count = |s: RunState| states.iter().filter(|&&x| x == s).count();
    let exe =
        std::env::current_exe().map_err(|e| refuse(format!("cannot find the hiu binary: {e}")))?;
    let mut sweep = Scheduler {
        display: SweepDisplay::new(&runs, &out),
        pending: (0..runs.len()).collect(),
        runs: &runs,
        out: &out,
        exe,
        jobs,
        running: Vec::new(),
        waiting: BTreeSet::new(),
        failed: Vec::new(),
        stopping: false,
    };
    sweep.display.line(&format!(
        "sweep {}: {} runs into {} ({} finished, {} to resume, {} to start), {jobs} at a time",
        file.display(),
        runs.len(),
        out.display(),
        count(RunState::Finished),
        count(RunState::Resume),
        count(RunState::Fresh)
    ));
    hiu_run::stop_signal::install();
    sweep.run()
}

fn default_out(file: &Path) -> PathBuf {
    let stem = file
        .file_stem()
        .map_or("sweep".into(), |s| s.to_string_lossy());
    Path::new("runs").join("sweeps").join(&*stem)
}

/// Runs the cores hold side by side: each needs a core per learner thread and per actor.
fn default_jobs(runs: &[SweepRun]) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let per_run = runs
        .iter()
        .map(|r| r.config.train.learner_threads + r.config.actors.count)
        .max()
        .unwrap_or(1);
    (cores / per_run).max(1)
}

struct Running {
    index: usize,
    child: Child,
    started: Instant,
    /// Keeps the run folder locked while the child lives (the child holds it too).
    _lock: File,
}

struct Scheduler<'a> {
    runs: &'a [SweepRun],
    out: &'a Path,
    exe: PathBuf,
    jobs: usize,
    pending: VecDeque<usize>,
    running: Vec<Running>,
    /// Pending runs whose folder a process of an earlier sweep still holds (already reported).
    waiting: BTreeSet<usize>,
    failed: Vec<String>,
    stopping: bool,
    display: SweepDisplay,
}

impl Scheduler<'_> {
    fn run(&mut self) -> Result<String, SweepError> {
        loop {
            if !self.stopping && hiu_run::stop_signal::requested() {
                self.stop_all();
            }
            if !self.stopping {
                self.start_more();
            }
            self.reap();
            self.display
                .update(&self.running.iter().map(|r| r.index).collect::<Vec<_>>());
            if self.running.is_empty() && (self.stopping || self.pending.is_empty()) {
                break;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        self.display.finish();
        let done = self.display.finished_runs();
        let summary = format!("{done} of {} runs finished", self.runs.len());
        if self.stopping {
            Err(SweepError::Stopped(format!(
                "stopped by a signal: {summary}; the same command resumes the others"
            )))
        } else if !self.failed.is_empty() {
            Err(SweepError::Failed(format!(
                "{summary}; {} failed: {}",
                self.failed.len(),
                self.failed.join("; ")
            )))
        } else {
            Ok(summary)
        }
    }

    /// Ctrl-C or SIGTERM: every child checkpoints and stops (on a terminal Ctrl-C reached
    /// them already; SIGTERM again is harmless), no run starts any more.
    fn stop_all(&mut self) {
        self.stopping = true;
        self.display.line(&format!(
            "stopping: asking the {} running runs to checkpoint and stop",
            self.running.len()
        ));
        for r in &self.running {
            // SAFETY: a signal to our own child, which has not been reaped yet.
            unsafe { libc::kill(r.child.id() as libc::pid_t, libc::SIGTERM) };
        }
    }

    /// Starts pending runs while fewer than `jobs` run, in grid order, passing over those
    /// whose folder is still held by a process of an earlier sweep.
    fn start_more(&mut self) {
        let mut passed = VecDeque::new();
        while self.running.len() < self.jobs {
            let Some(index) = self.pending.pop_front() else {
                break;
            };
            let dir = self.out.join(&self.runs[index].name);
            match try_lock(&dir.join(LOCK_FILE)) {
                Ok(Some(lock)) => self.start(index, lock),
                Ok(None) => {
                    if self.waiting.insert(index) {
                        self.display.line(&format!(
                            "waiting for {}: a process of an earlier sweep still holds it",
                            self.runs[index].name
                        ));
                    }
                    passed.push_back(index);
                }
                Err(e) => self.fail(index, e),
            }
        }
        passed.append(&mut self.pending);
        self.pending = passed;
    }

    /// Starts (or resumes, or skips) run `index`, whose folder `lock` holds.
    fn start(&mut self, index: usize, lock: File) {
        let run = &self.runs[index];
        let dir = self.out.join(&run.name);
        let state = match inspect(&dir, &run.config) {
            Ok(state) => state,
            Err(e) => return self.fail(index, e),
        };
        let verb = match state {
            RunState::Finished => {
                self.display
                    .finished(index, &format!("skip {}: finished", run.name));
                return;
            }
            RunState::Resume => "resume",
            RunState::Fresh => "start",
        };
        // A run stopped before its first checkpoint has nothing to resume from: it starts over,
        // as long as the sweep asks now.
        let stale = dir.join(PROGRESS_FILE);
        if state == RunState::Fresh {
            if stale.exists() {
                if let Err(e) = fs::remove_file(&stale) {
                    return self.fail(index, format!("cannot remove {}: {e}", stale.display()));
                }
            }
            let config = dir.join("config.toml");
            if let Err(e) = fs::write(&config, run.config.to_toml()) {
                return self.fail(index, format!("cannot write {}: {e}", config.display()));
            }
        }
        let resume = (state == RunState::Resume).then(|| run.config.total_env_steps());
        match spawn(&self.exe, &dir, resume, &lock) {
            Ok(child) => {
                self.display.line(&format!("{verb} {}", run.name));
                self.running.push(Running {
                    index,
                    child,
                    started: Instant::now(),
                    _lock: lock,
                });
            }
            Err(e) => self.fail(index, format!("cannot start hiu train: {e}")),
        }
    }

    /// Collects the children that ended and says how each did.
    fn reap(&mut self) {
        let mut i = 0;
        while i < self.running.len() {
            let status = match self.running[i].child.try_wait() {
                Ok(None) => {
                    i += 1;
                    continue;
                }
                Ok(Some(status)) => Ok(status),
                Err(e) => Err(e),
            };
            let r = self.running.swap_remove(i);
            let run = &self.runs[r.index];
            let dir = self.out.join(&run.name);
            let took = duration(r.started.elapsed().as_secs_f64());
            let state = inspect(&dir, &run.config);
            match (status, state) {
                (Ok(s), Ok(RunState::Finished)) if s.success() => {
                    let line = format!("done {} in {took}", run.name);
                    self.display.finished(r.index, &line);
                }
                (_, Ok(_)) if self.stopping => {
                    self.display
                        .line(&format!("stopped {} at a checkpoint", run.name));
                }
                (status, _) => {
                    let how = match status {
                        Ok(s) if s.success() => "ended before its last iteration".to_string(),
                        Ok(s) => match (s.code(), s.signal()) {
                            (Some(code), _) => format!("exit code {code}"),
                            (_, signal) => format!("killed by signal {}", signal.unwrap_or(0)),
                        },
                        Err(e) => format!("cannot wait for it: {e}"),
                    };
                    let log = dir.join(SWEEP_LOG);
                    let last = fs::read_to_string(&log).unwrap_or_default();
                    let last = last.lines().next_back().unwrap_or("").trim().to_string();
                    self.fail(r.index, format!("{how} ({last}); log {}", log.display()));
                }
            }
        }
    }

    fn fail(&mut self, index: usize, why: String) {
        let entry = format!("{}: {why}", self.runs[index].name);
        self.display.line(&format!("failed {entry}"));
        self.failed.push(entry);
    }
}

/// `hiu train` on run folder `dir` (from its config.toml, or `--resume` to `resume` env
/// steps), quiet, its output appended to `dir/sweep.log`. The child gets SIGTERM (checkpoint
/// and stop) if the sweep dies, even by `kill -9`, and inherits `lock`, so a later sweep waits
/// until it has stopped.
fn spawn(exe: &Path, dir: &Path, resume: Option<usize>, lock: &File) -> std::io::Result<Child> {
    let log = OpenOptions::new()
        .create(true)
        .append(true)
        .open(dir.join(SWEEP_LOG))?;
    let mut command = Command::new(exe);
    let dir_arg = dir.as_os_str();
    if let Some(steps) = resume {
        command.args(["train".as_ref(), "--resume".as_ref(), dir_arg]);
        command.args(["--steps".to_string(), steps.to_string()]);
    } else {
        let config = dir.join("config.toml");
        command.args(["train".as_ref(), "--config".as_ref(), config.as_os_str()]);
        command.args(["--run-dir".as_ref(), dir_arg]);
    }
    command
        .arg("--quiet")
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log);
    let parent = std::process::id() as libc::pid_t;
    let fd = lock.as_raw_fd();
    // SAFETY: between fork and exec only async-signal-safe calls (prctl, getppid, fcntl).
    unsafe {
        command.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The sweep may have died before prctl took effect.
            if libc::getppid() != parent {
                return Err(std::io::Error::other("the sweep has gone"));
            }
            // The lock's descriptor survives exec (Rust opens files close-on-exec).
            if libc::fcntl(fd, libc::F_SETFD, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    command.spawn()
}

/// Why a sweep must not start from a `hiu` of `version`: built from uncommitted sources
/// (`-dirty`), its runs could not name the code they ran; `allow_dirty` runs it anyway.
pub fn dirty_refusal(version: &str, allow_dirty: bool) -> Option<String> {
    (version.contains("-dirty)") && !allow_dirty).then(|| {
        format!(
            "this hiu ({version}) was built from uncommitted sources, so the sweep's runs could \
             not name their code: commit and rebuild, or pass --allow-dirty"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::dirty_refusal;

    #[test]
    fn a_dirty_build_refuses_a_sweep_unless_allowed() {
        let dirty = "0.1.0 (commit 0cd45a9a1b2c-dirty)";
        let why = dirty_refusal(dirty, false).unwrap();
        assert_eq!(
            why,
            "this hiu (0.1.0 (commit 0cd45a9a1b2c-dirty)) was built from uncommitted sources, so \
             the sweep's runs could not name their code: commit and rebuild, or pass --allow-dirty"
        );
        assert_eq!(dirty_refusal(dirty, true), None);
        assert_eq!(dirty_refusal("0.1.0 (commit 0cd45a9a1b2c)", false), None);
        // Outside a git checkout there is no commit to name, nor a dirty one.
        assert_eq!(dirty_refusal("0.1.0 (commit unknown)", false), None);
    }
}
