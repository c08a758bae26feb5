//! The feed's roll of actors: which ones ended (launcher exits, dead and vanished nodes), the
//! iceoryx2 resources of dead ones, actors.csv, and the end-of-run report per actor.

use hiu_shared::wire::{parse_actor_node_name, Transport};
use iceoryx2::prelude::NodeState;

use super::feed::ActorFeed;
use super::ingress::StreamState;
use super::launcher::{ActorExit, Launcher};
use crate::session::Session;

impl ActorFeed {
    /// Marks ended actors (launcher exits, dead and vanished nodes); says whether any node is
    /// dead, whose resources `remove_dead_nodes` removes once what it sent is drained.
    pub fn mark_ended(
        &mut self,
        session: &mut Session,
        transport: &Transport,
        launcher: &Launcher,
        exits: &[ActorExit],
    ) -> bool {
        self.follow_evaluator(launcher);
        for exit in exits {
            if exit.evaluator {
                // Its successor has not seen the unanswered requests.
                if let Some(evaluations) = &mut self.evaluations {
                    evaluations.forget_sent(session);
                }
                continue;
            }
            let state = if exit.clean {
                StreamState::Stopped
            } else {
                StreamState::Died
            };
            self.ingress.set_state(exit.actor_id, exit.pid, state);
        }
        let mut alive = Vec::new();
        let mut dead = false;
        for (name, state) in transport.nodes() {
            // Any dead node is cleaned up (a killed observer's ports too), actors' or not.
            dead |= matches!(state, NodeState::Dead(_));
            let Some((id, pid)) = parse_actor_node_name(&name) else {
                continue;
            };
            match state {
                NodeState::Alive(_) => alive.push((id, pid)),
                NodeState::Dead(_) => self.ingress.set_state(id, pid, StreamState::Died),
                _ => {}
            }
        }
        let launched = launcher.pids();
        for stream in &mut self.ingress.streams {
            let key = (stream.actor_id, stream.incarnation);
            if stream.state == StreamState::Live
                && !alive.contains(&key)
                && !launched.contains(&key)
            {
                stream.state = StreamState::Stopped;
            }
        }
        dead
    }

    /// Removes dead nodes' resources (after their sent batches are drained).
    pub fn remove_dead_nodes(&self, session: &mut Session, transport: &Transport) {
        let removed = transport.remove_dead_nodes();
        if !removed.is_empty() {
            session.log(&format!(
                "removed stale iceoryx2 resources of dead node(s): {}",
                removed.join(", ")
            ));
        }
    }

    /// The actor restarts so far into the counters, and actors.csv.
    pub fn count_actors(&self, session: &mut Session, launcher: &Launcher) {
        session.recorder.data.batches_mut().actor_restarts =
            self.restarts_before + launcher.restarts;
        self.write_actors_csv(session);
    }

    fn write_actors_csv(&self, session: &mut Session) {
        let csv = session.run_dir.join("actors.csv");
        // Replaced whole: a learner killed mid-write leaves the previous table, not an empty one.
        if let Err(e) = hiu_shared::file::replace(&csv, self.ingress.csv().as_bytes()) {
            session.log(&format!("cannot write {}: {e}", csv.display()));
        }
    }

    /// One log line per actor incarnation (and the rollbacks, if any), and the final
    /// actors.csv.
    pub fn report(&self, session: &mut Session) {
        if session.checkpointer.rollbacks > 0 {
            let line = format!(
                "{} rollback(s) after non-finite values",
                session.checkpointer.rollbacks
            );
            session.log(&line);
        }
        for s in &self.ingress.streams {
            session.log(&format!(
                "actor {} (pid {}, {}, {}{}): {} batches received, {} rejected, {} missing, {} transitions, policy lag mean {:.1} max {}",
                s.actor_id,
                s.incarnation,
                s.env,
                s.state.name(),
                if s.quarantined { ", quarantined" } else { "" },
                s.received,
                s.rejected,
                s.missing,
                s.transitions,
                s.lag_mean(),
                s.lag_max
            ));
        }
        if let Some(e) = &self.evaluations {
            session.log(&format!(
                "evaluator results: {} repeated answers ignored, {} rejected",
                e.repeated, e.rejected
            ));
        }
        self.write_actors_csv(session);
    }
}
