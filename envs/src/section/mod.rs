//! A config's `[env]` section, owned by the env crate: parsed, checked, resolved, and the env
//! it names built.

mod check;
mod env_section;
mod external;
mod section_error;

pub use env_section::EnvSection;
pub use section_error::SectionError;
