//! One URDF arm as a rapier multibody: built from the same [`RobotModel`] as
//! the controllers' model (one loader), actuated by exact joint torques,
//! sensed as (q, qdot).

use super::PlantError;
use super::convert::{iso_to_pose, rot_from_glam, vec_from_glam, vec_to_glam};
use super::mesh::load_vertices;
use crate::field::FieldError;
use crate::model::{JointKind, RobotModel, ShapeKind};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d_f64::math::Vector;
use rapier3d_f64::prelude::*;

/// The lightest body the plant simulates, kg: massless URDF links get this
/// (and a 1e-9 kg m^2 principal inertia floor) so the multibody mass matrix
/// stays invertible.
pub const MIN_BODY_MASS_KG: f64 = 1e-6;
const MIN_PRINCIPAL_INERTIA: f64 = 1e-9;

/// A collider that belongs to a robot.
#[derive(Debug, Clone, Copy)]
pub struct RobotCollider {
    /// Rapier collider.
    pub handle: ColliderHandle,
    /// Rigid body it is attached to.
    pub body: RigidBodyHandle,
    /// URDF link index (into `RobotModel::links`).
    pub link: usize,
    /// True if the collider is on the end-effector link (a grasp pad).
    pub is_pad: bool,
}

/// A robot in the physics world.
#[derive(Debug, Clone)]
pub struct PlantRobot {
    /// Scene name.
    pub name: String,
    /// Fixed base body.
    pub base: RigidBodyHandle,
    /// One dynamic body per movable joint, chain order.
    pub bodies: Vec<RigidBodyHandle>,
    /// The multibody joints, chain order.
    pub joints: Vec<MultibodyJointHandle>,
    /// URDF joint names, chain order.
    pub joint_names: Vec<String>,
    /// Joint kinds, chain order.
    pub kinds: Vec<JointKind>,
    /// Joint axes in the child body frame.
    pub axes: Vec<Vector3<f64>>,
    /// Effort limits (N m or N), chain order.
    pub effort_limits: Vec<Option<f64>>,
    /// All colliders.
    pub colliders: Vec<RobotCollider>,
    /// URDF link names, by link index (what a collider's `link` names).
    pub link_names: Vec<String>,
    /// How many steps each joint's command was clamped to its effort limit.
    pub clamp_counts: Vec<u64>,
    /// The URDF's joint damping, N m s/rad or N s/m, chain order.
    pub(crate) joint_damping: Vec<f64>,
    /// This step's implicit contact damping per joint (see
    /// `Plant::apply_contact_damping`).
    pub(crate) contact_damping: Vec<f64>,
    /// Whether the last step gave any joint contact damping.
    pub(crate) contact_damped: bool,
}

/// Collision groups: robots' colliders are in group 1, the ground in 2,
/// free objects in 3. A robot that touches nothing (the master) has no
/// colliders at all (see [`PlantRobot::build`]).
pub(crate) fn robot_groups() -> InteractionGroups {
    InteractionGroups::new(
        Group::GROUP_1,
        Group::GROUP_2 | Group::GROUP_3,
        InteractionTestMode::And,
    )
}

/// A rotation taking the x axis onto `axis` (unit).
fn x_to(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::x(), axis).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    })
}

fn mass_properties(body: &crate::model::SpatialInertia) -> MassProperties {
    let mass = body.mass.max(MIN_BODY_MASS_KG);
    let mut inertia = body.inertia_com;
    let eig = inertia.symmetric_eigen();
    if eig.eigenvalues.min() < MIN_PRINCIPAL_INERTIA {
        inertia += nalgebra::Matrix3::identity()
            * (MIN_PRINCIPAL_INERTIA - eig.eigenvalues.min().min(0.0));
    }
    let col = |c: usize| Vector::new(inertia[(0, c)], inertia[(1, c)], inertia[(2, c)]);
    let mat = rapier3d_f64::math::Matrix::from_cols(col(0), col(1), col(2));
    MassProperties::with_inertia_matrix(vec_to_glam(&body.com), mass, mat)
}

/// A URDF shape as a parry shape and its pose in the link frame (rapier's
/// cylinders and capsules run along y, URDF's along z).
fn parry_shape(
    kind: &ShapeKind,
    robot: &str,
    link: &str,
    warnings: &mut Vec<String>,
) -> Result<Option<(SharedShape, Isometry3<f64>)>, PlantError> {
    let y_to_z = Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
    );
    Ok(Some(match kind {
        ShapeKind::Box { size } => (
            SharedShape::cuboid(size.x / 2.0, size.y / 2.0, size.z / 2.0),
            Isometry3::identity(),
        ),
        ShapeKind::Sphere { radius } => (SharedShape::ball(*radius), Isometry3::identity()),
        ShapeKind::Cylinder { radius, length } => {
            (SharedShape::cylinder(length / 2.0, *radius), y_to_z)
        }
        ShapeKind::Capsule { radius, length } => {
            (SharedShape::capsule_y(length / 2.0, *radius), y_to_z)
        }
        ShapeKind::Mesh { path, scale } => {
            let Some(file) = &path.resolved else {
                warnings.push(format!(
                    "robot '{robot}', link '{link}': collision mesh '{}' not found; the link has no collider",
                    path.original
                ));
                return Ok(None);
            };
            let verts =
                load_vertices(file, [scale.x, scale.y, scale.z]).map_err(|e| PlantError::Mesh {
                    robot: robot.to_string(),
                    link: link.to_string(),
                    message: e.to_string(),
                })?;
            let pts: Vec<Vector> = verts
                .iter()
                .map(|p| Vector::new(p[0], p[1], p[2]))
                .collect();
            let hull = SharedShape::convex_hull(&pts).ok_or_else(|| PlantError::Mesh {
                robot: robot.to_string(),
                link: link.to_string(),
                message: format!("{}: no convex hull (degenerate mesh)", file.display()),
            })?;
            // As the one child of a compound: a hull's world AABB is taken
            // over all its vertices every step (SO-101's 35 000 hull
            // vertices were 40 % of its run), a compound's is its local AABB
            // moved (a looser box, the same contacts and projections).
            (
                SharedShape::compound(vec![(Default::default(), hull)]),
                Isometry3::identity(),
            )
        }
    }))
}

/// A robot's collision shapes, per link, with their poses in the link
/// frame: loaded once (meshes read, hulls computed) when a scene compiles.
#[derive(Clone, Default)]
pub struct RobotShapes {
    /// Per URDF link (empty for a robot that touches nothing).
    pub links: Vec<Vec<(SharedShape, Isometry3<f64>)>>,
    /// Per URDF link: whether its colliders are grasp pads (the grasp
    /// metrics read their forces): the end-effector link, and any contact
    /// links given (a gripper's fingers).
    pub pad_links: Vec<bool>,
}

impl std::fmt::Debug for RobotShapes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let counts: Vec<usize> = self.links.iter().map(Vec::len).collect();
        f.debug_struct("RobotShapes")
            .field("shapes_per_link", &counts)
            .finish()
    }
}

impl RobotShapes {
    /// The shapes of `model`'s links for robot `name`, plus an extra box pad
    /// (full size, pose in the link frame) on the end-effector link. A robot
    /// that touches nothing (the master) gets none: its colliders' bounding
    /// boxes would still be refit by the broad phase every step, and they
    /// carry no mass (the URDF inertials give it). A mesh file that cannot
    /// be found is a warning (the link has no collider); one that cannot be
    /// used is an error.
    pub fn load(
        model: &RobotModel,
        name: &str,
        touches_world: bool,
        extra_pad: Option<(Vector3<f64>, Isometry3<f64>)>,
        warnings: &mut Vec<String>,
    ) -> Result<Self, PlantError> {
        if !touches_world {
            return Ok(Self::default());
        }
        let mut links = Vec::with_capacity(model.links.len());
        for (li, link) in model.links.iter().enumerate() {
            let mut shapes = Vec::new();
            for s in &link.collisions {
                if let Some((shape, fix)) = parry_shape(&s.kind, name, &link.name, warnings)? {
                    shapes.push((shape, s.link_from_shape * fix));
                }
            }
            if li == model.ee_link
                && let Some((size, pose)) = extra_pad
            {
                shapes.push((
                    SharedShape::cuboid(size.x / 2.0, size.y / 2.0, size.z / 2.0),
                    pose,
                ));
            }
            links.push(shapes);
        }
        let pad_links = (0..links.len()).map(|li| li == model.ee_link).collect();
        Ok(Self { links, pad_links })
    }

    /// Also counts the colliders of `links` (URDF link indices) as grasp
    /// pads.
    pub fn with_contact_links(mut self, links: &[usize]) -> Self {
        for &li in links {
            if let Some(p) = self.pad_links.get_mut(li) {
                *p = true;
            }
        }
        self
    }

    /// Whether link `li`'s colliders are grasp pads.
    pub fn is_pad(&self, li: usize) -> bool {
        self.pad_links.get(li).copied().unwrap_or(false)
    }
}

/// Options for building one robot.
#[derive(Debug, Clone)]
pub struct RobotBuild<'a> {
    /// Scene name of the robot.
    pub name: &'a str,
    /// The true model (from the URDF), base pose already set.
    pub model: &'a RobotModel,
    /// Initial joint positions.
    pub q0: &'a [f64],
    /// Its collision shapes ([`RobotShapes::load`]).
    pub shapes: &'a RobotShapes,
    /// Friction coefficient of its colliders.
    pub friction: f64,
}

impl PlantRobot {
    /// Inserts the robot into `world`.
    pub(crate) fn build(world: &mut PhysicsWorld, b: RobotBuild<'_>) -> Result<Self, PlantError> {
        let model = b.model;
        let n = model.dof();
        if b.q0.len() != n {
            return Err(PlantError::Field(FieldError::new(
                format!("robots.{}.q0", b.name),
                format!(
                    "has {} values but the arm has {n} joints ({})",
                    b.q0.len(),
                    model.joint_names().join(", ")
                ),
            )));
        }
        let mut fk = model.make_data();
        crate::model::kinematics::forward_kinematics(model, &mut fk, b.q0).map_err(|e| {
            PlantError::Field(FieldError::new(
                format!("robots.{}.q0", b.name),
                e.to_string(),
            ))
        })?;
        let base = world
            .bodies
            .insert(RigidBodyBuilder::fixed().pose(iso_to_pose(&model.world_from_base)));
        let mut bodies = Vec::with_capacity(n);
        for k in 0..n {
            let rb = RigidBodyBuilder::dynamic()
                .pose(iso_to_pose(&fk.world_from_body[k]))
                .additional_mass_properties(mass_properties(&model.bodies[k]))
                .linear_damping(0.0)
                .angular_damping(0.0)
                .can_sleep(false)
                .build();
            bodies.push(world.bodies.insert(rb));
        }
        let mut joints = Vec::with_capacity(n);
        for (k, joint) in model.joints.iter().enumerate() {
            let align = Isometry3::from_parts(Translation3::identity(), x_to(&joint.axis));
            let (mask, axis) = match joint.kind {
                JointKind::Revolute => (JointAxesMask::LOCKED_REVOLUTE_AXES, JointAxis::AngX),
                JointKind::Prismatic => (JointAxesMask::LOCKED_PRISMATIC_AXES, JointAxis::LinX),
            };
            let mut builder = GenericJointBuilder::new(mask)
                .local_frame1(iso_to_pose(&(joint.parent_from_joint * align)))
                .local_frame2(iso_to_pose(&align))
                .contacts_enabled(false);
            if joint.limits.lower.is_finite() && joint.limits.upper.is_finite() {
                builder = builder.limits(axis, [joint.limits.lower, joint.limits.upper]);
            }
            let parent = if k == 0 { base } else { bodies[k - 1] };
            let handle = world
                .multibody_joints
                .insert(parent, bodies[k], builder.build(), true)
                .ok_or_else(|| {
                    PlantError::Field(FieldError::new(
                        format!("robots.{}", b.name),
                        format!("rapier refused joint '{}'", joint.name),
                    ))
                })?;
            joints.push(handle);
        }
        // Initial joint positions, URDF damping and friction (rapier's default
        // 0.1 angular damping must not leak in), no self-contacts.
        if let Some(&first) = joints.first() {
            let (mb, _) = world
                .multibody_joints
                .get_mut(first)
                .expect("joint just inserted");
            mb.set_self_contacts_enabled(false);
            mb.damping_mut().fill(0.0);
            mb.frictions_mut().fill(0.0);
        }
        for (k, &h) in joints.iter().enumerate() {
            let (mb, link_id) = world
                .multibody_joints
                .get_mut(h)
                .expect("joint just inserted");
            let dof = mb.link(link_id).expect("link").assembly_id();
            mb.damping_mut()[dof] = model.joints[k].damping;
            mb.frictions_mut()[dof] = model.joints[k].friction;
            mb.link_mut(link_id)
                .expect("link")
                .joint
                .apply_displacement(&[b.q0[k]]);
        }
        if let Some(&first) = joints.first() {
            let (mb, _) = world
                .multibody_joints
                .get_mut(first)
                .expect("joint just inserted");
            mb.forward_kinematics(&world.bodies, true);
            mb.update_rigid_bodies(&mut world.bodies, true);
        }
        // Colliders carry no mass (density 0; the URDF inertials give it).
        let groups = robot_groups();
        let mut colliders = Vec::new();
        for (li, shapes) in b.shapes.links.iter().enumerate() {
            let link = &model.links[li];
            let body = link.body.map(|k| bodies[k]).unwrap_or(base);
            let is_pad = b.shapes.is_pad(li);
            for (shape, link_from_shape) in shapes {
                let collider = ColliderBuilder::new(shape.clone())
                    .position(iso_to_pose(&(link.body_from_link * link_from_shape)))
                    .density(0.0)
                    .friction(b.friction)
                    .collision_groups(groups)
                    .build();
                let handle = world
                    .colliders
                    .insert_with_parent(collider, body, &mut world.bodies);
                colliders.push(RobotCollider {
                    handle,
                    body,
                    link: li,
                    is_pad,
                });
            }
        }
        // Rapier merges the additional mass properties only when a step
        // processes the bodies; do it now so the centre of mass is right
        // from the first step (forces at points are applied about it).
        for &h in std::iter::once(&base).chain(&bodies) {
            world.bodies[h].recompute_mass_properties_from_colliders(&world.colliders);
        }
        if let Some(&first) = joints.first() {
            let (mb, _) = world
                .multibody_joints
                .get_mut(first)
                .expect("joint just inserted");
            mb.update_rigid_bodies(&mut world.bodies, true);
        }
        Ok(Self {
            name: b.name.to_string(),
            link_names: model.links.iter().map(|l| l.name.clone()).collect(),
            base,
            bodies,
            joints,
            joint_names: model.joints.iter().map(|j| j.name.clone()).collect(),
            kinds: model.joints.iter().map(|j| j.kind).collect(),
            axes: model.joints.iter().map(|j| j.axis).collect(),
            effort_limits: model.joints.iter().map(|j| j.limits.effort).collect(),
            colliders,
            clamp_counts: vec![0; n],
            joint_damping: model.joints.iter().map(|j| j.damping).collect(),
            contact_damping: vec![0.0; n],
            contact_damped: false,
        })
    }

    /// The rapier body that carries a URDF link of this robot.
    pub(crate) fn body_of(&self, link: &crate::model::Link) -> RigidBodyHandle {
        link.body.map(|k| self.bodies[k]).unwrap_or(self.base)
    }

    /// Degrees of freedom.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Joint positions and velocities into `q`, `qd`.
    pub(crate) fn read_state(&self, world: &PhysicsWorld, q: &mut [f64], qd: &mut [f64]) {
        for (k, &h) in self.joints.iter().enumerate() {
            let (mb, link_id) = world.multibody_joints.get(h).expect("robot joint");
            let link = mb.link(link_id).expect("robot link");
            let coords = link.joint.coords();
            q[k] = match self.kinds[k] {
                JointKind::Revolute => coords[3],
                JointKind::Prismatic => coords[0],
            };
            qd[k] = mb.joint_velocity(link)[0];
        }
    }

    /// The first joint whose position or velocity is not finite or whose
    /// speed exceeds 1e4 (rad or m)/s: (index, q, qdot).
    pub(crate) fn first_bad_joint(&self, world: &PhysicsWorld) -> Option<(usize, f64, f64)> {
        for (k, &h) in self.joints.iter().enumerate() {
            let (mb, link_id) = world.multibody_joints.get(h).expect("robot joint");
            let link = mb.link(link_id).expect("robot link");
            let c = link.joint.coords();
            let q = if self.kinds[k] == JointKind::Revolute {
                c[3]
            } else {
                c[0]
            };
            let qd = mb.joint_velocity(link)[0];
            if !q.is_finite() || !qd.is_finite() || qd.abs() > 1e4 {
                return Some((k, q, qd));
            }
        }
        None
    }

    /// Sets the joint velocities.
    pub(crate) fn set_velocities(&self, world: &mut PhysicsWorld, qd: &[f64]) {
        for (k, &h) in self.joints.iter().enumerate() {
            let (mb, link_id) = world.multibody_joints.get_mut(h).expect("robot joint");
            let dof = mb.link(link_id).expect("robot link").assembly_id();
            mb.generalized_velocity_mut()[dof] = qd[k];
        }
    }

    /// Applies `tau` (clamped to the effort limits, in place) as generalized
    /// forces: equal and opposite torques about the joint axis on the child
    /// and parent bodies (revolute), or equal and opposite forces at the
    /// child's centre of mass (prismatic). Returns how many joints clamped.
    pub(crate) fn apply_torques(&mut self, world: &mut PhysicsWorld, tau: &mut [f64]) -> usize {
        let mut clamped = 0;
        for k in 0..self.dof() {
            if let Some(limit) = self.effort_limits[k]
                && tau[k].abs() > limit
            {
                tau[k] = tau[k].clamp(-limit, limit);
                self.clamp_counts[k] += 1;
                clamped += 1;
            }
            self.apply_generalized_force(world, k, tau[k]);
        }
        clamped
    }

    /// Adds the generalized force `value` (N m or N) on joint `k`: equal
    /// and opposite torques about its axis on the child and parent bodies
    /// (revolute), or equal and opposite forces at the child's centre of
    /// mass (prismatic).
    pub(crate) fn apply_generalized_force(&self, world: &mut PhysicsWorld, k: usize, value: f64) {
        let child = self.bodies[k];
        let parent = if k == 0 {
            self.base
        } else {
            self.bodies[k - 1]
        };
        let (axis_world, com) = {
            let rb = &world.bodies[child];
            (
                rot_from_glam(rb.position().rotation) * self.axes[k],
                rb.center_of_mass(),
            )
        };
        let g = vec_to_glam(&(axis_world * value));
        match self.kinds[k] {
            JointKind::Revolute => {
                world.bodies[child].add_torque(g, false);
                world.bodies[parent].add_torque(-g, false);
            }
            JointKind::Prismatic => {
                world.bodies[child].add_force(g, false);
                world.bodies[parent].add_force_at_point(-g, com, false);
            }
        }
    }

    /// Clears the forces and torques of every body of the robot.
    pub(crate) fn reset_forces(&self, world: &mut PhysicsWorld) {
        for &h in std::iter::once(&self.base).chain(&self.bodies) {
            let rb = &mut world.bodies[h];
            rb.reset_forces(false);
            rb.reset_torques(false);
        }
    }
}

/// The index of joint `h`'s coordinate among its multibody's generalized
/// coordinates now (it moves when rapier fixes the root at the first step).
pub(crate) fn joint_dof(joints: &MultibodyJointSet, h: MultibodyJointHandle) -> usize {
    let (mb, link_id) = joints.get(h).expect("robot joint");
    mb.link(link_id).expect("robot link").assembly_id()
}

/// Linear velocity of a body's centre of mass, its angular velocity and the
/// centre of mass, world frame.
pub(crate) fn body_twist(
    world: &PhysicsWorld,
    h: RigidBodyHandle,
) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let rb = &world.bodies[h];
    (
        vec_from_glam(rb.linvel()),
        vec_from_glam(rb.angvel()),
        vec_from_glam(rb.center_of_mass()),
    )
}
