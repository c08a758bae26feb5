//! `hiu train` with actor processes: the learner drains batches from shared memory into its
//! replay, takes gradient steps under update-to-data control, broadcasts weights, and keeps
//! the actor processes running; at the end it stops them, takes what they sent last, and
//! cleans the shared memory.

use std::time::{Duration, Instant};

use hiu_shared::wire::{Transport, LEARNER_NODE};
use iceoryx2::node::Node;
use iceoryx2::prelude::ipc;

use super::claim::claim_prefix;
use super::feed::ActorFeed;
use super::ingress::StreamState;
use super::launcher::{evaluator_log, Launcher};
use super::turns::{keep_house, learn, take_batches};
use crate::error::TrainError;
use crate::session::{RunPictures, Session, TrainOutcome};

/// Batches taken per loop turn before the learner looks at its other duties.
const DRAIN_PER_TURN: usize = 64;
/// Gradient steps per loop turn, between drains.
const STEPS_PER_TURN: usize = 8;
/// Process and node checks (crashes, dead nodes, clean exits).
const HOUSEKEEPING_EVERY: Duration = Duration::from_millis(100);
/// How long stopping actors get to hand in their last batches.
const STOP_GRACE: Duration = Duration::from_secs(10);

/// Why the loop ended.
/// How a wait for the evaluator ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Wait {
    Done,
    TimedOut,
    /// SIGINT or SIGTERM: a stop signal ends every wait at once.
    Signalled,
}

/// The ending of a run stopped by SIGINT or SIGTERM.
const SIGNAL_STOP: &str = "stopped by a signal";

/// How long after a stop signal the evaluator may still deliver the rows it owes (s), so that
/// a signal is heeded within 2 s in every state.
const SIGNAL_GRACE_S: f64 = 1.5;

struct Ending {
    reason: String,
    /// Set when the run cannot go on: the actors are stopped and the shared memory cleaned
    /// as after any run, then the run ends with this error.
    failure: Option<TrainError>,
    /// A watchdog's stop is worth a checkpoint to resume from; an error's is not.
    watchdog: bool,
}

impl Ending {
    fn failed(e: TrainError, watchdog: bool) -> Self {
        Ending {
            reason: e.to_string(),
            failure: Some(e),
            watchdog,
        }
    }
}

/// Runs `session` (new or resumed) to its end with `actors.count` actor processes.
pub fn run_with_actors(
    mut session: Session,
    pictures: RunPictures,
) -> Result<TrainOutcome, TrainError> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    // Two lanes pay even beside actors on 2 cores (measured with `hiu-bench system`: Reacher
    // with 2 actors at utd 1, 206 gradient steps/s on one lane, 278-303 on two): the second
    // lane parks when idle and throttled actors back off, so neither takes the other's core.
    let lanes = session.config.train.learner_threads;
    session.trainer.agent.set_lanes(lanes);
    session.log(&format!(
        "learner threads: {lanes} ({} actor processes, {cores} cores)",
        session.config.actors.count
    ));

    let transport = Transport::create_for_run(&session.run_dir).map_err(TrainError::Io)?;
    claim_prefix(&transport, &mut |line| session.log(line))?;
    let node = transport.node(LEARNER_NODE).map_err(TrainError::Io)?;
    let mut feed = ActorFeed::open(&mut session, &transport, &node)?;
    let mut launcher = start_actors(&mut session, &transport)?;
    feed.follow_evaluator(&launcher);
    let mut ending = run_loop(&mut session, &mut feed, &node, &transport, &mut launcher);
    // The evaluator is still running: the rows it owes come before anything is saved (after a
    // stop signal, only what arrives within `SIGNAL_GRACE_S`).
    let ports = (&node, &transport);
    let signalled = ending.reason == SIGNAL_STOP;
    if let Err(e) = settle_evaluations(&mut session, &mut feed, ports, &mut launcher, signalled) {
        if ending.failure.is_none() {
            // A checkpoint holds the outstanding evaluations: a resume asks for them again.
            ending = Ending::failed(e, true);
        }
    }
    if ending.failure.is_none() {
        if let Err(e) = final_external_evaluation(&mut session, &mut feed, ports, &mut launcher) {
            // The run itself is whole: it ends normally, without the extra evaluation.
            session.log(&format!("no final evaluation: {e}"));
        }
    }
    let resumable = stop_actors(&mut session, &mut feed, &transport, &mut launcher, &ending)?;
    drop(feed);
    drop(node);
    transport.remove_dead_nodes();
    let live = transport.live_node_names();
    if live.is_empty() {
        transport.remove_files();
    } else {
        // An observer (or any other process) still attached keeps what it uses.
        session.log(&format!(
            "left the run's shared memory (iceoryx2 prefix {}) to the live node(s) {}: the next \
             run on this folder, or hiu clean once they have ended, removes it",
            transport.prefix(),
            live.join(", ")
        ));
    }
    match ending.failure {
        Some(e) if resumable => Err(TrainError::Io(format!(
            "{e}: the run stopped; continue with hiu train --resume {}",
            session.run_dir.display()
        ))),
        Some(e) => Err(e),
        None => session.finish(pictures),
    }
}

/// Starts the actor processes, seeded so that a resumed run's do not repeat the first run's.
fn start_actors(session: &mut Session, transport: &Transport) -> Result<Launcher, TrainError> {
    let a = session.config.actors.clone();
    let launcher = Launcher::start(
        &session.run_dir,
        &a,
        actor_seed_base(session),
        session.config.env.external,
    )
    .map_err(TrainError::Io)?;
    session.log(&format!(
        "{} actor processes (logs in {}), {} transitions per batch, utd {} (tolerance {}), \
         weights every {} gradient steps, learner on {} thread(s), iceoryx2 prefix {}",
        a.count,
        session
            .run_dir
            .join(hiu_shared::run_folder::ACTORS_DIR)
            .display(),
        a.batch_transitions,
        a.utd,
        a.utd_tolerance,
        a.weights_every,
        session.config.train.learner_threads,
        transport.prefix()
    ));
    Ok(launcher)
}

/// Drains, learns and keeps house until the last iteration closes, a signal arrives, an
/// error occurs, or a watchdog sees no actor alive or no data coming.
fn run_loop(
    session: &mut Session,
    feed: &mut ActorFeed,
    node: &Node<ipc::Service>,
    transport: &Transport,
    launcher: &mut Launcher,
) -> Ending {
    let mut last_housekeeping = Instant::now();
    let stall_timeout_s = session.config.actors.stall_timeout_s;
    let stall_timeout = Duration::from_secs_f64(stall_timeout_s);
    // Since when the learner has waited for data with nothing else to do.
    let mut idle_since: Option<Instant> = None;
    while session.trainer.iteration < session.config.train.iterations {
        if node.wait(Duration::ZERO).is_err() {
            return Ending {
                reason: SIGNAL_STOP.to_string(),
                failure: None,
                watchdog: false,
            };
        }
        let admitted = match take_batches(session, feed, DRAIN_PER_TURN) {
            Ok(n) => n,
            Err(e) => return Ending::failed(e, false),
        };
        if let Err(e) = feed.evaluation_turn(session) {
            return Ending::failed(e, false);
        }
        let mut stepped = 0;
        while stepped < STEPS_PER_TURN && session.can_learn() && feed.may_step(session) {
            if let Err(e) = learn(session, feed) {
                return Ending::failed(e, false);
            }
            stepped += 1;
        }
        feed.publish_status(session, false);
        if last_housekeeping.elapsed() >= HOUSEKEEPING_EVERY {
            last_housekeeping = Instant::now();
            let exits = launcher.poll(&mut |line| session.log(&line));
            if let Err(e) = keep_house(session, feed, transport, launcher, &exits) {
                return Ending::failed(e, false);
            }
            if let Some(mut why) = nothing_can_come(feed, launcher) {
                if launcher.startup_fault {
                    why.push_str(&format!(
                        "; a restart cannot mend a start-up fault: correct [actors] or [env] in \
                         {} before a resume",
                        session.run_dir.join("config.toml").display()
                    ));
                }
                return Ending::failed(TrainError::Io(why), true);
            }
        }
        if admitted == 0 && stepped == 0 {
            let since = *idle_since.get_or_insert_with(Instant::now);
            if since.elapsed() >= stall_timeout {
                let why = format!(
                    "no batch was admitted for {stall_timeout_s} s while the learner waited for \
                     data (actors.stall_timeout_s; refused batches do not count: see the \
                     rejected lines above)"
                );
                return Ending::failed(TrainError::Io(why), true);
            }
            std::thread::sleep(Duration::from_micros(50));
        } else {
            idle_since = None;
        }
    }
    Ending {
        reason: "finished".to_string(),
        failure: None,
        watchdog: false,
    }
}

/// Waits until every closed iteration's evaluation has arrived (an external env's run ends
/// with all its rows), keeping the actors informed and the evaluator restarted; at most
/// `eval.timeout_s`.
fn settle_evaluations(
    session: &mut Session,
    feed: &mut ActorFeed,
    ports: (&Node<ipc::Service>, &Transport),
    launcher: &mut Launcher,
    signalled: bool,
) -> Result<(), TrainError> {
    let timeout_s = match signalled {
        true => SIGNAL_GRACE_S.min(evaluation_timeout_s(session)),
        false => evaluation_timeout_s(session),
    };
    let wait = serve_evaluator_until(session, feed, ports, launcher, timeout_s, |s| {
        s.recorder.pending.is_empty()
    })?;
    let settled = wait == Wait::Done;
    match session.recorder.pending.front() {
        Some(waiting) if !settled && (signalled || wait == Wait::Signalled) => {
            Err(TrainError::Io(format!(
                "stopped by a signal with the evaluation of iteration {} outstanding (the \
                 checkpoint holds the request: a resume asks for it again)",
                waiting.facts.iteration
            )))
        }
        Some(waiting) if !settled => Err(TrainError::Io(format!(
            "no evaluation of iteration {} arrived within {timeout_s} s (eval.timeout_s): is \
             the evaluator running? (its log: {})",
            waiting.facts.iteration,
            evaluator_log(&session.run_dir).display()
        ))),
        _ => Ok(()),
    }
}

/// An external env's final evaluation (`eval.final_episodes` episodes per task of the final
/// policy), asked of the evaluator once a complete run's rows are in; it waits
/// `eval.timeout_s` for each iteration's worth of episodes. A run whose evaluator does not
/// answer in time ends without one and says so: its training and rows are whole.
fn final_external_evaluation(
    session: &mut Session,
    feed: &mut ActorFeed,
    ports: (&Node<ipc::Service>, &Transport),
    launcher: &mut Launcher,
) -> Result<(), TrainError> {
    let episodes = session.config.eval.final_episodes;
    let complete = session.trainer.iteration >= session.config.train.iterations;
    let Some(evaluations) = feed.evaluations.as_mut() else {
        return Ok(());
    };
    if episodes == 0 || !complete {
        return Ok(());
    }
    evaluations.request_final();
    let timeout_s =
        evaluation_timeout_s(session) * episodes.div_ceil(session.recorder.eval.episodes) as f64;
    session.log(&format!(
        "final evaluation: asked the evaluator for {episodes} episodes per task (waiting at \
         most {timeout_s} s)"
    ));
    let wait = serve_evaluator_until(session, feed, ports, launcher, timeout_s, |s| {
        s.recorder.external_final.is_some()
    })?;
    if wait == Wait::Signalled {
        session.log("no final evaluation: stopped by a signal while the evaluator ran it");
    } else if wait == Wait::TimedOut {
        session.log(&format!(
            "no final evaluation: the evaluator sent none within {timeout_s} s (eval.timeout_s \
             per {} episodes; its log: {})",
            session.recorder.eval.episodes,
            evaluator_log(&session.run_dir).display()
        ));
    }
    Ok(())
}

fn evaluation_timeout_s(session: &Session) -> f64 {
    session
        .config
        .eval
        .timeout_s
        .unwrap_or(hiu_config::DEFAULT_EVAL_TIMEOUT_S)
}

/// Keeps the evaluator served (requests out, results in), the actors informed and the
/// evaluator restarted until `done` holds or `timeout_s` has passed; returns whether `done`
/// held.
fn serve_evaluator_until(
    session: &mut Session,
    feed: &mut ActorFeed,
    (node, transport): (&Node<ipc::Service>, &Transport),
    launcher: &mut Launcher,
    timeout_s: f64,
    done: impl Fn(&Session) -> bool,
) -> Result<Wait, TrainError> {
    let start = Instant::now();
    let mut last_housekeeping = Instant::now();
    while !done(session) {
        if node.wait(Duration::ZERO).is_err() {
            return Ok(Wait::Signalled);
        }
        if start.elapsed().as_secs_f64() > timeout_s {
            return Ok(Wait::TimedOut);
        }
        feed.evaluation_turn(session)?;
        feed.publish_status(session, false);
        if last_housekeeping.elapsed() >= HOUSEKEEPING_EVERY {
            last_housekeeping = Instant::now();
            let exits = launcher.poll(&mut |line| session.log(&line));
            keep_house(session, feed, transport, launcher, &exits)?;
            // Nothing more can come: say so now, not after the timeout.
            if let Some(why) = evaluator_gone(launcher) {
                return Err(TrainError::Io(why));
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(Wait::Done)
}

/// Stops the actors: they hand in what they sent while the learner keeps answering; then the
/// last counts, the report, and a checkpoint to resume from when the run was cut short by a
/// signal or a watchdog. Returns whether that checkpoint was written.
fn stop_actors(
    session: &mut Session,
    feed: &mut ActorFeed,
    transport: &Transport,
    launcher: &mut Launcher,
    ending: &Ending,
) -> Result<bool, TrainError> {
    session.log(&format!(
        "{} after {} env steps and {} gradient steps: stopping the actors",
        ending.reason, session.trainer.env_steps, session.trainer.grad_steps
    ));
    feed.stopping = true;
    feed.publish_status(session, true);
    let mut drain_error = None;
    let exits = launcher.stop(STOP_GRACE, &mut || {
        if let Err(e) = take_batches(session, feed, DRAIN_PER_TURN) {
            drain_error.get_or_insert(e);
        }
        feed.publish_status(session, false);
    });
    if let Some(e) = drain_error {
        return Err(e);
    }
    take_batches(session, feed, usize::MAX)?;
    keep_house(session, feed, transport, launcher, &exits)?;
    for stream in &mut feed.ingress.streams {
        if stream.state == StreamState::Live {
            stream.state = StreamState::Stopped;
        }
    }
    feed.report(session);
    let cut_short = ending.reason != "finished" && (ending.failure.is_none() || ending.watchdog);
    if !cut_short {
        return Ok(false);
    }
    match session.non_finite_parameters() {
        Some(why) => {
            session.log(&format!("no checkpoint of unusable networks: {why}"));
            Ok(false)
        }
        None => {
            let path = session.checkpoint(&[])?;
            session.log(&format!("checkpoint {}", path.display()));
            Ok(true)
        }
    }
}

/// The launcher's seed stream: from the run seed, and the env steps already taken so that a
/// resumed run's actors do not repeat the first run's episodes.
fn actor_seed_base(session: &Session) -> u64 {
    session.config.run.seed
        ^ 0xAC70
        ^ session
            .trainer
            .env_steps
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// Why the run cannot go on, if it cannot: no actor left and none to restart, or an external
/// env's evaluator gone for good (no row could be written any more: stop now, not at the end
/// of training). Each says what crashed last and how its log ends.
fn nothing_can_come(feed: &ActorFeed, launcher: &Launcher) -> Option<String> {
    let crash = launcher.last_crash.as_deref();
    if !feed.any_live() && launcher.exhausted() {
        let why = "no actor is alive and none can be restarted (all stopped, or crashed past \
                   actors.max_restarts)";
        return Some(match crash {
            Some(crash) => format!("{why}; the last crash: {crash}"),
            None => why.to_string(),
        });
    }
    evaluator_gone(launcher)
}

/// Why no evaluation can come any more, if the evaluator is gone for good: what crashed last
/// and how its log ends.
fn evaluator_gone(launcher: &Launcher) -> Option<String> {
    launcher.evaluator_exhausted().then(|| {
        format!(
            "the evaluator is not running and cannot be restarted (actors.max_restarts): {}",
            launcher.last_crash.as_deref().unwrap_or("no crash logged")
        )
    })
}
