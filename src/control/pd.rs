//! The simple controllers: joint-space PD and task-space PD, both with the
//! model's gravity compensation. The task PD's force reaches the joints
//! through the Jacobian transpose, tau = J^T F + g(q).

use super::trajectory::Waypoints;
use crate::model::{RobotData, TaskSpace};

/// Joint PD: tau = kp (q_d - q) + kd (qd_d - qd) + g(q).
#[allow(clippy::too_many_arguments)] // the law's inputs, each used once
pub fn joint_pd(
    data: &RobotData,
    target: &Waypoints,
    kp: f64,
    kd: f64,
    t: f64,
    q: &[f64],
    qd: &[f64],
    scratch: &mut [Vec<f64>; 2],
    tau: &mut [f64],
) {
    let [qdes, qddes] = scratch;
    target.sample(t, qdes, qddes);
    for k in 0..q.len() {
        tau[k] = kp * (qdes[k] - q[k]) + kd * (qddes[k] - qd[k]) + data.gravity[k];
    }
}

/// Task PD: F = kp (x_d - x) + kd (xd_d - xd) on the task axes, tau = J^T F + g(q).
/// `x` and `xd` are the current task position and velocity.
#[allow(clippy::too_many_arguments)]
pub fn task_pd(
    data: &RobotData,
    task: &TaskSpace,
    target: &Waypoints,
    kp: f64,
    kd: f64,
    t: f64,
    x: &[f64],
    xd: &[f64],
    scratch: &mut [Vec<f64>; 2],
    tau: &mut [f64],
) {
    let [xdes, xddes] = scratch;
    target.sample(t, xdes, xddes);
    let n = tau.len();
    for (k, tk) in tau.iter_mut().enumerate().take(n) {
        let mut s = data.gravity[k];
        for (r, &row) in task.axes.rows().iter().enumerate() {
            let f = kp * (xdes[r] - x[r]) + kd * (xddes[r] - xd[r]);
            s += data.jacobian[(row, k)] * f;
        }
        *tk = s;
    }
}
