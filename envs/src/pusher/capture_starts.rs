//! The settings of capture starts (`CaptureStarts`): which training episodes of the Pusher
//! start with the cylinder at or near the gripper's pocket, and how they are drawn. Where such
//! a start puts the arm and the cylinder is `capture_placement.rs`.

use std::fmt;

use crate::Named;

/// The largest capture-start reach or spread (m): a capture start is meant to lie near the
/// pocket, and 0.5 m is most of the arm's 0.8 m reach.
pub const MAX_CAPTURE_START_REACH: f64 = 0.5;

/// What a capture start keeps of the paper's draws, and places relative to it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CaptureAnchor {
    /// The arm's pose is the paper's; the cylinder is placed at (or ahead of) its pocket.
    #[default]
    Arm,
    /// The cylinder and the goal are the paper's; the arm is placed between a capture pose
    /// and the paper's pose.
    Cylinder,
}

impl Named for CaptureAnchor {
    const VARIANTS: &'static [(&'static str, Self)] = &[
        ("arm", CaptureAnchor::Arm),
        ("cylinder", CaptureAnchor::Cylinder),
    ];
}

/// Which way the gripper points in the capture pose of a start anchored at the cylinder.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CaptureHeading {
    /// At the goal, as near as the arm reaches (`Pusher::capture_heading`): driving straight
    /// on carries the cylinder there.
    #[default]
    Goal,
    /// Drawn uniformly among the headings the arm reaches (the first reachable of up to
    /// `HEADING_DRAWS` draws, else the goal's): the cylinder must be steered to the goal.
    Any,
}

impl Named for CaptureHeading {
    const VARIANTS: &'static [(&'static str, Self)] =
        &[("goal", CaptureHeading::Goal), ("any", CaptureHeading::Any)];
}

/// How a start anchored at the cylinder draws how far back from the capture it lies.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CaptureCurriculum {
    /// l ~ U(0, 1) (U(0, ramp progress) with a ramp).
    #[default]
    Uniform,
    /// From the bins of the way back whose recent episodes captured about half the time
    /// (`StartCurriculum`): a success-driven reverse curriculum.
    Frontier,
}

impl Named for CaptureCurriculum {
    const VARIANTS: &'static [(&'static str, Self)] = &[
        ("uniform", CaptureCurriculum::Uniform),
        ("frontier", CaptureCurriculum::Frontier),
    ];
}

/// Where training episodes start the cylinder relative to the gripper; the default, all 0, is
/// the paper's starts.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CaptureStarts {
    /// The fraction of episodes (in [0, 1]) that start with the cylinder near the pocket.
    pub fraction: f64,
    /// Which of the paper's draws a capture start keeps (the arm's pose by default).
    pub anchor: CaptureAnchor,
    /// Anchored at the cylinder: the capture pose's heading (at the goal by default).
    pub heading: CaptureHeading,
    /// Anchored at the cylinder: how the way back is drawn (uniformly by default).
    pub curriculum: CaptureCurriculum,
    /// Such a start puts the cylinder `POCKET_OFFSET + u * reach` in front of the end effector
    /// on the gripper's axis, u ~ U(0, 1) (m, at most `MAX_CAPTURE_START_REACH`): with a reach
    /// the last stretch of the approach is left to the policy. 0 is the pocket itself.
    pub reach: f64,
    /// And `v * across` across that axis, v ~ U(-1, 1) (m, at most `MAX_CAPTURE_START_REACH`),
    /// so that the approach must steer. 0 is on the axis.
    pub across: f64,
    /// Over the env's first `ramp` training episodes (`Env::set_training_episode`) the starts
    /// move out from the pocket and thin out: at episode e, with l = min(1, e / ramp), the
    /// fraction is `fraction * (1 - l)` and the reach and spread `l * reach`, `l * across`, so
    /// from episode `ramp` on every start is the paper's. 0 keeps them fixed.
    pub ramp: u64,
}

impl CaptureStarts {
    /// Refuses a fraction outside [0, 1], a distance outside [0, `MAX_CAPTURE_START_REACH`],
    /// a drawn heading or a curriculum without the cylinder anchor (the arm's own pose has its
    /// heading and no way back), and a curriculum with a ramp.
    pub fn check(&self) -> Result<(), CaptureStartsError> {
        if !(0.0..=1.0).contains(&self.fraction) {
            return Err(CaptureStartsError::Fraction(self.fraction.to_string()));
        }
        if self.anchor != CaptureAnchor::Cylinder {
            if self.heading != CaptureHeading::default() {
                let heading = self.heading.name();
                return Err(CaptureStartsError::CylinderAnchorOnly(
                    "capture_start_heading",
                    heading,
                ));
            }
            if self.curriculum != CaptureCurriculum::default() {
                let curriculum = self.curriculum.name();
                return Err(CaptureStartsError::CylinderAnchorOnly(
                    "capture_start_curriculum",
                    curriculum,
                ));
            }
        }
        if self.curriculum != CaptureCurriculum::default() && self.ramp != 0 {
            return Err(CaptureStartsError::CurriculumWithRamp(
                self.curriculum.name(),
            ));
        }
        for (key, value) in [
            ("capture_start_reach", self.reach),
            ("capture_start_across", self.across),
        ] {
            if !(0.0..=MAX_CAPTURE_START_REACH).contains(&value) {
                return Err(CaptureStartsError::Distance(key, value.to_string()));
            }
            if value != 0.0 && self.anchor == CaptureAnchor::Cylinder {
                return Err(CaptureStartsError::DistanceWithCylinderAnchor(key));
            }
        }
        Ok(())
    }

    /// Whether any option differs from the paper's starts.
    pub fn is_set(&self) -> bool {
        *self != CaptureStarts::default()
    }

    /// The starts of training episode `episode`, after the ramp's share of it.
    pub(super) fn at_episode(&self, episode: u64) -> CaptureStarts {
        if self.ramp == 0 {
            return *self;
        }
        let out = self.ramp_progress(episode);
        CaptureStarts {
            fraction: self.fraction * (1.0 - out),
            reach: self.reach * out,
            across: self.across * out,
            ..*self
        }
    }

    /// How far the ramp has come at training episode `episode`, in [0, 1] (1 without a ramp).
    pub(super) fn ramp_progress(&self, episode: u64) -> f64 {
        if self.ramp == 0 {
            return 1.0;
        }
        (episode as f64 / self.ramp as f64).min(1.0)
    }
}

/// Capture starts that `CaptureStarts::check` refuses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CaptureStartsError {
    /// A fraction outside [0, 1] (as written).
    Fraction(String),
    /// A reach or spread outside [0, `MAX_CAPTURE_START_REACH`]: the key, and the value as
    /// written.
    Distance(&'static str, String),
    /// A reach or spread (the key) with starts anchored at the cylinder, whose arm is placed
    /// on the way back to the paper's pose instead.
    DistanceWithCylinderAnchor(&'static str),
    /// A choice that places the arm (the key and the name of its value: a drawn heading, a
    /// curriculum) without the cylinder anchor.
    CylinderAnchorOnly(&'static str, &'static str),
    /// A ramp with a curriculum that draws the way back itself (its name).
    CurriculumWithRamp(&'static str),
}

impl fmt::Display for CaptureStartsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CaptureStartsError::Fraction(value) => write!(
                f,
                "capture_starts = {value}: must be a fraction of training episodes, in [0, 1]"
            ),
            CaptureStartsError::Distance(key, value) => write!(
                f,
                "{key} = {value}: must be a distance in [0, {MAX_CAPTURE_START_REACH}] m"
            ),
            CaptureStartsError::DistanceWithCylinderAnchor(key) => write!(
                f,
                "{key} must be 0 with capture_start_anchor = \"cylinder\": such starts place \
                 the arm between a capture pose and the paper's pose, not the cylinder"
            ),
            CaptureStartsError::CylinderAnchorOnly(key, name) => write!(
                f,
                "{key} = \"{name}\" needs capture_start_anchor = \"cylinder\": only starts \
                 that place the arm choose its heading and its way back"
            ),
            CaptureStartsError::CurriculumWithRamp(name) => write!(
                f,
                "capture_start_curriculum = \"{name}\" draws the way back from the capture \
                 itself: capture_start_ramp must be 0"
            ),
        }
    }
}

impl std::error::Error for CaptureStartsError {}
