//! The actuation stage between every controller and the plant: the torque
//! a joint receives is the command through the drive's bandwidth (a
//! first-order lag), rounded to its step; a haptic master's motors push
//! its end effector with at most `max_task_force_n` beyond the model's
//! gravity compensation (its gravity carried apart, as a device's
//! counterweights and driver do). The plant then clamps to the URDF's
//! effort limits. `ideal` actuation is no stage: the command is applied.

use crate::model::RobotData;
use crate::sensing::{lowpass_factor, quantize};

/// A robot's actuators, compiled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorModel {
    /// Torque bandwidth, Hz (0: none).
    pub bandwidth_hz: f64,
    /// Torque step, N m or N (0: continuous).
    pub resolution: f64,
    /// The end effector's largest force beyond gravity, N (0: none).
    pub max_task_force_n: f64,
}

impl ActuatorModel {
    /// The command applied as it is.
    pub fn ideal() -> Self {
        Self {
            bandwidth_hz: 0.0,
            resolution: 0.0,
            max_task_force_n: 0.0,
        }
    }

    /// Whether the command is applied as it is.
    pub fn is_ideal(&self) -> bool {
        *self == Self::ideal()
    }
}

/// A robot's actuators in a run: the lag's state.
#[derive(Debug, Clone)]
pub struct Actuators {
    model: ActuatorModel,
    alpha: f64,
    state: Vec<f64>,
    started: bool,
}

impl Actuators {
    /// The actuators of `model` on `n` joints, stepped every `h` s.
    pub fn new(model: &ActuatorModel, n: usize, h: f64) -> Self {
        Self {
            model: *model,
            alpha: lowpass_factor(model.bandwidth_hz, h),
            state: vec![0.0; n],
            started: false,
        }
    }

    /// The torques the joints receive this step for the `command`, into
    /// `applied`; `kernels` (the controller model's J and g at the last
    /// update) bound the task force when the model has a limit.
    pub fn apply(&mut self, command: &[f64], kernels: &RobotData, applied: &mut [f64]) {
        let m = &self.model;
        for (j, (&c, s)) in command.iter().zip(self.state.iter_mut()).enumerate() {
            if self.started {
                *s += self.alpha * (c - *s);
            } else {
                *s = c;
            }
            applied[j] = *s;
        }
        self.started = true;
        if m.max_task_force_n > 0.0 {
            limit_task_force(kernels, m.max_task_force_n, applied);
        }
        if m.resolution > 0.0 {
            for t in applied.iter_mut() {
                *t = quantize(*t, m.resolution);
            }
        }
    }
}

/// Scales tau - g so that the linear force it makes at the end effector,
/// F = (J_v J_v^T)^-1 J_v (tau - g), has at most `max_n`: the motors'
/// limit, gravity apart.
fn limit_task_force(kernels: &RobotData, max_n: f64, tau: &mut [f64]) {
    let n = tau.len();
    let j = &kernels.jacobian;
    // b = J_v (tau - g), A = J_v J_v^T (3 x 3).
    let mut a = nalgebra::Matrix3::<f64>::zeros();
    let mut b = nalgebra::Vector3::<f64>::zeros();
    for r in 0..3 {
        for k in 0..n {
            b[r] += j[(r, k)] * (tau[k] - kernels.gravity[k]);
        }
        for c in 0..3 {
            a[(r, c)] = (0..n).map(|k| j[(r, k)] * j[(c, k)]).sum();
        }
    }
    // A is singular for an arm that moves in a plane: its least-squares
    // force lies in the plane it spans.
    let eps = 1e-12 * a.trace().max(f64::MIN_POSITIVE);
    let Some(inv) = (a + nalgebra::Matrix3::identity() * eps).try_inverse() else {
        return;
    };
    let norm = (inv * b).norm();
    if norm > max_n {
        let scale = max_n / norm;
        for k in 0..n {
            tau[k] = kernels.gravity[k] + (tau[k] - kernels.gravity[k]) * scale;
        }
    }
}
