//! The planar 3-DoF arm of Reacher and Pusher (docs/environments.md), on rapier3d multibody joints.
//!
//! Morphology and inertias are those of the reference URDF (`pusher3dof.urdf` of the authors'
//! `robolearn_envs`): three revolute joints about z with limits +-2.18 rad and damping
//! 0.7 N m s/rad, joint-to-joint lengths 0.335 and 0.27 m and 0.195 m from the last joint to the
//! gripper centre (the end effector). The URDF's "couplers" at joints 1 and 2 and its gripper
//! each carry a dummy 1.0 kg m^2 inertia; they are rigidly fixed to the distal link, so this model
//! keeps them exactly so, as body inertia of links 2 and 3. That stands in for the reference's
//! rotor armature: it makes the arm as slow as the reference (a torque of 0.4 N m turns the wrist
//! by about 0.2 rad/s^2), and unlike a joint-space armature it also reproduces the reference's
//! coupling between the joints that the heavy distal inertias cause. No joint-space armature is
//! added on top.
//!
//! Torque semantics: the reference applied an action's torque (bound 20 N m) during only the first
//! 1 ms of each 50 ms control period, an impulse of at most 0.02 N m s. Here the torque is held for
//! the whole period (zero-order hold) and bounded by `TAU_MAX` = 0.02 / 0.05 = 0.4 N m, so the
//! largest impulse per step is the same.
//!
//! The arm moves in the plane z = 0 with gravity along -z, normal to the plane: gravity does no
//! work on the joints (the multibody has no out-of-plane coordinate), and it holds Pusher's
//! cylinder on its table.

use rapier3d::prelude::*;

use crate::articulation::{Articulation, Joint};

/// Control period (s).
pub const CONTROL_DT: f64 = 0.05;
/// Joint torque bound (N m) of the zero-order hold: the reference's 0.02 N m s impulse per step.
pub const TAU_MAX: f64 = 0.4;
/// Joint position limit (rad), symmetric.
pub const JOINT_LIMIT: f64 = 2.18;
/// Joint damping (N m s / rad).
pub const JOINT_DAMPING: f64 = 0.7;
/// Joint-to-joint lengths, then last joint to the end effector (m). Reach 0.80 m.
pub const SEGMENTS: [f64; 3] = [0.335, 0.27, 0.195];
/// Physics steps per control period: 10 ms steps. Chosen by measurement: the halving check of
/// `tests/planar_arm.rs` (1 s under fixed torques from rest) moves the joint angles by 0.28% of
/// their motion from 10 ms to 5 ms steps (the same in one rapier step per control step,
/// `PlanarArm::step_single`), and already stays under 1% at 25 ms; what sets 10 ms is Pusher's
/// light cylinder squeezed by the arm against the wall (`tests/pusher_contacts.rs`), which
/// overlaps the wall by 20, 10, 4.2, 2.1 and 1.8 mm at 25, 16.7, 12.5, 10 and 5 ms steps. A
/// rapier step of Pusher's scene costs about 14 us, half of it per-step work that `step_single`
/// pays once per control step.
pub const SUBSTEPS: usize = 5;

/// Rapier solver iterations per physics step: joint limits and Pusher's light contacts converge
/// with one at 1 ms steps (see the pusher tests); more only costs time.
pub const SOLVER_ITERATIONS: usize = 1;

/// Clips an action to the torque bound, reading non-finite values as zero torque.
pub(crate) fn clip_torque(a: f32) -> f64 {
    if a.is_finite() {
        (a as f64).clamp(-TAU_MAX, TAU_MAX)
    } else {
        0.0
    }
}

/// A rigid part of a link: a mass at `com_x` along the link with its own central inertia.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkPart {
    pub mass: f64,
    /// Distance of the part's centre of mass from the link's joint, along the link (m).
    pub com_x: f64,
    /// Principal central inertias about the link's (x along the link, y, z) axes (kg m^2).
    pub inertia: [f64; 3],
}

/// One link of a planar arm: its length to the next joint (or end effector) and its parts.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanarLink {
    pub length: f64,
    pub parts: Vec<LinkPart>,
}

impl PlanarLink {
    /// Inertia about the joint axis (z) of the link alone: sum of I_zz + m x^2.
    pub fn inertia_about_joint(&self) -> f64 {
        self.parts
            .iter()
            .map(|p| p.inertia[2] + p.mass * p.com_x * p.com_x)
            .sum()
    }
}

/// The reference URDF's links, couplers and gripper, grouped per moving body.
pub fn reference_links() -> Vec<PlanarLink> {
    // A cylinder along the link: small axial inertia, the given transverse one about y and z.
    let rod = |mass, com_x, axial, transverse| LinkPart {
        mass,
        com_x,
        inertia: [axial, transverse, transverse],
    };
    let dummy = |mass, com_x, i| LinkPart {
        mass,
        com_x,
        inertia: [i, i, i],
    };
    vec![
        PlanarLink {
            length: SEGMENTS[0],
            parts: vec![
                dummy(0.001, 0.0, 0.001),
                rod(
                    1.272_345_024_7,
                    0.15,
                    0.000_397_607_820_22,
                    0.009_741_391_595_39,
                ),
            ],
        },
        PlanarLink {
            length: SEGMENTS[1],
            parts: vec![
                dummy(0.001, 0.0, 1.0),
                rod(
                    0.848_230_016_469,
                    0.135,
                    0.000_265_071_880_147,
                    0.004_373_686_022_42,
                ),
            ],
        },
        PlanarLink {
            length: SEGMENTS[2],
            parts: vec![
                dummy(0.001, 0.0, 1.0),
                rod(
                    0.424_115_008_235,
                    0.085,
                    0.000_132_535_940_073,
                    0.001_126_555_490_62,
                ),
                // Gripper (0.1 kg, dummy inertia 1.0) and the massless-ish gripper-centre frame.
                dummy(0.1, 0.135, 1.0),
                dummy(0.001, 0.195, 0.001),
            ],
        },
    ]
}

/// Collision shapes of the reference URDF (moving body index from 1, shape, pose in the body
/// frame: x along the link, z up). Couplers are vertical cylinders at the joints, links are rods
/// of radius 0.025 (capsules of the rod's length, cheaper than cylinders), the gripper is a
/// crossbar with two fingers around the end effector (inner gap 0.12 m, for a 0.1 m cylinder).
fn reference_shapes() -> Vec<(usize, SharedShape, Pose)> {
    let vertical = Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0);
    let coupler = |body| {
        (
            body,
            SharedShape::cylinder(0.025, 0.045),
            Pose::rotation(vertical),
        )
    };
    let rod = |body, centre: f32, length: f32| {
        (
            body,
            SharedShape::capsule_x(0.5 * length - 0.025, 0.025),
            Pose::translation(centre, 0.0, 0.0),
        )
    };
    // The gripper frame sits 0.135 m past joint 2; the end effector 0.06 m further.
    let gripper_box = |x: f32, y: f32, hx: f32, hy: f32| {
        (
            3,
            SharedShape::cuboid(hx, hy, 0.0125),
            Pose::translation(0.135 + x, y, 0.0),
        )
    };
    vec![
        coupler(1),
        rod(1, 0.15, 0.3),
        coupler(2),
        rod(2, 0.135, 0.2),
        coupler(3),
        rod(3, 0.085, 0.1),
        gripper_box(0.0075, 0.0, 0.0075, 0.08),
        gripper_box(0.0575, 0.07, 0.0425, 0.01),
        gripper_box(0.0575, -0.07, 0.0425, 0.01),
    ]
}

/// The reference collision shapes (`attach_reference_colliders`) as boxes in their bodies'
/// frames: (moving body index from 1, [x_min, x_max, y_min, y_max] in m).
pub fn reference_shape_boxes() -> Vec<(usize, [f64; 4])> {
    reference_shapes()
        .into_iter()
        .map(|(body, shape, pose)| {
            let aabb = shape.compute_aabb(&pose);
            let (lo, hi) = (aabb.mins, aabb.maxs);
            (body, [lo.x, hi.x, lo.y, hi.y].map(f64::from))
        })
        .collect()
}

/// A planar arm in its own rapier world: joint i at the end of link i - 1, all axes along z.
pub struct PlanarArm {
    pub(crate) chain: Articulation,
    lengths: Vec<f64>,
}

impl PlanarArm {
    /// Builds `links` along +x at q = 0, with `substeps` physics steps per `CONTROL_DT`,
    /// limits +-`JOINT_LIMIT` when `limited`, and damping `JOINT_DAMPING`; `None` without links.
    pub fn new(links: &[PlanarLink], substeps: usize, limited: bool) -> Option<Self> {
        Self::with_damping(links, substeps, limited, JOINT_DAMPING)
    }

    /// As `new` with joint damping `damping` (N m s / rad).
    pub fn with_damping(
        links: &[PlanarLink],
        substeps: usize,
        limited: bool,
        damping: f64,
    ) -> Option<Self> {
        if links.is_empty() {
            return None;
        }
        let substeps = substeps.max(1);
        let mut x = 0.0;
        let joints: Vec<Joint> = links
            .iter()
            .map(|link| {
                let mass = link
                    .parts
                    .iter()
                    .map(|p| {
                        MassProperties::new(
                            Vector::new(p.com_x as f32, 0.0, 0.0),
                            p.mass as f32,
                            Vector::new(
                                p.inertia[0] as f32,
                                p.inertia[1] as f32,
                                p.inertia[2] as f32,
                            ),
                        )
                    })
                    .fold(MassProperties::default(), |a, b| a + b);
                let joint = Joint {
                    pose: Pose::translation(x as f32, 0.0, 0.0),
                    axis: Vector::Z,
                    limits: limited.then_some([-JOINT_LIMIT as f32, JOINT_LIMIT as f32]),
                    damping: damping as f32,
                    // The reference's rotor inertias are rigid body inertia here (module docs).
                    armature: 0.0,
                    mass,
                };
                x += link.length;
                joint
            })
            .collect();
        let chain = Articulation::new(
            Vector::new(0.0, 0.0, -9.81),
            (CONTROL_DT / substeps as f64) as f32,
            SOLVER_ITERATIONS,
            substeps,
            Pose::IDENTITY,
            &joints,
            1.0,
        );
        Some(PlanarArm {
            chain,
            lengths: links.iter().map(|l| l.length).collect(),
        })
    }

    /// The reference arm (docs/environments.md) with `SUBSTEPS` physics steps per control period.
    pub fn reference() -> Self {
        Self::new(&reference_links(), SUBSTEPS, true).expect("the reference arm has three links")
    }

    pub fn dof(&self) -> usize {
        self.lengths.len()
    }

    /// Physics steps per control period.
    pub fn substeps(&self) -> usize {
        self.chain.substeps()
    }

    pub fn positions(&self, q: &mut [f64]) {
        self.chain.positions(q);
    }

    pub fn velocities(&self, qdot: &mut [f64]) {
        self.chain.velocities(qdot);
    }

    pub fn set_state(&mut self, q: &[f64], qdot: &[f64]) {
        self.chain.set_state(q, qdot);
    }

    /// Holds joint torques `tau` (N m, not clipped here) for one control period.
    pub fn step(&mut self, tau: &[f64]) {
        self.chain.step(tau);
    }

    /// As `step`, in one rapier step with `substeps` internal substeps: the same integration,
    /// with collisions detected only at the start of the period (see `articulation`).
    pub fn step_single(&mut self, tau: &[f64]) {
        self.chain.step_single(tau);
    }

    /// World position of the end of the last link, as the simulator has it.
    pub fn end_effector(&self) -> [f64; 3] {
        let n = self.dof();
        let pose = self.chain.body_pose(n);
        let p = pose.transform_point(Vector::new(self.lengths[n - 1] as f32, 0.0, 0.0));
        [p.x as f64, p.y as f64, p.z as f64]
    }

    /// Joint angles and the arm from base to end effector, seen from above.
    pub fn snapshot(&self) -> crate::Snapshot {
        let mut joints = vec![0.0; self.dof()];
        self.positions(&mut joints);
        let mut arm: Vec<[f64; 2]> = (0..self.dof())
            .map(|i| {
                let p = self.joint_position(i);
                [p[0], p[1]]
            })
            .collect();
        let ee = self.end_effector();
        arm.push([ee[0], ee[1]]);
        crate::Snapshot {
            joints,
            arm,
            object: None,
            goal: None,
        }
    }

    /// World position of joint i's body origin (i = 0 is the base joint).
    pub fn joint_position(&self, i: usize) -> [f64; 3] {
        let t = self.chain.body_pose(i + 1).translation;
        [t.x as f64, t.y as f64, t.z as f64]
    }

    /// Gives the arm the reference URDF's collision shapes (massless: the inertias are the links'),
    /// in collision groups `groups` and with friction `friction`; returns their handles.
    pub(crate) fn attach_reference_colliders(
        &mut self,
        groups: InteractionGroups,
        friction: f32,
    ) -> Vec<ColliderHandle> {
        reference_shapes()
            .into_iter()
            .map(|(body, shape, pose)| {
                let collider = ColliderBuilder::new(shape)
                    .position(pose)
                    .density(0.0)
                    .friction(friction)
                    .collision_groups(groups);
                let parent = self.chain.bodies[body];
                self.chain.world.insert_collider(collider, Some(parent))
            })
            .collect()
    }

    /// Planar forward kinematics of the end effector from joint angles (no simulator).
    pub fn forward_kinematics(lengths: &[f64], q: &[f64]) -> [f64; 2] {
        let (mut x, mut y, mut angle) = (0.0, 0.0, 0.0);
        for (l, qi) in lengths.iter().zip(q) {
            angle += qi;
            x += l * angle.cos();
            y += l * angle.sin();
        }
        [x, y]
    }
}
