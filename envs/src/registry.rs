//! Environments by name, as configs and the command line give them.

use std::fmt;

use crate::pusher::ObsLayout;
use crate::{Env, Navigation2D, Pusher, Reacher, TrayBalance};

/// Every name `make_env` accepts.
pub const ENV_NAMES: &[&str] = &[Navigation2D::ID, Reacher::ID, Pusher::ID, TrayBalance::ID];

/// How to build an environment beyond its name.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EnvOptions {
    /// Steps before an episode is truncated (the env's own horizon when `None`).
    pub max_episode_steps: Option<usize>,
    /// Pusher only: which observation it writes (its default when `None`).
    pub obs_layout: Option<ObsLayout>,
}

/// The environment cannot be built as asked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EnvError {
    /// The name given is not an environment this build knows.
    Unknown(String),
    /// An observation layout was asked of an env that has only one.
    NoObsLayouts(String),
}

impl fmt::Display for EnvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EnvError::Unknown(name) => write!(
                f,
                "unknown environment '{name}' (known: {})",
                ENV_NAMES.join(", ")
            ),
            EnvError::NoObsLayouts(name) => write!(
                f,
                "environment '{name}' has one observation layout; obs_layout applies to {} only",
                Pusher::ID
            ),
        }
    }
}

impl std::error::Error for EnvError {}

/// Builds the environment `name`, truncating episodes after `max_episode_steps` steps
/// (the env's own horizon when `None`), with every other option at its default.
pub fn make_env(name: &str, max_episode_steps: Option<usize>) -> Result<Box<dyn Env>, EnvError> {
    build_env(
        name,
        &EnvOptions {
            max_episode_steps,
            ..EnvOptions::default()
        },
    )
}

/// Builds the environment `name` with `options`.
pub fn build_env(name: &str, options: &EnvOptions) -> Result<Box<dyn Env>, EnvError> {
    let steps = |horizon| options.max_episode_steps.unwrap_or(horizon);
    if options.obs_layout.is_some() && name != Pusher::ID {
        return Err(if ENV_NAMES.contains(&name) {
            EnvError::NoObsLayouts(name.to_string())
        } else {
            EnvError::Unknown(name.to_string())
        });
    }
    match name {
        Navigation2D::ID => Ok(Box::new(Navigation2D::new(steps(Navigation2D::HORIZON)))),
        Reacher::ID => Ok(Box::new(Reacher::new(steps(Reacher::HORIZON)))),
        Pusher::ID => Ok(Box::new(Pusher::with_layout(
            steps(Pusher::HORIZON),
            options.obs_layout.unwrap_or_default(),
        ))),
        TrayBalance::ID => Ok(Box::new(TrayBalance::new(steps(TrayBalance::HORIZON)))),
        other => Err(EnvError::Unknown(other.to_string())),
    }
}
