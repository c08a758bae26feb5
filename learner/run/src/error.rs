//! What stops a run, and the message of a failed file operation.

use std::path::Path;

use hiu_config::ConfigError;
use hiu_envs::section::SectionError;

/// What went wrong in a run that could not go on (or start).
#[derive(Debug)]
pub enum TrainError {
    Config(ConfigError),
    Io(String),
}

impl std::fmt::Display for TrainError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TrainError::Config(e) => write!(f, "{e}"),
            TrainError::Io(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for TrainError {}

impl From<ConfigError> for TrainError {
    fn from(e: ConfigError) -> Self {
        TrainError::Config(e)
    }
}

impl From<SectionError> for TrainError {
    fn from(e: SectionError) -> Self {
        TrainError::Config(e.into())
    }
}

pub(crate) fn io_error(what: &str, path: &Path, e: std::io::Error) -> TrainError {
    TrainError::Io(format!("cannot {what} {}: {e}", path.display()))
}
