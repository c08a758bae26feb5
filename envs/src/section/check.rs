//! An `[env]` section checked value by value: the first value that is not what its env
//! accepts is the error.

use super::{EnvSection, SectionError};
use crate::{keys_type, ENV_NAMES};

impl EnvSection {
    /// Checks the section: an env this build knows (or an external env's spec), and only
    /// keys that env owns, each within what it accepts.
    pub fn check(&self) -> Result<(), SectionError> {
        let keys = self.keys()?;
        if self.train_episode_length < 1 {
            return Err(SectionError(format!(
                "env.train_episode_length = {}: must be at least 1",
                self.train_episode_length
            )));
        }
        if self.uniform_start && !keys.uniform_start() {
            let uniform: Vec<&str> = (ENV_NAMES.iter().copied())
                .filter(|&name| keys_type(name, false).is_some_and(|k| k.uniform_start))
                .collect();
            return Err(SectionError(format!(
                "env.uniform_start = true: only {} have a uniform start, not {}",
                uniform.join(" and "),
                self.name
            )));
        }
        keys.check(&self.name)
    }
}
