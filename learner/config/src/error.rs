//! What is wrong with a config.

use std::fmt;

use hiu_envs::section::SectionError;

/// A config that cannot be used, with the key, the value and what is allowed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigError(pub String);

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ConfigError {}

/// The `[env]` section is the env crate's: its errors are the config's, word for word.
impl From<SectionError> for ConfigError {
    fn from(e: SectionError) -> Self {
        ConfigError(e.0)
    }
}
