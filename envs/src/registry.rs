//! Environments by name, as configs and the command line give them.

use std::fmt;

use crate::navigation_keys::{FourDirectionsKeys, NavigationKeys};
use crate::pusher::{CaptureStartsError, PusherKeys};
use crate::section::{ExternalKeys, KeysType, NoKeys};
use crate::{Env, EnvOptions, NavTasks, Navigation2D, Pusher, Reacher, TrayBalance};

/// Every name `make_env` accepts.
pub const ENV_NAMES: &[&str] = &[
    Navigation2D::ID,
    Navigation2D::FOUR_ID,
    Reacher::ID,
    Pusher::ID,
    TrayBalance::ID,
];

/// The type of env `name`'s own `[env]` keys (an external env's: its spec); `None` for a name
/// this build does not know.
pub fn keys_type(name: &str, external: bool) -> Option<KeysType> {
    if external {
        return Some(KeysType::of::<ExternalKeys>());
    }
    Some(match name {
        Navigation2D::ID => KeysType::of::<NavigationKeys>(),
        Navigation2D::FOUR_ID => KeysType::of::<FourDirectionsKeys>(),
        Pusher::ID => KeysType::of::<PusherKeys>(),
        Reacher::ID | TrayBalance::ID => KeysType::of::<NoKeys>(),
        _ => return None,
    })
}

/// The environment cannot be built as asked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EnvError {
    /// The name given is not an environment this build knows.
    Unknown(String),
    /// An observation layout or capture starts were asked of an env other than Pusher.
    PusherOnly(String),
    /// Capture starts that `CaptureStarts::check` refuses.
    CaptureStarts(CaptureStartsError),
    /// A compound goal for an env other than navigation2d-4 (its name), or not at a corner
    /// (why).
    CompoundGoal(String),
}

impl fmt::Display for EnvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EnvError::Unknown(name) => write!(
                f,
                "unknown environment '{name}' (known: {})",
                ENV_NAMES.join(", ")
            ),
            EnvError::PusherOnly(name) => write!(
                f,
                "environment '{name}' has one observation layout and no capture starts; \
                 obs_layout and capture_starts (with capture_start_anchor, capture_start_heading, \
                 capture_start_curriculum, \
                 capture_start_reach, capture_start_across and capture_start_ramp) apply to {} \
                 only",
                Pusher::ID
            ),
            EnvError::CaptureStarts(e) => write!(f, "{e}"),
            EnvError::CompoundGoal(why) => write!(f, "{why}"),
        }
    }
}

impl std::error::Error for EnvError {}

impl From<CaptureStartsError> for EnvError {
    fn from(e: CaptureStartsError) -> Self {
        EnvError::CaptureStarts(e)
    }
}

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
    let pusher_options = options.obs_layout.is_some() || options.capture_starts.is_set();
    if pusher_options && name != Pusher::ID {
        return Err(if ENV_NAMES.contains(&name) {
            EnvError::PusherOnly(name.to_string())
        } else {
            EnvError::Unknown(name.to_string())
        });
    }
    options.capture_starts.check()?;
    if options.compound_goal.is_some() && name != Navigation2D::FOUR_ID {
        return Err(EnvError::CompoundGoal(format!(
            "environment '{name}' has its own compound task; compound_goal applies to {} only",
            Navigation2D::FOUR_ID
        )));
    }
    let navigation = |tasks| {
        let env = Navigation2D::with_tasks(name, tasks, steps(Navigation2D::HORIZON));
        let env = match options.uniform_start {
            true => env.with_uniform_start(),
            false => env,
        };
        Ok(Box::new(env) as Box<dyn Env>)
    };
    match name {
        Navigation2D::ID => navigation(NavTasks::paper()),
        Navigation2D::FOUR_ID => {
            let goal = options.compound_goal.unwrap_or(NavTasks::DEFAULT_GOAL);
            navigation(NavTasks::four_directions(goal).map_err(EnvError::CompoundGoal)?)
        }
        Reacher::ID => Ok(Box::new(Reacher::new(steps(Reacher::HORIZON)))),
        Pusher::ID => Ok(Box::new(
            Pusher::with_layout(
                steps(Pusher::HORIZON),
                options.obs_layout.unwrap_or_default(),
            )
            .with_capture_starts(options.capture_starts),
        )),
        TrayBalance::ID => Ok(Box::new(TrayBalance::new(steps(TrayBalance::HORIZON)))),
        other => Err(EnvError::Unknown(other.to_string())),
    }
}
