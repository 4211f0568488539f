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
    /// The master-slave channel (default: no delay).
    #[serde(default)]
    pub channel: ChannelSpec,
    /// The operator's hand on the master (default: no force).
    #[serde(default)]
    pub operator: Option<OperatorSpec>,
    /// Model uncertainty of the controllers (default: exact models).
    #[serde(default)]
    pub uncertainty: Option<UncertaintySpec>,
}

/// `[channel]`: one delay model per direction.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelSpec {
    /// Master -> slaves, T_f(t) (carries X_m).
    #[serde(default = "zero_delay")]
    pub forward: crate::channel::DelaySpec,
    /// Slaves -> master, T_b(t) (carries X_L and Xdot_L).
    #[serde(default = "zero_delay")]
    pub backward: crate::channel::DelaySpec,
}

fn zero_delay() -> crate::channel::DelaySpec {
    crate::channel::DelaySpec::Constant { delay_s: 0.0 }
}

impl Default for ChannelSpec {
    fn default() -> Self {
        Self {
            forward: zero_delay(),
            backward: zero_delay(),
        }
    }
}

/// `[operator]`: F_h = F_h* - Z_h (Xdot_m, X_m - X_m(0)) on the master's end
/// effector, one entry per master task axis.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorSpec {
    /// F_h*: a list of terms per task axis (summed), e.g.
    /// `force = [[{ kind = "sine", amplitude_n = 1.0, omega_rad_s = 0.5 }], []]`.
    #[serde(default)]
    pub force: Option<Vec<Vec<crate::operator::ForceTerm>>>,
    /// F_h* from a CSV trace `time_s, f_1, ..., f_m` instead of `force`.
    #[serde(default)]
    pub trace: Option<PathBuf>,
    /// Hand damping (Z_h), N s/m per axis (default zeros).
    #[serde(default)]
    pub damping_n_s_per_m: Option<Vec<f64>>,
    /// Hand stiffness about the master's initial position (Z_h), N/m per
    /// axis (default zeros).
    #[serde(default)]
    pub stiffness_n_per_m: Option<Vec<f64>>,
}

/// How the controllers' masses are wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum UncertaintyKind {
    /// Every selected link's mass and inertia times `factor`.
    Scale,
    /// Every selected link's mass and inertia times 1 + u, u uniform in
    /// [-fraction, fraction], seeded by `sim.seed` (and the robot's name).
    Random,
}

/// `[uncertainty]`: the paper's eq. 60 (masses known to +-50 %).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct UncertaintySpec {
    /// scale or random.
    pub kind: UncertaintyKind,
    /// For `scale`: the factor (> 0).
    #[serde(default)]
    pub factor: Option<f64>,
    /// For `random`: the bound on the relative error, in [0, 1).
    #[serde(default)]
    pub fraction: Option<f64>,
    /// Robots whose controller model is perturbed (default: every slave;
    /// the master's own model is its haptic device's, known).
    #[serde(default)]
    pub robots: Option<Vec<String>>,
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
    crate::plant::DEFAULT_FRICTION
}

/// A coordinate axis of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// x.
    X,
    /// y.
    Y,
    /// z.
    Z,
}

impl Axis {
    /// 0, 1 or 2.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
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
    pub grasp_axis: Axis,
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
    /// The paper: master synchronization (eq. 16-22), passive decomposition
    /// (eq. 6-15, 26) and higher-order sliding mode on the locked and shape
    /// systems (eq. 29-40).
    Hosmc,
    /// First-order sliding mode on s = e' + lambda e (eq. 24), the sign on
    /// the force itself; same decomposition and master.
    Smc,
    /// PD on the shape and PID on the locked system with the model's
    /// gravity (the passive-decomposition controllers of the paper's
    /// refs. 7, 10-12); same decomposition and master.
    Pd,
}

impl ControlKind {
    /// Whether this is one of the teleoperation controllers (master,
    /// channel, decomposition).
    pub fn is_teleoperation(self) -> bool {
        matches!(
            self,
            ControlKind::Hosmc | ControlKind::Smc | ControlKind::Pd
        )
    }

    /// The scene spelling.
    pub fn name(self) -> &'static str {
        match self {
            ControlKind::None => "none",
            ControlKind::JointPd => "joint_pd",
            ControlKind::TaskPd => "task_pd",
            ControlKind::Hosmc => "hosmc",
            ControlKind::Smc => "smc",
            ControlKind::Pd => "pd",
        }
    }
}

/// `[control]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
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
    /// Shared settings of the teleoperation controllers.
    #[serde(default)]
    pub cooperative: CooperativeSpec,
    /// The master's synchronization controller (eq. 16-22).
    #[serde(default)]
    pub master: MasterSpec,
    /// Gains and discretization of `kind = "hosmc"`.
    #[serde(default)]
    pub hosmc: HosmcSpec,
    /// Gains of `kind = "smc"`.
    #[serde(default = "default_smc")]
    pub smc: SlidingSpec,
    /// Gains of `kind = "pd"`.
    #[serde(default)]
    pub pd: CoopPdSpec,
    /// Levant differentiators (accelerations of the slaves, derivatives of
    /// the received master position).
    #[serde(default)]
    pub differentiator: DifferentiatorSpec,
    /// Rate of the controllers, Hz: they, their differentiators and the
    /// channel's sampling run every 1 / rate_hz s with the torques held in
    /// between (zero-order hold); a whole number of physics steps.
    /// Default: every physics step.
    #[serde(default)]
    pub rate_hz: Option<f64>,
}

impl Default for ControlSpec {
    fn default() -> Self {
        Self {
            kind: ControlKind::default(),
            joint_pd: JointPdSpec::default(),
            task_pd: TaskPdSpec::default(),
            targets: BTreeMap::new(),
            cooperative: CooperativeSpec::default(),
            master: MasterSpec::default(),
            hosmc: HosmcSpec::default(),
            smc: default_smc(),
            pd: CoopPdSpec::default(),
            differentiator: DifferentiatorSpec::default(),
            rate_hz: None,
        }
    }
}

fn default_smc() -> SlidingSpec {
    SlidingSpec {
        k_l: vec![5.0],
        k_s: vec![5.0],
    }
}

/// `[control.cooperative]`: what every teleoperation controller shares.
/// Vectors have one value per task axis (a single value is used for all).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CooperativeSpec {
    /// lambda_L of the locked sliding surface (eq. 29), 1/s.
    #[serde(default = "default_lambda_l", deserialize_with = "one_or_many")]
    pub lambda_l: Vec<f64>,
    /// lambda_S of the shape sliding surface (eq. 35), 1/s.
    #[serde(default = "default_lambda_s", deserialize_with = "one_or_many")]
    pub lambda_s: Vec<f64>,
    /// Constant X_S^d (eq. 61): X_1 - X_2, X_2 - X_3, ... stacked, m.
    /// Default: the initial shape.
    #[serde(default)]
    pub x_s_desired: Option<Vec<f64>>,
    /// A time profile of X_S^d instead: rows `[t_s, values...]` joined
    /// smoothly (C1) and held after the last.
    #[serde(default)]
    pub x_s_waypoints: Option<Vec<Vec<f64>>>,
    /// Workspace offset: the locked system follows X_m(t - T_f) + offset
    /// and the master follows X_L(t - T_b) - offset, m (default zeros).
    #[serde(default)]
    pub workspace_offset_m: Option<Vec<f64>>,
    /// Engage the master where the grasp is: the workspace offset is
    /// X_L(0) - X_m(0), measured at the first step (instead of
    /// `workspace_offset_m`).
    #[serde(default)]
    pub align_workspaces: bool,
    /// Rate of the self-motion control of redundant arms, 1/s: in the null
    /// space the torque (I - J^T Jbar^T)(g + M (-(r/2)^2 (q - q0) - r qd))
    /// holds the initial posture q0 critically damped (scaled by the joint
    /// inertia, so it is stable at the step for light joints such as a tool
    /// roll) and carries the gravity the task force leaves out.
    #[serde(default = "default_null_damping")]
    pub null_space_rate_per_s: f64,
}

fn default_lambda_l() -> Vec<f64> {
    vec![15.0, 10.0]
}
fn default_lambda_s() -> Vec<f64> {
    vec![20.0]
}
fn default_null_damping() -> f64 {
    20.0
}

impl Default for CooperativeSpec {
    fn default() -> Self {
        Self {
            lambda_l: default_lambda_l(),
            lambda_s: default_lambda_s(),
            x_s_desired: None,
            x_s_waypoints: None,
            workspace_offset_m: None,
            align_workspaces: false,
            null_space_rate_per_s: default_null_damping(),
        }
    }
}

/// `[control.master]` (eq. 17, 22).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MasterSpec {
    /// lambda, 1/s.
    #[serde(default = "default_master_lambda", deserialize_with = "one_or_many")]
    pub lambda: Vec<f64>,
    /// K_m, N s/m.
    #[serde(default = "default_k_m", deserialize_with = "one_or_many")]
    pub k_m: Vec<f64>,
    /// Tbar_b, the bound on |dT_b/dt| the master law uses (default: the
    /// backward delay model's own bound).
    #[serde(default)]
    pub delay_rate_bound: Option<f64>,
}

fn default_master_lambda() -> Vec<f64> {
    vec![1.0]
}
fn default_k_m() -> Vec<f64> {
    vec![2.0]
}

impl Default for MasterSpec {
    fn default() -> Self {
        Self {
            lambda: default_master_lambda(),
            k_m: default_k_m(),
            delay_rate_bound: None,
        }
    }
}

/// `[control.hosmc]` / `[control.smc]`: switching gains of the locked and
/// shape systems (N/s for hosmc, whose sign acts on dT/dt; N for smc).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SlidingSpec {
    /// k_L.
    #[serde(default = "default_k_l", deserialize_with = "one_or_many")]
    pub k_l: Vec<f64>,
    /// k_S.
    #[serde(default = "default_k_s", deserialize_with = "one_or_many")]
    pub k_s: Vec<f64>,
}

fn default_k_l() -> Vec<f64> {
    vec![600.0]
}
fn default_k_s() -> Vec<f64> {
    vec![300.0]
}

impl Default for SlidingSpec {
    fn default() -> Self {
        Self {
            k_l: default_k_l(),
            k_s: default_k_s(),
        }
    }
}

/// `control.hosmc.discretization`: how the switching rate k sign(s) is
/// stepped from one control update to the next.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HosmcDiscretizationSpec {
    /// Backward Euler of the set-valued sign (chattering-free).
    #[default]
    Implicit,
    /// Forward Euler of sign(s) (chatters at haptic rates).
    Explicit,
    /// Forward Euler of sat(s / boundary_layer_m_s2).
    BoundaryLayer,
}

/// `[control.hosmc]`: switching gains of the locked and shape systems
/// (N/s: the sign acts on dT/dt) and their discretization.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct HosmcSpec {
    /// k_L.
    #[serde(default = "default_k_l", deserialize_with = "one_or_many")]
    pub k_l: Vec<f64>,
    /// k_S.
    #[serde(default = "default_k_s", deserialize_with = "one_or_many")]
    pub k_s: Vec<f64>,
    /// Default implicit.
    #[serde(default)]
    pub discretization: HosmcDiscretizationSpec,
    /// Width of the boundary layer on s, m/s^2 (`boundary_layer` only).
    #[serde(default)]
    pub boundary_layer_m_s2: Option<f64>,
}

impl Default for HosmcSpec {
    fn default() -> Self {
        Self {
            k_l: default_k_l(),
            k_s: default_k_s(),
            discretization: HosmcDiscretizationSpec::default(),
            boundary_layer_m_s2: None,
        }
    }
}

/// `control.differentiator.discretization`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DifferentiatorDiscretizationSpec {
    /// Backward Euler (chattering-free).
    #[default]
    Implicit,
    /// Forward Euler.
    Explicit,
}

/// `[control.pd]`: T_L = G_L - kp_l e_L - kd_l e_L' - ki_l int e_L,
/// T_S = G_S - kp_s e_S - kd_s e_S'.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CoopPdSpec {
    /// N/m.
    #[serde(default = "default_pd_kp", deserialize_with = "one_or_many")]
    pub kp_l: Vec<f64>,
    /// N s/m.
    #[serde(default = "default_pd_kd", deserialize_with = "one_or_many")]
    pub kd_l: Vec<f64>,
    /// N/(m s).
    #[serde(default, deserialize_with = "one_or_many")]
    pub ki_l: Vec<f64>,
    /// N/m.
    #[serde(default = "default_pd_kp", deserialize_with = "one_or_many")]
    pub kp_s: Vec<f64>,
    /// N s/m.
    #[serde(default = "default_pd_kd", deserialize_with = "one_or_many")]
    pub kd_s: Vec<f64>,
}

fn default_pd_kp() -> Vec<f64> {
    vec![400.0]
}
fn default_pd_kd() -> Vec<f64> {
    vec![40.0]
}

impl Default for CoopPdSpec {
    fn default() -> Self {
        Self {
            kp_l: default_pd_kp(),
            kd_l: default_pd_kd(),
            ki_l: Vec::new(),
            kp_s: default_pd_kp(),
            kd_s: default_pd_kd(),
        }
    }
}

/// `[control.differentiator]`: Lipschitz constants L of Levant's
/// differentiators (bounds on the highest derivative of the signal).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DifferentiatorSpec {
    /// Order 2 on the received X_m(t - T_f): bound on its third
    /// derivative, m/s^3.
    #[serde(default = "default_desired_lipschitz")]
    pub desired_lipschitz: f64,
    /// Order 1 on the slaves' Xdot_L and Xdot_S: bound on their third
    /// derivative, m/s^3.
    #[serde(default = "default_slave_lipschitz")]
    pub slave_lipschitz: f64,
    /// Discretization of both differentiators (default implicit).
    #[serde(default)]
    pub discretization: DifferentiatorDiscretizationSpec,
}

fn default_desired_lipschitz() -> f64 {
    10.0
}
fn default_slave_lipschitz() -> f64 {
    10000.0
}

impl Default for DifferentiatorSpec {
    fn default() -> Self {
        Self {
            desired_lipschitz: default_desired_lipschitz(),
            slave_lipschitz: default_slave_lipschitz(),
            discretization: DifferentiatorDiscretizationSpec::default(),
        }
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
    /// Ripple is the content above this frequency, Hz (default 5).
    #[serde(default)]
    pub ripple_cutoff_hz: Option<f64>,
    /// Ripple peak-to-peak is the median over windows this long, s (default 1).
    #[serde(default)]
    pub ripple_window_s: Option<f64>,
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
            ripple_cutoff_hz: None,
            ripple_window_s: None,
        }
    }
}

/// A gain vector written as a list, or as one number for every axis.
fn one_or_many<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum OneOrMany {
        One(f64),
        Many(Vec<f64>),
    }
    Ok(match OneOrMany::deserialize(d)? {
        OneOrMany::One(x) => vec![x],
        OneOrMany::Many(v) => v,
    })
}
