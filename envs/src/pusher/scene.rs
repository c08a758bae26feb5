//! The Pusher env: its rapier scene (arm, cylinder, table, wall), resets and steps.

use hiu_shared::{EnvSpec, Rng};
use rapier3d::parry::query;
use rapier3d::prelude::*;

use crate::buffers::{copy_into, write_f32};
use crate::env::{Env, Snapshot, Truncated, ValueBounds};
use crate::planar_arm::{
    clip_torque, reference_shape_boxes, PlanarArm, CONTROL_DT, SEGMENTS, TAU_MAX,
};

use super::friction::COMBINE;
use super::layout::DECIMETRES_PER_METRE;
use super::rewards::{pusher_dones, pusher_rewards, reach, INSIDE_RADIUS};
use super::start_curriculum::StartCurriculum;
use super::{CaptureStarts, Friction, ObsLayout};

/// Cylinder radius and half height (m), mass (kg).
pub const CYLINDER_RADIUS: f64 = 0.05;
pub const CYLINDER_HALF_HEIGHT: f64 = 0.05;
pub const CYLINDER_MASS: f64 = 0.01;
/// Height of the table top (m), 3 cm below the arm's plane z = 0, as in the reference scene.
pub const TABLE_TOP: f64 = -0.03;
/// x of the wall's face (m).
pub const WALL_X: f64 = -0.3;
/// A reset cylinder must keep this clearance from every arm shape (m).
pub const RESET_CLEARANCE: f64 = 0.005;
/// Distance (m) added to how far the arm's shapes can travel in one control period at their
/// current joint speeds, within which a contact counts as possible: it covers the speed the torque
/// adds within the period (under 2 mm of travel), rapier's contact prediction distance (2 mm) and
/// the cylinder's creep at rest.
pub const CONTACT_MARGIN: f64 = 0.01;
/// Below these speeds (m/s, rad/s) the cylinder counts as resting on the table: it moves under
/// 0.5 mm and turns under 0.005 rad in a control period.
const REST_SPEED: f64 = 0.01;
const REST_SPIN: f64 = 0.1;

const ARM: Group = Group::GROUP_1;
const OBJECT: Group = Group::GROUP_2;
const SCENERY: Group = Group::GROUP_3;

pub struct Pusher {
    spec: EnvSpec,
    max_episode_steps: usize,
    arm: PlanarArm,
    arm_colliders: Vec<ColliderHandle>,
    cylinder: RigidBodyHandle,
    /// The arm's shapes as boxes in their bodies' frames (`reference_shape_boxes`).
    arm_boxes: Vec<(usize, [f64; 4])>,
    /// How far the arm's shapes reach from the base along the stretched chain (m): no point of
    /// them moves faster than this times the sum of the joint speeds.
    reach: f64,
    friction: Friction,
    layout: ObsLayout,
    /// Where training episodes start the cylinder (`capture_starts.rs`).
    pub(super) capture_starts: CaptureStarts,
    /// Which training episode the next reset starts (`Env::set_training_episode`).
    pub(super) training_episode: u64,
    /// What the frontier curriculum has learned of the way back (`start_curriculum.rs`).
    pub(super) start_curriculum: StartCurriculum,
    pub(super) goal: [f64; 2],
    /// Where the cylinder stood at the reset: a success must have moved it (`MIN_PUSH`).
    pub(super) cylinder_start: [f64; 2],
    steps: usize,
}

impl Pusher {
    pub const ID: &'static str = "pusher";
    pub const HORIZON: usize = 1000;

    /// The reference scene with the default (relative) observation.
    pub fn new(max_episode_steps: usize) -> Self {
        Self::with_layout(max_episode_steps, ObsLayout::default())
    }

    /// The reference scene writing observations of `layout`.
    pub fn with_layout(max_episode_steps: usize, layout: ObsLayout) -> Self {
        Self::with_friction(max_episode_steps, layout, Friction::REFERENCE)
    }

    /// As `with_layout` with friction coefficients `friction` instead of the reference's.
    pub fn with_friction(max_episode_steps: usize, layout: ObsLayout, friction: Friction) -> Self {
        let (arm, arm_colliders, cylinder) = Self::build([0.0; 3], [0.5, 0.25], friction);
        let arm_boxes = reference_shape_boxes();
        let reach = arm_boxes
            .iter()
            .map(|(body, b)| {
                let corner = b[0].abs().max(b[1].abs()).hypot(b[2].abs().max(b[3].abs()));
                SEGMENTS[..body - 1].iter().sum::<f64>() + corner
            })
            .fold(0.0, f64::max);
        Pusher {
            spec: EnvSpec {
                id: Self::ID.to_string(),
                obs_dim: layout.obs_dim(),
                action_low: vec![-TAU_MAX as f32; 3],
                action_high: vec![TAU_MAX as f32; 3],
                task_names: vec!["x".into(), "y".into(), "compound".into()],
                horizon: Self::HORIZON,
            },
            max_episode_steps,
            arm,
            arm_colliders,
            cylinder,
            arm_boxes,
            reach,
            friction,
            layout,
            capture_starts: CaptureStarts::default(),
            training_episode: 0,
            start_curriculum: StartCurriculum::default(),
            goal: [0.525, 0.15],
            cylinder_start: [0.5, 0.25],
            steps: 0,
        }
    }

    /// A fresh scene: the arm at `q` at rest, the cylinder resting at `obj` on the table.
    fn build(
        q: [f64; 3],
        obj: [f64; 2],
        friction: Friction,
    ) -> (PlanarArm, Vec<ColliderHandle>, RigidBodyHandle) {
        let mut arm = PlanarArm::reference();
        arm.set_state(&q, &[0.0; 3]);
        let arm_groups = InteractionGroups::new(ARM, OBJECT | SCENERY, InteractionTestMode::And);
        let arm_colliders = arm.attach_reference_colliders(arm_groups, friction.arm as f32);
        let world = &mut arm.chain.world;
        for &h in &arm_colliders {
            world.colliders[h].set_friction_combine_rule(COMBINE);
        }
        // Contact tolerances scaled to this 10 cm scene (allowed overlap 0.5 mm instead of 5 mm)
        // and 4 PGS sweeps per substep: measured in tests/pusher_contacts.rs, the cylinder
        // squeezed by the arm against the wall then overlaps it by 2 mm instead of 9 mm, at 10%
        // of the speed.
        world.integration_parameters.length_unit = 0.1;
        world.integration_parameters.num_internal_pgs_iterations = 4;
        let scenery = InteractionGroups::new(SCENERY, ARM | OBJECT, InteractionTestMode::And);
        // Table: a 4 m x 4 m slab whose top is TABLE_TOP.
        world.insert_collider(
            ColliderBuilder::cuboid(2.0, 2.0, 0.05)
                .translation(Vector::new(0.0, 0.0, TABLE_TOP as f32 - 0.05))
                .friction(friction.table as f32)
                .friction_combine_rule(COMBINE)
                .collision_groups(scenery),
            None,
        );
        // Wall: 0.1 m thick behind its face, 3 m long, from the table up to z = 0.15.
        world.insert_collider(
            ColliderBuilder::cuboid(0.05, 1.5, 0.1)
                .translation(Vector::new(WALL_X as f32 - 0.05, 0.0, 0.05))
                .friction(friction.wall as f32)
                .friction_combine_rule(COMBINE)
                .collision_groups(scenery),
            None,
        );
        // Locked rotations: the reference cylinder's zero inertia (module docs).
        let cylinder = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(Self::cylinder_centre(obj))
                .lock_rotations(),
        );
        // A resting cylinder may sleep (rapier then skips it until something touches it) once
        // its points have moved slower than 2 mm/s for 0.5 s, rather than rapier's 1 cm/s, so that
        // the end of a slow slide is not cut short.
        world.bodies[cylinder]
            .activation_mut()
            .normalized_linear_threshold = 0.01;
        world.insert_collider(
            ColliderBuilder::new(Self::cylinder_shape())
                .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0))
                .mass(CYLINDER_MASS as f32)
                .friction(friction.cylinder as f32)
                .friction_combine_rule(COMBINE)
                .collision_groups(InteractionGroups::new(
                    OBJECT,
                    ARM | SCENERY,
                    InteractionTestMode::And,
                )),
            Some(cylinder),
        );
        (arm, arm_colliders, cylinder)
    }

    /// Replaces the scene by a fresh one (`build`) with this env's friction.
    pub(super) fn rebuild(&mut self, q: [f64; 3], obj: [f64; 2]) {
        (self.arm, self.arm_colliders, self.cylinder) = Self::build(q, obj, self.friction);
    }

    /// The object: a cylinder with its axis along z once rotated (parry's cylinders run along y).
    fn cylinder_shape() -> SharedShape {
        SharedShape::cylinder(CYLINDER_HALF_HEIGHT as f32, CYLINDER_RADIUS as f32)
    }

    fn cylinder_centre(obj: [f64; 2]) -> Vector {
        Vector::new(
            obj[0] as f32,
            obj[1] as f32,
            (TABLE_TOP + CYLINDER_HALF_HEIGHT) as f32,
        )
    }

    /// Whether a cylinder at `obj` would come within `RESET_CLEARANCE` of an arm shape.
    pub fn arm_touches(&self, obj: [f64; 2]) -> bool {
        self.arm_within(obj, RESET_CLEARANCE)
    }

    /// Whether a cylinder at `obj` would come within `clearance` of an arm shape.
    pub(super) fn arm_within(&self, obj: [f64; 2], clearance: f64) -> bool {
        let world = &self.arm.chain.world;
        let grown = SharedShape::cylinder(
            (CYLINDER_HALF_HEIGHT + clearance) as f32,
            (CYLINDER_RADIUS + clearance) as f32,
        );
        let pose = Pose::from_parts(
            Self::cylinder_centre(obj),
            Rotation::from_scaled_axis(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0)),
        );
        self.arm_colliders.iter().any(|&h| {
            let c = &world.colliders[h];
            query::intersection_test(c.position(), c.shape(), &pose, grown.as_ref())
                .map_or(true, |hit| hit.intersecting)
        })
    }

    /// Smallest signed distance (m) between the cylinder and the arm's shapes (negative when
    /// they overlap): how far contact let them interpenetrate.
    pub fn arm_clearance(&self) -> f64 {
        let world = &self.arm.chain.world;
        let cyl = &world.colliders[world.bodies[self.cylinder].colliders()[0]];
        self.arm_colliders
            .iter()
            .map(|&h| {
                let c = &world.colliders[h];
                signed_distance(c.position(), c.shape(), cyl.position(), cyl.shape())
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether a contact of the arm or the cylinder could begin or change within the next control
    /// period: the cylinder is not resting, or the box of an arm shape comes within its possible
    /// travel (plus `CONTACT_MARGIN`) of the cylinder or the wall.
    pub fn contact_possible(&self) -> bool {
        let world = &self.arm.chain.world;
        let cylinder = &world.bodies[self.cylinder];
        if cylinder.linvel().length() as f64 > REST_SPEED
            || cylinder.angvel().length() as f64 > REST_SPIN
        {
            return true;
        }
        let mut qdot = [0.0; 3];
        self.arm.velocities(&mut qdot);
        let travel = CONTROL_DT * self.reach * qdot.iter().map(|v| v.abs()).sum::<f64>();
        let margin = travel + CONTACT_MARGIN;
        let centre = cylinder.translation();
        self.arm_boxes.iter().any(|&(body, b)| {
            let pose = self.arm.chain.body_pose(body);
            let c = pose.inverse_transform_point(centre);
            let dx = (b[0] - c.x as f64).max(c.x as f64 - b[1]).max(0.0);
            let dy = (b[2] - c.y as f64).max(c.y as f64 - b[3]).max(0.0);
            let corners = [[b[0], b[2]], [b[0], b[3]], [b[1], b[2]], [b[1], b[3]]];
            dx.hypot(dy) < CYLINDER_RADIUS + margin
                || corners.iter().any(|p| {
                    let w = pose.transform_point(Vector::new(p[0] as f32, p[1] as f32, 0.0));
                    (w.x as f64) < WALL_X + margin
                })
        })
    }

    pub fn arm(&self) -> &PlanarArm {
        &self.arm
    }

    pub fn goal(&self) -> [f64; 2] {
        self.goal
    }

    /// The cylinder's centre (m), world frame.
    pub fn cylinder_position(&self) -> [f64; 3] {
        let t = self.arm.chain.world.bodies[self.cylinder].translation();
        [t.x as f64, t.y as f64, t.z as f64]
    }

    /// Lowest x reached by any arm shape (m): the arm never enters the wall if this stays at
    /// or above `WALL_X` (to contact tolerance).
    pub fn arm_min_x(&self) -> f64 {
        let world = &self.arm.chain.world;
        self.arm_colliders
            .iter()
            .map(|&h| world.colliders[h].compute_aabb().mins.x as f64)
            .fold(f64::INFINITY, f64::min)
    }

    /// Rebuilds the scene with the arm at rest at `q`, the cylinder at rest at `obj` and the goal
    /// at `goal` (for tests and rollouts); the step count is untouched.
    pub fn set_state(&mut self, q: [f64; 3], obj: [f64; 2], goal: [f64; 2]) {
        self.rebuild(q, obj);
        self.cylinder_start = obj;
        self.goal = goal;
    }

    /// Sets the cylinder's velocity in the table plane (m/s), e.g. to test its friction.
    pub fn set_cylinder_velocity(&mut self, v: [f64; 2]) {
        let body = &mut self.arm.chain.world.bodies[self.cylinder];
        body.set_linvel(Vector::new(v[0] as f32, v[1] as f32, 0.0), true);
    }

    /// The cylinder's velocity (m/s), world frame.
    pub fn cylinder_velocity(&self) -> [f64; 3] {
        let v = self.arm.chain.world.bodies[self.cylinder].linvel();
        [v.x as f64, v.y as f64, v.z as f64]
    }

    /// The angle (rad) between the cylinder's axis and the vertical (the body starts unrotated
    /// with its collider's axis along z).
    pub fn cylinder_tilt(&self) -> f64 {
        let axis = self.arm.chain.world.bodies[self.cylinder].rotation() * Vector::Z;
        (axis.z as f64).clamp(-1.0, 1.0).acos()
    }

    /// Sets the joint velocities (rad/s), keeping the joint angles, so a script can drive the arm
    /// along a path (e.g. a straight approach of the gripper) while physics resolves contacts.
    pub fn set_joint_velocities(&mut self, qdot: [f64; 3]) {
        let mut q = [0.0; 3];
        self.arm.positions(&mut q);
        self.arm.set_state(&q, &qdot);
    }

    pub fn obs_layout(&self) -> ObsLayout {
        self.layout
    }

    pub fn end_effector(&self) -> [f64; 2] {
        let ee = self.arm.end_effector();
        [ee[0], ee[1]]
    }

    /// Writes the observation of the env's layout (as much of it as `obs` holds).
    pub fn write_obs(&self, obs: &mut [f32]) {
        debug_assert!(obs.len() >= self.layout.obs_dim());
        let (mut q, mut qdot) = ([0.0; 3], [0.0; 3]);
        self.arm.positions(&mut q);
        self.arm.velocities(&mut qdot);
        let ee = self.end_effector();
        let obj = self.cylinder_position();
        match self.layout {
            ObsLayout::Relative => {
                let reach = [obj[0] - ee[0], obj[1] - ee[1]];
                let to_goal = [self.goal[0] - obj[0], self.goal[1] - obj[1]];
                write_f32(obs, [&q[..], &qdot, &reach, &to_goal]);
            }
            ObsLayout::Absolute => write_f32(obs, [&q[..], &qdot, &ee, &obj[..2], &self.goal]),
            ObsLayout::RelativeDecimetres => {
                let dm = |m: f64| m * DECIMETRES_PER_METRE;
                let reach = [dm(obj[0] - ee[0]), dm(obj[1] - ee[1])];
                let to_goal = [dm(self.goal[0] - obj[0]), dm(self.goal[1] - obj[1])];
                write_f32(obs, [&q[..], &qdot, &reach, &to_goal]);
            }
        }
    }
}

/// Distance between two shapes, or minus their penetration depth when they overlap.
fn signed_distance(p1: &Pose, s1: &dyn Shape, p2: &Pose, s2: &dyn Shape) -> f64 {
    match query::contact(p1, s1, p2, s2, 0.0) {
        Ok(Some(contact)) => contact.dist as f64,
        _ => query::distance(p1, s1, p2, s2)
            .map(|d| d.distance as f64)
            .unwrap_or(f64::INFINITY),
    }
}

impl Env for Pusher {
    /// Observation entries measured up to 2.2 in the default layout and 11.0 in decimetres,
    /// rewards up to 7.2, over 150 episodes of random and extreme torques per layout.
    fn value_bounds(&self) -> ValueBounds {
        ValueBounds {
            obs: 50.0,
            reward: 50.0,
        }
    }

    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// Draws the arm, the goal and the cylinder (in that order) from `seed` and rebuilds the
    /// scene from scratch, so an episode depends on nothing but the seed and the actions (and,
    /// with a capture-start ramp, the training episode's number). With capture starts, one more
    /// draw then decides whether the cylinder starts near the pocket.
    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        let mut rng = Rng::new(seed);
        let q = Self::sample_arm(&mut rng);
        self.goal = Self::sample_goal(&mut rng);
        // The arm alone at q answers the "touches" question of the cylinder draws.
        self.rebuild(q, [0.5, 0.25]);
        let obj = Self::sample_cylinder(&mut rng, |obj| self.arm_touches(obj));
        let (q, obj) = self.start_pose(q, obj, &mut rng);
        self.rebuild(q, obj);
        self.cylinder_start = obj;
        self.steps = 0;
        self.write_obs(obs);
    }

    fn step(
        &mut self,
        action: &[f32],
        next_obs: &mut [f32],
        reward: &mut [f32],
        done: &mut [bool],
    ) -> Truncated {
        let tau = [0, 1, 2].map(|i| clip_torque(action.get(i).copied().unwrap_or(0.0)));
        if self.contact_possible() {
            self.arm.step(&tau);
        } else {
            self.arm.step_single(&tau);
        }
        let ee = self.end_effector();
        let obj = self.cylinder_position();
        let obj = [obj[0], obj[1]];
        self.start_curriculum
            .observe(reach(ee, obj) < INSIDE_RADIUS);
        for (r, value) in reward
            .iter_mut()
            .zip(pusher_rewards(ee, obj, self.goal, tau))
        {
            *r = value as f32;
        }
        copy_into(done, &pusher_dones(ee, obj));
        self.write_obs(next_obs);
        self.steps += 1;
        self.steps >= self.max_episode_steps
    }

    fn snapshot(&self) -> Snapshot {
        let obj = self.cylinder_position();
        Snapshot {
            object: Some([obj[0], obj[1]]),
            goal: Some(self.goal()),
            ..self.arm().snapshot()
        }
    }

    fn physics_substeps(&self) -> usize {
        self.arm().substeps()
    }

    fn success(&self, task: usize) -> Option<bool> {
        Some(self.pushed_to_goal(task))
    }

    /// The goal half of `success` only: an observation does not say where the cylinder
    /// started.
    fn success_in(&self, obs: &[f32], _terminated: bool, task: usize) -> Option<bool> {
        Some(crate::success::planar_success(
            [0.0; 2],
            self.layout.to_goal(obs),
            task,
        ))
    }

    fn set_training_episode(&mut self, episode: u64) {
        self.training_episode = episode;
    }

    fn training_episode_ended(&mut self) {
        self.start_curriculum.episode_ended();
    }

    fn training_starts_state(&self) -> Vec<f64> {
        self.curriculum_values()
    }

    fn restore_training_starts(&mut self, values: &[f64]) -> Result<(), String> {
        self.restore_curriculum(values)
    }

    fn training_starts_summary(&self) -> Option<String> {
        self.curriculum_summary()
    }

    fn gate_open(&self, obs: &[f32]) -> Option<bool> {
        let [dx, dy] = self.layout.reach(obs);
        Some(dx.hypot(dy) < INSIDE_RADIUS)
    }

    fn object_clearance(&self) -> Option<f64> {
        Some(self.arm_clearance())
    }
}
