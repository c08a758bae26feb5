//! Environments that return a reward VECTOR: one reward per composable task, then the compound's.

mod env;
mod navigation2d;
mod registry;

pub use env::{Env, Truncated};
pub use navigation2d::Navigation2D;
pub use registry::{make_env, UnknownEnv, ENV_NAMES};
