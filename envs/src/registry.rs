//! Environments by name, as configs and the command line give them.

use std::fmt;

use crate::{Env, Navigation2D, Pusher, Reacher, TrayBalance};

/// Every name `make_env` accepts.
pub const ENV_NAMES: &[&str] = &[Navigation2D::ID, Reacher::ID, Pusher::ID, TrayBalance::ID];

/// The name given is not an environment this build knows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownEnv(pub String);

impl fmt::Display for UnknownEnv {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "unknown environment '{}' (known: {})",
            self.0,
            ENV_NAMES.join(", ")
        )
    }
}

impl std::error::Error for UnknownEnv {}

/// Builds the environment `name`, truncating episodes after `max_episode_steps` steps
/// (the env's own horizon when `None`).
pub fn make_env(name: &str, max_episode_steps: Option<usize>) -> Result<Box<dyn Env>, UnknownEnv> {
    match name {
        Navigation2D::ID => Ok(Box::new(Navigation2D::new(
            max_episode_steps.unwrap_or(Navigation2D::HORIZON),
        ))),
        Reacher::ID => Ok(Box::new(Reacher::new(
            max_episode_steps.unwrap_or(Reacher::HORIZON),
        ))),
        Pusher::ID => Ok(Box::new(Pusher::new(
            max_episode_steps.unwrap_or(Pusher::HORIZON),
        ))),
        TrayBalance::ID => Ok(Box::new(TrayBalance::new(
            max_episode_steps.unwrap_or(TrayBalance::HORIZON),
        ))),
        other => Err(UnknownEnv(other.to_string())),
    }
}
