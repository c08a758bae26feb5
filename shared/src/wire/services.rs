//! The run's iceoryx2 services, configured once for the process that creates them (the
//! learner) and every process that opens them.

use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use super::headers::{EvalRequestHeader, EvalResultHeader, TransitionBatchHeader};

type Ipc = ipc::Service;

/// Actor processes one run can hold at once (publishers on `transitions`).
pub const MAX_ACTORS: usize = 64;
/// Batches queued from one actor before its `send` waits for the learner (backpressure); a
/// sequence number further ahead than this is refused.
pub const TRANSITION_QUEUE: usize = 64;
/// Extra nodes and publishers beyond the actors: the learner, observers, benchmarks.
pub(super) const SPARE_PORTS: usize = 4;
pub(super) const TRANSITIONS: &str = "hiu/transitions";
pub(super) const WEIGHTS: &str = "hiu/weights";
pub(super) const STATUS: &str = "hiu/status";
pub(super) const TAP: &str = "hiu/tap";
pub(super) const EVAL_REQUESTS: &str = "hiu/eval_requests";
pub(super) const EVAL_RESULTS: &str = "hiu/eval_results";
/// Evaluation requests (or results) one subscriber queues before the oldest is overwritten;
/// more than a run has outstanding (the learner waits for them at every checkpoint).
pub const EVAL_QUEUE: usize = 16;
/// Batches an observer's tap subscriber queues before the oldest is overwritten.
const TAP_QUEUE: usize = 16;
/// Whether a process creates a service (the learner) or opens the learner's.
#[derive(Clone, Copy)]
pub(super) enum Access {
    Create,
    Open,
}

pub(super) enum ServiceError {
    /// Creating: a service of that name exists already.
    Exists,
    Other(String),
}

impl std::fmt::Display for ServiceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ServiceError::Exists => f.write_str("it exists already"),
            ServiceError::Other(e) => f.write_str(e),
        }
    }
}

/// Creates or opens the service `builder` describes.
fn access<T, H>(
    builder: iceoryx2::service::builder::publish_subscribe::Builder<[T], H, Ipc>,
    name: &str,
    access: Access,
) -> Result<PortFactory<Ipc, [T], H>, ServiceError>
where
    T: std::fmt::Debug + ZeroCopySend + 'static,
    H: std::fmt::Debug + ZeroCopySend + 'static,
{
    use iceoryx2::service::builder::publish_subscribe::PublishSubscribeCreateError;
    match access {
        Access::Create => builder.create().map_err(|e| match e {
            PublishSubscribeCreateError::AlreadyExists => ServiceError::Exists,
            e => ServiceError::Other(format!("cannot create service {name}: {e}")),
        }),
        Access::Open => builder
            .open()
            .map_err(|e| ServiceError::Other(format!("cannot open service {name}: {e}"))),
    }
}

pub(super) fn transitions_service(
    node: &Node<Ipc>,
    how: Access,
) -> Result<PortFactory<Ipc, [f32], TransitionBatchHeader>, ServiceError> {
    let builder = node
        .service_builder(&service_name(TRANSITIONS).map_err(ServiceError::Other)?)
        .publish_subscribe::<[f32]>()
        .user_header::<TransitionBatchHeader>()
        .max_publishers(MAX_ACTORS + SPARE_PORTS)
        // The learner alone: a subscriber that stops reading would block every actor (their
        // sends wait until delivered). Observers read `hiu/tap`.
        .max_subscribers(1)
        // One held sample per publisher makes `receive` skip a publisher whose sample the
        // learner holds: receiving until `None` takes one batch from each actor in turn.
        .subscriber_max_borrowed_samples(1)
        .max_nodes(MAX_ACTORS + SPARE_PORTS)
        .subscriber_max_buffer_size(TRANSITION_QUEUE)
        .history_size(0)
        // Nothing is ever overwritten: a full queue makes the actor wait (backpressure).
        .enable_safe_overflow(false);
    access(builder, TRANSITIONS, how)
}

/// The admitted batches again, for observers: overwriting, so a slow or stuck observer loses
/// batches and never blocks the learner.
pub(super) fn tap_service(
    node: &Node<Ipc>,
    how: Access,
) -> Result<PortFactory<Ipc, [f32], TransitionBatchHeader>, ServiceError> {
    let ports = Queue {
        publishers: 1,
        subscribers: SPARE_PORTS,
        buffer: TAP_QUEUE,
    };
    queued_service(node, TAP, how, ports)
}

/// Learner -> evaluators: the policies to evaluate, queued and overwriting (a stuck evaluator
/// never blocks the learner, which sends a request again when it has no answer).
pub(super) fn eval_requests_service(
    node: &Node<Ipc>,
    how: Access,
) -> Result<PortFactory<Ipc, [f32], EvalRequestHeader>, ServiceError> {
    let ports = Queue {
        publishers: 1,
        subscribers: SPARE_PORTS,
        buffer: EVAL_QUEUE,
    };
    queued_service(node, EVAL_REQUESTS, how, ports)
}

/// Evaluators -> learner: the scores of each requested policy, queued and overwriting.
pub(super) fn eval_results_service(
    node: &Node<Ipc>,
    how: Access,
) -> Result<PortFactory<Ipc, [f64], EvalResultHeader>, ServiceError> {
    let ports = Queue {
        publishers: SPARE_PORTS,
        subscribers: 1,
        buffer: EVAL_QUEUE,
    };
    queued_service(node, EVAL_RESULTS, how, ports)
}

/// The ports of a queued service: publishers, subscribers, and the samples each subscriber
/// queues.
struct Queue {
    publishers: usize,
    subscribers: usize,
    buffer: usize,
}

/// A queued service that overwrites (safe overflow, no history): a subscriber that falls
/// behind loses the oldest samples, a publisher never waits.
fn queued_service<T, H>(
    node: &Node<Ipc>,
    name: &str,
    how: Access,
    ports: Queue,
) -> Result<PortFactory<Ipc, [T], H>, ServiceError>
where
    T: std::fmt::Debug + ZeroCopySend + 'static,
    H: std::fmt::Debug + ZeroCopySend + 'static,
{
    let builder = node
        .service_builder(&service_name(name).map_err(ServiceError::Other)?)
        .publish_subscribe::<[T]>()
        .user_header::<H>()
        .max_publishers(ports.publishers)
        .max_subscribers(ports.subscribers)
        .max_nodes(MAX_ACTORS + SPARE_PORTS)
        .subscriber_max_buffer_size(ports.buffer)
        .history_size(0)
        .enable_safe_overflow(true);
    access(builder, name, how)
}

/// A latest-value service: one publisher, a late subscriber still gets the newest sample.
pub(super) fn broadcast_service<T, H>(
    node: &Node<Ipc>,
    name: &str,
    how: Access,
) -> Result<PortFactory<Ipc, [T], H>, ServiceError>
where
    T: std::fmt::Debug + ZeroCopySend + 'static,
    H: std::fmt::Debug + ZeroCopySend + Default + 'static,
{
    let builder = node
        .service_builder(&service_name(name).map_err(ServiceError::Other)?)
        .publish_subscribe::<[T]>()
        .user_header::<H>()
        .max_publishers(1)
        .max_subscribers(MAX_ACTORS + SPARE_PORTS)
        .max_nodes(MAX_ACTORS + SPARE_PORTS)
        .history_size(1)
        .subscriber_max_buffer_size(1)
        .enable_safe_overflow(true);
    access(builder, name, how)
}

/// Whether the run's `transitions` service exists: a learner created it, and it or a process
/// attached to it is still alive (or a killed one left it).
pub(super) fn transitions_exist(config: &iceoryx2::config::Config) -> bool {
    service_name(TRANSITIONS).is_ok_and(|name| {
        Ipc::does_exist(&name, config, MessagingPattern::PublishSubscribe).unwrap_or(false)
    })
}

fn service_name(name: &str) -> Result<ServiceName, String> {
    ServiceName::new(name).map_err(|e| format!("service name {name:?}: {e:?}"))
}
