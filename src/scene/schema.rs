//! The scene file schema (TOML). Every table denies unknown keys; units are
//! in the names (`_s`, `_m`, `_kg`, `_n_per_m`...) where they are not obvious.

use crate::control::Role;
use crate::field::{FieldError, FieldErrors};
use crate::sensing::{ActuatorsSpec, SensorsSpec};
use crate::sim::RecordLevel;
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
    /// The UDP link to an external device (a robot with `role = "device"`,
    /// or `[operator] kind = "device"`).
    #[serde(default)]
    pub device: Option<crate::device::DeviceSpec>,
    /// Model uncertainty of the controllers (default: exact models).
    #[serde(default)]
    pub uncertainty: Option<UncertaintySpec>,
    /// What every robot's sensors measure (default: the exact state).
    #[serde(default)]
    pub sensors: SensorsSpec,
    /// What every robot's actuators apply (default: the command).
    #[serde(default)]
    pub actuators: ActuatorsSpec,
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
    /// Where F_h comes from: "profile" (`force` or `trace`, the default)
    /// or "device" (an external force input over `[device]`).
    #[serde(default)]
    pub kind: OperatorKind,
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

/// Where the operator's force comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OperatorKind {
    /// A scripted F_h* and hand impedance.
    #[default]
    Profile,
    /// F_h measured by an external device (a force sensor, a joystick).
    Device,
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

/// `[robots.<name>]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// master, slave or device.
    pub role: Role,
    /// URDF file, relative to the scene file (or to the working directory
    /// when set with `--set`); none for a device.
    #[serde(default)]
    pub urdf: Option<PathBuf>,
    /// End-effector link (default: the last link before the gripper, or where the tree splits).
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
    /// Instead of `q0`: where the end effector starts, solved for `q0` by
    /// inverse kinematics at compile time.
    #[serde(default)]
    pub ee_start: Option<EeStartSpec>,
    /// The posture an `ee_start` solution stays close to (redundant arms;
    /// default mid-range), rad or m per joint.
    #[serde(default)]
    pub q_hint: Option<Vec<f64>>,
    /// Task axes of the end effector, e.g. "xy", "xz", "xyz".
    pub task_axes: String,
    /// An extra box grasp pad on the end-effector link (for arms whose URDF
    /// has none).
    #[serde(default)]
    pub pad: Option<PadSpec>,
    /// Links whose colliders also grasp (a gripper's fingers): the grasp
    /// metrics read the forces on them too.
    #[serde(default)]
    pub contact_links: Option<Vec<String>>,
    /// Friction coefficient of the robot's colliders (default 0.8).
    #[serde(default = "default_friction")]
    pub friction: f64,
    /// Its own sensors: overrides `[sensors]` key by key.
    #[serde(default)]
    pub sensors: Option<SensorsSpec>,
    /// Its own actuators: overrides `[actuators]` key by key.
    #[serde(default)]
    pub actuators: Option<ActuatorsSpec>,
}

/// `robots.<name>.ee_start`: the end effector's starting place.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct EeStartSpec {
    /// End-effector origin, world frame, m.
    pub xyz: [f64; 3],
    /// The world direction the end effector's `approach_axis` points along.
    #[serde(default)]
    pub approach: Option<[f64; 3]>,
    /// The end-effector axis that approaches: `x`, `y`, `z` (default), or
    /// one of them negated (`-z`).
    #[serde(default = "default_approach_axis")]
    pub approach_axis: String,
    /// The world direction the next axis after the approach axis (z -> x,
    /// x -> y, y -> z) turns towards: fixes the roll. Needs `approach`.
    #[serde(default)]
    pub up: Option<[f64; 3]>,
}

fn default_approach_axis() -> String {
    "z".into()
}

/// `[robots.<name>.pad]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PadSpec {
    /// Full box size, m.
    #[serde(alias = "size")]
    pub size_m: [f64; 3],
    /// Position in the end-effector link frame, m.
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Orientation in the end-effector link frame, rad.
    #[serde(default)]
    pub rpy: [f64; 3],
    /// The end-effector axis (`x`, `y`, `z`, `-x`, ...) the pad faces: its
    /// first side, `size_m[0]`, is its thickness along that axis. Default:
    /// the `ee_start` approach axis when an approach is given, else the
    /// box as `rpy` turns it.
    #[serde(default)]
    pub facing: Option<String>,
}

/// `[sponge]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SpongeSpec {
    /// Outer size (x, y, z), m.
    #[serde(alias = "size")]
    pub size_m: [f64; 3],
    /// Nodes along x, y, z (each >= 2).
    pub resolution: [usize; 3],
    /// Total mass, kg.
    #[serde(alias = "mass")]
    pub mass_kg: f64,
    /// Compression stiffness along the grasp axis, N/m.
    #[serde(alias = "stiffness")]
    pub stiffness_n_per_m: f64,
    /// Compression damping along the grasp axis, N s/m.
    #[serde(default, alias = "damping")]
    pub damping_n_s_per_m: f64,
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
    #[serde(default, alias = "node_radius")]
    pub node_radius_m: Option<f64>,
    /// Penalty stiffness of one node's contact, N/m (default: see sponge docs).
    #[serde(default, alias = "contact_stiffness")]
    pub contact_stiffness_n_per_m: Option<f64>,
}

/// `[objects.<name>]`: a free rigid box.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Full size, m.
    #[serde(alias = "size")]
    pub size_m: [f64; 3],
    /// Mass, kg.
    #[serde(alias = "mass")]
    pub mass_kg: f64,
    /// Centre position, m.
    pub xyz: [f64; 3],
    /// Orientation, rad.
    #[serde(default)]
    pub rpy: [f64; 3],
    /// Friction coefficient (default 0.8).
    #[serde(default = "default_friction")]
    pub friction: f64,
    /// Fixed in the world (a wall, a table): it does not move, its mass
    /// unused (default false).
    #[serde(default)]
    pub fixed: bool,
}

/// `[control]`: which controller runs, at what rate, and the tables the
/// controllers read. Each kind reads its own tables (its gains, its
/// targets); this schema does not know them (see
/// [`crate::scene::kinds`]).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
pub struct ControlSpec {
    /// The controller, by its registry name (default `task_pd`).
    #[serde(default = "default_kind")]
    pub kind: String,
    /// Rate of the controllers, Hz: they, their differentiators and the
    /// channel's sampling run every 1 / rate_hz s with the torques held in
    /// between (zero-order hold); a whole number of physics steps.
    /// Default: every physics step.
    #[serde(default)]
    pub rate_hz: Option<f64>,
    /// Every other key of `[control]`: the controllers' own tables by name.
    #[serde(flatten)]
    pub tables: BTreeMap<String, toml::Value>,
}

fn default_kind() -> String {
    "task_pd".into()
}

impl Default for ControlSpec {
    fn default() -> Self {
        Self {
            kind: default_kind(),
            rate_hz: None,
            tables: BTreeMap::new(),
        }
    }
}

/// `[record]`.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RecordSpec {
    /// Output recording, relative to the scene file (default
    /// `<scene name>.rrd` in the working directory).
    #[serde(default)]
    pub rrd: Option<PathBuf>,
    /// What is recorded (default `"figures"`).
    #[serde(default)]
    pub level: RecordLevel,
    /// Rate of the signals the figures draw (the paper's figures, the
    /// delays, the grasp forces, the sponge's compression), Hz; `"figures"`
    /// level only (default: every step).
    #[serde(default)]
    pub figure_rate_hz: Option<f64>,
    /// Rate of the signals no figure draws (joint positions, end-effector
    /// positions, sliding surfaces, ...), Hz; `"figures"` level only
    /// (default 100; the other levels record every signal every step).
    #[serde(default)]
    pub signal_rate_hz: Option<f64>,
    /// Rate of link poses, sponge nodes and contact arrows, Hz (default
    /// 30 at `"figures"`, 100 at `"full"`; `"signals"` records none).
    #[serde(default)]
    pub pose_rate_hz: Option<f64>,
    /// Rate of the sponge's spring polylines, Hz (default 10 at
    /// `"figures"`, the pose rate at `"full"`).
    #[serde(default)]
    pub spring_rate_hz: Option<f64>,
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

/// A gain vector written as a list, or as one number for every axis (for
/// `#[serde(deserialize_with)]` in controllers' tables).
pub(crate) fn one_or_many<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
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

/// Deserializes `value` as the table at `prefix`, or records why not (the
/// field the deserializer stopped at, and for an unknown key the key).
pub(crate) fn deserialize_at<T: serde::de::DeserializeOwned>(
    prefix: &str,
    value: toml::Value,
    errors: &mut FieldErrors,
) -> Option<T> {
    match serde_path_to_error::deserialize::<_, T>(value) {
        Ok(v) => Some(v),
        Err(e) => {
            let path = e.path().to_string();
            let message = e.into_inner().message().trim().to_string();
            let mut field = FieldError::new(if path == "." { "" } else { &path }, "")
                .within(prefix)
                .field;
            // Name an unknown key itself, so its line is the one reported.
            if let Some(key) = message
                .strip_prefix("unknown field `")
                .and_then(|r| r.split('`').next())
                && !field.ends_with(key)
            {
                field = FieldError::new(key, "").within(&field).field;
            }
            errors.push(field, message);
            None
        }
    }
}

impl Scene {
    /// The top-level tables of a scene.
    pub const TABLES: [&'static str; 13] = [
        "sim",
        "robots",
        "sponge",
        "objects",
        "control",
        "record",
        "metrics",
        "channel",
        "operator",
        "uncertainty",
        "device",
        "sensors",
        "actuators",
    ];

    /// A scene from its TOML table, table by table: every table (and every
    /// robot and object) that does not fit the schema is recorded, not just
    /// the first.
    pub fn from_table(mut table: toml::Table, errors: &mut FieldErrors) -> Option<Scene> {
        let before = errors.0.len();
        for key in table.keys() {
            if !Self::TABLES.contains(&key.as_str()) {
                errors.push(
                    key.clone(),
                    format!("unknown table; a scene has {}", Self::TABLES.join(", ")),
                );
            }
        }
        fn section<T: serde::de::DeserializeOwned>(
            table: &mut toml::Table,
            key: &str,
            errors: &mut FieldErrors,
        ) -> Option<Option<T>> {
            match table.remove(key) {
                None => Some(None),
                Some(v) => deserialize_at(key, v, errors).map(Some),
            }
        }
        fn named<T: serde::de::DeserializeOwned>(
            table: &mut toml::Table,
            key: &str,
            errors: &mut FieldErrors,
        ) -> Option<BTreeMap<String, T>> {
            match table.remove(key) {
                None => Some(BTreeMap::new()),
                Some(toml::Value::Table(t)) => {
                    let mut out = BTreeMap::new();
                    let mut ok = true;
                    for (name, v) in t {
                        match deserialize_at(&format!("{key}.{name}"), v, errors) {
                            Some(spec) => {
                                out.insert(name, spec);
                            }
                            None => ok = false,
                        }
                    }
                    ok.then_some(out)
                }
                Some(other) => {
                    errors.push(
                        key,
                        format!(
                            "must be a table of named entries ([{key}.<name>]), got a {}",
                            other.type_str()
                        ),
                    );
                    None
                }
            }
        }
        let sim = section::<Sim>(&mut table, "sim", errors);
        if let Some(None) = sim {
            errors.push("sim", "missing; add a [sim] table with at least duration_s");
        }
        let robots = named::<RobotSpec>(&mut table, "robots", errors);
        let sponge = section(&mut table, "sponge", errors);
        let objects = named::<ObjectSpec>(&mut table, "objects", errors);
        let control = section::<ControlSpec>(&mut table, "control", errors);
        let record = section::<RecordSpec>(&mut table, "record", errors);
        let metrics = section::<MetricsSpec>(&mut table, "metrics", errors);
        let channel = section::<ChannelSpec>(&mut table, "channel", errors);
        let operator = section(&mut table, "operator", errors);
        let uncertainty = section(&mut table, "uncertainty", errors);
        let device = section(&mut table, "device", errors);
        let sensors = section::<SensorsSpec>(&mut table, "sensors", errors);
        let actuators = section::<ActuatorsSpec>(&mut table, "actuators", errors);
        if errors.0.len() > before {
            return None;
        }
        Some(Scene {
            sim: sim??,
            robots: robots?,
            sponge: sponge?,
            objects: objects?,
            control: control?.unwrap_or_default(),
            record: record?.unwrap_or_default(),
            metrics: metrics?.unwrap_or_default(),
            channel: channel?.unwrap_or_default(),
            operator: operator?,
            uncertainty: uncertainty?,
            device: device?,
            sensors: sensors?.unwrap_or_default(),
            actuators: actuators?.unwrap_or_default(),
        })
    }
}
