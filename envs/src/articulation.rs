//! A fixed-base serial chain of rigid bodies on rapier3d multibody revolute joints, driven by
//! joint torques held constant over each control period (zero-order hold).
//!
//! Why multibody (reduced-coordinate) joints: the bodies move only along the joint coordinates,
//! so a planar arm stays exactly in its plane and no joint drifts apart. Rapier has no
//! generalised-force input, so a joint torque is applied as an equal and opposite pair of body
//! torques about the joint axis, `+tau a` on the child and `-tau a` on the parent: through the
//! multibody Jacobians the pair reaches joint i alone. User torques persist in rapier, so they
//! are cleared and re-applied before every physics substep.
//!
//! Zero-order hold on a staggered integrator: rapier integrates with semi-implicit (symplectic)
//! Euler, whose velocities are best read as half-step velocities v(t - dt/2). The physically
//! natural force over the first substep [t - dt/2, t + dt/2] of a control period, where the held
//! torque jumps from its previous value to the new one at t, is therefore their average; later
//! substeps get the new torque. With this leapfrog start the positions are second-order accurate
//! under piecewise-constant torques (exact for a lone constant torque: q = tau t^2 / (2 I) to
//! rounding), instead of the first-order error dt / t of a naive hold, which needs steps under
//! 5 ms (half the speed) to bring one constant-torque second within 0.5%. Under rapier's implicit
//! joint damping the average delays the held torque by dt / 2, a small lag in a damping-dominated
//! motion; measured on the reference arm under random torques changing every 50 ms, 1 s of
//! 10 ms steps lands 0.7-1.4e-4 rad from a 0.25 ms solution with the average and 0.8-2.4e-4 rad
//! without it, and on an undamped link under 1e-7 rad instead of 1.8e-4 rad.
//!
//! One rapier step per control period (`step_single`) makes rapier's own solver substeps the
//! physics substeps: they integrate the chain like separate steps (a held torque: the same joint
//! angles to 1e-7 rad after 1 s), while collision detection and most of rapier's per-step setup
//! run once per period instead of once per substep. Rapier holds a user torque over its whole
//! step, so the first substep's average becomes a generalised impulse dt (tau_prev - tau) / 2
//! applied just before the step, which leaves the first substep with the average's velocity.
//! Measured on the reference arm under random torques changing every period, 1 s of it lands
//! 1.4e-5 rad from per-substep steps (1.9e-4 rad without the damping correction below, 3e-3 rad
//! with no impulse at all).
//!
//! Each body's frame has its joint at the origin; the chain is described by the bodies' world
//! poses at q = 0 and each joint's axis in its body's frame.

use rapier3d::na::DVector;
use rapier3d::prelude::*;

/// One revolute joint and the body it moves.
#[derive(Clone, Debug)]
pub(crate) struct Joint {
    /// World pose of the child body at q = 0; the joint sits at the body's origin.
    pub pose: Pose,
    /// Joint axis (unit) in the child body's frame; the positive rotation sense of q.
    pub axis: Vector,
    /// Position limits [lower, upper] in rad, or `None` for a free joint.
    pub limits: Option<[f32; 2]>,
    /// Viscous joint damping in N m s / rad (rapier's implicit multibody damping).
    pub damping: f32,
    /// Reflected rotor inertia (kg m^2) on the joint coordinate's mass-matrix diagonal.
    pub armature: f32,
    /// Mass properties of the child body in its own frame (origin at the joint).
    pub mass: MassProperties,
}

/// The chain inside its own rapier world, with the handles needed to drive and read it.
pub(crate) struct Articulation {
    pub world: PhysicsWorld,
    /// `bodies[0]` is the fixed base; `bodies[i + 1]` is moved by joint i.
    pub bodies: Vec<RigidBodyHandle>,
    axes: Vec<Vector>,
    /// Physics steps per control period.
    substeps: usize,
    /// The torque held during the previous control period (zero after a state reset).
    previous_tau: Vec<f64>,
    /// The first substep's averaged torque (kept to allocate nothing per step).
    first_tau: Vec<f64>,
    /// A constant world force held on a body at a point of its frame: (body, point, force).
    load: Option<(usize, Vector, Vector)>,
    /// Whether a step has run since the last state change, so that rapier holds a factorisation
    /// of the joint-space inertia at (nearly) the current configuration.
    factorised: bool,
    /// The generalised velocity change of `step_single` (kept to allocate nothing per step).
    kick: DVector<f32>,
}

impl Articulation {
    /// Builds the chain at q = 0 in a fresh world with gravity `gravity`, physics step `dt` and
    /// `solver_iterations` rapier solver iterations per step. `gravity_scale` multiplies gravity
    /// on the moving bodies (0 is the gravity compensation of the tray arm).
    ///
    /// `base` is the pose of the fixed base body, `joints` the chain from base to tip.
    pub fn new(
        gravity: Vector,
        dt: f32,
        solver_iterations: usize,
        substeps: usize,
        base: Pose,
        joints: &[Joint],
        gravity_scale: f32,
    ) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = gravity;
        world.integration_parameters.dt = dt;
        world.integration_parameters.num_solver_iterations = solver_iterations.max(1);

        let mut bodies = Vec::with_capacity(joints.len() + 1);
        bodies.push(world.insert_body(RigidBodyBuilder::fixed().pose(base)));
        let mut parent_pose = base;
        for joint in joints {
            let body = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(joint.pose)
                    .additional_mass_properties(joint.mass)
                    .gravity_scale(gravity_scale)
                    // A still arm must keep answering torques: sleeping would freeze it.
                    .can_sleep(false),
            );
            // A revolute joint turns about its frame's x axis: the child's frame maps x to the
            // axis, the parent's frame is the same frame seen from the parent at q = 0.
            let frame2 = Pose::from_rotation(Rotation::from_rotation_arc(Vector::X, joint.axis));
            let frame1 = parent_pose.inv_mul(&(joint.pose * frame2));
            let mut builder = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(frame1)
                .local_frame2(frame2)
                .contacts_enabled(false);
            if let Some(limits) = joint.limits {
                builder = builder.limits(JointAxis::AngX, limits);
            }
            let parent = *bodies.last().expect("the base is always there");
            world
                .insert_multibody_joint(parent, body, builder)
                .expect("a serial chain is a valid multibody");
            bodies.push(body);
            parent_pose = joint.pose;
        }

        let mut articulation = Articulation {
            world,
            bodies,
            axes: joints.iter().map(|j| j.axis).collect(),
            substeps: substeps.max(1),
            previous_tau: vec![0.0; joints.len()],
            first_tau: vec![0.0; joints.len()],
            load: None,
            factorised: false,
            kick: DVector::zeros(joints.len()),
        };
        let (mb, bodies) = Self::multibody_mut(&mut articulation.world, &articulation.bodies);
        // Until its first forward kinematics the multibody treats its root as free (six extra
        // coordinates); this turns the fixed base into a fixed root so joint i owns coordinate i.
        mb.forward_kinematics(bodies, true);
        debug_assert_eq!(mb.ndofs(), joints.len());
        for (i, joint) in joints.iter().enumerate() {
            mb.damping_mut()[i] = joint.damping;
            mb.armature_mut()[i] = joint.armature;
        }
        articulation
    }

    pub fn dof(&self) -> usize {
        self.axes.len()
    }

    pub fn substeps(&self) -> usize {
        self.substeps
    }

    fn multibody(&self) -> &Multibody {
        let handle = MultibodyJointHandle(self.bodies[1].0);
        self.world
            .multibody_joints
            .get(handle)
            .expect("the chain's first joint exists")
            .0
    }

    /// The chain's multibody and the rigid bodies, borrowing only `world` (so the articulation's
    /// own buffers stay usable alongside); `bodies` are the chain's handles.
    fn multibody_mut<'w>(
        world: &'w mut PhysicsWorld,
        bodies: &[RigidBodyHandle],
    ) -> (&'w mut Multibody, &'w mut RigidBodySet) {
        let mb = world
            .multibody_joints
            .get_mut(MultibodyJointHandle(bodies[1].0))
            .expect("the chain's first joint exists")
            .0;
        (mb, &mut world.bodies)
    }

    /// Joint angles q (rad).
    pub fn positions(&self, q: &mut [f64]) {
        let mb = self.multibody();
        for (i, qi) in q.iter_mut().enumerate().take(self.dof()) {
            let link = mb.link(i + 1).expect("one link per joint");
            // A revolute joint's free coordinate is the rotation about its frame's x axis.
            *qi = link.joint().coords()[3] as f64;
        }
    }

    /// Joint speeds qdot (rad/s).
    pub fn velocities(&self, qdot: &mut [f64]) {
        let v = self.multibody().generalized_velocity();
        for (i, qi) in qdot.iter_mut().enumerate().take(self.dof()) {
            *qi = v[i] as f64;
        }
    }

    /// Puts the chain at angles `q` with speeds `qdot` and moves the bodies there; the previously
    /// held torque counts as zero.
    pub fn set_state(&mut self, q: &[f64], qdot: &[f64]) {
        self.previous_tau.fill(0.0);
        self.factorised = false;
        let n = self.dof();
        let mut now = vec![0.0; n];
        self.positions(&mut now);
        let disp: Vec<f32> = (0..n).map(|i| (q[i] - now[i]) as f32).collect();
        let (mb, bodies) = Self::multibody_mut(&mut self.world, &self.bodies);
        mb.apply_displacements(&disp);
        for (i, v) in mb.generalized_velocity_mut().iter_mut().enumerate() {
            *v = qdot[i] as f32;
        }
        mb.forward_kinematics(bodies, false);
        mb.update_rigid_bodies(bodies, true);
    }

    /// Pose of body `i` (0 is the base, i + 1 is moved by joint i).
    pub fn body_pose(&self, i: usize) -> Pose {
        *self.world.bodies[self.bodies[i]].position()
    }

    /// Holds joint torques `tau` (N m) for one control period of `substeps` physics steps (the
    /// first substep averages them with the previous period's, see the module docs).
    pub fn step(&mut self, tau: &[f64]) {
        for s in 0..self.substeps {
            if s == 0 {
                let mut first = std::mem::take(&mut self.first_tau);
                for (i, f) in first.iter_mut().enumerate() {
                    *f = 0.5 * (self.previous_tau[i] + tau[i]);
                }
                self.apply_torques(&first);
                self.first_tau = first;
            } else {
                self.apply_torques(tau);
            }
            self.world.step();
        }
        let n = self.dof();
        self.previous_tau.copy_from_slice(&tau[..n]);
        self.factorised = true;
    }

    /// As `step`, in one rapier step of `substeps` internal substeps of the same length (module
    /// docs): for periods in which no contact can begin or change, since collisions are detected
    /// only at its start. Falls back to `step` right after a state change, before rapier has
    /// factored the joint-space inertia.
    pub fn step_single(&mut self, tau: &[f64]) {
        if !self.factorised {
            return self.step(tau);
        }
        let n = self.dof();
        let dt = self.world.integration_parameters.dt;
        let (mb, _) = Self::multibody_mut(&mut self.world, &self.bodies);
        // The velocity change M^-1 dt (tau_prev - tau) / 2 with M the joint-space inertia.
        // Rapier factored M + dt D (implicit damping) at the start of the last substep, in joint
        // order since no link is kinematic; one fixed-point sweep takes dt D back out (under 1%
        // of M), and the configuration left one substep old is a second-order effect.
        let impulse = |i: usize| (0.5 * dt as f64 * (self.previous_tau[i] - tau[i])) as f32;
        for i in 0..n {
            self.kick[i] = impulse(i);
        }
        let lu = mb.inv_augmented_mass();
        let mut solved = lu.solve_mut(&mut self.kick);
        for i in 0..n {
            self.kick[i] = impulse(i) + dt * mb.damping()[i] * self.kick[i];
        }
        solved &= lu.solve_mut(&mut self.kick);
        if solved {
            let mut v = mb.generalized_velocity_mut();
            for i in 0..n {
                v[i] += self.kick[i];
            }
        }

        let params = &mut self.world.integration_parameters;
        let iterations = params.num_solver_iterations;
        params.dt = dt * self.substeps as f32;
        params.num_solver_iterations = iterations * self.substeps;
        self.apply_torques(tau);
        self.world.step();
        let params = &mut self.world.integration_parameters;
        params.dt = dt;
        params.num_solver_iterations = iterations;
        self.previous_tau.copy_from_slice(&tau[..n]);
    }

    /// Holds the world force `force` on body `body` at `point` (in the body's frame) from now on,
    /// like a robot controller's compensation of a configured load.
    pub fn set_load(&mut self, body: usize, point: Vector, force: Vector) {
        self.load = Some((body, point, force));
    }

    /// Sets the user torques of every moving body to the sum of its joint-torque pairs.
    fn apply_torques(&mut self, tau: &[f64]) {
        for &body in &self.bodies[1..] {
            let rb = &mut self.world.bodies[body];
            rb.reset_torques(false);
            rb.reset_forces(false);
        }
        if let Some((body, point, force)) = self.load {
            let rb = &mut self.world.bodies[self.bodies[body]];
            let at = rb.position().transform_point(point);
            rb.add_force_at_point(force, at, false);
        }
        for (i, axis_local) in self.axes.iter().enumerate() {
            // The axis is fixed in the child body's frame (and in the parent's).
            let parent = self.bodies[i];
            let child = self.bodies[i + 1];
            let axis = *self.world.bodies[child].rotation() * *axis_local;
            let torque = axis * tau[i] as f32;
            self.world.bodies[child].add_torque(torque, false);
            if i > 0 {
                self.world.bodies[parent].add_torque(-torque, false);
            }
        }
    }
}
