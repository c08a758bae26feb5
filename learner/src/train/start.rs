//! Starting a run, or resuming one, in the mode its config asks for.

use std::path::Path;

use hiu_envs::acting::Actor;

use super::in_process::{in_process_actor, run_in_process};
use crate::config::Config;
use crate::plots::run_end::draw_run_end;
use crate::run::error::TrainError;
use crate::run::run_log::Display;
use crate::run::session::{Session, TrainOutcome};

/// Trains per `config` into `run_dir` (created; must not hold a previous run): with
/// `actors.count` actor processes, or, with none, stepping the env in this process.
pub fn train(
    config: &Config,
    run_dir: &Path,
    display: Display,
) -> Result<TrainOutcome, TrainError> {
    if config.actors.count == 0 {
        train_in_process(config, run_dir, display)
    } else {
        crate::distributed::run_with_actors(Session::create(config, run_dir, display)?)
    }
}

/// The paper's loop in one process: one env step, then `gradient_steps_per_env_step`
/// gradient steps. Deterministic for a seed.
fn train_in_process(
    config: &Config,
    run_dir: &Path,
    display: Display,
) -> Result<TrainOutcome, TrainError> {
    let session = Session::create(config, run_dir, display)?;
    let actor = in_process_actor(&session)?;
    run_until_done_or_stopped(session, actor)
}

/// Runs the in-process loop to its end or, on Ctrl-C/SIGTERM, to the next env step, where it
/// writes a checkpoint to resume from; then saves the results.
fn run_until_done_or_stopped(
    mut session: Session,
    mut actor: Actor,
) -> Result<TrainOutcome, TrainError> {
    crate::run::stop_signal::install();
    let done = run_in_process(&mut session, &mut actor, |_| {
        crate::run::stop_signal::requested()
    })?;
    if !done {
        let path = session.checkpoint(&[actor.state()])?;
        let line = format!(
            "stopped by a signal after {} env steps: checkpoint {}; continue with hiu train --resume {}",
            session.env_steps,
            path.display(),
            session.run_dir.display()
        );
        session.log(&line);
    }
    session.finish(draw_run_end)
}

/// Continues the run in `run_dir` from its newest intact checkpoint to its end, in the run's
/// mode. In-process, progress.csv, the counters and (with the checkpoint's replay buffer and
/// actor) every number come out as in an uninterrupted run; with actor processes the actors
/// start new episodes. `total_steps` makes the run that long, so a finished run trains on as
/// if it had been started with that length.
pub fn resume(
    run_dir: &Path,
    total_steps: Option<u64>,
    display: Display,
) -> Result<TrainOutcome, TrainError> {
    let (mut session, actors) = Session::resume(run_dir, total_steps, display)?;
    if session.config.actors.count > 0 {
        // Remote actors start new episodes; the learner's state continues exactly.
        return crate::distributed::run_with_actors(session);
    }
    let mut actor = in_process_actor(&session)?;
    match actors.first() {
        Some(state) => actor
            .restore(state)
            .map_err(|e| TrainError::Io(format!("cannot restore the actor: {e}")))?,
        None => session.log("the checkpoint holds no actor: the actor starts a new episode"),
    }
    run_until_done_or_stopped(session, actor)
}
