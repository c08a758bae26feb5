//! The iceoryx2 services of one run, opened the same way by every process.
//!
//! Each run has its own file prefix, derived from its run folder and a secret key the learner
//! writes there (`RUN_KEY_FILE`, mode 0600), so that concurrent runs (and parallel tests) never
//! see each other's services, leftovers of a killed run can be found and removed by name, and a
//! process that knows only the folder cannot find the services to take the learner's subscriber
//! slot before the learner subscribes.

use std::path::Path;
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::BackpressureAction;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;

use super::headers::{
    ActorAck, EvalRequestHeader, EvalResultHeader, LearnerStatus, PolicyWeightsHeader,
    TransitionBatchHeader, EVAL_EPISODE_VALUES,
};
use super::services::{
    broadcast_service, eval_requests_service, eval_results_service, tap_service,
    transitions_service, Access, ServiceError, EVAL_QUEUE, EVAL_REQUESTS, EVAL_RESULTS, MAX_ACTORS,
    STATUS, TAP, TRANSITIONS, TRANSITION_QUEUE, WEIGHTS,
};

type Ipc = ipc::Service;
pub type TransitionPublisher = Publisher<Ipc, [f32], TransitionBatchHeader>;
pub type TransitionSubscriber = Subscriber<Ipc, [f32], TransitionBatchHeader>;
pub type TransitionSample = Sample<Ipc, [f32], TransitionBatchHeader>;
pub type WeightsPublisher = Publisher<Ipc, [f32], PolicyWeightsHeader>;
pub type WeightsSubscriber = Subscriber<Ipc, [f32], PolicyWeightsHeader>;
pub type StatusPublisher = Publisher<Ipc, [ActorAck], LearnerStatus>;
pub type StatusSubscriber = Subscriber<Ipc, [ActorAck], LearnerStatus>;
pub type EvalRequestPublisher = Publisher<Ipc, [f32], EvalRequestHeader>;
pub type EvalRequestSubscriber = Subscriber<Ipc, [f32], EvalRequestHeader>;
pub type EvalResultPublisher = Publisher<Ipc, [f64], EvalResultHeader>;
pub type EvalResultSubscriber = Subscriber<Ipc, [f64], EvalResultHeader>;

/// How long an actor waits for the learner to create the run's services.
const OPEN_TIMEOUT: Duration = Duration::from_secs(30);

/// How long the learner waits for live nodes to release a service of its run (actors of a
/// killed learner leave within 2 s) before it refuses to start.
const HOLDER_WAIT: Duration = Duration::from_secs(5);

/// The iceoryx2 configuration and names of one run.
#[derive(Clone, Debug)]
pub struct Transport {
    pub(super) config: Config,
    prefix: String,
}

/// The run folder's file holding its transport key: 32 hex digits from the OS's random source,
/// written once by the run's first learner, read by every process of the run.
pub const RUN_KEY_FILE: &str = ".transport_key";

impl Transport {
    /// The transport of the run in `run_dir` (which must exist and hold the key a learner
    /// wrote): its prefix hashes the canonical path and the key, so every process that reads
    /// the same folder meets the same services.
    pub fn for_run(run_dir: &Path) -> Result<Transport, String> {
        let canonical = std::fs::canonicalize(run_dir)
            .map_err(|e| format!("cannot resolve run dir {}: {e}", run_dir.display()))?;
        let path = canonical.join(RUN_KEY_FILE);
        let key = std::fs::read_to_string(&path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => format!(
                "{} has no transport key ({RUN_KEY_FILE}): no learner has started there",
                canonical.display()
            ),
            _ => format!("cannot read {}: {e}", path.display()),
        })?;
        let key = key.trim();
        if key.len() != 32 || !key.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(format!(
                "{}: not a transport key (32 hex digits)",
                path.display()
            ));
        }
        let mut named = canonical.to_string_lossy().into_owned().into_bytes();
        named.push(0);
        named.extend_from_slice(key.as_bytes());
        Transport::with_prefix(&format!("hiu_{:016x}_", fnv1a64(&named)))
    }

    /// As `for_run` for an actor or evaluator, which may start before the learner: waits up to
    /// `OPEN_TIMEOUT` for the learner to write the run's key.
    pub fn await_run(run_dir: &Path) -> Result<Transport, String> {
        let start = Instant::now();
        while !run_dir.join(RUN_KEY_FILE).exists() && start.elapsed() < OPEN_TIMEOUT {
            std::thread::sleep(Duration::from_millis(50));
        }
        Transport::for_run(run_dir)
    }

    /// As `for_run`, first writing the run's key where there is none yet (the learner, which
    /// holds the run's lock; a resumed run keeps its key).
    pub fn create_for_run(run_dir: &Path) -> Result<Transport, String> {
        use std::io::{Read, Write};
        use std::os::unix::fs::OpenOptionsExt;
        let path = run_dir.join(RUN_KEY_FILE);
        if !path.exists() {
            let mut random = [0u8; 16];
            std::fs::File::open("/dev/urandom")
                .and_then(|mut f| f.read_exact(&mut random))
                .map_err(|e| format!("cannot read /dev/urandom for a transport key: {e}"))?;
            let key: String = random.iter().map(|b| format!("{b:02x}")).collect();
            std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .mode(0o600)
                .open(&path)
                .and_then(|mut f| f.write_all(key.as_bytes()))
                .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        }
        Transport::for_run(run_dir)
    }

    /// A transport under an explicit file prefix (benchmarks, tests).
    pub fn with_prefix(prefix: &str) -> Result<Transport, String> {
        let mut config = Config::default();
        config.global.prefix = FileName::new(prefix.as_bytes())
            .map_err(|e| format!("invalid iceoryx2 prefix {prefix:?}: {e:?}"))?;
        Ok(Transport {
            config,
            prefix: prefix.to_string(),
        })
    }

    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// A node of this run; its name shows in `Node::list` (and so in dead-node reports).
    pub fn node(&self, name: &str) -> Result<Node<Ipc>, String> {
        let node_name = NodeName::new(name).map_err(|e| format!("node name {name:?}: {e:?}"))?;
        NodeBuilder::new()
            .name(&node_name)
            .config(&self.config)
            .create::<Ipc>()
            .map_err(|e| format!("cannot create iceoryx2 node {name}: {e:?}"))
    }

    /// The learner's ports. It creates every service itself: a service that already exists
    /// belongs to someone else (a squatter could have chosen its limits) or to a run that
    /// crashed; dead nodes' resources are removed, and a service held by live nodes for longer
    /// than `HOLDER_WAIT` refuses the start, naming them. `tap_floats`: publish admitted
    /// batches (up to that many values each, larger ones grow the pool) on `hiu/tap`.
    pub fn learner_ports(
        &self,
        node: &Node<Ipc>,
        param_count: usize,
        tap_floats: Option<usize>,
    ) -> Result<LearnerPorts, String> {
        let transitions = self.created(node, TRANSITIONS, || {
            transitions_service(node, Access::Create)
        })?;
        let weights = self.created(node, WEIGHTS, || {
            broadcast_service::<f32, PolicyWeightsHeader>(node, WEIGHTS, Access::Create)
        })?;
        let status = self.created(node, STATUS, || {
            broadcast_service::<ActorAck, LearnerStatus>(node, STATUS, Access::Create)
        })?;
        let tap = match tap_floats {
            Some(floats) => Some(
                self.created(node, TAP, || tap_service(node, Access::Create))?
                    .publisher_builder()
                    .initial_max_slice_len(floats.max(1))
                    .allocation_strategy(AllocationStrategy::PowerOfTwo)
                    .create()
                    .map_err(|e| format!("cannot publish {TAP}: {e:?}"))?,
            ),
            None => None,
        };
        Ok(LearnerPorts {
            transitions: transitions
                .subscriber_builder()
                .buffer_size(TRANSITION_QUEUE)
                .create()
                .map_err(|e| self.port_refused(node, &format!("subscribe to {TRANSITIONS}"), e))?,
            weights: weights
                .publisher_builder()
                .initial_max_slice_len(param_count.max(1))
                .create()
                .map_err(|e| self.port_refused(node, &format!("publish {WEIGHTS}"), e))?,
            status: status
                .publisher_builder()
                .initial_max_slice_len(MAX_ACTORS)
                .create()
                .map_err(|e| self.port_refused(node, &format!("publish {STATUS}"), e))?,
            tap,
        })
    }

    /// `make()`'s new service, waiting while live nodes hold an existing one of that name.
    fn created<S>(
        &self,
        node: &Node<Ipc>,
        name: &str,
        make: impl Fn() -> Result<S, ServiceError>,
    ) -> Result<S, String> {
        let start = Instant::now();
        loop {
            let holders = match make() {
                Ok(service) => return Ok(service),
                Err(ServiceError::Exists) => {
                    self.remove_dead_nodes();
                    self.live_nodes_except(node)
                }
                Err(ServiceError::Other(e)) => return Err(e),
            };
            if start.elapsed() > HOLDER_WAIT {
                return Err(if holders.is_empty() {
                    format!(
                        "service {name} of this run (iceoryx2 prefix {}) already exists with no \
                         live node: `hiu clean` removes it",
                        self.prefix
                    )
                } else {
                    format!(
                        "service {name} of this run (iceoryx2 prefix {}) already exists and live \
                         node(s) {} hold it: stop them first",
                        self.prefix,
                        holders.join(", ")
                    )
                });
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Why the learner could not take a port of a service it has just created: another
    /// process took the one slot in between (the live nodes named), or iceoryx2's error.
    fn port_refused(&self, node: &Node<Ipc>, what: &str, e: impl std::fmt::Debug) -> String {
        let others = self.live_nodes_except(node);
        if others.is_empty() {
            return format!("cannot {what}: {e:?}");
        }
        format!(
            "cannot {what}: {e:?}; live node(s) of this run (iceoryx2 prefix {}) that may hold \
             its slot: {}",
            self.prefix,
            others.join(", ")
        )
    }

    /// An actor's ports, once the learner has created the services (waits up to 30 s).
    /// Batches hold up to `max_batch_floats` values.
    pub fn actor_ports(
        &self,
        node: &Node<Ipc>,
        max_batch_floats: usize,
    ) -> Result<ActorPorts, String> {
        let (transitions, weights, status) = self.opened(|| {
            Ok((
                transitions_service(node, Access::Open)?,
                broadcast_service::<f32, PolicyWeightsHeader>(node, WEIGHTS, Access::Open)?,
                broadcast_service::<ActorAck, LearnerStatus>(node, STATUS, Access::Open)?,
            ))
        })?;
        Ok(ActorPorts {
            transitions: transitions
                .publisher_builder()
                .initial_max_slice_len(max_batch_floats.max(1))
                .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
                .set_backpressure_handler(wait_for_room)
                .create()
                .map_err(|e| format!("cannot publish {TRANSITIONS}: {e:?}"))?,
            weights: weights
                .subscriber_builder()
                .buffer_size(1)
                .create()
                .map_err(|e| format!("cannot subscribe to {WEIGHTS}: {e:?}"))?,
            status: status
                .subscriber_builder()
                .buffer_size(1)
                .create()
                .map_err(|e| format!("cannot subscribe to {STATUS}: {e:?}"))?,
        })
    }

    /// `open()`'s services once the learner has created them (waits up to 30 s).
    fn opened<S>(&self, open: impl Fn() -> Result<S, ServiceError>) -> Result<S, String> {
        let start = Instant::now();
        loop {
            match open() {
                Ok(services) => return Ok(services),
                Err(e) if start.elapsed() > OPEN_TIMEOUT => {
                    return Err(format!(
                        "no learner after {} s (prefix {}): {e}",
                        OPEN_TIMEOUT.as_secs(),
                        self.prefix
                    ))
                }
                Err(_) => std::thread::sleep(Duration::from_millis(20)),
            }
        }
    }

    /// The learner's side of external evaluation: requests out (each up to `param_count`
    /// parameters), results in. Created like the other services.
    pub fn learner_eval_ports(
        &self,
        node: &Node<Ipc>,
        param_count: usize,
    ) -> Result<LearnerEvalPorts, String> {
        let requests = self.created(node, EVAL_REQUESTS, || {
            eval_requests_service(node, Access::Create)
        })?;
        let results = self.created(node, EVAL_RESULTS, || {
            eval_results_service(node, Access::Create)
        })?;
        Ok(LearnerEvalPorts {
            requests: requests
                .publisher_builder()
                .initial_max_slice_len(param_count.max(1))
                .create()
                .map_err(|e| format!("cannot publish {EVAL_REQUESTS}: {e:?}"))?,
            results: results
                .subscriber_builder()
                .buffer_size(EVAL_QUEUE)
                .create()
                .map_err(|e| format!("cannot subscribe to {EVAL_RESULTS}: {e:?}"))?,
        })
    }

    /// An evaluator's ports, once the learner has created the services (waits up to 30 s);
    /// its results hold up to `max_episodes` episodes of `n_tasks` tasks.
    pub fn evaluator_ports(
        &self,
        node: &Node<Ipc>,
        n_tasks: usize,
        max_episodes: usize,
    ) -> Result<EvaluatorPorts, String> {
        let (requests, results) = self.opened(|| {
            Ok((
                eval_requests_service(node, Access::Open)?,
                eval_results_service(node, Access::Open)?,
            ))
        })?;
        Ok(EvaluatorPorts {
            requests: requests
                .subscriber_builder()
                .buffer_size(EVAL_QUEUE)
                .create()
                .map_err(|e| format!("cannot subscribe to {EVAL_REQUESTS}: {e:?}"))?,
            results: results
                .publisher_builder()
                .initial_max_slice_len((n_tasks * max_episodes * EVAL_EPISODE_VALUES).max(1))
                .create()
                .map_err(|e| format!("cannot publish {EVAL_RESULTS}: {e:?}"))?,
        })
    }

    /// An observer's subscriber to `hiu/tap`: the batches the learner admitted, lossy (the
    /// oldest queued one is overwritten when the observer falls behind), so it never slows the
    /// run. Exists only while a learner with `ingress.tap = true` runs.
    pub fn tap_subscriber(&self, node: &Node<Ipc>) -> Result<TransitionSubscriber, String> {
        tap_service(node, Access::Open)
            .map_err(|e| format!("cannot open {TAP} (is `ingress.tap` on?): {e}"))?
            .subscriber_builder()
            .create()
            .map_err(|e| format!("cannot subscribe to {TAP}: {e:?}"))
    }

    /// The runs whose files are in /dev/shm or iceoryx2's folder, by prefix (`hiu clean`).
    pub fn runs_with_files() -> Vec<Transport> {
        let mut prefixes: Vec<String> = Transport::with_prefix("hiu_")
            .map(|t| t.file_dirs().to_vec())
            .unwrap_or_default()
            .iter()
            .flat_map(|dir| prefixed_entries(dir, "hiu_"))
            .filter_map(|path| {
                let name = path.file_name()?.to_string_lossy().into_owned();
                let hash = name.strip_prefix("hiu_")?.get(..17)?;
                let is_run =
                    hash.ends_with('_') && hash[..16].bytes().all(|b| b.is_ascii_hexdigit());
                is_run.then(|| format!("hiu_{hash}"))
            })
            .collect();
        prefixes.sort();
        prefixes.dedup();
        prefixes
            .iter()
            .filter_map(|p| Transport::with_prefix(p).ok())
            .collect()
    }

    /// Deletes every file under this run's prefix in /dev/shm and iceoryx2's root folder: what
    /// a clean shutdown leaves (one management file) and what a killed run left. Only call it
    /// when no process of the run is alive. Returns how many files it removed.
    pub fn remove_files(&self) -> usize {
        self.file_dirs()
            .iter()
            .map(|dir| remove_prefixed(dir, &self.prefix))
            .sum()
    }

    /// Whether any file of this run's prefix exists (tests check that none remain).
    pub fn has_files(&self) -> bool {
        self.file_dirs()
            .iter()
            .any(|dir| !prefixed_entries(dir, &self.prefix).is_empty())
    }

    /// Where iceoryx2 puts the run's files: shared memory and its root folder.
    fn file_dirs(&self) -> [std::path::PathBuf; 2] {
        let root = self.config.global.root_path().to_string();
        ["/dev/shm".into(), root.into()]
    }
}

/// What the learner holds: batches in, weights and status out, and the optional tap.
pub struct LearnerPorts {
    pub transitions: TransitionSubscriber,
    pub weights: WeightsPublisher,
    pub status: StatusPublisher,
    pub tap: Option<TransitionPublisher>,
}

/// What an actor holds: batches out, weights and status in.
pub struct ActorPorts {
    pub transitions: TransitionPublisher,
    pub weights: WeightsSubscriber,
    pub status: StatusSubscriber,
}

/// The learner's side of external evaluation.
pub struct LearnerEvalPorts {
    pub requests: EvalRequestPublisher,
    pub results: EvalResultSubscriber,
}

/// An evaluator's: requests in, results out.
pub struct EvaluatorPorts {
    pub requests: EvalRequestSubscriber,
    pub results: EvalResultPublisher,
}

/// A full learner queue: wait for room, unless this process is asked to terminate.
fn wait_for_room(_: &iceoryx2::port::BackpressureInfo) -> BackpressureAction {
    if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
        BackpressureAction::DiscardDataAndFail
    } else {
        std::thread::sleep(Duration::from_micros(50));
        BackpressureAction::Retry
    }
}

fn prefixed_entries(dir: &Path, prefix: &str) -> Vec<std::path::PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut found = Vec::new();
    for entry in entries.flatten() {
        let path = entry.path();
        if entry.file_name().to_string_lossy().starts_with(prefix) {
            found.push(path);
        } else if path.is_dir() {
            found.extend(prefixed_entries(&path, prefix));
        }
    }
    found
}

fn remove_prefixed(dir: &Path, prefix: &str) -> usize {
    prefixed_entries(dir, prefix)
        .into_iter()
        .filter(|p| {
            if p.is_dir() {
                std::fs::remove_dir_all(p).is_ok()
            } else {
                std::fs::remove_file(p).is_ok()
            }
        })
        .count()
}

/// FNV-1a: a stable hash of the run folder's path (std's hasher is not stable across builds).
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}
