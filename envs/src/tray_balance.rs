//! Tray balance (docs/environments.md, the paper's CENTAURO task) with a Franka Panda: carry a tray
//! with a loose cylinder on it to a random pose without letting the cylinder tilt or fall.
//! Composable tasks: "balance" (keep the cylinder level and on the tray) and "reach" (bring the
//! tray to the target pose); the compound task wants both. It follows the reference's CENTAURO
//! env (robolearn_envs, tag `hiusac`) wherever the arm allows; docs/environments.md lists what
//! differs and why.
//!
//! Scene (world frame, the arm's base `BASE_HEIGHT` = 0.8 m above the floor): the tray, a box
//! 0.2 x 0.3 x 0.02 m of 0.1 kg, is fixed to link 7 with its centre `TRAY_REACH` = 0.15 m beyond
//! the flange along the flange axis, level (z up, its 0.2 m side along world x) in the home pose
//! `HOME`, where the flange points horizontally forward. A cylinder (radius 0.05, height 0.1,
//! 0.05 kg, the reference's inertia `CYLINDER_INERTIA`, friction 1 as the tray's) starts at its
//! nominal pose `CYLINDER_LIFT` above the tray's centre (2 mm above resting, as there). The arm's
//! links have no collision shapes: a cylinder that left the tray has ended the episode (done).
//!
//! Control: joint torques `a` in [-5, 5]^7 N m (non-finite read as 0), held for the 10 ms control
//! period, on top of gravity compensation of the links and the tray only (gravity switched off
//! for them, the equivalent of the reference's inverse dynamics at zero acceleration). Nothing
//! compensates the cylinder and the joints have no damping, so zero torque lets the cylinder's
//! weight tilt the tray: balance is an active skill, as in the paper.
//!
//! The reach weld: while `reach` is the active task (`Env::set_active_task`: its policy is
//! evaluated, or single-task SAC trains on it), the next reset welds the cylinder to the tray at
//! its nominal pose, as the reference does; its weight still loads the arm.
//!
//! Target: the reference box [0.85, 0.95] x [-0.15, 0.05] x [0.87, 0.92] of the CENTAURO frame
//! is adapted to the Panda's workspace as a box of the same size, `TARGET_BOX` in the base frame,
//! to the home tray's left front (where turning the base joint also turns the tray by a yaw in
//! the reference's range); a draw is redone until |p_tgt - p_tray| is in [0.2, 0.6]. The target yaw
//! (about world z, from the home orientation) is U(-0.05, 0.70).
//!
//! Observation (38): `[q (7), qdot (7), e_tgt (6), delta e_tgt (6), e_obj (6), delta e_obj (6)]`,
//! errors as desired minus current: e_tgt = (p_tgt - p_tray, vec(q_tgt q_tray^-1)); e_obj =
//! (p_des - p_cyl, vec(q_tray q_cyl^-1)), with p_des the cylinder's nominal centre and vec the
//! vector part (sin(theta/2) times the axis) of the unit quaternion with w >= 0; positions in m in
//! the world frame; deltas are the change over the last step (0 after a reset).
//!
//! Rewards on the state after the step: bal = 0.3 exp(-5 |(roll, pitch)_cyl| / 0.8)
//! with the cylinder's world roll and pitch; fall = 0.6 exp(-50 |e_obj,z|); tgt = 15
//! (exp(-|(1, 1, 1.5) e_tgt,pos| / 0.4) + 0.01 exp(-|(1, 1, 5) e_tgt,ori| / 0.8)); ctrl = 0.005
//! |a|^2. Tasks: balance = bal + fall - ctrl, reach = tgt - ctrl, compound = bal + fall + tgt - ctrl.
//! Dones (all tasks, absolute geometry in the base frame): the cylinder's centre height outside
//! `CYLINDER_HEIGHTS` or more than 0.20 m from the tray's centre, or the tray's centre out of
//! `WORKSPACE` (no upper x wall, as in the reference).
//! Success (evaluation, at the episode's end): none for an episode that terminated (its cylinder
//! left the tray, or its tray the workspace); otherwise balance always, reach and compound with
//! the tray's centre within `SUCCESS_RADIUS` (5 cm) of the target position.

use hiu_shared::{EnvSpec, Rng};
use rapier3d::prelude::*;

use crate::buffers::{copy_into, write_f32};
use crate::env::{Env, Snapshot, Truncated, ValueBounds};
use crate::franka::{Franka, BASE_HEIGHT, DOF};
use crate::success::SUCCESS_RADIUS;

pub const CONTROL_DT: f64 = 0.01;
/// Physics steps per control period (5 ms steps), chosen by measurement in
/// `tests/tray_balance.rs`: halving the step changes a 1 s rollout under fixed torques by under
/// 1% of the arm's motion.
pub const SUBSTEPS: usize = 2;
/// Joint torque bound of the action (N m).
pub const ACTION_MAX: f64 = 5.0;
/// Home joint angles: Menagerie's home pose with the wrist (joint 6) turned to pi so that the
/// flange points horizontally forward, 0.57 m ahead of and 0.49 m above the shoulder.
pub const HOME: [f64; DOF] = [
    0.0,
    0.0,
    0.0,
    -std::f64::consts::FRAC_PI_2,
    0.0,
    std::f64::consts::PI,
    -std::f64::consts::FRAC_PI_4,
];
/// Tray half extents (m) and mass (kg).
pub const TRAY_HALF: [f64; 3] = [0.1, 0.15, 0.01];
pub const TRAY_MASS: f64 = 0.1;
/// Distance from the flange to the tray's centre along the flange axis (m).
pub const TRAY_REACH: f64 = 0.15;
pub const CYLINDER_RADIUS: f64 = 0.05;
pub const CYLINDER_HALF_HEIGHT: f64 = 0.05;
pub const CYLINDER_MASS: f64 = 0.05;
/// The cylinder's principal inertia (kg m^2) about a diameter and about its axis: the
/// reference URDF's, about 20x a solid cylinder's, so that it tips slowly.
pub const CYLINDER_INERTIA: [f64; 2] = [1.46e-3, 1.25e-3];
/// The cylinder's nominal centre above the tray's centre (m): 2 mm above resting, as the
/// reference's pose offset, so `fall` is 0.6 exp(-0.1) = 0.543 at rest.
pub const CYLINDER_LIFT: f64 = 0.062;
pub const FRICTION: f32 = 1.0;
/// Target position box in the base frame (m): x, y, z ranges.
pub const TARGET_BOX: [[f64; 2]; 3] = [[0.55, 0.65], [0.15, 0.35], [0.70, 0.75]];
/// Allowed distance between the reset tray and the target (m).
pub const TARGET_DISTANCE: [f64; 2] = [0.2, 0.6];
pub const TARGET_YAW: [f64; 2] = [-0.05, 0.70];
/// Tray workspace box in the base frame (m): each wall keeps the reference's distance from the
/// nearest of the home tray and `TARGET_BOX`; no upper x wall, as there.
pub const WORKSPACE: [[f64; 2]; 3] = [[0.36, f64::INFINITY], [-0.29, 0.50], [0.38, 1.40]];
/// Allowed heights (base frame, m) of the cylinder's centre, placed as `WORKSPACE`'s walls.
pub const CYLINDER_HEIGHTS: [f64; 2] = [0.43, 1.10];
/// Allowed distance of the cylinder's centre from the tray's (m).
pub const MAX_CYLINDER_DISTANCE: f64 = 0.20;
/// The reach task's index in the env's task order.
pub const REACH: usize = 1;

/// Where e_tgt and e_obj begin in the observation.
const TARGET_ERROR: usize = 2 * DOF;
const GRAVITY: f64 = 9.81;
const MAX_DRAWS: usize = 10_000;

/// Rewards [balance, reach, compound] of a state with target error `e_tgt`, cylinder height
/// error `e_obj_z` (m) and cylinder world roll and pitch (rad), under torques `a` (N m).
pub fn tray_rewards(e_tgt: [f64; 6], e_obj_z: f64, roll_pitch: [f64; 2], a: &[f64]) -> [f64; 3] {
    let tilt = (roll_pitch[0].powi(2) + roll_pitch[1].powi(2)).sqrt();
    let bal = 0.3 * (-5.0 * tilt / 0.8).exp();
    let fall = 0.6 * (-(50.0 * e_obj_z).abs()).exp();
    let pos = length([e_tgt[0], e_tgt[1], 1.5 * e_tgt[2]]);
    let ori = length([e_tgt[3], e_tgt[4], 5.0 * e_tgt[5]]);
    let tgt = 15.0 * ((-pos / 0.4).exp() + 0.01 * (-ori / 0.8).exp());
    let ctrl = 0.005 * a.iter().map(|x| x * x).sum::<f64>();
    [bal + fall - ctrl, tgt - ctrl, bal + fall + tgt - ctrl]
}

/// Done flags (the same for every task) from the cylinder centre's height (base frame, m), its
/// distance from the tray's centre (m) and the tray centre's position in the base frame (m).
pub fn tray_dones(
    cylinder_height: f64,
    cylinder_distance: f64,
    tray_in_base: [f64; 3],
) -> [bool; 3] {
    let outside = (0..3).any(|i| !(WORKSPACE[i][0]..=WORKSPACE[i][1]).contains(&tray_in_base[i]));
    let fallen = !(CYLINDER_HEIGHTS[0]..=CYLINDER_HEIGHTS[1]).contains(&cylinder_height)
        || cylinder_distance > MAX_CYLINDER_DISTANCE;
    [fallen || outside; 3]
}

/// Success [balance, reach, compound] at an episode's end (module docs) from the target error
/// and whether the episode terminated.
pub fn tray_success(e_tgt: [f64; 6], terminated: bool) -> [bool; 3] {
    let reached = !terminated && length([e_tgt[0], e_tgt[1], e_tgt[2]]) <= SUCCESS_RADIUS;
    [!terminated, reached, reached]
}

fn length(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The orientation error from `current` to `desired`: the vector part of desired current^-1
/// with w >= 0, sin(theta / 2) times the rotation's axis (the reference's `quat_difference`).
pub fn orientation_error(desired: Rotation, current: Rotation) -> [f64; 3] {
    let q = desired * current.inverse();
    let q = if q.w < 0.0 { -q } else { q };
    [q.x as f64, q.y as f64, q.z as f64]
}

fn to_f64(v: Vector) -> [f64; 3] {
    [v.x as f64, v.y as f64, v.z as f64]
}

/// The cylinder as the scene holds it.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Cylinder {
    /// A loose body resting on the tray.
    Loose(RigidBodyHandle),
    /// Welded to the tray at its nominal pose (the reach weld): a collider of link 7.
    Welded,
}

pub struct TrayBalance {
    spec: EnvSpec,
    max_episode_steps: usize,
    arm: Franka,
    cylinder: Cylinder,
    /// Whether the next reset welds the cylinder (`reach` is the active task).
    weld: bool,
    /// The tray's pose in link 7's frame.
    tray_mount: Pose,
    target: Pose,
    e_tgt: [f64; 6],
    e_obj: [f64; 6],
    delta_tgt: [f64; 6],
    delta_obj: [f64; 6],
    steps: usize,
}

impl TrayBalance {
    pub const ID: &'static str = "tray";
    pub const HORIZON: usize = 1000;
    pub const OBS_DIM: usize = 38;

    pub fn new(max_episode_steps: usize) -> Self {
        let (arm, cylinder, tray_mount) = Self::build(false);
        let mut env = TrayBalance {
            spec: EnvSpec {
                id: Self::ID.to_string(),
                obs_dim: Self::OBS_DIM,
                action_low: vec![-ACTION_MAX as f32; DOF],
                action_high: vec![ACTION_MAX as f32; DOF],
                task_names: vec!["balance".into(), "reach".into(), "compound".into()],
                horizon: Self::HORIZON,
            },
            max_episode_steps,
            arm,
            cylinder,
            weld: false,
            tray_mount,
            target: Pose::IDENTITY,
            e_tgt: [0.0; 6],
            e_obj: [0.0; 6],
            delta_tgt: [0.0; 6],
            delta_obj: [0.0; 6],
            steps: 0,
        };
        env.target = env.tray_pose();
        env.refresh_errors(true);
        env
    }

    /// A fresh scene in the home pose, at rest: the arm, the tray on link 7, the cylinder at its
    /// nominal pose on it, loose or (`weld`) welded there.
    fn build(weld: bool) -> (Franka, Cylinder, Pose) {
        let mut arm = Franka::new(CONTROL_DT, SUBSTEPS, 0.0);
        arm.set_state(&HOME, &[0.0; DOF]);
        let flange = arm.flange_pose();
        let tray = Pose::from_translation(
            flange.translation + flange.rotation * Vector::new(0.0, 0.0, TRAY_REACH as f32),
        );
        let tray_mount = arm.link_pose(DOF).inv_mul(&tray);
        let on_tray = Pose::translation(0.0, 0.0, CYLINDER_LIFT as f32);
        let chain = &mut arm.chain;
        let world = &mut chain.world;
        // Contact tolerances for this 10 cm scale and 4 PGS sweeps, as in Pusher.
        world.integration_parameters.length_unit = 0.1;
        world.integration_parameters.num_internal_pgs_iterations = 4;
        let link7 = chain.bodies[DOF];
        let tray_shape = ColliderBuilder::cuboid(
            TRAY_HALF[0] as f32,
            TRAY_HALF[1] as f32,
            TRAY_HALF[2] as f32,
        );
        world.insert_collider(
            tray_shape
                .position(tray_mount)
                .mass(TRAY_MASS as f32)
                .friction(FRICTION),
            Some(link7),
        );
        // Rapier's cylinders stand along y: turned onto the tray's z.
        let [across, along] = CYLINDER_INERTIA.map(|i| i as f32);
        let cylinder_shape =
            ColliderBuilder::cylinder(CYLINDER_HALF_HEIGHT as f32, CYLINDER_RADIUS as f32)
                .mass_properties(MassProperties::new(
                    Vector::ZERO,
                    CYLINDER_MASS as f32,
                    Vector::new(across, along, across),
                ))
                .friction(FRICTION);
        let upright = Pose::from_rotation(Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2));
        if weld {
            // On link 7, whose gravity is switched off: its weight is put back as a load.
            let at = tray_mount * on_tray;
            world.insert_collider(cylinder_shape.position(at * upright), Some(link7));
            let weight = Vector::new(0.0, 0.0, -(CYLINDER_MASS * GRAVITY) as f32);
            chain.set_load(DOF, at.translation, weight);
            return (arm, Cylinder::Welded, tray_mount);
        }
        let cylinder = world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(tray * on_tray)
                .can_sleep(false),
        );
        world.insert_collider(cylinder_shape.position(upright), Some(cylinder));
        (arm, Cylinder::Loose(cylinder), tray_mount)
    }

    /// A target of a reset: position in `TARGET_BOX` (base frame) redrawn until its distance
    /// from `tray` (world) is in `TARGET_DISTANCE`; yaw in `TARGET_YAW` about world z.
    pub fn sample_target(rng: &mut Rng, tray: Vector) -> Pose {
        let base = Vector::new(0.0, 0.0, BASE_HEIGHT as f32);
        let mut position = base + Vector::new(0.6, 0.25, 0.725);
        for _ in 0..MAX_DRAWS {
            let p = base
                + Vector::new(
                    rng.uniform_in(TARGET_BOX[0][0], TARGET_BOX[0][1]) as f32,
                    rng.uniform_in(TARGET_BOX[1][0], TARGET_BOX[1][1]) as f32,
                    rng.uniform_in(TARGET_BOX[2][0], TARGET_BOX[2][1]) as f32,
                );
            let d = (p - tray).length() as f64;
            if (TARGET_DISTANCE[0]..=TARGET_DISTANCE[1]).contains(&d) {
                position = p;
                break;
            }
        }
        let yaw = rng.uniform_in(TARGET_YAW[0], TARGET_YAW[1]);
        Pose::from_parts(position, Rotation::from_rotation_z(yaw as f32))
    }

    pub fn arm(&self) -> &Franka {
        &self.arm
    }

    pub fn target(&self) -> Pose {
        self.target
    }

    /// Sets the target pose (for tests and rollouts): the errors follow, their deltas are those
    /// of the last step.
    pub fn set_target(&mut self, target: Pose) {
        self.target = target;
        (self.e_tgt, self.e_obj) = self.errors();
    }

    /// World pose of the tray's centre.
    pub fn tray_pose(&self) -> Pose {
        self.arm.link_pose(DOF) * self.tray_mount
    }

    /// World pose of the cylinder.
    pub fn cylinder_pose(&self) -> Pose {
        match self.cylinder {
            Cylinder::Loose(body) => *self.arm.chain.world.bodies[body].position(),
            Cylinder::Welded => self.cylinder_nominal(),
        }
    }

    /// Whether the cylinder is welded to the tray (the reach weld of this episode).
    pub fn cylinder_welded(&self) -> bool {
        self.cylinder == Cylinder::Welded
    }

    /// Where the cylinder belongs: its nominal pose on the tray, level with it.
    pub fn cylinder_nominal(&self) -> Pose {
        self.tray_pose() * Pose::translation(0.0, 0.0, CYLINDER_LIFT as f32)
    }

    /// Target error (p_tgt - p_tray, vec(q_tgt q_tray^-1)).
    pub fn target_error(&self) -> [f64; 6] {
        self.e_tgt
    }

    /// Cylinder error (p_des - p_cyl, vec(q_tray q_cyl^-1)).
    pub fn cylinder_error(&self) -> [f64; 6] {
        self.e_obj
    }

    /// The cylinder's world roll and pitch (rad): its z axis's tilt in x-y-z Euler terms.
    pub fn cylinder_roll_pitch(&self) -> [f64; 2] {
        let m = Matrix::from_quat(self.cylinder_pose().rotation);
        // R = Rz(yaw) Ry(pitch) Rx(roll): R20 = -sin pitch, R21 / R22 = tan roll.
        let roll = (m.y_axis.z as f64).atan2(m.z_axis.z as f64);
        let pitch = (-(m.x_axis.z as f64)).clamp(-1.0, 1.0).asin();
        [roll, pitch]
    }

    /// The current (e_tgt, e_obj).
    fn errors(&self) -> ([f64; 6], [f64; 6]) {
        let error = |desired: Pose, current: Pose| {
            let p = to_f64(desired.translation - current.translation);
            let r = orientation_error(desired.rotation, current.rotation);
            [p[0], p[1], p[2], r[0], r[1], r[2]]
        };
        let e_tgt = error(self.target, self.tray_pose());
        let e_obj = error(self.cylinder_nominal(), self.cylinder_pose());
        (e_tgt, e_obj)
    }

    /// Recomputes the errors and their change since the last call (zero when `reset`).
    fn refresh_errors(&mut self, reset: bool) {
        let (e_tgt, e_obj) = self.errors();
        for i in 0..6 {
            self.delta_tgt[i] = if reset { 0.0 } else { e_tgt[i] - self.e_tgt[i] };
            self.delta_obj[i] = if reset { 0.0 } else { e_obj[i] - self.e_obj[i] };
        }
        self.e_tgt = e_tgt;
        self.e_obj = e_obj;
    }

    /// Writes `[q, qdot, e_tgt, delta e_tgt, e_obj, delta e_obj]` (as much as `obs` holds).
    pub fn write_obs(&self, obs: &mut [f32]) {
        debug_assert!(obs.len() >= Self::OBS_DIM);
        let (mut q, mut qdot) = ([0.0; DOF], [0.0; DOF]);
        self.arm.positions(&mut q);
        self.arm.velocities(&mut qdot);
        let parts = [
            &q[..],
            &qdot,
            &self.e_tgt,
            &self.delta_tgt,
            &self.e_obj,
            &self.delta_obj,
        ];
        write_f32(obs, parts);
    }

    /// Rewards and dones of the current state under torques `a`.
    fn score(&self, a: &[f64]) -> ([f64; 3], [bool; 3]) {
        let rewards = tray_rewards(self.e_tgt, self.e_obj[2], self.cylinder_roll_pitch(), a);
        (rewards, self.dones())
    }

    /// The done flags of the current state.
    pub fn dones(&self) -> [bool; 3] {
        let base = Vector::new(0.0, 0.0, BASE_HEIGHT as f32);
        let tray = to_f64(self.tray_pose().translation - base);
        let height = (self.cylinder_pose().translation - base).z as f64;
        tray_dones(height, self.cylinder_distance(), tray)
    }

    /// Distance (m) of the cylinder's centre from the tray's.
    fn cylinder_distance(&self) -> f64 {
        (self.cylinder_pose().translation - self.tray_pose().translation).length() as f64
    }
}

impl Env for TrayBalance {
    /// Joint speeds measured up to 18 rad/s under random and extreme torques (a joint spun
    /// from limit to limit at full torque reaches about 25), errors within metres; a reward's
    /// magnitude is at most 16.05.
    fn value_bounds(&self) -> ValueBounds {
        ValueBounds {
            obs: 100.0,
            reward: 20.0,
        }
    }

    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// Rebuilds the scene in the home pose and draws the target from `seed`.
    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        let mut rng = Rng::new(seed);
        (self.arm, self.cylinder, self.tray_mount) = Self::build(self.weld);
        self.target = Self::sample_target(&mut rng, self.tray_pose().translation);
        self.refresh_errors(true);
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
        debug_assert_eq!(action.len(), DOF);
        let mut a = [0.0; DOF];
        for (ai, &x) in a.iter_mut().zip(action) {
            *ai = if x.is_finite() {
                (x as f64).clamp(-ACTION_MAX, ACTION_MAX)
            } else {
                0.0
            };
        }
        self.arm.step(&a);
        self.refresh_errors(false);
        let (rewards, dones) = self.score(&a);
        for (r, value) in reward.iter_mut().zip(rewards) {
            *r = value as f32;
        }
        copy_into(done, &dones);
        self.write_obs(next_obs);
        self.steps += 1;
        self.steps >= self.max_episode_steps
    }

    fn snapshot(&self) -> Snapshot {
        let mut joints = vec![0.0; DOF];
        self.arm().positions(&mut joints);
        let xy = |pose: Pose| [pose.translation.x as f64, pose.translation.y as f64];
        let mut arm: Vec<[f64; 2]> = (0..=DOF).map(|i| xy(self.arm().link_pose(i))).collect();
        arm.push(xy(self.tray_pose()));
        Snapshot {
            joints,
            arm,
            object: Some(xy(self.cylinder_pose())),
            goal: Some(xy(self.target())),
        }
    }

    fn physics_substeps(&self) -> usize {
        self.arm().substeps()
    }

    fn success(&self, task: usize) -> Option<bool> {
        tray_success(self.e_tgt, self.dones()[0]).get(task).copied()
    }

    fn success_in(&self, obs: &[f32], terminated: bool, task: usize) -> Option<bool> {
        let e = &obs[TARGET_ERROR..TARGET_ERROR + 6];
        let e_tgt = std::array::from_fn(|i| e[i] as f64);
        tray_success(e_tgt, terminated).get(task).copied()
    }

    /// `reach` active: the next reset welds the cylinder to the tray (module docs).
    fn set_active_task(&mut self, task: Option<usize>) {
        self.weld = task == Some(REACH);
    }
}
