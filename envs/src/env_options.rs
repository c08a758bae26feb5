//! How to build an environment beyond its name: what `build_env` takes, filled from a
//! config's `[env]` section by the env's own keys (`section::EnvKeys`).

use crate::pusher::{CaptureStarts, ObsLayout};

/// How to build an environment beyond its name.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnvOptions {
    /// Steps before an episode is truncated (the env's own horizon when `None`).
    pub max_episode_steps: Option<usize>,
    /// Pusher only: which observation it writes (its default when `None`).
    pub obs_layout: Option<ObsLayout>,
    /// Pusher only: training episodes that start the cylinder near the pocket
    /// (`Pusher::with_capture_starts`; none, the paper's starts, by default).
    pub capture_starts: CaptureStarts,
    /// navigation2d-4 only: the compound task's corner (its default (-2, -2) when `None`).
    pub compound_goal: Option<[f64; 2]>,
    /// Navigation2D's: episodes start anywhere in the box (`Navigation2D::with_uniform_start`).
    pub uniform_start: bool,
}
