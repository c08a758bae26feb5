//! A starting learner makes the run's iceoryx2 prefix its own: it removes what a killed run
//! left, refuses to share the prefix with another live learner, and sees off the actors of
//! a learner that died (`kill -9`), which would otherwise hold the services it must create.

use std::time::{Duration, Instant};

use hiu_shared::wire::{parse_actor_node_name, Transport, LEARNER_NODE};

use crate::error::TrainError;

/// How long the actors of a dead learner get to leave on their own (they check on their
/// learner within 2 s of its death), and then after a SIGTERM, before a SIGKILL.
const STALE_ACTORS_LEAVE: Duration = Duration::from_secs(5);
const STALE_ACTORS_STOP: Duration = Duration::from_secs(2);

/// Makes the run's iceoryx2 prefix ours: removes what a killed run left, refuses to share
/// it with live processes of another learner, and waits for (then stops) the actors of a
/// learner that died.
pub fn claim_prefix(transport: &Transport, log: &mut dyn FnMut(&str)) -> Result<(), TrainError> {
    let removed = transport.remove_dead_nodes();
    if !removed.is_empty() {
        log(&format!(
            "removed stale iceoryx2 resources of dead node(s): {}",
            removed.join(", ")
        ));
    }
    if transport
        .live_node_names()
        .iter()
        .any(|n| n == LEARNER_NODE)
    {
        return Err(TrainError::Io(format!(
            "another learner is running on this run dir (iceoryx2 prefix {})",
            transport.prefix()
        )));
    }
    see_off_stale_actors(transport, log);
    transport.remove_dead_nodes();
    if transport.live_node_names().is_empty() {
        transport.remove_files();
    }
    Ok(())
}

/// The live actor nodes of the prefix, by name and pid. With no learner alive, every one of
/// them followed a learner that is gone.
fn stale_actors(transport: &Transport) -> Vec<(String, u32)> {
    transport
        .live_node_names()
        .into_iter()
        .filter_map(|name| parse_actor_node_name(&name).map(|(_, pid)| (name, pid)))
        .collect()
}

/// Waits up to `STALE_ACTORS_LEAVE` for the actors of a dead learner to leave, then stops
/// those left: SIGTERM, and SIGKILL after `STALE_ACTORS_STOP`. Each step is logged. Only while
/// the dead learner's `transitions` service exists: an actor started before any learner holds
/// no service and waits for this one to create them.
fn see_off_stale_actors(transport: &Transport, log: &mut dyn FnMut(&str)) {
    let stale = stale_actors(transport);
    if stale.is_empty() || !transport.has_transitions_service() {
        return;
    }
    let names: Vec<&str> = stale.iter().map(|(n, _)| n.as_str()).collect();
    log(&format!(
        "waiting up to {} s for {} actor(s) of a learner that is gone to leave: {}",
        STALE_ACTORS_LEAVE.as_secs(),
        stale.len(),
        names.join(", ")
    ));
    let start = Instant::now();
    if wait_until_gone(transport, STALE_ACTORS_LEAVE) {
        log(&format!(
            "they left after {:.1} s",
            start.elapsed().as_secs_f64()
        ));
        return;
    }
    for (signal, name) in [(libc::SIGTERM, "SIGTERM"), (libc::SIGKILL, "SIGKILL")] {
        let left = stale_actors(transport);
        let names: Vec<&str> = left.iter().map(|(n, _)| n.as_str()).collect();
        log(&format!("stopping them with {name}: {}", names.join(", ")));
        for (_, pid) in &left {
            // SAFETY: kill(2) with a pid read off a live node of this run's prefix.
            unsafe { libc::kill(*pid as libc::pid_t, signal) };
        }
        if wait_until_gone(transport, STALE_ACTORS_STOP) {
            return;
        }
    }
}

/// Whether no actor node of the prefix is alive within `timeout`.
fn wait_until_gone(transport: &Transport, timeout: Duration) -> bool {
    let start = Instant::now();
    loop {
        if stale_actors(transport).is_empty() {
            return true;
        }
        if start.elapsed() > timeout {
            return false;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
