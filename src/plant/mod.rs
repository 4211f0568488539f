//! The simulated world: URDF arms as rapier3d-f64 multibodies, the sponge,
//! free rigid objects and the ground. Owns every rapier type; the rest of
//! coteleop sees joint states, torques and contact forces.

pub mod contact;
pub mod convert;
pub mod mesh;
pub mod robot;
pub mod sponge;
pub mod start_check;

use crate::field::FieldError;
use contact::{Obstacle, ObstacleWrench, ShapeBounds};
use convert::{iso_from_pose, iso_to_pose, vec_from_glam, vec_to_glam};
use nalgebra::{Isometry3, Vector3};
use rapier3d_f64::prelude::*;
use robot::PlantRobot;
use sponge::{SpongeModel, SpongeState};

thread_local! {
    static IN_RAPIER: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Whether this thread is inside a call into rapier made by the plant's
/// step now (rapier's step, and the writes of body forces). Rapier
/// allocates its solver's work buffers each step; an allocation count (the
/// tests' counting allocator) tells those from coteleop's own with this.
pub fn in_rapier() -> bool {
    IN_RAPIER.try_with(std::cell::Cell::get).unwrap_or(false)
}

/// A robot of the plant, and of the simulation around it: its position
/// among the robots in the order they were added (a scene's name order),
/// `input.robots[id.index()]`, `output.torques[id.index()]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RobotId(pub(crate) usize);

impl RobotId {
    /// The robot at position `index` in scene (name) order (for a
    /// controller's view built outside a simulation, in tests).
    pub fn from_index(index: usize) -> Self {
        Self(index)
    }

    /// The position in scene (name) order.
    pub fn index(self) -> usize {
        self.0
    }
}

/// Coulomb friction coefficient of robots, objects, the sponge and the
/// ground when a scene does not give one.
pub const DEFAULT_FRICTION: f64 = 0.8;

/// Why the plant could not be built or stepped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlantError {
    /// A configuration value the plant cannot use.
    #[error(transparent)]
    Field(#[from] FieldError),
    /// A collision mesh that exists but cannot be used.
    #[error("robot '{robot}', link '{link}': {message}")]
    Mesh {
        /// Robot name.
        robot: String,
        /// Link name.
        link: String,
        /// What failed.
        message: String,
    },
    /// The simulation produced non-finite or exploding values.
    #[error("simulation diverged at t = {time_s:.4} s (step {step}): {what}")]
    Diverged {
        /// Simulation time, s.
        time_s: f64,
        /// Step index.
        step: u64,
        /// Where: which robot, joint or the sponge.
        what: String,
    },
}

/// Global settings of the physics world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantConfig {
    /// Step, s.
    pub dt_s: f64,
    /// Rapier solver substeps per step.
    pub substeps: usize,
    /// Gravity, m/s^2, world.
    pub gravity: Vector3<f64>,
    /// Ground plane z = 0 (a half-space collider), or none.
    pub ground: bool,
}

impl PlantConfig {
    /// Whether the plant can run at these settings.
    pub fn check(&self) -> Result<(), FieldError> {
        if !(self.dt_s.is_finite() && self.dt_s >= MIN_DT_S && self.dt_s <= MAX_DT_S) {
            return Err(FieldError::new(
                "sim.dt_s",
                format!(
                    "must be in [{MIN_DT_S:e}, {MAX_DT_S}] s (1 MHz to 100 Hz), got {}",
                    self.dt_s
                ),
            ));
        }
        if self.substeps == 0 || self.substeps > 64 {
            return Err(FieldError::new(
                "sim.substeps",
                format!("must be in 1..=64, got {}", self.substeps),
            ));
        }
        if !self.gravity.iter().all(|g| g.is_finite()) {
            return Err(FieldError::new(
                "sim.gravity",
                "must be three finite numbers, m/s^2",
            ));
        }
        // A hundred times the Earth's: beyond, no arm or grasp means anything.
        // amax first: the norm of [0, 0, 1e308] overflows.
        if self.gravity.amax() > MAX_GRAVITY_M_S2 || self.gravity.norm() > MAX_GRAVITY_M_S2 {
            return Err(FieldError::new(
                "sim.gravity",
                format!(
                    "{:?} m/s^2 is beyond {MAX_GRAVITY_M_S2} m/s^2 in magnitude (the Earth's is 9.81)",
                    self.gravity.as_slice()
                ),
            ));
        }
        Ok(())
    }
}

/// The largest gravity a scene may set, m/s^2.
pub const MAX_GRAVITY_M_S2: f64 = 1000.0;

/// The shortest physics step, s: below a microsecond the run's step count
/// (and every rate derived from it) leaves any meaningful range.
pub const MIN_DT_S: f64 = 1e-6;

/// The longest physics step, s: the contacts and the lattice need at least
/// 100 Hz.
pub const MAX_DT_S: f64 = 0.01;

/// A free rigid box (test objects, props).
#[derive(Debug, Clone)]
pub struct RigidObject {
    /// Scene name.
    pub name: String,
    /// Rapier body.
    pub body: RigidBodyHandle,
    /// Rapier collider.
    pub collider: ColliderHandle,
    /// Full size, m.
    pub size_m: Vector3<f64>,
    /// Its index among the sponge's obstacles.
    obstacle: usize,
    /// Fixed in the world (the environment of a contact task).
    pub fixed: bool,
}

/// Contact seen by one robot's end-effector pad during the last step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PadContact {
    /// Total force the environment exerts on the pad, N, world.
    pub force_n: Vector3<f64>,
    /// The part of it that comes from the sponge.
    pub sponge_force_n: Vector3<f64>,
    /// Where the contact force is drawn (world): the mean sponge contact
    /// when the sponge touches the pad, else the last rigid contact point
    /// found; none without contact.
    pub point: Option<Vector3<f64>>,
    /// Deepest penetration of the pad into anything, m.
    pub max_penetration_m: f64,
}

/// The sponge inside the plant.
#[derive(Debug, Clone)]
pub struct SpongeSim {
    /// Constant lattice.
    pub model: SpongeModel,
    /// Nodes.
    pub state: SpongeState,
    /// Substeps of the lattice integration per plant step.
    pub substeps: usize,
}

/// A rigid shape the sponge touches: a slave's collider or a free object.
struct ObstacleRef {
    body: RigidBodyHandle,
    collider: ColliderHandle,
    shape: SharedShape,
    bounds: ShapeBounds,
}

/// A force on a body this step: (body, force N, world point of application m).
type ExternalForce = (RigidBodyHandle, Vector3<f64>, Vector3<f64>);

/// The physics world and what lives in it.
pub struct Plant {
    /// Rapier state.
    pub(crate) world: PhysicsWorld,
    /// Measure the time of the sponge and rapier steps.
    pub(crate) profile: bool,
    /// Seconds in the sponge lattice (when profiling).
    pub(crate) sponge_s: f64,
    /// Seconds in rapier's step (when profiling).
    pub(crate) rapier_s: f64,
    /// Robots, scene order.
    pub robots: Vec<PlantRobot>,
    /// The sponge, if the scene has one.
    pub sponge: Option<SpongeSim>,
    /// Free rigid objects.
    pub objects: Vec<RigidObject>,
    /// Settings.
    pub config: PlantConfig,
    obstacles: Vec<ObstacleRef>,
    /// Per robot and collider: its index in `obstacles`, if the sponge touches it.
    obstacle_of: Vec<Vec<Option<usize>>>,
    /// Per obstacle: the robot and the joint (chain index) whose child body
    /// carries it; none for a robot's base and for free objects.
    obstacle_joint: Vec<Option<(usize, usize)>>,
    /// Per robot: an external force on a body at a world point this step.
    external: Vec<Option<ExternalForce>>,
    obstacle_buf: Vec<Obstacle>,
    wrenches: Vec<ObstacleWrench>,
    pads: Vec<PadContact>,
    step_count: u64,
}

impl Plant {
    /// An empty world.
    pub fn new(config: PlantConfig) -> Result<Self, PlantError> {
        config.check()?;
        let mut world = PhysicsWorld::new();
        world.gravity = vec_to_glam(&config.gravity);
        world.integration_parameters.dt = config.dt_s;
        world.integration_parameters.num_solver_iterations = config.substeps;
        // No automatic CCD sweeps: rapier sweeps every dynamic body it deems
        // fast (motion per step above its thinnest collider) against fixed
        // colliders, and for a convex-hull link it recomputes the hull's
        // mass properties each sweep: SO-101's mesh arm ran at 1.2x real time,
        // over half of it in those sweeps. Rapier's contacts here are arms and boxes
        // on the ground and pads at a few m/s, millimetres per step.
        world.integration_parameters.max_ccd_substeps = 0;
        if config.ground {
            // A 1 km x 1 km slab with its top at z = 0 rather than a
            // halfspace: a halfspace's infinite bounding box pairs it in the
            // broad phase with every collider of the scene, so each step
            // computed manifolds for arm links far above the floor.
            let ground = world
                .bodies
                .insert(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -5.0)));
            let collider = ColliderBuilder::cuboid(500.0, 500.0, 5.0)
                .friction(DEFAULT_FRICTION)
                .collision_groups(InteractionGroups::new(
                    Group::GROUP_2,
                    Group::GROUP_1 | Group::GROUP_3,
                    InteractionTestMode::And,
                ))
                .build();
            world
                .colliders
                .insert_with_parent(collider, ground, &mut world.bodies);
        }
        Ok(Self {
            world,
            robots: Vec::new(),
            sponge: None,
            objects: Vec::new(),
            config,
            obstacles: Vec::new(),
            profile: false,
            sponge_s: 0.0,
            rapier_s: 0.0,
            obstacle_of: Vec::new(),
            obstacle_joint: Vec::new(),
            external: Vec::new(),
            obstacle_buf: Vec::new(),
            wrenches: Vec::new(),
            pads: Vec::new(),
            step_count: 0,
        })
    }

    /// Adds a robot; returns its handle.
    pub fn add_robot(&mut self, build: robot::RobotBuild<'_>) -> Result<RobotId, PlantError> {
        let touches = !build.shapes.links.is_empty();
        let robot = PlantRobot::build(&mut self.world, build)?;
        let index = self.robots.len();
        let mut obstacle_of = vec![None; robot.colliders.len()];
        if touches {
            for (ci, c) in robot.colliders.iter().enumerate() {
                obstacle_of[ci] = Some(self.obstacles.len());
                self.obstacle_joint.push(
                    robot
                        .bodies
                        .iter()
                        .position(|&b| b == c.body)
                        .map(|k| (index, k)),
                );
                let col = &self.world.colliders[c.handle];
                let shape = col.shared_shape().clone();
                self.obstacles.push(ObstacleRef {
                    body: c.body,
                    collider: c.handle,
                    bounds: ShapeBounds::of(&shape),
                    shape,
                });
            }
        }
        self.wrenches = vec![ObstacleWrench::default(); self.obstacles.len()];
        self.robots.push(robot);
        self.obstacle_of.push(obstacle_of);
        self.pads.push(PadContact::default());
        self.external.push(None);
        Ok(RobotId(index))
    }

    /// Most lattice substeps per step before a sponge counts as too stiff.
    pub const MAX_SPONGE_SUBSTEPS: usize = 1000;

    /// Lattice substeps the sponge needs per step of `dt_s`; refuses one
    /// too stiff (or too light) to integrate stably in at most
    /// [`Self::MAX_SPONGE_SUBSTEPS`] substeps.
    pub fn sponge_substeps(model: &SpongeModel, dt_s: f64) -> Result<usize, FieldError> {
        let substeps = model.substeps_for(dt_s, 1);
        if substeps > Self::MAX_SPONGE_SUBSTEPS {
            return Err(FieldError::new(
                "sponge",
                format!(
                    "needs {substeps} substeps per {dt_s} s step to stay stable (stable substep {:.2e} s); lower stiffness_n_per_m or contact_stiffness_n_per_m, raise mass_kg, or lower sim.dt_s",
                    model.max_stable_dt_s
                ),
            ));
        }
        Ok(substeps)
    }

    /// Adds the sponge (see [`Self::sponge_substeps`]).
    pub fn set_sponge(&mut self, model: SpongeModel) -> Result<(), PlantError> {
        let substeps = Self::sponge_substeps(&model, self.config.dt_s)?;
        let state = model.rest_state();
        self.sponge = Some(SpongeSim {
            model,
            state,
            substeps,
        });
        Ok(())
    }

    /// Adds a free rigid box of full size `size_m` and mass `mass_kg`.
    pub fn add_box(
        &mut self,
        name: &str,
        size_m: Vector3<f64>,
        mass_kg: f64,
        pose: Isometry3<f64>,
        friction: f64,
        fixed: bool,
    ) -> Result<usize, PlantError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(mass_kg) || !size_m.iter().all(|s| positive(*s)) {
            return Err(PlantError::Field(FieldError::new(
                format!("objects.{name}"),
                "size and mass must be positive",
            )));
        }
        let builder = if fixed {
            RigidBodyBuilder::fixed()
        } else {
            RigidBodyBuilder::dynamic()
        };
        let body = self.world.bodies.insert(
            builder
                .pose(iso_to_pose(&pose))
                .can_sleep(false)
                .linear_damping(0.0)
                .angular_damping(0.0),
        );
        let volume = size_m.x * size_m.y * size_m.z;
        let collider = ColliderBuilder::cuboid(size_m.x / 2.0, size_m.y / 2.0, size_m.z / 2.0)
            .density(mass_kg / volume)
            .friction(friction)
            .collision_groups(InteractionGroups::new(
                Group::GROUP_3,
                Group::GROUP_1 | Group::GROUP_2 | Group::GROUP_3,
                InteractionTestMode::And,
            ))
            .build();
        let collider =
            self.world
                .colliders
                .insert_with_parent(collider, body, &mut self.world.bodies);
        let shape = self.world.colliders[collider].shared_shape().clone();
        self.obstacles.push(ObstacleRef {
            body,
            collider,
            bounds: ShapeBounds::of(&shape),
            shape,
        });
        self.obstacle_joint.push(None);
        self.wrenches = vec![ObstacleWrench::default(); self.obstacles.len()];
        self.objects.push(RigidObject {
            name: name.to_string(),
            body,
            collider,
            size_m,
            obstacle: self.obstacles.len() - 1,
            fixed,
        });
        Ok(self.objects.len() - 1)
    }

    /// The sponge's force on object `i` during the last step, N (world),
    /// and the node contacts it summed (0: not touching).
    pub fn object_sponge_contact(&self, i: usize) -> (Vector3<f64>, usize) {
        let w = &self.wrenches[self.objects[i].obstacle];
        (w.force_n, w.contacts)
    }

    /// An external force (N, world) on robot `id`'s link `link` (index into
    /// its model's links) at its point `link_point` (link frame), applied
    /// during every following step until changed or cleared with `None`:
    /// the operator's hand on the master's end effector.
    pub fn set_external_force(
        &mut self,
        id: RobotId,
        link: &crate::model::Link,
        link_point: Vector3<f64>,
        force_n: Option<Vector3<f64>>,
    ) {
        let i = id.index();
        let Some(f) = force_n else {
            self.external[i] = None;
            return;
        };
        let body = self.robots[i].body_of(link);
        let world_point = self
            .link_pose(id, link)
            .transform_point(&nalgebra::Point3::from(link_point));
        self.external[i] = Some((body, f, world_point.coords));
    }

    /// Sets the joint velocities of robot `id` (initial conditions, tests).
    pub fn set_joint_velocities(&mut self, id: RobotId, qd: &[f64]) {
        self.robots[id.index()].set_velocities(&mut self.world, qd);
    }

    /// Joint positions and velocities of robot `id`.
    pub fn read_state(&self, id: RobotId, q: &mut [f64], qd: &mut [f64]) {
        self.robots[id.index()].read_state(&self.world, q, qd);
    }

    /// One step: `tau[i]` (clamped in place to the effort limits) acts on
    /// robot i; the sponge is advanced in its own substeps against the
    /// robots' colliders at their start-of-step motion and its reactions act
    /// on them, the part of them that depends on the arms' own motion during
    /// the step implicitly (see `Plant::apply_contact_damping`); then
    /// rapier steps.
    pub fn step(&mut self, tau: &mut [Vec<f64>]) -> Result<(), PlantError> {
        // Writing a body's forces marks it modified in rapier, whose list of
        // modified bodies is reallocated each step: rapier's allocation.
        IN_RAPIER.set(true);
        for (i, (robot, t)) in self.robots.iter_mut().zip(tau.iter_mut()).enumerate() {
            robot.reset_forces(&mut self.world);
            robot.apply_torques(&mut self.world, t);
            if let Some((body, force, point)) = self.external[i] {
                let rb = &mut self.world.bodies[body];
                let com = vec_from_glam(rb.center_of_mass());
                rb.add_force(vec_to_glam(&force), false);
                rb.add_torque(vec_to_glam(&(point - com).cross(&force)), false);
            }
        }
        IN_RAPIER.set(false);
        for w in &mut self.wrenches {
            w.clear();
        }
        if let Some(sim) = &mut self.sponge {
            let mut obstacles = std::mem::take(&mut self.obstacle_buf);
            obstacles.clear();
            obstacles.extend(self.obstacles.iter().map(|o| {
                let (lin, ang, com) = robot::body_twist(&self.world, o.body);
                Obstacle {
                    shape: o.shape.clone(),
                    world_from_shape: iso_from_pose(self.world.colliders[o.collider].position()),
                    center_m: com,
                    linear_velocity: lin,
                    angular_velocity: ang,
                    bounds: o.bounds,
                }
            }));
            let t0 = self.profile.then(std::time::Instant::now);
            sim.state.step(
                &sim.model,
                self.config.dt_s,
                sim.substeps,
                &self.config.gravity,
                &obstacles,
                self.config.ground.then_some(0.0),
                &mut self.wrenches,
            );
            if let Some(t0) = t0 {
                self.sponge_s += t0.elapsed().as_secs_f64();
            }
            self.obstacle_buf = obstacles;
            for (o, w) in self.obstacles.iter().zip(&self.wrenches) {
                if w.contacts == 0 {
                    continue;
                }
                IN_RAPIER.set(true);
                let rb = &mut self.world.bodies[o.body];
                let com = vec_from_glam(rb.center_of_mass());
                rb.add_force(vec_to_glam(&w.force_n), false);
                rb.add_torque(vec_to_glam(&w.torque_about(&com)), false);
                IN_RAPIER.set(false);
            }
            self.apply_contact_damping();
        }
        let t1 = self.profile.then(std::time::Instant::now);
        IN_RAPIER.set(true);
        self.world.step();
        IN_RAPIER.set(false);
        if let Some(t1) = t1 {
            self.rapier_s += t1.elapsed().as_secs_f64();
        }
        self.step_count += 1;
        self.check_finite()?;
        self.update_pad_contacts();
        Ok(())
    }

    /// Makes the sponge's reaction on the arms implicit in their own motion.
    ///
    /// The sponge computes its contact forces against each collider moving
    /// at its start-of-step twist, and rapier then integrates the arm under
    /// that force held for the step: an explicit coupling. A contact's
    /// dashpot c and spring k (normal, and friction anchor scaled by its
    /// grip) would push back by (c + k dt) per m/s the touched point gains
    /// during the step, and this part goes unseen. On a light joint it is
    /// unstable:
    /// the tool roll of the RRPR (1e-5 kg m^2) against the friction anchors
    /// of the 16 node contacts on its 8 cm pad, 4-6 cm off its axis, sees
    /// sum (c + k dt) r^2 dt / I of about 2, and rings at 230 Hz.
    ///
    /// Per joint j, the sponge's impedance projected on it, d_j = xi_j^T Z
    /// xi_j (xi_j the body's twist per unit joint speed, Z the collider's
    /// [`contact::ObstacleWrench::impedance`]), is given to rapier's
    /// multibody as joint damping, which rapier integrates implicitly (it
    /// adds dt d_j to the mass matrix), and a generalized force d_j qdot_j
    /// (start of step) cancels its explicit part. The net force is the
    /// sponge's, minus d_j (qdot_j(end) - qdot_j(start)): the contact's
    /// dashpot and spring evaluated at the end-of-step velocity (backward
    /// Euler on the arm's side). It vanishes at constant velocity, so the
    /// grasp's statics and the sponge's stiffness are unchanged; the joints'
    /// coupling through the contacts (off-diagonal terms of J^T Z J) stays
    /// explicit.
    fn apply_contact_damping(&mut self) {
        for r in &mut self.robots {
            r.contact_damping.iter_mut().for_each(|d| *d = 0.0);
        }
        for (oi, w) in self.wrenches.iter().enumerate() {
            let Some((ri, k)) = self.obstacle_joint[oi] else {
                continue;
            };
            if w.contacts == 0 {
                continue;
            }
            let robot = &mut self.robots[ri];
            let joints = &self.world.multibody_joints;
            let (mb, link_id) = joints.get(robot.joints[k]).expect("robot joint");
            let jac = mb.body_jacobian(link_id);
            for j in 0..=k {
                let dof = robot::joint_dof(joints, robot.joints[j]);
                let xi = nalgebra::Vector6::from_iterator(jac.column(dof).iter().copied());
                robot.contact_damping[j] += xi.dot(&(w.impedance * xi)).max(0.0);
            }
        }
        IN_RAPIER.set(true);
        for robot in &mut self.robots {
            let any = robot.contact_damping.iter().any(|d| *d > 0.0);
            if !any && !robot.contact_damped {
                continue;
            }
            robot.contact_damped = any;
            for j in 0..robot.dof() {
                let d = robot.contact_damping[j];
                let dof = robot::joint_dof(&self.world.multibody_joints, robot.joints[j]);
                let (mb, _) = self
                    .world
                    .multibody_joints
                    .get_mut(robot.joints[j])
                    .expect("robot joint");
                mb.damping_mut()[dof] = robot.joint_damping[j] + d;
                let qd = mb.generalized_velocity()[dof];
                if d > 0.0 {
                    robot.apply_generalized_force(&mut self.world, j, d * qd);
                }
            }
        }
        IN_RAPIER.set(false);
    }

    fn check_finite(&self) -> Result<(), PlantError> {
        let time_s = self.step_count as f64 * self.config.dt_s;
        let diverged = |what: String| PlantError::Diverged {
            time_s,
            step: self.step_count,
            what,
        };
        for r in &self.robots {
            if let Some((k, q, qd)) = r.first_bad_joint(&self.world) {
                return Err(diverged(format!(
                    "robot '{}' joint '{}' (chain index {k}): q = {q}, qdot = {qd}; torques too large for what the joint moves at this step (a damping gain d on a joint of inertia M_kk needs d dt / M_kk < 2): lower the control gains, or sim.dt_s",
                    r.name, r.joint_names[k]
                )));
            }
        }
        if let Some(s) = &self.sponge
            && (s.state.has_non_finite() || s.state.vel.iter().any(|v| v.norm() > 1e3))
        {
            return Err(diverged(
                "sponge node positions or velocities exploded (lower sponge.stiffness_n_per_m or sim.dt_s)"
                    .into(),
            ));
        }
        Ok(())
    }

    fn update_pad_contacts(&mut self) {
        let dt = self.config.dt_s;
        for (ri, robot) in self.robots.iter().enumerate() {
            let mut pad = PadContact::default();
            for (ci, c) in robot.colliders.iter().enumerate() {
                if !c.is_pad {
                    continue;
                }
                for pair in self.world.narrow_phase.contact_pairs_with(c.handle) {
                    if !pair.has_any_active_contact() {
                        continue;
                    }
                    // Impulses push collider2 along the normal (1 -> 2).
                    let impulse = vec_from_glam(pair.total_impulse());
                    let sign = if pair.collider1 == c.handle {
                        -1.0
                    } else {
                        1.0
                    };
                    pad.force_n += impulse * (sign / dt);
                    for m in pair.manifolds() {
                        for p in &m.points {
                            let local = if pair.collider1 == c.handle {
                                p.local_p1
                            } else {
                                p.local_p2
                            };
                            let world_point = self.world.colliders[c.handle]
                                .position()
                                .transform_point(local);
                            pad.point = Some(vec_from_glam(world_point));
                            pad.max_penetration_m = pad.max_penetration_m.max(-p.dist);
                        }
                    }
                }
                if let Some(oi) = self.obstacle_of[ri][ci] {
                    let w = &self.wrenches[oi];
                    pad.sponge_force_n += w.force_n;
                    if let Some(p) = w.mean_point() {
                        pad.point = Some(p);
                    }
                }
            }
            pad.force_n += pad.sponge_force_n;
            if let Some(s) = &self.sponge
                && pad.sponge_force_n.norm() > 0.0
            {
                pad.max_penetration_m = pad.max_penetration_m.max(s.state.max_penetration_m);
            }
            self.pads[ri] = pad;
        }
    }

    /// Pad contact of robot `id` during the last step.
    pub fn pad_contact(&self, id: RobotId) -> &PadContact {
        &self.pads[id.index()]
    }

    /// World pose of robot `id`'s URDF link `link` now.
    pub fn link_pose(&self, id: RobotId, link: &crate::model::Link) -> Isometry3<f64> {
        self.body_pose(self.robots[id.index()].body_of(link)) * link.body_from_link
    }

    /// The shape of robot `id`'s collider `index` (its links' colliders in
    /// model order), for checks against parry.
    pub fn robot_collider_shape(&self, id: RobotId, index: usize) -> &SharedShape {
        let handle = self.robots[id.index()].colliders[index].handle;
        self.world.colliders[handle].shared_shape()
    }

    /// World pose of a rapier body.
    pub fn body_pose(&self, h: RigidBodyHandle) -> Isometry3<f64> {
        iso_from_pose(self.world.bodies[h].position())
    }
}
