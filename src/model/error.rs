//! Typed errors of the robot model: URDF loading and the numerical kernels.

use std::path::PathBuf;

/// Why a URDF could not become a [`crate::model::RobotModel`].
///
/// Every variant names the file, so a one-line `Display` is enough for the CLI.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// The file could not be read at all.
    #[error("{file}: cannot read URDF: {source}")]
    Io {
        /// URDF path.
        file: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The XML is malformed or does not follow the URDF schema.
    #[error("{file}: malformed URDF: {message}")]
    Parse {
        /// URDF path.
        file: PathBuf,
        /// What the XML parser reported (first line only).
        message: String,
    },
    /// The kinematic tree is not a tree (missing link, cycle, several roots...).
    #[error("{file}: {message}")]
    Tree {
        /// URDF path.
        file: PathBuf,
        /// What is wrong, naming the joints and links involved.
        message: String,
    },
    /// A joint type this release does not simulate.
    #[error(
        "{file}: joint '{joint}' is of type {kind}, which coteleop does not support (use revolute, continuous, prismatic or fixed)"
    )]
    UnsupportedJoint {
        /// URDF path.
        file: PathBuf,
        /// Joint name.
        joint: String,
        /// `floating`, `planar` or `spherical`.
        kind: String,
    },
    /// A joint value that makes no sense (zero axis, NaN origin...).
    #[error("{file}: joint '{joint}': {message}")]
    BadJoint {
        /// URDF path.
        file: PathBuf,
        /// Joint name.
        joint: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// An `<inertial>` that is not physical.
    #[error("{file}: link '{link}': {message}")]
    BadInertial {
        /// URDF path.
        file: PathBuf,
        /// Link name.
        link: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// A `<collision>` or `<visual>` geometry that is not physical.
    #[error("{file}: link '{link}': {message}")]
    BadGeometry {
        /// URDF path.
        file: PathBuf,
        /// Link name.
        link: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// The requested end-effector link does not exist.
    #[error("{file}: no link named '{link}' to use as end effector (links: {known})")]
    UnknownLink {
        /// URDF path.
        file: PathBuf,
        /// The name asked for.
        link: String,
        /// Comma-separated list of the links that exist.
        known: String,
    },
    /// A mass perturbation that would make a mass negative or is not finite.
    #[error("{file}: bad mass perturbation: {message}")]
    BadPerturbation {
        /// URDF path.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// Why a kernel could not produce a trustworthy result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum KernelError {
    /// A state vector of the wrong length.
    #[error("{what} has {got} values but the model has {expected} joints")]
    Dimension {
        /// Which input (`q`, `qdot`, ...).
        what: &'static str,
        /// Its length.
        got: usize,
        /// The model's DOF.
        expected: usize,
    },
    /// The task-space Jacobian is (close to) singular: its condition number
    /// exceeds the configured bound, so M_x, C_x, G_x would be garbage.
    #[error(
        "task Jacobian is near a singularity: condition number {condition_number:.3e} exceeds {limit:.3e}"
    )]
    Singular {
        /// sigma_max / sigma_min of the task Jacobian (infinite if rank-deficient).
        condition_number: f64,
        /// The bound that was exceeded.
        limit: f64,
    },
    /// The joint-space mass matrix is not positive definite (massless chain end).
    #[error("joint-space mass matrix is not positive definite (a joint moves no mass)")]
    MassMatrixNotPositiveDefinite,
    /// More task axes than joints.
    #[error("{axes} task axes but only {dof} joints: the task space would be over-determined")]
    TooManyTaskAxes {
        /// Number of task axes.
        axes: usize,
        /// Number of joints.
        dof: usize,
    },
    /// A task axis specification that cannot be parsed.
    #[error("bad task axes '{spec}': {message}")]
    BadTaskAxes {
        /// What the user wrote.
        spec: String,
        /// What is wrong.
        message: String,
    },
}
