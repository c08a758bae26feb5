//! A stand-in learner on squatted services, for any actor program: weights and a stop from
//! another node must be ignored, the learner's heeded (`docs/multiprocess.md`, section 5).

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use super::waiting::output_within;
use hiu_shared::wire::{
    ActorAck, LearnerStatus, PolicyWeightsHeader, TransitionBatchHeader, Transport, MAX_ACTORS,
    TRANSITION_QUEUE,
};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSub;

type Ipc = ipc::Service;

/// Ports of each service: the run's actors and a few more.
const PORTS: usize = MAX_ACTORS + 4;

fn name(n: &str) -> ServiceName {
    ServiceName::new(n).unwrap()
}

/// The transitions service as the learner creates it.
fn transitions(learner: &Node<Ipc>) -> PubSub<Ipc, [f32], TransitionBatchHeader> {
    learner
        .service_builder(&name("hiu/transitions"))
        .publish_subscribe::<[f32]>()
        .user_header::<TransitionBatchHeader>()
        .max_publishers(PORTS)
        .max_subscribers(1)
        .subscriber_max_borrowed_samples(1)
        .max_nodes(PORTS)
        .subscriber_max_buffer_size(TRANSITION_QUEUE)
        .history_size(0)
        .enable_safe_overflow(false)
        .create()
        .unwrap()
}

/// The latest-value service `service` (weights or status), opened or created by `node`, with
/// room for a second publisher.
fn latest<P, H>(node: &Node<Ipc>, service: &str) -> PubSub<Ipc, [P], H>
where
    P: std::fmt::Debug + ZeroCopySend,
    H: std::fmt::Debug + ZeroCopySend,
{
    node.service_builder(&name(service))
        .publish_subscribe::<[P]>()
        .user_header::<H>()
        .max_publishers(2)
        .max_subscribers(PORTS)
        .max_nodes(PORTS)
        .history_size(1)
        .subscriber_max_buffer_size(1)
        .enable_safe_overflow(true)
        .open_or_create()
        .unwrap()
}

fn weights(node: &Node<Ipc>) -> PubSub<Ipc, [f32], PolicyWeightsHeader> {
    latest(node, "hiu/weights")
}

fn status(node: &Node<Ipc>) -> PubSub<Ipc, [ActorAck], LearnerStatus> {
    latest(node, "hiu/status")
}

/// One parameter of weights `version`.
fn send_weights(publisher: &Publisher<Ipc, [f32], PolicyWeightsHeader>, version: u64) {
    publisher.update_connections().unwrap();
    let mut sample = publisher.loan_slice_uninit(1).unwrap();
    *sample.user_header_mut() = PolicyWeightsHeader {
        version,
        grad_steps: 0,
        param_count: 1,
    };
    sample.write_from_slice(&[0.0]).send().unwrap();
}

/// A status that says the learner stops.
fn send_stop(publisher: &Publisher<Ipc, [ActorAck], LearnerStatus>) {
    publisher.update_connections().unwrap();
    let mut sample = publisher.loan_slice_uninit(0).unwrap();
    *sample.user_header_mut() = LearnerStatus {
        stopping: 1,
        ..Default::default()
    };
    sample.write_from_slice(&[]).send().unwrap();
}

/// Runs `actor` (an actor process of the run in `run`, which holds its config.toml) against
/// a stand-in `hiu-learner` node whose weights and status services have room for a second
/// publisher, as if squatted, and a spoofer node publishing weights version 9 and a stop on
/// both. Asserts that the actor outlives the spoofed stop for 3 s once it has subscribed to
/// both services (a slow start would otherwise miss the learner's weights and stop, and hang the
/// test), logs both refusals, connects
/// with the learner's version 1 and stops on the learner's stop; removes the services' files.
pub fn an_actor_heeds_only_the_learners_node(run: &Path, mut actor: Command) {
    let transport = Transport::create_for_run(run).unwrap();
    let learner = transport.node("hiu-learner").unwrap();
    let spoofer = transport.node("spoofer").unwrap();
    let transitions = transitions(&learner);
    let (weights_service, status_service) = (weights(&learner), status(&learner));
    let learner_weights = weights_service.publisher_builder().create().unwrap();
    let learner_status = status_service.publisher_builder().create().unwrap();
    let spoofed_weights = weights(&spoofer).publisher_builder().create().unwrap();
    let spoofed_status = status(&spoofer).publisher_builder().create().unwrap();
    let subscribed = || {
        weights_service.dynamic_config().number_of_subscribers() > 0
            && status_service.dynamic_config().number_of_subscribers() > 0
    };
    let mut actor = actor.stdout(Stdio::piped()).spawn().unwrap();
    let start = Instant::now();
    let mut subscribed_at = None;
    while subscribed_at.is_none_or(|at: Instant| at.elapsed() < Duration::from_secs(3)) {
        send_weights(&spoofed_weights, 9);
        send_weights(&learner_weights, 1);
        send_stop(&spoofed_status);
        if subscribed_at.is_none() && subscribed() {
            subscribed_at = Some(Instant::now());
        }
        if subscribed_at.is_none() && start.elapsed() > Duration::from_secs(60) {
            let _ = actor.kill();
            panic!("the actor did not subscribe within 60 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        actor.try_wait().unwrap().is_none(),
        "a spoofed stop stopped the actor"
    );
    send_stop(&learner_status);
    let out = output_within(
        actor,
        Duration::from_secs(60),
        "the actor, sent the learner's stop,",
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    let spoofer_id = format!("{:x}", spoofer.id().value());
    for expected in [
        "ignoring weights version 9: not from the learner's node".to_string(),
        format!("ignoring a status (a stop) from node {spoofer_id}, not the learner's"),
        "connected, weights version 1".to_string(),
        "stopped (the learner finished the run)".to_string(),
    ] {
        assert!(
            stdout.contains(&expected),
            "missing {expected:?} in\n{stdout}"
        );
    }
    drop((
        learner_weights,
        learner_status,
        spoofed_weights,
        spoofed_status,
    ));
    drop((transitions, learner, spoofer));
    // What the stand-in learner leaves, it removes (as the real one does).
    transport.remove_files();
}
