//! The paper's reset draws: the arm's pose, the goal and the cylinder, in that order.

use hiu_shared::Rng;

use super::scene::Pusher;
use crate::planar_arm::{PlanarArm, SEGMENTS};
use crate::reacher::{EE_X_MIN, MAX_DRAWS};

impl Pusher {
    /// Joint angles of a reset: q ~ U([-1.35, 1.35] x [-0.9, 0.9] x [-1.5, 1.5]) redrawn until
    /// ee_x > -0.10.
    pub fn sample_arm(rng: &mut Rng) -> [f64; 3] {
        for _ in 0..MAX_DRAWS {
            let q = [
                rng.uniform_in(-1.35, 1.35),
                rng.uniform_in(-0.9, 0.9),
                rng.uniform_in(-1.5, 1.5),
            ];
            if PlanarArm::forward_kinematics(&SEGMENTS, &q)[0] > EE_X_MIN {
                return q;
            }
        }
        [0.0; 3]
    }

    /// A goal of a reset: x in [0.50, 0.55], y in [0.10, 0.20].
    pub fn sample_goal(rng: &mut Rng) -> [f64; 2] {
        [rng.uniform_in(0.50, 0.55), rng.uniform_in(0.10, 0.20)]
    }

    /// A cylinder position of a reset: (0.5, 0.25) + N(0, diag(0.05, 0.02)) (variances), clipped
    /// to x in [0.40, 0.65] and y in [0, 0.30], redrawn while the unclipped norm is outside
    /// [0.45, 0.65] or `touches(clipped)`.
    pub fn sample_cylinder(rng: &mut Rng, touches: impl Fn([f64; 2]) -> bool) -> [f64; 2] {
        for _ in 0..MAX_DRAWS {
            let raw = [
                0.5 + 0.05f64.sqrt() * rng.normal(),
                0.25 + 0.02f64.sqrt() * rng.normal(),
            ];
            let norm = (raw[0] * raw[0] + raw[1] * raw[1]).sqrt();
            let obj = [raw[0].clamp(0.40, 0.65), raw[1].clamp(0.0, 0.30)];
            if (0.45..=0.65).contains(&norm) && !touches(obj) {
                return obj;
            }
        }
        [0.5, 0.25]
    }
}
