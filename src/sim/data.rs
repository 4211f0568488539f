//! Everything of a simulation that changes: the plant, every robot's state
//! as its controller model sees it, the commands, the controller, the
//! scene channel's samples.

use super::channel_stage::ChannelStage;
use super::model::{SimModel, SimRobotModel};
use crate::control::{ChannelSamples, Controller, LoopSignals, RobotId, RobotState};
use crate::device::DeviceInput;
use crate::model::{KernelError, RobotData, TaskSpace, dynamics, kinematics};
use crate::plant::Plant;
use crate::plant::sponge::SpongeShape;
use crate::timing::PhaseTimes;
use nalgebra::Vector3;

/// One robot's state: what the plant measured at the last step and what
/// its controller model computed from it.
#[derive(Debug, Clone)]
pub struct SimRobotData {
    /// Joint positions, rad or m (URDF joint order).
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// End-effector task position, m.
    pub x: Vec<f64>,
    /// End-effector task velocity.
    pub xd: Vec<f64>,
    /// The controller model's kernels at (q, qd).
    pub kernels: RobotData,
    /// Task-space quantities of the controller model.
    pub task: TaskSpace,
    /// The environment's force on the pad along the task axes, N (at the
    /// last control update).
    pub force: Vec<f64>,
    /// Whether the kernels succeeded at the last control update.
    pub observed: bool,
}

impl SimRobotData {
    pub(super) fn new(r: &SimRobotModel) -> Self {
        let (n, k) = (r.info.q0.len(), r.info.x0.len());
        Self {
            q: r.info.q0.clone(),
            qd: vec![0.0; n],
            x: r.info.x0.clone(),
            xd: vec![0.0; k],
            kernels: r.info.model.make_data(),
            task: r.task.clone(),
            force: vec![0.0; k],
            observed: false,
        }
    }

    /// Reads the joint state from the plant and updates the controller
    /// model: kernels, task position and velocity, and the task-space
    /// dynamics when `with_task_dynamics`.
    pub(super) fn observe(
        &mut self,
        r: &SimRobotModel,
        plant: &Plant,
        with_task_dynamics: bool,
    ) -> Result<(), KernelError> {
        plant.read_state(r.id(), &mut self.q, &mut self.qd);
        dynamics::compute_all(&r.info.model, &mut self.kernels, &self.q, &self.qd)?;
        if with_task_dynamics {
            self.task.compute(&self.kernels)?;
        }
        self.task_from_kinematics();
        Ok(())
    }

    /// Reads the joint state and the end effector's pose and task position
    /// and velocity (kinematics only: the dynamics kept are those of the
    /// last control update).
    pub(super) fn sense(&mut self, r: &SimRobotModel, plant: &Plant) -> Result<(), KernelError> {
        plant.read_state(r.id(), &mut self.q, &mut self.qd);
        kinematics::jacobian(&r.info.model, &mut self.kernels, &self.q)?;
        self.task_from_kinematics();
        Ok(())
    }

    /// X and Xdot = J qdot on the task axes from the current kinematics.
    fn task_from_kinematics(&mut self) {
        self.task
            .axes
            .position(&self.kernels.world_from_ee, &mut self.x);
        for (o, &row) in self.xd.iter_mut().zip(self.task.axes.rows()) {
            *o = (0..self.qd.len())
                .map(|k| self.kernels.jacobian[(row, k)] * self.qd[k])
                .sum();
        }
    }

    /// The controller's view of this robot.
    pub(super) fn view<'a>(&'a self, r: &'a SimRobotModel) -> RobotState<'a> {
        RobotState {
            id: r.info.id,
            name: &r.info.name,
            observed: self.observed,
            role: r.info.role,
            model: &r.info.model,
            data: &self.kernels,
            task: &self.task,
            q: &self.q,
            qd: &self.qd,
            q0: &r.info.q0,
            x0: &r.info.x0,
            x: &self.x,
            xd: &self.xd,
            force: &self.force,
        }
    }
}

/// Everything of a simulation that changes.
pub struct SimData {
    /// Steps done; the time is `step * dt`.
    pub step: u64,
    /// Robots, scene order: `robots[id.index()]`.
    pub robots: Vec<SimRobotData>,
    /// Joint commands of every robot (a value per joint, N m or N): what
    /// the controller computed at the last update (or a caller put in their
    /// place); after [`super::Simulation::step_apply`], as the plant
    /// applied them (clamped to the URDF's effort limits).
    pub commands: Vec<Vec<f64>>,
    /// The controller's end-effector forces, world frame, N.
    pub end_effector_forces_n: Vec<Option<Vector3<f64>>>,
    /// The operator's force F_h on the master's task axes, N (last update).
    pub operator_force_n: Vec<f64>,
    /// The external device's values for the coming update (the caller
    /// writes them between steps; None without a device).
    pub device: Option<DeviceInput>,
    /// The master law's task force U_m for the device to render, N (last
    /// update; empty without a device).
    pub device_force_n: Vec<f64>,
    /// The physics world.
    pub plant: Plant,
    /// The controller of every robot.
    pub controller: Box<dyn Controller>,
    /// The scene's channel stage (when the scene has a task and the
    /// controller reads it).
    pub(super) channel: Option<ChannelStage>,
    /// The sponge's shape after the last step (at rest before the first).
    pub sponge_shape: Option<SpongeShape>,
    /// Views of the robots handed to the controller (empty between updates).
    pub(super) states: Vec<RobotState<'static>>,
    /// The simulation's own phase timers of a profiled run (see
    /// [`SimData::phase_times`]).
    pub(super) timers: PhaseTimes,
}

impl SimData {
    /// The time of the next step's start, s.
    pub fn time_s(&self, model: &SimModel) -> f64 {
        self.step as f64 * model.dt_s()
    }

    /// Seconds spent so far in each phase of the steps of a profiled run
    /// (zero when the run is not profiled): the simulation's own timers,
    /// the plant's (rapier, sponge) and the controller's delay lines.
    pub fn phase_times(&self) -> PhaseTimes {
        let channel_s = self.timers.channel_s + self.controller.channel_time_s();
        PhaseTimes {
            channel_s,
            // The controller's delay lines are timed inside its update.
            control_s: self.timers.control_s - self.controller.channel_time_s(),
            rapier_s: self.plant.rapier_s,
            sponge_s: self.plant.sponge_s,
            ..self.timers
        }
    }

    /// The robot of `id`.
    pub fn robot(&self, id: RobotId) -> &SimRobotData {
        &self.robots[id.index()]
    }

    /// What the scene's channel delivered at the last update, when the
    /// controller reads it.
    pub fn channel(&self) -> Option<&ChannelSamples> {
        self.channel.as_ref().map(|c| &c.samples)
    }

    /// The loop's signals of the last update, when the controller
    /// publishes them.
    pub fn signals(&self) -> Option<&LoopSignals> {
        self.controller.signals()
    }
}
