//! The constant part of a simulation, compiled from a scene: robots (the
//! plant's true model beside what the controller knows), the sponge and
//! objects, the channel's delay models, the operator, the device link, the
//! cooperative task, the controller's model, what the metrics and the
//! recording take.

use crate::actuation::ActuatorModel;
use crate::channel::ChannelModel;
use crate::control::{ControllerModel, CooperativeTask, RobotId, RobotInfo, Role};
use crate::device::DeviceModel;
use crate::metrics::RippleSpec;
use crate::model::{RobotModel, TaskAxes, TaskSpace};
use crate::operator::Operator;
use crate::plant::PlantConfig;
use crate::plant::robot::RobotShapes;
use crate::plant::sponge::SpongeModel;
use crate::sensing::{SensorModel, SensorsProfile};
use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// One robot, compiled.
#[derive(Clone)]
pub struct SimRobotModel {
    /// What a controller knows of it: handle, name, role, the controller's
    /// model, q0, x0, task axes.
    pub info: RobotInfo,
    /// The URDF it was loaded from.
    pub urdf: PathBuf,
    /// The model from the URDF, base pose and gravity set (the plant is
    /// built from it).
    pub model: RobotModel,
    /// The inverse-kinematics solution `q0` came from (`ee_start`).
    pub ik: Option<crate::model::ik::IkSolution>,
    /// Extra box pad on the end effector: full size, pose in the link frame.
    pub extra_pad: Option<(Vector3<f64>, Isometry3<f64>)>,
    /// Friction coefficient of its colliders.
    pub friction: f64,
    /// Its collision shapes (none for a robot that touches nothing).
    pub shapes: RobotShapes,
    /// What its sensors measure (`[sensors]`, `[robots.<name>.sensors]`).
    pub sensors: SensorModel,
    /// What its actuators apply (`[actuators]`, `[robots.<name>.actuators]`).
    pub actuators: ActuatorModel,
    /// Task-space work space of the controller model on its axes (each run
    /// clones it).
    pub(crate) task: TaskSpace,
}

impl SimRobotModel {
    /// Its handle.
    pub fn id(&self) -> RobotId {
        self.info.id
    }

    /// Scene name.
    pub fn name(&self) -> &str {
        &self.info.name
    }

    /// Master or slave.
    pub fn role(&self) -> Role {
        self.info.role
    }

    /// Task axes of the end effector.
    pub fn axes(&self) -> &TaskAxes {
        &self.info.axes
    }
}

/// A free rigid box, compiled.
#[derive(Debug, Clone)]
pub struct ObjectModel {
    /// Scene name.
    pub name: String,
    /// Full size, m.
    pub size_m: Vector3<f64>,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Initial pose.
    pub pose: Isometry3<f64>,
    /// Friction coefficient.
    pub friction: f64,
    /// Fixed in the world.
    pub fixed: bool,
}

/// The operator's hand: a plant input on one robot's end effector.
#[derive(Debug, Clone)]
pub struct OperatorModel {
    /// The robot it pushes (the master).
    pub robot: RobotId,
    /// F_h = F_h* - Z_h (Xdot_m, X_m - X_m(0)) on its task axes.
    pub hand: Operator,
    /// F_h is the external device's measurement instead (`hand` unused).
    pub from_device: bool,
}

/// What the metrics measure and when.
#[derive(Debug, Clone)]
pub struct MetricsModel {
    /// Errors are measured after this time, s.
    pub settle_s: f64,
    /// Grasp forces are measured this long after the grasp closes, s.
    pub grasp_settle_s: f64,
    /// Ripple settings (none when the defaults do not fit a coarse step).
    pub ripple: Option<RippleSpec>,
    /// The sponge's weight, N (0 without a sponge).
    pub sponge_weight_n: f64,
}

/// The constant part of a simulation.
pub struct SimModel {
    /// The scene file it was compiled from.
    pub scene: PathBuf,
    /// `sim.seed`: every random stream of the run derives from it.
    pub seed: u64,
    /// The scene's `[sensors] profile`.
    pub sensors_profile: SensorsProfile,
    /// Physics settings.
    pub plant: PlantConfig,
    /// Steps of a run.
    pub total_steps: u64,
    /// Physics steps per control update (`control.rate_hz`).
    pub control_every: u64,
    /// What the recording keeps (`[record]`).
    pub record: RecordModel,
    /// Robots, scene (name) order: `robots[id.index()]`.
    pub robots: Vec<SimRobotModel>,
    /// The sponge's lattice.
    pub sponge: Option<SpongeModel>,
    /// Free rigid boxes.
    pub objects: Vec<ObjectModel>,
    /// Delay models of both directions.
    pub channel: ChannelModel,
    /// The operator's hand, if the scene has one.
    pub operator: Option<OperatorModel>,
    /// The UDP link to an external device, if the scene has one.
    pub device: Option<DeviceModel>,
    /// One master and two or more slaves: the cooperative task every
    /// teleoperation controller reads (None without them).
    pub task: Option<CooperativeTask>,
    /// Its compiled model (gains, targets).
    pub controller: Box<dyn ControllerModel>,
    /// Metric settings.
    pub metrics: MetricsModel,
    /// Findings that do not stop a run (a missing mesh...).
    pub warnings: Vec<String>,
}

impl SimModel {
    /// The robot named `name`.
    pub fn robot_id(&self, name: &str) -> Option<RobotId> {
        self.robots
            .iter()
            .find(|r| r.name() == name)
            .map(|r| r.id())
    }

    /// The robot of `id`.
    pub fn robot(&self, id: RobotId) -> &SimRobotModel {
        &self.robots[id.0]
    }

    /// The robots of `role`, in scene order.
    pub fn robots_of(&self, role: Role) -> impl Iterator<Item = &SimRobotModel> {
        self.robots.iter().filter(move |r| r.role() == role)
    }

    /// The physics step, s.
    pub fn dt_s(&self) -> f64 {
        self.plant.dt_s
    }

    /// The control period, s.
    pub fn control_dt_s(&self) -> f64 {
        self.control_every as f64 * self.plant.dt_s
    }
}

/// The most physics steps a run may have: four months at 1 kHz.
pub const MAX_STEPS: u64 = 10_000_000_000;

/// What a recording keeps, in physics steps between rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordModel {
    /// The scene's `record.level`.
    pub level: RecordLevel,
    /// Steps between rows of the signals the figures draw (1: every step).
    pub figure_every: u64,
    /// Steps between rows of the signals no figure draws (1: every step).
    pub signal_every: u64,
    /// Steps between rows of link poses, sponge nodes and contact arrows;
    /// None: no motion in 3D.
    pub pose_every: Option<u64>,
    /// Steps between rows of the spring polylines (a multiple of
    /// `pose_every`: they are drawn at pose rows).
    pub spring_every: Option<u64>,
}

/// How much of a run the recording keeps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RecordLevel {
    /// Every signal every step, the static 3D geometry, no motion in 3D.
    Signals,
    /// The figures' signals every step, the other signals at
    /// `signal_rate_hz`, the 3D scene at `pose_rate_hz` (springs at
    /// `spring_rate_hz`): sized for long runs.
    #[default]
    Figures,
    /// Every signal every step and the whole 3D scene at `pose_rate_hz`.
    Full,
}
