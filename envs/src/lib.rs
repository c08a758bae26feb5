//! Environments that return a reward VECTOR: one reward per composable task, then the compound's.

pub mod acting;
mod articulation;
mod buffers;
mod env;
pub mod franka;
mod named;
mod navigation2d;
pub mod planar_arm;
pub mod pusher;
mod reacher;
mod registry;
pub mod section;
mod success;
pub mod tray_balance;

pub use env::{Env, Snapshot, Truncated, ValueBounds};
pub use named::Named;
pub use navigation2d::{NavTasks, Navigation2D};
pub use planar_arm::PlanarArm;
pub use pusher::Pusher;
pub use reacher::{distance_reward, Reacher};
pub use registry::{build_env, make_env, EnvError, EnvOptions, ENV_NAMES};
pub use success::{planar_success, SUCCESS_RADIUS};
pub use tray_balance::TrayBalance;
