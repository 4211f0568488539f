//! The controller API: what a whole-loop controller sees at a control
//! update and what it returns. The built-in kinds (`none`, `joint_pd`,
//! `task_pd` in [`super::pd`], the teleoperation loop `hosmc`, `smc`, `pd`
//! in [`crate::teleop`]) implement [`Controller`] and are named by
//! [`super::registry`]; so can a researcher's own controller, installed
//! with [`crate::runner::Simulation::set_controller`] (see
//! `examples/custom_controller.rs`).

use crate::compile::RobotId;
use crate::metrics::Summary;
use crate::model::{RobotData, RobotModel, TaskSpace};
use crate::scene::Role;
use nalgebra::Vector3;
use std::any::Any;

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
    /// End-effector task position, m (rad for rotation axes).
    pub x: &'a [f64],
    /// End-effector task velocity.
    pub xd: &'a [f64],
    /// The environment's force on the end effector's pad along the task
    /// axes, N (measured; zero on rotation axes).
    pub force: &'a [f64],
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
    pub device: Option<&'a crate::device::DeviceInput>,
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
    /// A state the controller cannot handle (a singular configuration, a
    /// failed decomposition), naming the robot.
    #[error("{0}")]
    Failed(String),
}

/// A whole-loop controller: every robot's commands at every control update.
/// `Send`, so a simulation can run on another thread (a study's worker);
/// `Any`, so an observer that knows the concrete type can read it
/// (`&dyn Controller as &dyn Any`).
pub trait Controller: Any + Send {
    /// The name a summary reports (`control.kind` for the built-ins).
    fn name(&self) -> &str;

    /// Whether the task-space dynamics (M_x, C_x, G_x) must be computed
    /// before [`Controller::control`]; J and the joint-space kernels always
    /// are. With them a singular task Jacobian stops the run with the
    /// controller's error; without them `RobotState::task` holds only the
    /// axes and the Jacobian of the last computation.
    fn needs_task_dynamics(&self) -> bool {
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

    /// Adds the controller's own measures to the run's summary; `robots`
    /// names the robots in scene order, `dt_s` is the physics step.
    fn summarize(&self, _summary: &mut Summary, _robots: &[String], _dt_s: f64) {}
}
