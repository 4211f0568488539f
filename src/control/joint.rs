//! From a task force to joint torques: tau = J^T U through the Jacobian
//! transpose and, on a redundant arm, a self-motion controller in the null
//! space that does not disturb the task. Every teleoperation kind uses it;
//! a researcher's controller can too.

use super::RobotState;
use super::ensure_len;
use nalgebra::{DMatrix, DVector};

/// What the self-motion of a redundant arm holds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum NullSpaceHold {
    /// The initial joint positions q0.
    #[default]
    Posture,
    /// The end effector's initial orientation (and weakly q0).
    Orientation,
}

/// tau = J^T U + (I - J^T Jbar^T) tau_0 with
/// tau_0 = g + M (-(r/2)^2 (q - q0) - r qd): the task force through the
/// Jacobian transpose and, on redundant arms, a self-motion controller that
/// does not disturb the task (Jbar is the dynamically consistent inverse,
/// so the null-space torque produces no task acceleration). tau_0 carries
/// the part of gravity the task force G_x = Jbar^T g leaves out and holds
/// the posture q0 critically damped at rate r (1/s); scaling by M keeps it
/// stable at the step on light and heavy joints alike. Holding the
/// orientation instead, tau_0 adds J_w^T K e_R (K = (r/2)^2 times the
/// tool's rotational inertia, e_R the rotation vector from the end
/// effector's orientation to its first) and keeps a hundredth of the
/// posture pull.
pub fn task_to_joint(
    robot: &RobotState<'_>,
    u: &DVector<f64>,
    rate_per_s: f64,
    hold: NullSpaceHold,
    tau: &mut [f64],
    work: &mut NullSpaceWork,
) {
    let j = &robot.task.jacobian;
    let n = tau.len();
    // tau = J^T U, written in place.
    nalgebra::DVectorViewMut::from_slice(tau, n).gemv_tr(1.0, j, u, 0.0);
    if n > j.nrows() {
        let m = j.nrows();
        let w = work;
        ensure_len(&mut w.acc, n);
        ensure_len(&mut w.t0, n);
        ensure_len(&mut w.task, m);
        ensure_len(&mut w.correction, n);
        if w.jacobian_t.shape() != (n, m) {
            w.jacobian_t = DMatrix::zeros(n, m);
            w.inverse_t = DMatrix::zeros(m, n);
        }
        let k = 0.25 * rate_per_s * rate_per_s;
        let orientation = hold == NullSpaceHold::Orientation;
        // Holding the orientation, a posture pull of any strength fights it
        // on a 6-DOF arm (the heavy shoulder outweighs the tool): a
        // hundredth keeps a 7th joint from wandering.
        let k_posture = if orientation { 0.01 * k } else { k };
        for i in 0..n {
            w.acc[i] = -k_posture * (robot.q[i] - robot.q0[i]) - rate_per_s * robot.qd[i];
        }
        // t0 = M acc + g.
        w.t0.gemv(1.0, &robot.data.mass_matrix, &w.acc, 0.0);
        w.t0 += &robot.data.gravity;
        if orientation {
            // A torque J_w^T K e_R, not an acceleration: projected, it turns
            // the tool through J_w N M^-1 J_w^T, positive semi-definite (an
            // M-scaled acceleration is not). K = k Lambda_w, the tool's
            // rotational inertia (J_w D^-1 J_w^T)^-1 with D the diagonal of
            // M, so the tool turns back at about k whatever the arm's size.
            let now = robot.data.world_from_ee.rotation;
            let first = *w.rotation0.get_or_insert(now);
            let e = (first * now.inverse()).scaled_axis();
            let jac = &robot.data.jacobian;
            let column = |i: usize| nalgebra::Vector3::new(jac[(3, i)], jac[(4, i)], jac[(5, i)]);
            let mut mobility = nalgebra::Matrix3::zeros();
            for i in 0..n {
                let c = column(i);
                mobility += c * c.transpose() / robot.data.mass_matrix[(i, i)];
            }
            let eps = 1e-6 * mobility.trace().max(f64::MIN_POSITIVE);
            if let Some(inertia) = (mobility + nalgebra::Matrix3::identity() * eps).try_inverse() {
                let f = inertia * e * k;
                for i in 0..n {
                    w.t0[i] += column(i).dot(&f);
                }
            }
        }
        // (I - J^T Jbar^T) tau_0, through the same products as the
        // transposes written out.
        robot.task.jacobian_inverse.transpose_to(&mut w.inverse_t);
        w.task.gemv(1.0, &w.inverse_t, &w.t0, 0.0);
        j.transpose_to(&mut w.jacobian_t);
        w.correction.gemv(1.0, &w.jacobian_t, &w.task, 0.0);
        for i in 0..n {
            tau[i] += w.t0[i] - w.correction[i];
        }
    }
}

impl NullSpaceWork {
    /// Buffers whose held orientation (`NullSpaceHold::Orientation`) is
    /// `first` instead of the end effector's at the first call.
    pub fn holding(first: nalgebra::UnitQuaternion<f64>) -> Self {
        Self {
            rotation0: Some(first),
            ..Default::default()
        }
    }
}

/// Buffers of [`task_to_joint`], sized at the first call on a redundant arm.
#[derive(Debug, Clone, Default)]
pub struct NullSpaceWork {
    /// The end effector's orientation at the first call (held by
    /// `NullSpaceHold::Orientation`).
    rotation0: Option<nalgebra::UnitQuaternion<f64>>,
    acc: DVector<f64>,
    t0: DVector<f64>,
    task: DVector<f64>,
    correction: DVector<f64>,
    jacobian_t: DMatrix<f64>,
    inverse_t: DMatrix<f64>,
}
