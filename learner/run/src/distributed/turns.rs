//! What the learner loop decides, turn by turn. The feed admits batches and stops at an
//! iteration's end; here, and only here, an iteration's end leads to its evaluation and, when
//! due, a checkpoint, as the in-process loop (`train/in_process.rs`) does for its own steps.

use super::feed::ActorFeed;
use super::launcher::{ActorExit, Launcher};
use crate::error::TrainError;
use crate::session::Session;
use hiu_shared::wire::Transport;

/// Takes up to `limit` batches, closing each iteration they complete; the limit holds across
/// the iterations closed, so that a flood of data cannot keep the loop from learning and
/// broadcasting. Returns how many batches were admitted.
pub(super) fn take_batches(
    session: &mut Session,
    feed: &mut ActorFeed,
    limit: usize,
) -> Result<usize, TrainError> {
    let (mut left, mut admitted) = (limit, 0);
    loop {
        let drained = feed.drain(session, left)?;
        admitted += drained.admitted;
        left = left.saturating_sub(drained.taken);
        if !feed.at_iteration_end(session) {
            return Ok(admitted);
        }
        close_iteration(session, feed)?;
        if left == 0 {
            return Ok(admitted);
        }
    }
}

/// An iteration's end: its row (evaluated, or queued for an external env's evaluator), the
/// evaluator's turn, and the checkpoint when due. Remote actors' episodes are theirs: a
/// resume starts new ones, so the checkpoint holds no actor.
fn close_iteration(session: &mut Session, feed: &mut ActorFeed) -> Result<(), TrainError> {
    session.end_iteration(&feed.ingress.deliveries())?;
    feed.evaluation_turn(session)?;
    checkpoint_if_due(session, feed)
}

/// One gradient step (with the weights broadcast when due), then the checkpoint when due.
pub(super) fn learn(session: &mut Session, feed: &mut ActorFeed) -> Result<(), TrainError> {
    feed.learn(session)?;
    checkpoint_if_due(session, feed)
}

fn checkpoint_if_due(session: &mut Session, feed: &mut ActorFeed) -> Result<(), TrainError> {
    match session.checkpoint_due() {
        true => feed.checkpoint(session),
        false => Ok(()),
    }
}

/// Marks ended actors; what dead ones sent before they died is still readable, so it is taken
/// (closing the iterations it completes) before their resources are removed; then the
/// counters and actors.csv.
pub(super) fn keep_house(
    session: &mut Session,
    feed: &mut ActorFeed,
    transport: &Transport,
    launcher: &Launcher,
    exits: &[ActorExit],
) -> Result<(), TrainError> {
    if feed.mark_ended(session, transport, launcher, exits) {
        take_batches(session, feed, usize::MAX)?;
        feed.remove_dead_nodes(session, transport);
    }
    feed.count_actors(session, launcher);
    Ok(())
}
