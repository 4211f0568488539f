//! The controller-side robot model: a URDF serial chain and its rigid-body
//! dynamics. Never touches the physics engine.
//!
//! [`RobotModel`] is constant (tree, axes, inertias, limits); [`RobotData`]
//! holds every intermediate and is reused so the kernels allocate nothing
//! (the Model/Data split of MuJoCo and Pinocchio). Conventions:
//!
//! - joint-space dynamics `tau = M(q) qddot + C(q, qdot) qdot + g(q)`;
//! - spatial vectors are `[angular; linear]`, expressed in world axes at the
//!   world origin (Featherstone's absolute-coordinate formulation);
//! - the end-effector Jacobian is 6 x n with linear rows first, then angular,
//!   world axes, at the end-effector origin ("local world aligned").

mod data;
pub mod dynamics;
mod error;
pub mod ik;
pub mod kinematics;
mod perturb;
pub mod spatial;
pub mod task_space;
mod urdf;

pub use data::RobotData;
pub use error::{KernelError, ModelError};
pub use perturb::MassPerturbation;
pub use spatial::{SpatialInertia, pose_from_xyz_rpy};
pub use task_space::{TaskAxes, TaskSpace};
pub use urdf::{MeshPath, Shape, ShapeKind, resolve_mesh_path};

use nalgebra::{Isometry3, Vector3};
use std::path::PathBuf;

/// Default gravity, m/s^2, world frame (z up).
pub const DEFAULT_GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// Kind of a movable joint of the chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, rad (URDF `revolute` or `continuous`).
    Revolute,
    /// Translation along the axis, m.
    Prismatic,
}

/// Joint limits as read from `<limit>`; absent limits are infinite / `None`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limit (rad or m), `-inf` if none.
    pub lower: f64,
    /// Upper position limit (rad or m), `+inf` if none.
    pub upper: f64,
    /// Effort limit (N m or N), `None` if the URDF gives none.
    pub effort: Option<f64>,
    /// Velocity limit (rad/s or m/s), `None` if the URDF gives none.
    pub velocity: Option<f64>,
}

/// One movable joint of the serial chain (fixed joints are merged away).
#[derive(Debug, Clone)]
pub struct Joint {
    /// URDF joint name.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// URDF `continuous` (revolute without position limits).
    pub continuous: bool,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Placement of the joint frame (at q = 0) in the previous body's frame
    /// (the world-fixed base frame for the first joint); folds in every fixed
    /// joint between the two.
    pub parent_from_joint: Isometry3<f64>,
    /// Limits from `<limit>`.
    pub limits: JointLimits,
    /// Viscous damping from `<dynamics>`, N m s/rad or N s/m (0 if absent).
    pub damping: f64,
    /// Coulomb friction from `<dynamics>`, N m or N (0 if absent).
    pub friction: f64,
    /// The axis in the previous body's frame (constant).
    pub(crate) axis_in_parent: Vector3<f64>,
    /// parent_from_joint's rotation times the pure quaternion (0, axis): the
    /// rotation of the body is then cos(q/2) R_pj + sin(q/2) this (FK).
    pub(crate) parent_rot_axis: nalgebra::Quaternion<f64>,
}

/// One URDF link: its own inertia and where it sits on the chain.
#[derive(Debug, Clone)]
pub struct Link {
    /// URDF link name.
    pub name: String,
    /// Inertia in the link frame (zero for links without `<inertial>`).
    pub inertia: SpatialInertia,
    /// Body (index of the chain joint that carries it), `None` for links
    /// rigidly fixed to the base.
    pub body: Option<usize>,
    /// Placement of the link frame in its body frame (or the base frame).
    pub body_from_link: Isometry3<f64>,
    /// `<collision>` shapes in the link frame.
    pub collisions: Vec<Shape>,
    /// `<visual>` shapes in the link frame.
    pub visuals: Vec<Shape>,
}

/// A URDF serial chain from the root link to a chosen end-effector link,
/// ready for the dynamics kernels. Constant once built.
#[derive(Debug, Clone)]
pub struct RobotModel {
    /// `<robot name>`.
    pub name: String,
    /// The URDF file this came from (for error messages).
    pub urdf_path: PathBuf,
    /// Movable joints of the chain, root to end effector.
    pub joints: Vec<Joint>,
    /// Lumped inertia of every body (chain link plus everything rigidly
    /// attached to it), in that body's frame.
    pub bodies: Vec<SpatialInertia>,
    /// Every URDF link, in URDF order.
    pub links: Vec<Link>,
    /// Index into `links` of the end-effector link.
    pub ee_link: usize,
    /// Pose of the base (root link) frame in the world.
    pub world_from_base: Isometry3<f64>,
    /// Gravity, m/s^2, world frame.
    pub gravity: Vector3<f64>,
    /// Non-fatal findings of the loader (missing meshes, joints held fixed...).
    pub warnings: Vec<String>,
}

impl RobotModel {
    /// Loads a URDF file and builds the chain to `ee_link` (or, if `None`, to
    /// the last link before the gripper: down the one moving branch,
    /// stopping before links named like fingers or where moving branches
    /// split, then along a single fixed child such as `tool0`).
    pub fn from_urdf_file(
        path: impl Into<PathBuf>,
        ee_link: Option<&str>,
    ) -> Result<Self, ModelError> {
        let path = path.into();
        let text = std::fs::read_to_string(&path).map_err(|source| ModelError::Io {
            file: path.clone(),
            source,
        })?;
        urdf::build(&text, &path, ee_link)
    }

    /// Builds from URDF text; `path` is used to resolve relative mesh paths
    /// and to name the source in errors.
    pub fn from_urdf_str(
        text: &str,
        path: impl Into<PathBuf>,
        ee_link: Option<&str>,
    ) -> Result<Self, ModelError> {
        urdf::build(text, &path.into(), ee_link)
    }

    /// Number of degrees of freedom (movable chain joints).
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Joint names in chain order.
    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }

    /// Name of the end-effector link.
    pub fn ee_link_name(&self) -> &str {
        &self.links[self.ee_link].name
    }

    /// Index of a link by name.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Total mass of the moving bodies plus the base, kg.
    pub fn total_mass(&self) -> f64 {
        self.links.iter().map(|l| l.inertia.mass).sum()
    }

    /// Sets gravity (m/s^2, world frame).
    pub fn set_gravity(&mut self, gravity: Vector3<f64>) {
        self.gravity = gravity;
    }

    /// Sets the pose of the base in the world.
    pub fn set_base_pose(&mut self, world_from_base: Isometry3<f64>) {
        self.world_from_base = world_from_base;
    }

    /// A fresh [`RobotData`] sized for this model.
    pub fn make_data(&self) -> RobotData {
        RobotData::new(self)
    }

    /// Recomputes the lumped body inertias from the link inertias (after a
    /// change to any link's inertia).
    pub(crate) fn relump_bodies(&mut self) {
        self.bodies = urdf::lump_bodies(&self.links, self.joints.len());
    }

    /// Checks a state vector's length against the DOF.
    pub(crate) fn check_len(&self, what: &'static str, len: usize) -> Result<(), KernelError> {
        if len == self.dof() {
            Ok(())
        } else {
            Err(KernelError::Dimension {
                what,
                got: len,
                expected: self.dof(),
            })
        }
    }
}
