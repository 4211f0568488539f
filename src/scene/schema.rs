//! The scene file schema (TOML). Every table denies unknown keys; units are
//! in the names (`_s`, `_m`, `_kg`, `_n_per_m`...) where they are not obvious.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A whole scene.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Integration and global settings.
    pub sim: Sim,
    /// Robots by name (iterated in name order, so runs are reproducible).
    pub robots: BTreeMap<String, RobotSpec>,
    /// The compliant object, if any.
    #[serde(default)]
    pub sponge: Option<SpongeSpec>,
    /// Free rigid boxes by name.
    #[serde(default)]
    pub objects: BTreeMap<String, ObjectSpec>,
    /// Controllers.
    #[serde(default)]
    pub control: ControlSpec,
    /// Recording.
    #[serde(default)]
    pub record: RecordSpec,
    /// Metric settings.
    #[serde(default)]
    pub metrics: MetricsSpec,
}

fn default_dt() -> f64 {
    0.001
}
fn default_substeps() -> usize {
    4
}
fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}
fn yes() -> bool {
    true
}
fn default_friction() -> f64 {
    0.8
}

/// `[sim]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Sim {
    /// Step, s (default 0.001).
    #[serde(default = "default_dt")]
    pub dt_s: f64,
    /// Length of the run, s.
    pub duration_s: f64,
    /// Rapier solver substeps per step (default 4).
    #[serde(default = "default_substeps")]
    pub substeps: usize,
    /// Gravity, m/s^2 (default [0, 0, -9.81]).
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    /// Seed of every random choice of the run (mass perturbation, jitter...).
    #[serde(default)]
    pub seed: u64,
    /// Ground plane at z = 0 (default true).
    #[serde(default = "yes")]
    pub ground: bool,
}

/// A robot's role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Driven by the operator; its colliders touch nothing.
    Master,
    /// Grasps the sponge.
    Slave,
}

/// `[robots.<name>]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// master or slave.
    pub role: Role,
    /// URDF file, relative to the scene file (or to the working directory
    /// when set with `--set`).
    pub urdf: PathBuf,
    /// End-effector link (default: the last link of the longest chain).
    #[serde(default)]
    pub ee_link: Option<String>,
    /// Base position in the world, m.
    #[serde(default)]
    pub base_xyz: [f64; 3],
    /// Base orientation (roll, pitch, yaw), rad.
    #[serde(default)]
    pub base_rpy: [f64; 3],
    /// Initial joint positions (default zeros).
    #[serde(default)]
    pub q0: Option<Vec<f64>>,
    /// Task axes of the end effector, e.g. "xy", "xz", "xyz".
    pub task_axes: String,
    /// An extra box grasp pad on the end-effector link (for arms whose URDF
    /// has none).
    #[serde(default)]
    pub pad: Option<PadSpec>,
    /// Friction coefficient of the robot's colliders (default 0.8).
    #[serde(default = "default_friction")]
    pub friction: f64,
}

/// `[robots.<name>.pad]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PadSpec {
    /// Full box size, m.
    pub size: [f64; 3],
    /// Position in the end-effector link frame, m.
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Orientation in the end-effector link frame, rad.
    #[serde(default)]
    pub rpy: [f64; 3],
}

/// `[sponge]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SpongeSpec {
    /// Outer size (x, y, z), m.
    pub size: [f64; 3],
    /// Nodes along x, y, z (each >= 2).
    pub resolution: [usize; 3],
    /// Total mass, kg.
    pub mass: f64,
    /// Compression stiffness along the grasp axis, N/m.
    pub stiffness: f64,
    /// Compression damping along the grasp axis, N s/m.
    #[serde(default)]
    pub damping: f64,
    /// Friction coefficient against pads and ground (default 0.8).
    #[serde(default = "default_friction")]
    pub friction: f64,
    /// Grasp axis in the sponge frame: "x", "y" or "z".
    pub grasp_axis: String,
    /// Centre position, m.
    pub xyz: [f64; 3],
    /// Orientation (roll, pitch, yaw), rad.
    #[serde(default)]
    pub rpy: [f64; 3],
    /// Node sphere radius, m (default: a quarter of the smallest spacing).
    #[serde(default)]
    pub node_radius: Option<f64>,
    /// Penalty stiffness of one node's contact, N/m (default: see sponge docs).
    #[serde(default)]
    pub contact_stiffness: Option<f64>,
}

/// `[objects.<name>]`: a free rigid box.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Full size, m.
    pub size: [f64; 3],
    /// Mass, kg.
    pub mass: f64,
    /// Centre position, m.
    pub xyz: [f64; 3],
    /// Orientation, rad.
    #[serde(default)]
    pub rpy: [f64; 3],
    /// Friction coefficient (default 0.8).
    #[serde(default = "default_friction")]
    pub friction: f64,
}

/// Which controller runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ControlKind {
    /// No torques at all.
    None,
    /// Joint-space PD on the targets, with model gravity compensation.
    JointPd,
    /// Task-space PD, tau = J^T F + g(q), on the targets.
    #[default]
    TaskPd,
}

/// `[control]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ControlSpec {
    /// Controller (default task_pd).
    #[serde(default)]
    pub kind: ControlKind,
    /// Gains of the joint PD.
    #[serde(default)]
    pub joint_pd: JointPdSpec,
    /// Gains of the task PD.
    #[serde(default)]
    pub task_pd: TaskPdSpec,
    /// Targets by robot name; robots without one hold their initial pose.
    #[serde(default)]
    pub targets: BTreeMap<String, TargetSpec>,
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

/// `[record]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RecordSpec {
    /// Output recording, relative to the scene file (default
    /// `<scene name>.rrd` in the working directory).
    #[serde(default)]
    pub rrd: Option<PathBuf>,
    /// Rate of link poses, sponge nodes and contact arrows, Hz (default 100).
    #[serde(default = "default_pose_rate")]
    pub pose_rate_hz: f64,
}

fn default_pose_rate() -> f64 {
    100.0
}

impl Default for RecordSpec {
    fn default() -> Self {
        Self {
            rrd: None,
            pose_rate_hz: default_pose_rate(),
        }
    }
}

/// `[metrics]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MetricsSpec {
    /// Errors are measured after this time, s (default 2).
    #[serde(default = "default_settle")]
    pub settle_s: f64,
    /// Grasp forces are measured this long after the grasp closes, s (default 0.5).
    #[serde(default = "default_grasp_settle")]
    pub grasp_settle_s: f64,
}

fn default_settle() -> f64 {
    2.0
}
fn default_grasp_settle() -> f64 {
    0.5
}

impl Default for MetricsSpec {
    fn default() -> Self {
        Self {
            settle_s: default_settle(),
            grasp_settle_s: default_grasp_settle(),
        }
    }
}
