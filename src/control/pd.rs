//! The simple controllers: joint-space PD and task-space PD, both with the
//! model's gravity compensation. The task PD's force reaches the joints
//! through the Jacobian transpose, tau = J^T F + g(q).

use super::registry::{ControlContext, ControllerKind, ControllerModel, Table};
use super::trajectory::Waypoints;
use crate::field::FieldErrors;
use crate::model::{RobotData, TaskSpace};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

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

/// `control.kind = "none"`: no torques.
pub const NONE: ControllerKind = ControllerKind {
    name: "none",
    summary: "no torques at all",
    tables: &[Table::of::<BTreeMap<String, TargetSpec>>("targets")],
    compile: |ctx| compile(ctx, SimpleLaw::None),
};

/// `control.kind = "joint_pd"`: [`joint_pd`] on every robot's joint targets.
pub const JOINT_PD: ControllerKind = ControllerKind {
    name: "joint_pd",
    summary: "joint-space PD on the targets, with the model's gravity compensation",
    tables: &[
        Table::of::<JointPdSpec>("joint_pd"),
        Table::of::<BTreeMap<String, TargetSpec>>("targets"),
    ],
    compile: |ctx| {
        let g: JointPdSpec = ctx.table("joint_pd")?;
        compile(ctx, SimpleLaw::JointPd { kp: g.kp, kd: g.kd })
    },
};

/// `control.kind = "task_pd"` (the default): [`task_pd`] on every robot's
/// task targets.
pub const TASK_PD: ControllerKind = ControllerKind {
    name: "task_pd",
    summary: "task-space PD, tau = J^T F + g(q), on the targets",
    tables: &[
        Table::of::<TaskPdSpec>("task_pd"),
        Table::of::<BTreeMap<String, TargetSpec>>("targets"),
    ],
    compile: |ctx| {
        let g: TaskPdSpec = ctx.table("task_pd")?;
        compile(ctx, SimpleLaw::TaskPd { kp: g.kp, kd: g.kd })
    },
};

/// The robots' targets (`[control.targets.<robot>]`; robots without one
/// hold their initial pose) and the controller model of `law`.
fn compile(
    ctx: &ControlContext<'_>,
    law: SimpleLaw,
) -> Result<Box<dyn ControllerModel>, FieldErrors> {
    let specs: BTreeMap<String, TargetSpec> = ctx.table("targets")?;
    let mut errors = FieldErrors::default();
    let word = |s: TargetSpace| match s {
        TargetSpace::Joint => "joint",
        TargetSpace::Task => "task",
    };
    let mut targets = Vec::with_capacity(ctx.robots.len());
    for r in ctx.robots {
        let (hold, dim) = match law {
            SimpleLaw::JointPd { .. } => (Waypoints::hold(&r.q0), r.q0.len()),
            _ => (Waypoints::hold(&r.x0), r.x0.len()),
        };
        let Some(t) = specs.get(&r.name) else {
            targets.push(hold);
            continue;
        };
        let field = format!("targets.{}", r.name);
        let wanted = match law {
            SimpleLaw::JointPd { .. } => TargetSpace::Joint,
            SimpleLaw::TaskPd { .. } => TargetSpace::Task,
            SimpleLaw::None => t.space,
        };
        if t.space != wanted {
            errors.add(ctx.error(
                &format!("{field}.space"),
                format!(
                    "is \"{}\" but control.kind = \"{}\" follows \"{}\" targets; give {} waypoints or change control.kind",
                    word(t.space),
                    ctx.kind.name,
                    word(wanted),
                    word(wanted)
                ),
            ));
            continue;
        }
        match Waypoints::new(&t.waypoints, dim) {
            Ok(w) => targets.push(w),
            Err(m) => errors.add(ctx.error(&format!("{field}.waypoints"), m)),
        }
    }
    for name in specs.keys() {
        if !ctx.robots.iter().any(|r| &r.name == name) {
            errors.add(ctx.error(
                &format!("targets.{name}"),
                format!("no robot named '{name}'"),
            ));
        }
    }
    errors
        .into_result(Box::new(SimpleController::new(ctx.kind.name, law, targets))
            as Box<dyn ControllerModel>)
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

    fn control(
        &mut self,
        input: &super::ControlInput<'_>,
        output: &mut super::ControlOutput<'_>,
    ) -> Result<(), super::ControlError> {
        let t = input.t_s;
        if self.targets.len() != input.robots.len() {
            return Err(super::ControlError::Failed(format!(
                "{} targets for {} robots",
                self.targets.len(),
                input.robots.len()
            )));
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

fn default_joint_kp() -> f64 {
    50.0
}
fn default_joint_kd() -> f64 {
    5.0
}
fn default_task_kp() -> f64 {
    2000.0
}
fn default_task_kd() -> f64 {
    60.0
}

/// `[control.joint_pd]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct JointPdSpec {
    /// Stiffness, N m/rad (or N/m).
    #[serde(default = "default_joint_kp")]
    pub kp: f64,
    /// Damping, N m s/rad (or N s/m).
    #[serde(default = "default_joint_kd")]
    pub kd: f64,
}

impl Default for JointPdSpec {
    fn default() -> Self {
        Self {
            kp: default_joint_kp(),
            kd: default_joint_kd(),
        }
    }
}

/// `[control.task_pd]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TaskPdSpec {
    /// Stiffness, N/m.
    #[serde(default = "default_task_kp")]
    pub kp: f64,
    /// Damping, N s/m.
    #[serde(default = "default_task_kd")]
    pub kd: f64,
}

impl Default for TaskPdSpec {
    fn default() -> Self {
        Self {
            kp: default_task_kp(),
            kd: default_task_kd(),
        }
    }
}

/// The space a target's values live in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TargetSpace {
    /// One value per task axis of the robot (m, or rad for rx ry rz).
    Task,
    /// One value per joint (rad or m).
    Joint,
}

/// `[control.targets.<robot>]`: waypoints `[t_s, v1, v2, ...]` joined by
/// smooth (C1) segments and held after the last one.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSpec {
    /// `task` (for task_pd) or `joint` (for joint_pd).
    pub space: TargetSpace,
    /// Waypoints, time-ordered.
    pub waypoints: Vec<Vec<f64>>,
}
