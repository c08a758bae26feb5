//! The shared-memory wire between actor processes and the learner (iceoryx2), documented for other
//! languages in docs/multiprocess.md.
//!
//! Three publish-subscribe services per run, all `#[repr(C)]` headers over `[f32]` or plain
//! struct slices so that a process in another language can join:
//! - `transitions`: actors -> learner, a `TransitionBatchHeader` over `count` transition records
//!   (`hiu_shared::transition::TransitionLayout`), written in place in the shared sample;
//! - `weights`: learner -> actors, the newest policy parameters (history 1, safe overflow);
//! - `status`: learner -> actors, throttling credit and per-actor acknowledgements;
//! - `tap` (optional): learner -> observers, the admitted batches again, lossy;
//! - `eval_requests` and `eval_results` (runs of an external env only): learner -> evaluator,
//!   the policies to evaluate; evaluator -> learner, their scores.

mod headers;
mod node_list;
mod nodes;
mod services;
mod transport;

pub use headers::{
    env_id_bytes, env_id_str, ActorAck, EvalRequestHeader, EvalResultHeader, LearnerStatus,
    PolicyWeightsHeader, TransitionBatchHeader, ENV_ID_LEN, EVAL_EPISODE_VALUES, MAX_EVAL_TASKS,
    WIRE_FORMAT,
};
pub use nodes::{actor_node_name, evaluator_node_name, parse_actor_node_name, LEARNER_NODE};
pub use services::{EVAL_QUEUE, MAX_ACTORS, TRANSITION_QUEUE};
pub use transport::{
    ActorPorts, EvalRequestPublisher, EvalRequestSubscriber, EvalResultPublisher,
    EvalResultSubscriber, EvaluatorPorts, LearnerEvalPorts, LearnerPorts, StatusPublisher,
    StatusSubscriber, TransitionPublisher, TransitionSample, TransitionSubscriber, Transport,
    WeightsPublisher, WeightsSubscriber, RUN_KEY_FILE,
};
