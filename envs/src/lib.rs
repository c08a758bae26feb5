//! Environments that return a reward VECTOR: one reward per composable task, then the compound's.

pub mod acting;
mod articulation;
mod buffers;
mod env;
mod env_facts;
mod env_options;
pub mod franka;
mod named;
mod navigation2d;
mod navigation_keys;
pub mod planar_arm;
pub mod pusher;
mod reacher;
mod registry;
pub mod section;
mod success;
pub mod tray_balance;

pub use env::{Env, Snapshot, Truncated, ValueBounds};
pub use env_facts::{env_facts, EnvFacts};
pub use env_options::EnvOptions;
pub use named::Named;
pub use navigation2d::{NavTasks, Navigation2D};
pub use planar_arm::PlanarArm;
pub use pusher::Pusher;
pub use reacher::{distance_reward, Reacher};
pub use registry::{build_env, keys_type, make_env, EnvError, ENV_NAMES};
pub use success::{planar_success, SUCCESS_RADIUS};
pub use tray_balance::TrayBalance;
