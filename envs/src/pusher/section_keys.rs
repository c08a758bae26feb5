//! The Pusher's own keys of a config's `[env]` section: its observation layout and its
//! capture starts (docs/environments.md).

use serde::{Deserialize, Serialize};

use super::{CaptureAnchor, CaptureStarts, ObsLayout};
use crate::section::{named, EnvKeys, SectionError};
use crate::{EnvOptions, Named};

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PusherKeys {
    /// Its observation, "relative" (default) or "absolute" (docs/environments.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obs_layout: Option<String>,
    /// The fraction of training episodes that start with the cylinder between the fingers
    /// (evaluations keep the env's own start). Default 0, the paper's set-up.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub capture_starts: f64,
    /// What capture starts keep of the paper's draws, "arm" (default: its pose, the cylinder
    /// placed at its pocket) or "cylinder" (the cylinder and goal, the arm placed between a
    /// capture pose and the paper's pose).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capture_start_anchor: Option<String>,
    /// With the cylinder anchor: the capture pose's heading, "goal" (default: the gripper
    /// points at the goal as near as the arm reaches) or "any" (drawn among the headings the
    /// arm reaches, so that a held cylinder must be steered).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capture_start_heading: Option<String>,
    /// With the cylinder anchor: how far back from the capture pose starts lie, "uniform"
    /// (default: anywhere on the way back to the paper's pose) or "frontier" (most often where
    /// recent episodes captured about half the time).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capture_start_curriculum: Option<String>,
    /// Capture starts put the cylinder anywhere from the pocket to this far (m) ahead of it on
    /// the gripper's axis. Default 0, the pocket.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub capture_start_reach: f64,
    /// Capture starts also move the cylinder up to this far (m) across the gripper's axis, to
    /// either side. Default 0, on the axis.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub capture_start_across: f64,
    /// Over each training env's first this many episodes the capture starts move out from the
    /// pocket to the reach and spread above while their fraction falls to 0, so that the env
    /// then starts as the paper's. Default 0, fixed capture starts.
    #[serde(default, skip_serializing_if = "is_zero_count")]
    pub capture_start_ramp: u64,
}

const KEYS: &[&str] = &[
    "obs_layout",
    "capture_starts",
    "capture_start_anchor",
    "capture_start_heading",
    "capture_start_curriculum",
    "capture_start_reach",
    "capture_start_across",
    "capture_start_ramp",
];

impl EnvKeys for PusherKeys {
    fn keys(&self) -> &'static [&'static str] {
        KEYS
    }

    /// A known layout, and capture starts that `CaptureStarts::check` accepts and that have a
    /// fraction wherever they place or anchor starts.
    fn check(&self, _name: &str) -> Result<(), SectionError> {
        named::<ObsLayout>("obs_layout", self.obs_layout.as_deref())?;
        let starts = self.capture_starts()?;
        starts
            .check()
            .map_err(|e| SectionError(format!("env.{e}")))?;
        if self.capture_starts != 0.0 {
            return Ok(());
        }
        let shaping = [
            ("capture_start_reach", self.capture_start_reach),
            ("capture_start_across", self.capture_start_across),
            ("capture_start_ramp", self.capture_start_ramp as f64),
        ];
        if let Some((key, value)) = shaping.into_iter().find(|(_, value)| *value != 0.0) {
            return Err(SectionError(format!(
                "env.{key} = {value}: places capture starts, and env.capture_starts is 0 \
                 (set a fraction of training episodes)"
            )));
        }
        if starts.anchor != CaptureAnchor::default() {
            return Err(SectionError(format!(
                "env.capture_start_anchor = \"{}\": anchors capture starts, and \
                 env.capture_starts is 0 (set a fraction of training episodes)",
                starts.anchor.name()
            )));
        }
        Ok(())
    }

    fn resolve(&mut self) {
        let layout = ObsLayout::default().name().to_string();
        self.obs_layout.get_or_insert(layout);
    }

    fn options(&self, training: bool) -> Result<EnvOptions, SectionError> {
        let obs_layout = named::<ObsLayout>("obs_layout", self.obs_layout.as_deref())?;
        Ok(EnvOptions {
            obs_layout: Some(obs_layout),
            capture_starts: match training {
                true => self.capture_starts()?,
                false => CaptureStarts::default(),
            },
            ..EnvOptions::default()
        })
    }
}

impl PusherKeys {
    /// The capture starts these keys ask of training envs; refuses an unknown anchor, heading
    /// or curriculum.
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
}

/// A default-zero option stays out of a resolved config.toml, which then reads as before the
/// option existed.
fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn is_zero_count(n: &u64) -> bool {
    *n == 0
}
