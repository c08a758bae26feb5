//! The scene's friction coefficients and how a touching pair combines them.

use rapier3d::prelude::CoefficientCombineRule;

/// Friction coefficients of the scene's colliders; a touching pair's are multiplied.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Friction {
    pub cylinder: f64,
    pub table: f64,
    pub arm: f64,
    pub wall: f64,
}

impl Friction {
    /// The reference scene's: cylinder and table 1.0, arm and wall 0.5 (Bullet's default).
    pub const REFERENCE: Friction = Friction {
        cylinder: 1.0,
        table: 1.0,
        arm: 0.5,
        wall: 0.5,
    };
}

/// Combines every collider's friction with its partner's by multiplication, as Bullet does.
pub(super) const COMBINE: CoefficientCombineRule = CoefficientCombineRule::Multiply;
