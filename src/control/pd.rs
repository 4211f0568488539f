//! The simple controllers: joint-space PD and task-space PD, both with the
//! model's gravity compensation. The task PD's force reaches the joints
//! through the Jacobian transpose, tau = J^T F + g(q).

use super::ControllerModel;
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

/// Which of the simple laws, with its gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimpleLaw {
    /// Zero torque.
    None,
    /// [`joint_pd`]: N m/rad (N/m) and N m s/rad (N s/m).
    JointPd {
        /// Stiffness.
        kp: f64,
        /// Damping.
        kd: f64,
    },
    /// [`task_pd`]: N/m and N s/m.
    TaskPd {
        /// Stiffness.
        kp: f64,
        /// Damping.
        kd: f64,
    },
}

impl ControllerModel for SimpleController {
    fn instantiate(&self) -> Box<dyn super::Controller> {
        Box::new(self.clone())
    }
}

/// `none`, `joint_pd` or `task_pd` on every robot, each following its own
/// target (joint waypoints for the joint PD, task waypoints otherwise).
#[derive(Debug, Clone)]
pub struct SimpleController {
    name: String,
    law: SimpleLaw,
    targets: Vec<Waypoints>,
    scratch: Vec<[Vec<f64>; 2]>,
}

impl SimpleController {
    /// The law `name`d as in the scene, one target per robot (scene order).
    pub fn new(name: &str, law: SimpleLaw, targets: Vec<Waypoints>) -> Self {
        let scratch = targets
            .iter()
            .map(|t| [vec![0.0; t.dim()], vec![0.0; t.dim()]])
            .collect();
        Self {
            name: name.to_string(),
            law,
            targets,
            scratch,
        }
    }
}

impl super::Controller for SimpleController {
    fn name(&self) -> &str {
        &self.name
    }

    fn needs_task_dynamics(&self) -> bool {
        false
    }

    fn reads_channel(&self) -> bool {
        false
    }

    fn control(
        &mut self,
        input: &super::ControlInput<'_>,
        output: &mut super::ControlOutput<'_>,
    ) -> Result<(), super::ControlError> {
        let t = input.t_s;
        if self.targets.len() != input.robots.len() {
            return Err(super::ControlError::RobotCount {
                expected: self.targets.len(),
                given: input.robots.len(),
            });
        }
        for (i, r) in input.robots.iter().enumerate() {
            let tau = &mut output.torques[i];
            let (target, scratch) = (&self.targets[i], &mut self.scratch[i]);
            match self.law {
                SimpleLaw::None => tau.iter_mut().for_each(|x| *x = 0.0),
                SimpleLaw::JointPd { kp, kd } => {
                    joint_pd(r.data, target, kp, kd, t, r.q, r.qd, scratch, tau)
                }
                SimpleLaw::TaskPd { kp, kd } => {
                    task_pd(r.data, r.task, target, kp, kd, t, r.x, r.xd, scratch, tau)
                }
            }
        }
        Ok(())
    }
}
