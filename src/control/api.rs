//! The controller API: what a whole-loop controller knows of the robots,
//! what it reads at a control update, what it writes, and the signals it
//! may publish. The built-in kinds (`none`, `joint_pd`, `task_pd` in
//! [`super::pd`], the six teleoperation kinds `hosmc`, `smc`, `pd`,
//! `p_plus_d`, `wave`, `tdpa` in [`super::teleop`]) implement
//! [`Controller`]; so can a researcher's own controller, installed with
//! [`crate::sim::Simulation::set_controller`] (see
//! `examples/custom_controller.rs` and `docs/controllers.md`).

pub use crate::plant::RobotId;

use super::decomposition::DecompositionError;
use super::signals::LoopSignals;
use super::task::CooperativeTask;
use crate::device::DeviceInput;
use crate::metrics::Summary;
use crate::model::{KernelError, RobotData, RobotModel, TaskAxes, TaskSpace};
use nalgebra::Vector3;
use std::any::Any;

/// A robot's role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Driven by the operator; its colliders touch nothing.
    Master,
    /// Grasps the sponge.
    Slave,
    /// The master is an external device over UDP (`[device]`): no
    /// simulated arm, no URDF. Such a robot is not among a controller's
    /// robots; it comes as [`ControlInput::device`].
    Device,
}

/// What a controller knows of a robot before the run: constant.
#[derive(Debug, Clone)]
pub struct RobotInfo {
    /// Its handle.
    pub id: RobotId,
    /// Scene name.
    pub name: String,
    /// Master or slave.
    pub role: Role,
    /// The model the controllers use (its masses may be deliberately
    /// wrong, `[uncertainty]`).
    pub model: RobotModel,
    /// Initial joint positions, rad or m (URDF joint order).
    pub q0: Vec<f64>,
    /// Initial task position (of the controller model at `q0`), m.
    pub x0: Vec<f64>,
    /// The end effector's task axes.
    pub axes: TaskAxes,
}

/// One robot at a control update, as its controller model sees it: the
/// measured joint state and everything the model computes from it.
#[derive(Debug, Clone, Copy)]
pub struct RobotState<'a> {
    /// Its handle: `input.robots[id.index()]`, `output.torques[id.index()]`.
    pub id: RobotId,
    /// Scene name.
    pub name: &'a str,
    /// Whether the model's kernels succeeded on this state. A controller
    /// without task dynamics is still called when they fail (its torques
    /// for the robot are then zeroed); the robot's other fields are stale.
    pub observed: bool,
    /// Master or slave.
    pub role: Role,
    /// The controller's model (its masses may be deliberately wrong).
    pub model: &'a RobotModel,
    /// The model's kernels at (q, qdot): link poses, J, Jdot, M, C, g.
    pub data: &'a RobotData,
    /// Task-space quantities on the robot's task axes: J rows, M_x, C_x,
    /// G_x (computed when [`Controller::needs_task_dynamics`]).
    pub task: &'a TaskSpace,
    /// Joint positions, rad or m (URDF joint order).
    pub q: &'a [f64],
    /// Joint velocities, rad/s or m/s.
    pub qd: &'a [f64],
    /// The initial joint positions.
    pub q0: &'a [f64],
    /// The initial task position, m.
    pub x0: &'a [f64],
    /// End-effector task position, m (rad for rotation axes).
    pub x: &'a [f64],
    /// End-effector task velocity.
    pub xd: &'a [f64],
    /// End-effector task acceleration, when the robot's sensing stage
    /// estimates it (an observer on the model); None: the controller
    /// differentiates the velocity itself, as under exact sensing.
    pub xdd: Option<&'a [f64]>,
    /// The environment's force on the end effector's pad along the task
    /// axes, N (measured; zero on rotation axes).
    pub force: &'a [f64],
}

/// What the scene's channel delivers at a control update: each side's
/// measured task state as the other side receives it now. The delay
/// lines are the scene's `[channel]`; a controller that sends something
/// else (a computed X_L, wave variables, energies) builds its own
/// [`crate::channel::Channel`] from [`ControlContext::channel`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChannelSamples {
    /// T_f(t), the forward (master to slaves) delay now, s.
    pub forward_delay_s: f64,
    /// T_b(t), the backward delay now, s.
    pub backward_delay_s: f64,
    /// X_m(t - T_f(t)), m: the master's task position as the slaves
    /// receive it (a device master's, offset not added).
    pub master_x: Vec<f64>,
    /// Xdot_m(t - T_f(t)), m/s.
    pub master_xd: Vec<f64>,
    /// X_i(t - T_b(t)) of each slave in [`CooperativeTask::slaves`] order,
    /// as the master receives them, m.
    pub slaves_x: Vec<Vec<f64>>,
    /// Xdot_i(t - T_b(t)) of each slave, m/s.
    pub slaves_xd: Vec<Vec<f64>>,
}

/// Everything a controller reads at one update.
#[derive(Debug, Clone, Copy)]
pub struct ControlInput<'a> {
    /// Simulation time, s.
    pub t_s: f64,
    /// Control period, s (the time to the next update).
    pub dt_s: f64,
    /// Every robot, in scene (name) order.
    pub robots: &'a [RobotState<'a>],
    /// The external device's values for this update, when the scene has
    /// a device (a device master's X_m and Xdot_m, or a force input's F_h).
    pub device: Option<&'a DeviceInput>,
    /// The scene's cooperative task (one master, two or more slaves): the
    /// shape set point X_S^d(t) resolved, the workspace offset, the grasp
    /// geometry. None in a scene without a master and two slaves.
    pub task: Option<&'a CooperativeTask>,
    /// The scene's channel at this update, when the scene has a task and
    /// the controller reads it ([`Controller::reads_channel`]).
    pub channel: Option<&'a ChannelSamples>,
}

/// What a controller writes at one update.
#[derive(Debug)]
pub struct ControlOutput<'a> {
    /// Joint commands, one vector per robot (scene order), a value per
    /// joint, N m or N. They start as the last applied ones (after the
    /// plant's clamping to the URDF's effort limits, or as a caller
    /// replaced them between the step's halves).
    pub torques: &'a mut [Vec<f64>],
    /// An external force on a robot's end effector, world frame, N (for a
    /// simulated operator's hand), held until the next update. It starts as
    /// the last update's; `None` is no force.
    pub end_effector_forces_n: &'a mut [Option<Vector3<f64>>],
    /// The force for a device master to render on its task axes, N (empty
    /// without one; the link clamps it to the scene's `max_force_n`).
    pub device_force_n: &'a mut [f64],
}

/// Why a controller cannot go on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ControlError {
    /// The controller model failed on a robot's state: a singular task
    /// Jacobian, a non-finite or diverging state.
    #[error("robot '{robot}': {source}")]
    Kernel {
        /// The robot's scene name.
        robot: String,
        /// What failed.
        source: KernelError,
    },
    /// The passive decomposition of the slaves could not be formed.
    #[error(transparent)]
    Decomposition(#[from] DecompositionError),
    /// The master is an external device and this update has no device
    /// input (a simulation stepped without its device link).
    #[error("the master is a device, and the run has no device input")]
    DeviceInputMissing,
    /// The controller needs a robot of this role the scene does not have.
    #[error("the controller needs {what}; the scene has none")]
    MissingRobot {
        /// What it needs ("a master", "two slaves").
        what: String,
    },
    /// The controller was built for other robots than it is given.
    #[error("the controller was built for {expected} robots and is given {given}")]
    RobotCount {
        /// Robots it was built for.
        expected: usize,
        /// Robots at this update.
        given: usize,
    },
    /// A researcher's controller's own failure, in its words.
    #[error("{0}")]
    Custom(String),
}

/// A whole-loop controller: every robot's commands at every control update.
/// `Send`, so a simulation can run on another thread (a study's worker);
/// `Any`, so code that installed a controller of its own type can read it
/// back ([`crate::sim::Simulation::controller_as`]).
pub trait Controller: Any + Send {
    /// The name a summary reports (`control.kind` for the built-ins).
    fn name(&self) -> &str;

    /// Whether the task-space dynamics (M_x, C_x, G_x) must be computed
    /// before [`Controller::control`]; J and the joint-space kernels always
    /// are. With them a singular task Jacobian stops the run with the
    /// controller's error; without them `RobotState::task` holds only the
    /// axes and the Jacobian of the last computation. Default: `true`
    /// (a joint-space controller says `false` and saves the step's
    /// task-space kernels).
    fn needs_task_dynamics(&self) -> bool {
        true
    }

    /// Whether the simulation runs the scene's channel for it
    /// ([`ControlInput::channel`]); a controller with delay lines of its
    /// own says no, and the scene's are not stepped. Default: `true`.
    fn reads_channel(&self) -> bool {
        true
    }

    /// Once, before the first update (when the simulation is built, or when
    /// the controller is installed), on the state then: the controller sets
    /// what depends on the initial state (a reference, an integral's start,
    /// what a channel holds before its first sample).
    fn init(&mut self, _input: &ControlInput<'_>) -> Result<(), ControlError> {
        Ok(())
    }

    /// The commands for the coming control period.
    fn control(
        &mut self,
        input: &ControlInput<'_>,
        output: &mut ControlOutput<'_>,
    ) -> Result<(), ControlError>;

    /// After every physics step, with the torques the plant applied.
    fn after_step(&mut self, _t_s: f64, _applied: &[Vec<f64>]) {}

    /// The loop's signals of the last update, if the controller publishes
    /// them: the metrics (locked, shape and master errors, chattering,
    /// channel energy), the recording and the paper's figures read them.
    fn signals(&self) -> Option<&LoopSignals> {
        None
    }

    /// Whether to time the controller's own delay lines (a profiled run).
    fn set_profiling(&mut self, _on: bool) {}

    /// Seconds spent in the controller's own delay lines since profiling
    /// was turned on (the profile's channel phase).
    fn channel_time_s(&self) -> f64 {
        0.0
    }

    /// Adds the controller's own measures to the run's summary; `robots`
    /// names the robots in scene order, `dt_s` is the physics step.
    fn summarize(&self, _summary: &mut Summary, _robots: &[String], _dt_s: f64) {}
}

/// The constant part of a controller, made once by the compile stage:
/// its gains, targets and models. Every run (and every run of a study)
/// instantiates a fresh controller from it.
pub trait ControllerModel: Send + Sync {
    /// The controller in its initial state.
    fn instantiate(&self) -> Box<dyn Controller>;
}

/// What a controller's constructor may read of the compiled scene.
#[derive(Clone, Copy)]
pub struct ControlContext<'a> {
    /// The robots, scene (name) order.
    pub robots: &'a [&'a RobotInfo],
    /// Control period, s (`control.rate_hz`, default the physics step).
    pub control_dt_s: f64,
    /// Errors are measured after this time, s (`metrics.settle_s`).
    pub settle_s: f64,
    /// The scene's channel (both directions' delay models).
    pub channel: &'a crate::channel::ChannelModel,
    /// The scene's cooperative task, if it has one.
    pub task: Option<&'a CooperativeTask>,
    /// The external device's link, if the scene has one (a device master
    /// is not among `robots`).
    pub device: Option<&'a crate::device::DeviceModel>,
}
