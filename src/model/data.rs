//! [`RobotData`]: every intermediate of the kernels, allocated once per model.

use super::RobotModel;
use super::spatial::{InertiaMatrix, SpatialVec};
use nalgebra::{DMatrix, DVector, Isometry3};

/// Work space and results of the kernels for one [`RobotModel`].
///
/// Create with [`RobotModel::make_data`]; the kernels overwrite the fields they
/// compute (documented on each kernel) and allocate nothing.
#[derive(Debug, Clone)]
pub struct RobotData {
    /// Pose of every body in the world (forward kinematics).
    pub world_from_body: Vec<Isometry3<f64>>,
    /// Pose of the end-effector link frame in the world (set by
    /// `forward_kinematics`, `jacobian`, `jacobian_dot` and `compute_all`;
    /// the other dynamics kernels leave it as it was).
    pub world_from_ee: Isometry3<f64>,
    /// Joint motion subspace S_k (world axes, world origin), `[ang; lin]`.
    pub motion_subspace: Vec<SpatialVec>,
    /// Body spatial inertia in world axes at the world origin.
    pub body_inertia_world: Vec<InertiaMatrix>,
    /// Body spatial velocity (world axes, world origin).
    pub body_velocity: Vec<SpatialVec>,
    /// d/dt S_k = v_k xm S_k.
    pub motion_subspace_dot: Vec<SpatialVec>,
    /// Composite inertia of the subtree from body k to the end, world.
    pub composite_inertia: Vec<InertiaMatrix>,
    /// End-effector geometric Jacobian, 6 x n, linear rows then angular.
    pub jacobian: DMatrix<f64>,
    /// Its time derivative, 6 x n.
    pub jacobian_dot: DMatrix<f64>,
    /// Jdot * qdot: end-effector acceleration at qddot = 0, `[lin; ang]`.
    pub jdot_qdot: nalgebra::Vector6<f64>,
    /// Joint-space mass matrix M(q), n x n.
    pub mass_matrix: DMatrix<f64>,
    /// Christoffel-consistent Coriolis matrix C(q, qdot), n x n.
    pub coriolis: DMatrix<f64>,
    /// Gravity torques g(q), n.
    pub gravity: DVector<f64>,
    /// C(q, qdot) qdot + g(q), n.
    pub bias: DVector<f64>,
    /// Output of inverse dynamics, n.
    pub tau: DVector<f64>,
    // scratch
    pub(crate) force: Vec<SpatialVec>,
    /// d/dt of the composite inertias (Coriolis matrix).
    pub(crate) composite_inertia_dot: Vec<InertiaMatrix>,
    /// Sum over the subtree of I_b v_b (Coriolis matrix).
    pub(crate) composite_momentum: Vec<SpatialVec>,
    /// Per column of C: Ic_j Sdot_j + Bc_j S_j.
    pub(crate) coriolis_f: Vec<SpatialVec>,
    /// Per row of C below the diagonal: (Ic_j S_j, Bc_j^T S_j).
    pub(crate) coriolis_g: Vec<(SpatialVec, SpatialVec)>,
}

impl RobotData {
    /// Allocates data for `model`.
    pub fn new(model: &RobotModel) -> Self {
        let n = model.dof();
        Self {
            world_from_body: vec![Isometry3::identity(); n],
            world_from_ee: Isometry3::identity(),
            motion_subspace: vec![SpatialVec::zeros(); n],
            body_inertia_world: vec![InertiaMatrix::zero(); n],
            body_velocity: vec![SpatialVec::zeros(); n],
            motion_subspace_dot: vec![SpatialVec::zeros(); n],
            composite_inertia: vec![InertiaMatrix::zero(); n],
            jacobian: DMatrix::zeros(6, n),
            jacobian_dot: DMatrix::zeros(6, n),
            jdot_qdot: nalgebra::Vector6::zeros(),
            mass_matrix: DMatrix::zeros(n, n),
            coriolis: DMatrix::zeros(n, n),
            gravity: DVector::zeros(n),
            bias: DVector::zeros(n),
            tau: DVector::zeros(n),
            force: vec![SpatialVec::zeros(); n],
            composite_inertia_dot: vec![InertiaMatrix::zero(); n],
            composite_momentum: vec![SpatialVec::zeros(); n],
            coriolis_f: vec![SpatialVec::zeros(); n],
            coriolis_g: vec![(SpatialVec::zeros(), SpatialVec::zeros()); n],
        }
    }
}
