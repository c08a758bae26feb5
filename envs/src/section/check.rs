//! An `[env]` section checked value by value: the first value that is not what its env
//! accepts is the error.

use super::env_section::named;
use super::{EnvSection, SectionError};
use crate::pusher::{CaptureAnchor, ObsLayout};
use crate::{Named, Navigation2D, Pusher, ENV_NAMES};

impl EnvSection {
    /// Checks the section: an env this build knows (or an external env's spec), and only
    /// options that env has, each within what it accepts.
    pub fn check(&self) -> Result<(), SectionError> {
        if self.external {
            self.spec()?;
        } else if !ENV_NAMES.contains(&self.name.as_str()) {
            return Err(SectionError(format!(
                "env.name = \"{}\": must be one of {}",
                self.name,
                ENV_NAMES.join(", ")
            )));
        }
        if self.train_episode_length < 1 {
            return Err(SectionError(format!(
                "env.train_episode_length = {}: must be at least 1",
                self.train_episode_length
            )));
        }
        if let Some(layout) = &self.obs_layout {
            if self.name != Pusher::ID {
                return Err(SectionError(format!(
                    "env.obs_layout: applies to {} only, not {}",
                    Pusher::ID,
                    self.name
                )));
            }
            named::<ObsLayout>("obs_layout", Some(layout))?;
        }
        let navigation = [Navigation2D::ID, Navigation2D::FOUR_ID];
        if self.uniform_start && !navigation.contains(&self.name.as_str()) {
            return Err(SectionError(format!(
                "env.uniform_start = true: only {} have a uniform start, not {}",
                navigation.join(" and "),
                self.name
            )));
        }
        self.check_capture_starts()
    }

    /// Pusher's capture starts: a fraction of training episodes, how far past the pocket and
    /// across the gripper's axis they may put the cylinder and over how many episodes they
    /// ramp out, which mean nothing without a fraction.
    fn check_capture_starts(&self) -> Result<(), SectionError> {
        let env = self;
        let shaping = [
            ("capture_start_reach", env.capture_start_reach),
            ("capture_start_across", env.capture_start_across),
            ("capture_start_ramp", env.capture_start_ramp as f64),
        ];
        for (key, value) in [("capture_starts", env.capture_starts)]
            .iter()
            .chain(&shaping)
        {
            if *value != 0.0 && env.name != Pusher::ID {
                return Err(SectionError(format!(
                    "env.{key} = {value}: only {} has capture starts, not {}",
                    Pusher::ID,
                    env.name
                )));
            }
        }
        let starts = env.capture_starts()?;
        let anchored = starts.anchor != CaptureAnchor::default();
        if anchored && env.name != Pusher::ID {
            return Err(SectionError(format!(
                "env.capture_start_anchor = \"{}\": only {} has capture starts, not {}",
                starts.anchor.name(),
                Pusher::ID,
                env.name
            )));
        }
        starts
            .check()
            .map_err(|e| SectionError(format!("env.{e}")))?;
        for (key, value) in shaping {
            if value != 0.0 && env.capture_starts == 0.0 {
                return Err(SectionError(format!(
                    "env.{key} = {value}: places capture starts, and env.capture_starts is 0 \
                     (set a fraction of training episodes)"
                )));
            }
        }
        if anchored && env.capture_starts == 0.0 {
            return Err(SectionError(format!(
                "env.capture_start_anchor = \"{}\": anchors capture starts, and \
                 env.capture_starts is 0 (set a fraction of training episodes)",
                starts.anchor.name()
            )));
        }
        Ok(())
    }
}
