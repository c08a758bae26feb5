//! What is wrong with an `[env]` section.

use std::fmt;

/// An `[env]` section that cannot be used, with the key, the value and what is allowed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SectionError(pub String);

impl fmt::Display for SectionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SectionError {}
