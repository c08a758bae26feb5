//! Resuming a run from its newest intact checkpoint, and rolling back to it after non-finite
//! values: damaged checkpoints are moved aside, progress.csv is cut back to the checkpoint's rows.

use std::fs::{self, OpenOptions};
use std::path::{Path, PathBuf};

use hiu_envs::acting::ActorState;

use super::board::{Board, ClosePoint};
use super::checkpoint::{self, CHECKPOINTS_DIR};
use super::error::{io_error, TrainError};
use super::memory_check::check_memory;
use super::progress::ProgressTable;
use super::progress::{progress_header, DataCounters};
use super::progress_file::{ProgressFile, PROGRESS_FILE};
use super::run_lock::lock_run;
use super::run_log::{Display, RunLog};
use super::session::{RunFiles, Session};
use super::state::{Refusal, Restored};
use hiu_algo::tasks::{current_column_name, nets_of};
use hiu_config::{kernel_name, Config, ConfigError, Precision};

/// Rollbacks one process does before it stops the run: data that poisons the networks once
/// mostly poisons them again.
const MAX_ROLLBACKS: u64 = 3;

impl Session {
    /// Rebuilds the session of the run in `run_dir` from its newest intact checkpoint, with
    /// progress.csv cut back to the checkpoint's rows; also returns the in-process actors'
    /// states it holds. Damaged checkpoints are reported by file, moved aside (`NAME.refused`)
    /// and skipped; one that is intact but does not fit the run's config stops the resume.
    /// With `total_steps` the run is that many env steps long from now on (a finished run
    /// trains on), recorded in its config.toml; the checkpoint must not be past it.
    pub fn resume(
        run_dir: &Path,
        total_steps: Option<u64>,
        display: Display,
    ) -> Result<(Session, Vec<ActorState>), TrainError> {
        let config_path = run_dir.join("config.toml");
        let mut config = Config::load(&config_path)?;
        // Read only so far: nothing is written before the lock is held.
        let lock = lock_run(run_dir)?;
        if config.run.kernel.is_none() {
            // Written before `train.precision` existed, when every product was f32: resume
            // in f32, not in the default that came later.
            config.train.precision = Precision::F32;
        }
        let recorded_iterations = config.train.iterations;
        if let Some(steps) = total_steps {
            config.set_total_env_steps(&format!("--steps {steps}"), steps)?;
        }
        let (spec, policy, tasks) = nets_of(&config)?;
        check_memory(&config, &spec, &policy)?;
        let dir = run_dir.join(CHECKPOINTS_DIR);
        if checkpoint::list(&dir).is_empty() {
            return Err(TrainError::Io(format!(
                "{} holds no checkpoint to resume from",
                dir.display()
            )));
        }
        let log_path = run_dir.join("train.log");
        let log_file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .map_err(|e| io_error("open", &log_path, e))?;
        let log = RunLog::new(log_file, display, config.total_env_steps() as u64);
        let progress = ProgressFile::open(run_dir)?;
        let files = RunFiles {
            lock,
            log,
            progress,
        };
        let mut session = Session::assemble(&config, spec, policy, tasks, run_dir, files)?;

        let (path, restored) = session.newest_checkpoint("resuming from")?;
        if config.train.iterations != recorded_iterations {
            session.set_length(&config_path, recorded_iterations, &restored)?;
        }
        session.cut_back(restored.evaluations.len(), true)?;
        if restored.replay.is_none() {
            session.recorder.log.warning(
                "the checkpoint holds no replay buffer (checkpoint.include_replay = false): \
                 training goes on from an empty one, unlike an uninterrupted run",
            );
        }
        let actors = session.apply(restored);
        session.log(&format!(
            "resumed from {} at iteration {} (+{} env steps), {} env steps, {} grad steps, by hiu {}",
            path.display(),
            session.trainer.iteration,
            session.trainer.iteration_steps,
            session.trainer.env_steps,
            session.trainer.grad_steps,
            crate::VERSION
        ));
        let kernel = session.trainer.agent.products();
        session.log(&super::session::products_line(kernel));
        if let Some(recorded) = config.run.kernel.as_deref() {
            if recorded != kernel_name(kernel) {
                session.recorder.log.warning(&format!(
                    "the run's products ran on {recorded} and now run on {}: the resumed run \
                     no longer matches an uninterrupted one bit for bit",
                    kernel_name(kernel)
                ));
            }
        }
        session.recorder.log.progress(session.trainer.env_steps);
        Ok((session, actors))
    }

    /// Records the run's new length (the session's `train.iterations`, `recorded` before) in
    /// its config.toml, once the checkpoint it resumes from is known not to be past it.
    fn set_length(
        &mut self,
        config_path: &Path,
        recorded: usize,
        restored: &Restored,
    ) -> Result<(), TrainError> {
        let per = self.config.train.steps_per_iteration;
        let at = restored.counters.iteration * per + restored.counters.iteration_steps;
        let total = self.config.total_env_steps();
        if at > total {
            return Err(TrainError::Config(ConfigError(format!(
                "--steps {total}: the run's newest checkpoint is already {at} env steps in"
            ))));
        }
        let mut on_disk = Config::load(config_path)?;
        on_disk.train.iterations = self.config.train.iterations;
        // Replaced whole: a kill mid-write must not leave a run without its config.
        hiu_shared::file::replace_synced(config_path, on_disk.to_toml().as_bytes())
            .map_err(|e| io_error("write", config_path, e))?;
        self.log(&format!(
            "the run's length changes from {recorded} to {} iterations ({} to {total} env steps), \
             recorded in {}",
            self.config.train.iterations,
            recorded * per,
            config_path.display()
        ));
        Ok(())
    }

    /// The newest intact checkpoint of the run, decoded. Damaged ones are reported by file,
    /// moved aside (`NAME.refused`) and skipped; one that is intact but does not fit the run's
    /// config is an error.
    fn newest_checkpoint(&mut self, purpose: &str) -> Result<(PathBuf, Restored), TrainError> {
        let dir = self.run_dir.join(CHECKPOINTS_DIR);
        let mut refused = 0;
        let mut chosen = None;
        for candidate in checkpoint::list(&dir) {
            match self.read_checkpoint(&candidate) {
                Ok(restored) => {
                    chosen = Some((candidate, restored));
                    break;
                }
                Err(Refusal::Damaged(why)) => {
                    refused += 1;
                    let mut aside = candidate.clone().into_os_string();
                    aside.push(".refused");
                    let moved = match fs::rename(&candidate, &aside) {
                        Ok(()) => format!("; moved to {}", Path::new(&aside).display()),
                        Err(_) => String::new(),
                    };
                    self.recorder.log.warning(&format!(
                        "refusing checkpoint {}: {why}{moved}",
                        candidate.display()
                    ));
                }
                Err(Refusal::Incompatible(why)) => {
                    return Err(TrainError::Io(format!(
                        "checkpoint {} does not fit {}: {why}",
                        candidate.display(),
                        self.run_dir.join("config.toml").display()
                    )))
                }
            }
        }
        let (path, restored) = chosen.ok_or_else(|| {
            TrainError::Io(format!("no intact checkpoint left in {}", dir.display()))
        })?;
        if refused > 0 {
            self.recorder.log.warning(&format!(
                "{purpose} the newest intact checkpoint, {}",
                path.display()
            ));
        }
        Ok((path, restored))
    }

    /// After a gradient step whose loss or parameters are not finite (`why`, naming the
    /// network): logs one line, and goes back to the newest checkpoint (its networks, replay
    /// and progress rows; the data counters go on) so that the bad values are never trained
    /// on, saved or broadcast. Returns the checkpoint's in-process actor states. Without a
    /// checkpoint, or after `MAX_ROLLBACKS` (the same data would fail the same way), the run
    /// stops with an error.
    pub fn roll_back(&mut self, why: &str) -> Result<Vec<ActorState>, TrainError> {
        self.checkpointer.rollbacks = self.checkpointer.rollbacks.saturating_add(1);
        let at = format!(
            "iteration {} (gradient step {}): {why}",
            self.trainer.iteration, self.trainer.grad_steps
        );
        let dir = self.run_dir.join(CHECKPOINTS_DIR);
        if self.checkpointer.rollbacks > MAX_ROLLBACKS || checkpoint::list(&dir).is_empty() {
            let reason = if self.checkpointer.rollbacks > MAX_ROLLBACKS {
                format!("{MAX_ROLLBACKS} rollbacks already")
            } else {
                "no checkpoint to roll back to".to_string()
            };
            let line = format!("{at}; {reason}: stopping the run");
            self.log(&line);
            return Err(TrainError::Io(line));
        }
        let (path, restored) = self.newest_checkpoint("rolling back to")?;
        self.log(&format!(
            "{at}; rollback {} to checkpoint {}",
            self.checkpointer.rollbacks,
            path.display()
        ));
        self.cut_back(restored.evaluations.len(), false)?;
        // The refusals so far stay counted; the episodes are those of the restored replay.
        let data = DataCounters {
            episodes: restored.data.episodes,
            ..self.recorder.data.clone()
        };
        let actors = self.apply(restored);
        self.recorder.data = data;
        Ok(actors)
    }

    /// progress.csv and the TensorBoard events cut back to a checkpoint's `rows` rows: on
    /// `resuming`, by a new process whose board opens the run's files.
    fn cut_back(&mut self, rows: usize, resuming: bool) -> Result<(), TrainError> {
        self.truncate_progress(rows)?;
        let wanted = match resuming {
            true => self.config.run.tensorboard,
            false => self.recorder.board.is_on(),
        };
        if !wanted {
            return Ok(());
        }
        let board = self.last_row().and_then(|row| match resuming {
            true => Board::resume(&self.run_dir, row).map(|board| self.recorder.board = board),
            false => self.recorder.board.cut(row),
        });
        if let Err(warning) = board {
            self.recorder.log.warning(&warning);
        }
        Ok(())
    }

    /// Where progress.csv's last row closed its iteration.
    fn last_row(&self) -> Result<ClosePoint, String> {
        let path = self.run_dir.join(PROGRESS_FILE);
        let table = ProgressTable::read(&path)?;
        let last = |name: &str| -> Result<f64, String> {
            let values = table.numbers(name)?;
            let why = || format!("{} has no rows", path.display());
            values.last().copied().ok_or_else(why)
        };
        Ok(ClosePoint {
            env_steps: last("env_steps")? as u64,
            grad_steps: last("grad_steps")? as u64,
            wall_s: last("wall_s")?,
        })
    }

    /// Cuts progress.csv back to its header and the checkpoint's `rows` rows, adding the
    /// columns this build writes and an earlier one did not (logged; empty in earlier rows).
    fn truncate_progress(&mut self, rows: usize) -> Result<(), TrainError> {
        let header = progress_header(&self.spec, &self.tasks);
        let spec = &self.spec;
        let added = self
            .recorder
            .progress
            .truncate(&header, rows, |name| current_column_name(spec, name))?;
        if !added.is_empty() {
            self.log(&format!(
                "progress.csv: new columns {} (empty in the rows before this resume)",
                added.join(", ")
            ));
        }
        Ok(())
    }
}
