//! A config's `[env]` section: which env a run trains on and that env's own options. The env
//! crate owns it (parses it, checks it, builds the env it names), so that the learner passes
//! it on without naming an env's types.

use serde::{Deserialize, Serialize};

use super::SectionError;
use crate::pusher::{CaptureStarts, ObsLayout};
use crate::Named;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
/// The `[env]` section, as a config file spells it.
#[serde(deny_unknown_fields)]
pub struct EnvSection {
    pub name: String,
    /// Steps before a training episode is truncated (the reference uses its horizon + 1).
    pub train_episode_length: usize,
    /// Training episodes start uniformly anywhere in the state box (Navigation2D only);
    /// evaluations keep the env's own start. Default false, the paper's set-up.
    #[serde(default)]
    pub uniform_start: bool,
    /// Pusher only: its observation, "relative" (default) or "absolute" (docs/environments.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obs_layout: Option<String>,
    /// Pusher only: the fraction of training episodes that start with the cylinder between
    /// the fingers (evaluations keep the env's own start). Default 0, the paper's set-up.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub capture_starts: f64,
    /// Pusher only: what capture starts keep of the paper's draws, "arm" (default: its pose,
    /// the cylinder placed at its pocket) or "cylinder" (the cylinder and goal, the arm placed
    /// between a capture pose and the paper's pose; docs/environments.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capture_start_anchor: Option<String>,
    /// Pusher only, with the cylinder anchor: the capture pose's heading, "goal" (default:
    /// the gripper points at the goal as near as the arm reaches) or "any" (drawn among the
    /// headings the arm reaches, so that a held cylinder must be steered; docs/environments.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capture_start_heading: Option<String>,
    /// Pusher only, with the cylinder anchor: how far back from the capture pose starts lie,
    /// "uniform" (default: anywhere on the way back to the paper's pose) or "frontier" (most
    /// often where recent episodes captured about half the time; docs/environments.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capture_start_curriculum: Option<String>,
    /// Pusher only: capture starts put the cylinder anywhere from the pocket to this far (m)
    /// ahead of it on the gripper's axis. Default 0, the pocket.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub capture_start_reach: f64,
    /// Pusher only: capture starts also move the cylinder up to this far (m) across the
    /// gripper's axis, to either side. Default 0, on the axis.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub capture_start_across: f64,
    /// Pusher only: over each training env's first this many episodes the capture starts
    /// move out from the pocket to the reach and spread above while their fraction falls to
    /// 0, so that the env then starts as the paper's. Default 0, fixed capture starts.
    #[serde(default, skip_serializing_if = "is_zero_count")]
    pub capture_start_ramp: u64,
    /// The env lives outside the learner (a Python or other actor steps it): the run is
    /// defined by the spec below, and an evaluator process evaluates the policies
    /// (docs/multiprocess.md). `name` is then the id its actors report.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub external: bool,
    /// External env: observation size.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obs_dim: Option<usize>,
    /// External env: the action box, per dimension.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub action_low: Option<Vec<f32>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub action_high: Option<Vec<f32>>,
    /// External env: the composable tasks' names, then the compound task's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tasks: Option<Vec<String>>,
    /// External env: its episode length.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizon: Option<usize>,
    /// navigation2d-4 only: the corner of its compound task (default [-2.0, -2.0]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compound_goal: Option<[f64; 2]>,
}

impl EnvSection {
    /// The env this section names, truncating episodes after `max_episode_steps` (its horizon
    /// when `None`).
    pub fn make(
        &self,
        max_episode_steps: Option<usize>,
    ) -> Result<Box<dyn crate::Env>, SectionError> {
        if self.external {
            return Err(SectionError(format!(
                "env {} is external (env.external = true): its actors and evaluator step it, \
                 not this process",
                self.name
            )));
        }
        self.make_named(&self.name, max_episode_steps)
    }

    /// As `make` for the env `name` (an actor's `--env`), with this section's options where
    /// they are this env's.
    pub fn make_named(
        &self,
        name: &str,
        max_episode_steps: Option<usize>,
    ) -> Result<Box<dyn crate::Env>, SectionError> {
        self.build(name, max_episode_steps, false)
    }

    /// As `make_named` for training episodes of `length` steps, with this section's training
    /// starts where they are this env's: `uniform_start` (Navigation2D) or `capture_starts`
    /// (Pusher). Evaluations never use them.
    pub fn make_training(
        &self,
        name: &str,
        length: usize,
    ) -> Result<Box<dyn crate::Env>, SectionError> {
        self.build(name, Some(length), true)
    }

    /// The env `name` with this section's options where they are its own; a `training` env
    /// also with the capture starts.
    fn build(
        &self,
        name: &str,
        max_episode_steps: Option<usize>,
        training: bool,
    ) -> Result<Box<dyn crate::Env>, SectionError> {
        let this_env = name == self.name;
        let obs_layout = self
            .obs_layout
            .as_deref()
            .filter(|_| this_env)
            .map(|l| named::<ObsLayout>("obs_layout", Some(l)))
            .transpose()?;
        let mut options = crate::EnvOptions {
            max_episode_steps,
            obs_layout,
            compound_goal: self.compound_goal.filter(|_| this_env),
            ..crate::EnvOptions::default()
        };
        if training && this_env {
            options.capture_starts = self.capture_starts()?;
            options.uniform_start = self.uniform_start;
        }
        crate::build_env(name, &options).map_err(|e| SectionError(format!("env: {e}")))
    }

    /// The capture starts this section asks of its training envs; refuses an unknown anchor,
    /// heading or curriculum.
    pub fn capture_starts(&self) -> Result<CaptureStarts, SectionError> {
        Ok(CaptureStarts {
            fraction: self.capture_starts,
            anchor: named("capture_start_anchor", self.capture_start_anchor.as_deref())?,
            heading: named(
                "capture_start_heading",
                self.capture_start_heading.as_deref(),
            )?,
            curriculum: named(
                "capture_start_curriculum",
                self.capture_start_curriculum.as_deref(),
            )?,
            reach: self.capture_start_reach,
            across: self.capture_start_across,
            ramp: self.capture_start_ramp,
        })
    }

    /// This section with every default made explicit, as a run folder records it.
    pub fn resolved(&self) -> EnvSection {
        let mut env = self.clone();
        if env.name == crate::Pusher::ID && env.obs_layout.is_none() {
            env.obs_layout = Some(ObsLayout::default().name().to_string());
        }
        if env.name == crate::Navigation2D::FOUR_ID && env.compound_goal.is_none() {
            env.compound_goal = Some(crate::NavTasks::DEFAULT_GOAL);
        }
        env
    }
}

/// The option `env.key`'s value named `name` (its default when not given); refuses a name
/// that is none of its variants'.
pub(super) fn named<T: Named + Default>(key: &str, name: Option<&str>) -> Result<T, SectionError> {
    let Some(name) = name else {
        return Ok(T::default());
    };
    T::from_name(name).ok_or_else(|| {
        SectionError(format!(
            "env.{key} = \"{name}\": must be one of {}",
            T::names()
        ))
    })
}

/// A default-zero option stays out of a resolved config.toml, which then reads as before the
/// option existed.
fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn is_zero_count(n: &u64) -> bool {
    *n == 0
}
