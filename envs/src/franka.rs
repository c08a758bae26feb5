//! The 7-DoF Franka Emika Panda arm on rapier3d multibody joints, the stand-in for the paper's
//! CENTAURO arm (docs/environments.md, TrayBalance).
//!
//! Source: the Panda model of MuJoCo Menagerie (`google-deepmind/mujoco_menagerie`,
//! `franka_emika_panda/panda_nohand.xml`, Apache-2.0). Its body offsets are Franka's published
//! modified Denavit-Hartenberg parameters (d1 = 0.333, d3 = 0.316, a4 = 0.0825, a5 = -0.0825,
//! d5 = 0.384, a7 = 0.088, flange d = 0.107 m, alternating +-90 degree twists), its joint limits
//! are Franka's datasheet limits, and its inertial parameters (masses, centres of mass and full
//! inertia tensors per link) are those of `franka_description`. Its armature 0.1 kg m^2 (the
//! motors' reflected inertia) is kept; its joint damping (1 N m s/rad) is not: the reference
//! arm's joints have none, and with it zero torque would hold the tray still. The hand is left
//! off: the tray takes its place.
//!
//! The base stands `BASE_HEIGHT` above the floor; every position here is in the world frame
//! (base frame shifted up by that height).

use rapier3d::prelude::*;

use crate::articulation::{Articulation, Joint};

pub const DOF: usize = 7;
/// Height of the base above the floor (m).
pub const BASE_HEIGHT: f64 = 0.8;
/// Distance from joint 7's frame to the flange along its z axis (m).
pub const FLANGE_OFFSET: f64 = 0.107;
/// Joint limits (rad): Franka's datasheet.
pub const JOINT_LIMITS: [[f64; 2]; DOF] = [
    [-2.8973, 2.8973],
    [-1.7628, 1.7628],
    [-2.8973, 2.8973],
    [-3.0718, -0.0698],
    [-2.8973, 2.8973],
    [-0.0175, 3.7525],
    [-2.8973, 2.8973],
];
pub const ARMATURE: f64 = 0.1;

/// One link as Menagerie gives it: offset from the parent's frame, twist about the parent's x
/// axis (+-90 degrees or none), mass, centre of mass and (ixx, iyy, izz, ixy, ixz, iyz) about it.
struct Link {
    offset: [f32; 3],
    twist: f32,
    mass: f32,
    com: [f32; 3],
    inertia: [f32; 6],
}

const HALF_PI: f32 = std::f32::consts::FRAC_PI_2;

const LINKS: [Link; DOF] = [
    Link {
        offset: [0.0, 0.0, 0.333],
        twist: 0.0,
        mass: 4.970684,
        com: [0.003875, 0.002081, -0.04762],
        inertia: [0.70337, 0.70661, 0.009117, -0.000139, 0.006772, 0.019169],
    },
    Link {
        offset: [0.0, 0.0, 0.0],
        twist: -HALF_PI,
        mass: 0.646926,
        com: [-0.003141, -0.02872, 0.003495],
        inertia: [0.007962, 0.02811, 0.025995, -0.003925, 0.010254, 0.000704],
    },
    Link {
        offset: [0.0, -0.316, 0.0],
        twist: HALF_PI,
        mass: 3.228604,
        com: [0.027518, 0.039252, -0.066502],
        inertia: [0.037242, 0.036155, 0.01083, -0.004761, -0.011396, -0.012805],
    },
    Link {
        offset: [0.0825, 0.0, 0.0],
        twist: HALF_PI,
        mass: 3.587895,
        com: [-0.05317, 0.104419, 0.027454],
        inertia: [0.025853, 0.019552, 0.028323, 0.007796, -0.001332, 0.008641],
    },
    Link {
        offset: [-0.0825, 0.384, 0.0],
        twist: -HALF_PI,
        mass: 1.225946,
        com: [-0.011953, 0.041065, -0.038437],
        inertia: [0.035549, 0.029474, 0.008627, -0.002117, -0.004037, 0.000229],
    },
    Link {
        offset: [0.0, 0.0, 0.0],
        twist: HALF_PI,
        mass: 1.666555,
        com: [0.060149, -0.014117, -0.010517],
        inertia: [0.001964, 0.004354, 0.005433, 0.000109, -0.001158, 0.000341],
    },
    Link {
        offset: [0.088, 0.0, 0.0],
        twist: HALF_PI,
        mass: 0.735522,
        com: [0.010517, -0.004252, 0.061597],
        inertia: [
            0.012516, 0.010027, 0.004815, -0.000428, -0.001196, -0.000741,
        ],
    },
];

/// The chain's joints: body i's world pose at q = 0 and its joint about the body's z axis.
fn joints() -> Vec<Joint> {
    let mut pose = Pose::translation(0.0, 0.0, BASE_HEIGHT as f32);
    LINKS
        .iter()
        .zip(JOINT_LIMITS)
        .map(|(link, limits)| {
            let [ixx, iyy, izz, ixy, ixz, iyz] = link.inertia;
            let inertia = Matrix::from_cols(
                Vector::new(ixx, ixy, ixz),
                Vector::new(ixy, iyy, iyz),
                Vector::new(ixz, iyz, izz),
            );
            pose *= Pose::from_parts(
                Vector::from(link.offset),
                Rotation::from_rotation_x(link.twist),
            );
            Joint {
                pose,
                axis: Vector::Z,
                limits: Some([limits[0] as f32, limits[1] as f32]),
                damping: 0.0,
                armature: ARMATURE as f32,
                mass: MassProperties::with_inertia_matrix(
                    Vector::from(link.com),
                    link.mass,
                    inertia,
                ),
            }
        })
        .collect()
}

/// The Panda in its own rapier world.
pub struct Franka {
    pub(crate) chain: Articulation,
}

impl Franka {
    /// Builds the arm at q = 0 with `substeps` physics steps per control period `control_dt`.
    /// `gravity_scale` multiplies gravity on the links (0: perfect gravity compensation).
    pub fn new(control_dt: f64, substeps: usize, gravity_scale: f32) -> Self {
        let substeps = substeps.max(1);
        Franka {
            chain: Articulation::new(
                Vector::new(0.0, 0.0, -9.81),
                (control_dt / substeps as f64) as f32,
                1,
                substeps,
                Pose::translation(0.0, 0.0, BASE_HEIGHT as f32),
                &joints(),
                gravity_scale,
            ),
        }
    }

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

    /// Holds joint torques `tau` (N m) for one control period.
    pub fn step(&mut self, tau: &[f64]) {
        self.chain.step(tau);
    }

    /// World pose of link `i` (1..=7; 0 is the base).
    pub fn link_pose(&self, i: usize) -> Pose {
        self.chain.body_pose(i)
    }

    /// World pose of the flange: link 7's frame moved `FLANGE_OFFSET` along its z axis.
    pub fn flange_pose(&self) -> Pose {
        self.link_pose(DOF) * Pose::translation(0.0, 0.0, FLANGE_OFFSET as f32)
    }
}
