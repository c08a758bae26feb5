//! The Pusher's observation layouts.

use crate::Named;

/// Which observation a Pusher writes (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ObsLayout {
    /// `[q, qdot, obj_xy - ee_xy, goal_xy - obj_xy]` (10 values), the reference code's.
    #[default]
    Relative,
    /// `[q, qdot, ee_xy, obj_xy, goal_xy]` (12 values), the paper's text.
    Absolute,
    /// `Relative` with the two distances in decimetres (`DECIMETRES_PER_METRE` times the
    /// metres), so that the 3 cm gate spans 0.3 of an input instead of 0.03.
    RelativeDecimetres,
}

/// The scale of `ObsLayout::RelativeDecimetres`' distances.
pub(super) const DECIMETRES_PER_METRE: f64 = 10.0;

impl Named for ObsLayout {
    const VARIANTS: &'static [(&'static str, Self)] = &[
        ("relative", ObsLayout::Relative),
        ("absolute", ObsLayout::Absolute),
        ("relative-dm", ObsLayout::RelativeDecimetres),
    ];
}

impl ObsLayout {
    pub fn obs_dim(self) -> usize {
        match self {
            ObsLayout::Relative | ObsLayout::RelativeDecimetres => 10,
            ObsLayout::Absolute => 12,
        }
    }

    /// goal_xy - obj_xy from an observation of this layout.
    pub(super) fn to_goal(self, obs: &[f32]) -> [f64; 2] {
        self.offset(obs, 8, [8, 10])
    }

    /// obj_xy - ee_xy from an observation of this layout.
    pub(super) fn reach(self, obs: &[f32]) -> [f64; 2] {
        self.offset(obs, 6, [6, 8])
    }

    /// The offset `to - from` between two points an observation shows: the relative layouts
    /// hold it at `relative` (in decimetres in one of them), the absolute one the points
    /// themselves at `[from, to]`.
    fn offset(self, obs: &[f32], relative: usize, [from, to]: [usize; 2]) -> [f64; 2] {
        let at = |i: usize| obs[i] as f64;
        match self {
            ObsLayout::Relative => [at(relative), at(relative + 1)],
            ObsLayout::Absolute => [at(to) - at(from), at(to + 1) - at(from + 1)],
            ObsLayout::RelativeDecimetres => [
                at(relative) / DECIMETRES_PER_METRE,
                at(relative + 1) / DECIMETRES_PER_METRE,
            ],
        }
    }
}
