//! Starts the run's actor processes and restarts crashed ones with backoff.

use std::fs::{self, OpenOptions};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use hiu_shared::run_folder::{slot_file, ACTORS_DIR};
use hiu_shared::Rng;

use hiu_config::ActorsConfig;

/// The first restart waits this long; each further one twice as long.
const FIRST_BACKOFF: Duration = Duration::from_millis(250);
const MAX_BACKOFF: Duration = Duration::from_secs(8);
/// A process that fails within this long of its start, twice the same way (the same end of
/// its log), has a fault a restart cannot mend (a missing module, a wrong env): it is not
/// restarted again.
const START_UP: Duration = Duration::from_secs(10);

/// How an actor process ended, as the launcher saw it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ActorExit {
    pub actor_id: u32,
    pub pid: u32,
    /// Exit code 0: it stopped on purpose (no restart).
    pub clean: bool,
    pub description: String,
    /// The run's evaluator, not an actor.
    pub evaluator: bool,
}

struct Slot {
    id: u32,
    /// The evaluator of an external env's run (`--evaluate`): restarted like an actor, but
    /// no actor.
    evaluator: bool,
    child: Option<Child>,
    restarts: usize,
    /// When a crashed actor is due to start again.
    restart_at: Option<Instant>,
    /// When its process started.
    started: Instant,
    /// How its last process failed (its log's tail), if that was within `START_UP`.
    startup_failure: Option<String>,
}

/// The actor processes of `hiu train`: `hiu actor --run RUN_DIR --id I --seed S` (or the
/// configured actor command with those arguments appended), each logging to
/// `RUN_DIR/actors/actor-I.log`; for an external env also its evaluator, the same command with
/// `--evaluate`, logging to `RUN_DIR/actors/evaluator.log`.
pub struct Launcher {
    /// The program and its first arguments.
    command: Vec<std::ffi::OsString>,
    /// Where they run (`actors.workdir`; unset: where `hiu` runs).
    workdir: Option<PathBuf>,
    /// Niceness steps below the learner (`actors.nice`).
    nice: i32,
    /// Absolute: the commands may run elsewhere.
    run_dir: PathBuf,
    slots: Vec<Slot>,
    max_restarts: usize,
    seeds: Rng,
    /// Restarts done, over all slots.
    pub restarts: u64,
    /// The latest crash: who, how, and the end of its log (for the run's last word when no
    /// actor is left).
    pub last_crash: Option<String>,
    /// A process failed at start-up the same way twice: the run's command or env is at fault.
    pub startup_fault: bool,
}

impl Launcher {
    /// Starts `actors.count` actors: `actors.command` (program, then its first arguments), or
    /// this `hiu` binary's `actor` subcommand when it is empty; and an evaluator when
    /// `evaluator`. Each slot restarts up to `actors.max_restarts` times.
    pub fn start(
        run_dir: &Path,
        actors: &ActorsConfig,
        seed: u64,
        evaluator: bool,
    ) -> Result<Launcher, String> {
        let command = match actors.program() {
            None => {
                let exe = std::env::current_exe()
                    .map_err(|e| format!("cannot find the hiu binary: {e}"))?;
                vec![exe.into_os_string(), "actor".into()]
            }
            Some(program) => std::iter::once(program.into_os_string())
                .chain(actors.command[1..].iter().map(Into::into))
                .collect(),
        };
        if let Some(dir) = actors.workdir.as_ref().filter(|d| !d.is_dir()) {
            return Err(format!("actors.workdir {}: no such folder", dir.display()));
        }
        let count = actors.count;
        let run_dir = std::path::absolute(run_dir)
            .map_err(|e| format!("cannot resolve {}: {e}", run_dir.display()))?;
        let logs = run_dir.join(ACTORS_DIR);
        fs::create_dir_all(&logs).map_err(|e| format!("cannot create {}: {e}", logs.display()))?;
        let mut launcher = Launcher {
            command,
            workdir: actors.workdir.clone(),
            nice: actors.nice,
            run_dir,
            slots: (0..count as u32 + evaluator as u32)
                .map(|id| Slot {
                    id,
                    evaluator: id == count as u32,
                    child: None,
                    restarts: 0,
                    restart_at: None,
                    started: Instant::now(),
                    startup_failure: None,
                })
                .collect(),
            max_restarts: actors.max_restarts,
            seeds: Rng::new(seed),
            restarts: 0,
            last_crash: None,
            startup_fault: false,
        };
        for i in 0..launcher.slots.len() {
            launcher.spawn(i)?;
        }
        Ok(launcher)
    }

    fn spawn(&mut self, slot: usize) -> Result<(), String> {
        let Slot { id, evaluator, .. } = self.slots[slot];
        let log_path = slot_log(&self.run_dir, id, evaluator);
        let log = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .map_err(|e| format!("cannot open {}: {e}", log_path.display()))?;
        let err = log
            .try_clone()
            .map_err(|e| format!("cannot open {}: {e}", log_path.display()))?;
        let mut command = Command::new(&self.command[0]);
        if let Some(dir) = &self.workdir {
            command.current_dir(dir);
        }
        let nice = self.nice;
        // SAFETY: between fork and exec only nice(2), which is async-signal-safe. A refusal
        // leaves the process at the learner's priority, which is no fault.
        unsafe {
            command.pre_exec(move || {
                libc::nice(nice);
                Ok(())
            });
        }
        let child = command
            .args(&self.command[1..])
            .arg("--run")
            .arg(&self.run_dir)
            .args(["--id", &id.to_string()])
            .args(["--seed", &self.seeds.next_u64().to_string()])
            .args(evaluator.then_some("--evaluate"))
            .stdin(Stdio::null())
            .stdout(log)
            .stderr(err)
            .spawn()
            .map_err(|e| {
                format!(
                    "cannot start {} ({}): {e}",
                    label(id, evaluator),
                    self.command[0].to_string_lossy()
                )
            })?;
        self.slots[slot].child = Some(child);
        self.slots[slot].restart_at = None;
        self.slots[slot].started = Instant::now();
        Ok(())
    }

    /// Reaps ended actors, schedules restarts of crashed ones (with backoff, up to the limit)
    /// and starts those that are due. Returns the exits seen and lines worth logging.
    pub fn poll(&mut self, log: &mut dyn FnMut(String)) -> Vec<ActorExit> {
        let mut exits = Vec::new();
        for i in 0..self.slots.len() {
            let slot = &mut self.slots[i];
            if let Some(child) = &mut slot.child {
                if let Ok(Some(status)) = child.try_wait() {
                    let exit = ActorExit {
                        actor_id: slot.id,
                        pid: child.id(),
                        clean: status.success(),
                        description: describe(status),
                        evaluator: slot.evaluator,
                    };
                    let who = label(slot.id, slot.evaluator);
                    slot.child = None;
                    if !exit.clean {
                        let why = log_tail(&slot_log(&self.run_dir, slot.id, slot.evaluator));
                        self.last_crash = Some(format!(
                            "{who} (pid {}) {}; {why}",
                            exit.pid, exit.description
                        ));
                        let early = slot.started.elapsed() < START_UP;
                        let again = early && slot.startup_failure.as_ref() == Some(&why);
                        slot.startup_failure = early.then(|| why.clone());
                        self.startup_fault |= again;
                        if again {
                            log(format!(
                                "{who} (pid {}) {}: not restarted (it failed the same way at \
                                 its last start, within {} s: a restart cannot mend it); {why}",
                                exit.pid,
                                exit.description,
                                START_UP.as_secs()
                            ));
                        } else if slot.restarts < self.max_restarts {
                            let backoff = (FIRST_BACKOFF * 2u32.pow(slot.restarts.min(5) as u32))
                                .min(MAX_BACKOFF);
                            slot.restart_at = Some(Instant::now() + backoff);
                            log(format!(
                                "{who} (pid {}) {}: restarting in {} ms ({} of {} restarts); {why}",
                                exit.pid,
                                exit.description,
                                backoff.as_millis(),
                                slot.restarts + 1,
                                self.max_restarts
                            ));
                        } else {
                            log(format!(
                                "{who} (pid {}) {}: not restarted (limit of {} restarts \
                                 reached); {why}",
                                exit.pid, exit.description, self.max_restarts
                            ));
                        }
                    }
                    exits.push(exit);
                }
            }
            let slot = &mut self.slots[i];
            if slot.restart_at.is_some_and(|t| Instant::now() >= t) {
                slot.restarts += 1;
                self.restarts += 1;
                if let Err(e) = self.spawn(i) {
                    log(e);
                    self.slots[i].restart_at = None;
                }
            }
        }
        exits
    }

    /// Asks every actor to stop (SIGTERM), waits up to `grace` while `tick` keeps the learner
    /// answering, then kills what is left. Returns the exits seen.
    pub fn stop(&mut self, grace: Duration, tick: &mut dyn FnMut()) -> Vec<ActorExit> {
        for slot in &mut self.slots {
            slot.restart_at = None;
            if let Some(child) = &slot.child {
                // SAFETY: kill(2) on the pid of a child we have not reaped.
                unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
            }
        }
        let start = Instant::now();
        let mut exits = Vec::new();
        while self.slots.iter().any(|s| s.child.is_some()) {
            tick();
            for slot in &mut self.slots {
                let Some(child) = &mut slot.child else {
                    continue;
                };
                let ended = match child.try_wait() {
                    Ok(Some(status)) => Some((status.success(), describe(status))),
                    Ok(None) if start.elapsed() > grace => {
                        let _ = child.kill();
                        let _ = child.wait();
                        Some((false, "killed: it did not stop in time".to_string()))
                    }
                    Ok(None) => None,
                    Err(e) => Some((false, format!("lost: {e}"))),
                };
                if let Some((clean, description)) = ended {
                    exits.push(ActorExit {
                        actor_id: slot.id,
                        pid: child.id(),
                        clean,
                        description,
                        evaluator: slot.evaluator,
                    });
                    slot.child = None;
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        exits
    }

    /// Whether no actor runs and none is due to restart (all stopped, or crashed past the
    /// restart limit); the evaluator does not count.
    pub fn exhausted(&self) -> bool {
        self.slots
            .iter()
            .filter(|s| !s.evaluator)
            .all(|s| s.child.is_none() && s.restart_at.is_none())
    }

    /// Whether the run's evaluator has ended for good: not running, and no restart due (it
    /// crashed past the restart limit). False for a run without one.
    pub fn evaluator_exhausted(&self) -> bool {
        self.slots
            .iter()
            .any(|s| s.evaluator && s.child.is_none() && s.restart_at.is_none())
    }

    /// The pid of the running evaluator, if the run has one and it runs now.
    pub fn evaluator_pid(&self) -> Option<u32> {
        let slot = self.slots.iter().find(|s| s.evaluator)?;
        slot.child.as_ref().map(|c| c.id())
    }

    /// The pids of the running actors, by slot.
    pub fn pids(&self) -> Vec<(u32, u32)> {
        self.slots
            .iter()
            .filter_map(|s| s.child.as_ref().map(|c| (s.id, c.id())))
            .collect()
    }
}

/// A learner that ends on an error leaves no actor behind (their stale shared-memory files are
/// removed by the next run on the same folder).
impl Drop for Launcher {
    fn drop(&mut self) {
        for slot in &mut self.slots {
            if let Some(child) = &mut slot.child {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}

/// Where a slot's process writes its output: an actor's slot file, or the evaluator's log.
fn slot_log(run_dir: &Path, id: u32, evaluator: bool) -> PathBuf {
    match evaluator {
        true => evaluator_log(run_dir),
        false => slot_file(run_dir, id, "log"),
    }
}

/// Lines of a crashed process's log shown where the crash is logged.
const LOG_TAIL_LINES: usize = 3;
/// At most this many characters of each.
const LOG_TAIL_WIDTH: usize = 300;

/// "its log PATH ends: LINE / LINE / LINE": why a process ended is mostly in its last lines
/// (a Python traceback's last is the error), which the terminal would otherwise never show.
fn log_tail(path: &Path) -> String {
    let text = fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<String> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(|l| l.chars().take(LOG_TAIL_WIDTH).collect())
        .collect();
    let tail = &lines[lines.len().saturating_sub(LOG_TAIL_LINES)..];
    match tail.is_empty() {
        true => format!("its log {} is empty", path.display()),
        false => format!("its log {} ends: {}", path.display(), tail.join(" / ")),
    }
}

/// Where the launched evaluator's output goes (the learner's messages name it).
pub fn evaluator_log(run_dir: &Path) -> PathBuf {
    run_dir.join(ACTORS_DIR).join("evaluator.log")
}

fn label(id: u32, evaluator: bool) -> String {
    match evaluator {
        true => "the evaluator".to_string(),
        false => format!("actor {id}"),
    }
}

fn describe(status: std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(0), _) => "stopped".to_string(),
        (Some(code), _) => format!("exited with code {code}"),
        (None, Some(signal)) => format!("was killed by signal {signal}"),
        (None, None) => "ended".to_string(),
    }
}
