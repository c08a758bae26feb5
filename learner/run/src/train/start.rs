//! Starting a run, or resuming one, in the mode its config asks for.

use std::path::Path;

use hiu_envs::acting::Actor;

use super::in_process::{in_process_actor, run_in_process};
use crate::error::TrainError;
use crate::run_log::Display;
use crate::session::{RunPictures, Session, TrainOutcome};
use hiu_config::Config;

/// Trains per `config` into `run_dir` (created; must not hold a previous run): with
/// `actors.count` actor processes, or, with none, stepping the env in this process; draws
/// the finished run's `pictures`.
pub fn train(
    config: &Config,
    run_dir: &Path,
    display: Display,
    pictures: RunPictures,
) -> Result<TrainOutcome, TrainError> {
    let session = Session::create(config, run_dir, display)?;
    if config.actors.count == 0 {
        let actor = in_process_actor(&session)?;
        run_until_done_or_stopped(session, actor, pictures)
    } else {
        crate::distributed::run_with_actors(session, pictures)
    }
}

/// Runs the in-process loop to its end or, on Ctrl-C/SIGTERM, to the next env step, where it
/// writes a checkpoint to resume from; then saves the results.
fn run_until_done_or_stopped(
    mut session: Session,
    mut actor: Actor,
    pictures: RunPictures,
) -> Result<TrainOutcome, TrainError> {
    crate::stop_signal::install();
    let done = run_in_process(&mut session, &mut actor, |_| {
        crate::stop_signal::requested()
    })?;
    if !done {
        let path = session.checkpoint(&[actor.state()])?;
        let line = format!(
            "stopped by a signal after {} env steps: checkpoint {}; continue with hiu train --resume {}",
            session.trainer.env_steps,
            path.display(),
            session.run_dir.display()
        );
        session.log(&line);
    }
    session.finish(pictures)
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
    pictures: RunPictures,
) -> Result<TrainOutcome, TrainError> {
    let (mut session, actors) = Session::resume(run_dir, total_steps, display)?;
    if session.config.actors.count > 0 {
        // Remote actors start new episodes; the learner's state continues exactly.
        return crate::distributed::run_with_actors(session, pictures);
    }
    let mut actor = in_process_actor(&session)?;
    match actors.first() {
        Some(state) => actor
            .restore(state)
            .map_err(|e| TrainError::Io(format!("cannot restore the actor: {e}")))?,
        None => session.log("the checkpoint holds no actor: the actor starts a new episode"),
    }
    run_until_done_or_stopped(session, actor, pictures)
}
