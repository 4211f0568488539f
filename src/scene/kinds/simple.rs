//! The simple kinds: `none`, `joint_pd` and `task_pd` on every robot's
//! waypoint targets (`[control.targets.<robot>]`).

use super::{ControllerKind, KindContext, Table};
use crate::control::ControllerModel;
use crate::control::pd::{SimpleController, SimpleLaw};
use crate::control::trajectory::Waypoints;
use crate::field::FieldErrors;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// `control.kind = "none"`: no torques.
pub const NONE: ControllerKind = ControllerKind {
    name: "none",
    summary: "no torques at all",
    tables: &[Table::of::<BTreeMap<String, TargetSpec>>("targets")],
    compile: |ctx| compile(ctx, SimpleLaw::None),
};

/// `control.kind = "joint_pd"`: [`crate::control::pd::joint_pd`] on every robot's joint targets.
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

/// `control.kind = "task_pd"` (the default): [`crate::control::pd::task_pd`] on every robot's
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
fn compile(ctx: &KindContext<'_>, law: SimpleLaw) -> Result<Box<dyn ControllerModel>, FieldErrors> {
    let specs: BTreeMap<String, TargetSpec> = ctx.table("targets")?;
    let mut errors = FieldErrors::default();
    let word = |s: TargetSpace| match s {
        TargetSpace::Joint => "joint",
        TargetSpace::Task => "task",
    };
    let mut targets = Vec::with_capacity(ctx.control.robots.len());
    for r in ctx.control.robots {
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
            Err(m) => errors.add(ctx.error(&format!("{field}.waypoints"), m.to_string())),
        }
    }
    for name in specs.keys() {
        if !ctx.control.robots.iter().any(|r| &r.name == name) {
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
