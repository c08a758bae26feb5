//! Environments that return a reward VECTOR: one reward per composable task, then the compound's.

mod articulation;
mod buffers;
mod env;
pub mod franka;
mod navigation2d;
pub mod planar_arm;
pub mod pusher;
mod reacher;
mod registry;
pub mod tray_balance;

pub use env::{Env, Snapshot, Truncated};
pub use navigation2d::Navigation2D;
pub use planar_arm::PlanarArm;
pub use pusher::Pusher;
pub use reacher::{distance_reward, Reacher};
pub use registry::{make_env, UnknownEnv, ENV_NAMES};
pub use tray_balance::TrayBalance;
