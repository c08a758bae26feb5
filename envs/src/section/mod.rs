//! A config's `[env]` section, owned by the env crate: parsed, checked, resolved, and the env
//! it names built. Each env's own keys are its `EnvKeys` type.

mod check;
mod env_keys;
mod env_section;
mod external;
mod section_error;

pub(crate) use env_keys::{named, NoKeys};
pub use env_keys::{EnvKeys, KeysType, ToTable};
pub use env_section::EnvSection;
pub use external::ExternalKeys;
pub use section_error::SectionError;
