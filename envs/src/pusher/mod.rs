//! Pusher: the planar 3-DoF arm must push a free cylinder on a table to a random goal; the
//! composable tasks bring the cylinder to the goal's x and to its y.
//!
//! Scene, as the authors' released code simulated it for the paper (their URDFs and env read fact
//! by fact; `docs/environments.md` lists each difference from a first reading of the paper and
//! what it did to learning):
//! - the arm of `planar_arm`, with the reference URDF's collision shapes, moves in the plane z = 0;
//!   the table top is `TABLE_TOP` = 3 cm below that plane, so the gripper (2.5 cm tall) spans 1.75
//!   to 4.25 cm above the table and pushes the 10 cm cylinder below its centre; a static wall
//!   along y has its face at x = -0.3;
//! - the cylinder (radius 0.05, height 0.1, 0.01 kg) cannot rotate: the reference URDF gives it
//!   zero inertia, which Bullet treats as infinite, so it slides like a puck and never tips, rocks
//!   or spins; here its rotations are locked;
//! - friction (`Friction::REFERENCE`): cylinder 1.0, table 1.0, arm and wall 0.5 (Bullet's
//!   default), and a touching pair's coefficients MULTIPLY, as in Bullet (rapier averages by
//!   default): cylinder-table 1.0, cylinder-arm 0.5, cylinder-wall 0.5;
//! - the arm does not collide with itself or the table (its shapes stay within 4.5 cm of its
//!   plane, above the table top).
//!
//! Action: joint torques in [-0.4, 0.4] N m held for the 50 ms control period, as Reacher.
//!
//! Observation (`ObsLayout`): by default the reference's 10 relative values
//! `[q (3), qdot (3), obj_xy - ee_xy (2), goal_xy - obj_xy (2)]` (rad, rad/s, m): the approach
//! term and the 3 cm gate depend only on obj - ee, so the network is handed the quantity it must
//! drive to zero. `ObsLayout::Absolute` writes the 12 values `[q, qdot, ee_xy, obj_xy, goal_xy]`
//! of the paper's text (absolute positions in the base frame), `ObsLayout::RelativeDecimetres`
//! the relative ones with both distances in decimetres. Rewards and dones are functions of
//! the state after the step and of the action.
//!
//! Success (evaluation): the cylinder's centre within `SUCCESS_RADIUS` (5 cm) of the goal at the
//! episode's end, on the task's own coordinate (x, y) or in the plane (compound), and at least
//! `MIN_PUSH` (2 cm) from where it started: a cylinder left where it was is no success. The gate
//! (`Env::gate_open`): the cylinder's centre within `INSIDE_RADIUS` (3 cm) of the end effector,
//! between the fingers, where the goal term pays.
//!
//! Stepping: 10 ms physics steps, five per control step (`planar_arm::SUBSTEPS`, set by the
//! cylinder squeezed against the wall). A control step in which no contact can begin or change
//! (`contact_possible`: the cylinder rests, and no arm shape can come within `CONTACT_MARGIN` of
//! it or of the wall at the current joint speeds) runs as one rapier step of five internal 10 ms
//! substeps (`PlanarArm::step_single`): the same integration (1.4e-5 rad off per-substep steps
//! after 1 s of random torques) with one collision detection instead of five. A resting cylinder
//! also sleeps until touched, which drops its table contact from the solver. Single rapier steps
//! throughout were measured and rejected: with contacts detected once per 50 ms the fingers ran
//! up to 12 mm into the cylinder, whatever the prediction distance.

mod capture_placement;
mod capture_starts;
mod draws;
mod friction;
mod layout;
mod pushed;
mod rewards;
mod scene;
mod section_keys;
mod start_curriculum;
mod training_starts;

pub use capture_placement::POCKET_OFFSET;
pub use capture_starts::{
    CaptureAnchor, CaptureCurriculum, CaptureHeading, CaptureStarts, CaptureStartsError,
    MAX_CAPTURE_START_REACH,
};
pub use friction::Friction;
pub use layout::ObsLayout;
pub use pushed::MIN_PUSH;
pub use rewards::{pusher_dones, pusher_rewards, INSIDE_RADIUS};
pub use scene::{
    Pusher, CONTACT_MARGIN, CYLINDER_HALF_HEIGHT, CYLINDER_MASS, CYLINDER_RADIUS, RESET_CLEARANCE,
    TABLE_TOP, WALL_X,
};
pub use section_keys::PusherKeys;
pub use start_curriculum::{StartCurriculum, BINS as CURRICULUM_BINS};
