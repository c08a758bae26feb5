//! The training configuration: a TOML file (see `configs/`), checked value by value.
//!
//! What a run used is written back, fully resolved, to `RUN_DIR/config.toml`; training with that
//! file reproduces the run.

mod actors;
mod error;
mod hyper;
mod precision;
mod reuse;
mod sections;
mod validate;

pub use actors::{ActorsConfig, IngressConfig, DEFAULT_NICE};
pub use error::ConfigError;
pub use hyper::Hyper;
pub use precision::{kernel_name, Precision};
pub use reuse::ReuseConfig;
pub use sections::{
    Algo, CheckpointConfig, Config, EvalConfig, NetworkConfig, RunConfig, TrainConfig,
    DEFAULT_EVAL_TIMEOUT_S,
};
