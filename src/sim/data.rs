//! Everything of a simulation that changes: the plant, every robot's state
//! as its controller model sees it, the commands, the controller, the
//! scene channel's samples.

use super::channel_stage::ChannelStage;
use super::model::{SimModel, SimRobotModel};
use crate::actuation::Actuators;
use crate::control::{ChannelSamples, Controller, LoopSignals, RobotId, RobotState};
use crate::device::DeviceInput;
use crate::metrics::SensingErrors;
use crate::model::{KernelError, RobotData, TaskSpace, dynamics, kinematics};
use crate::plant::Plant;
use crate::plant::sponge::SpongeShape;
use crate::sensing::{Reading, RobotSensors};
use crate::timing::PhaseTimes;
use nalgebra::Vector3;

/// One robot's state as its controller sees it (what its sensors measured
/// at the last update, or the plant's own state under ideal sensing) and
/// what its controller model computed from it; with sensors, the true
/// state beside.
pub struct SimRobotData {
    /// Joint positions, rad or m (URDF joint order), as measured.
    pub q: Vec<f64>,
    /// Joint velocities, as measured or estimated.
    pub qd: Vec<f64>,
    /// End-effector task position, m (of the measured q).
    pub x: Vec<f64>,
    /// End-effector task velocity.
    pub xd: Vec<f64>,
    /// End-effector task acceleration J qdd + Jdot qd, when the sensing
    /// stage estimates qdd (else empty).
    pub xdd: Vec<f64>,
    /// The controller model's kernels at (q, qd).
    pub kernels: RobotData,
    /// Task-space quantities of the controller model.
    pub task: TaskSpace,
    /// The environment's force on the pad along the task axes, N (at the
    /// last control update, as measured).
    pub force: Vec<f64>,
    /// Whether the kernels succeeded at the last control update.
    pub observed: bool,
    /// The sensing stage, when the robot's sensors are not ideal.
    pub(super) sensing: Option<Box<Sensing>>,
}

/// A robot's sensors in a run, the true state they measure and how far
/// their readings were from it.
pub(super) struct Sensing {
    pub(super) sensors: RobotSensors,
    /// The plant's state, read every step.
    pub(super) truth: Reading,
    /// What the sensors gave at the last update.
    pub(super) reading: Reading,
    /// Sums of squared reading errors and their counts: q, qd, force.
    pub(super) error_sq: [f64; 3],
    pub(super) error_n: [u64; 3],
}

impl SimRobotData {
    pub(super) fn new(r: &SimRobotModel, control_dt_s: f64, seed: u64) -> Self {
        let (n, k) = (r.info.q0.len(), r.info.x0.len());
        Self {
            q: r.info.q0.clone(),
            qd: vec![0.0; n],
            x: r.info.x0.clone(),
            xd: vec![0.0; k],
            xdd: Vec::new(),
            kernels: r.info.model.make_data(),
            task: r.task.clone(),
            force: vec![0.0; k],
            observed: false,
            sensing: (!r.sensors.is_ideal()).then(|| {
                Box::new(Sensing {
                    sensors: RobotSensors::new(
                        &r.sensors,
                        n,
                        r.info.axes.rows(),
                        control_dt_s,
                        seed,
                    ),
                    truth: Reading::zeros(n, k),
                    reading: Reading::zeros(n, k),
                    error_sq: [0.0; 3],
                    error_n: [0; 3],
                })
            }),
        }
    }

    /// The robot's true joint positions (the plant's, read at the last
    /// step).
    pub fn true_q(&self) -> &[f64] {
        self.sensing.as_ref().map_or(&self.q, |s| &s.truth.q)
    }

    /// The robot's true joint velocities.
    pub fn true_qd(&self) -> &[f64] {
        self.sensing.as_ref().map_or(&self.qd, |s| &s.truth.qd)
    }

    /// Whether its sensors are not ideal (its readings differ from the
    /// truth).
    pub fn is_sensed(&self) -> bool {
        self.sensing.is_some()
    }

    /// How far its readings were from the truth so far (None under ideal
    /// sensing).
    pub fn sensing_errors(&self) -> Option<SensingErrors> {
        self.sensing.as_ref().map(|s| {
            let rms = |i: usize| (s.error_sq[i] / s.error_n[i].max(1) as f64).sqrt();
            SensingErrors {
                q_rms: rms(0),
                qd_rms: rms(1),
                force_rms_n: rms(2),
            }
        })
    }

    /// Its measured pad force at the last update, and the true one.
    pub fn measured_and_true_force(&self) -> Option<(&[f64], &[f64])> {
        self.sensing
            .as_ref()
            .map(|s| (s.reading.force.as_slice(), s.truth.force.as_slice()))
    }

    /// Reads the robot's state from the plant, through its sensors (with
    /// the torque `applied` over the period that ended): q, qd and the pad
    /// force as the controller will see them.
    pub(super) fn read(&mut self, r: &SimRobotModel, plant: &Plant, applied: &[f64]) {
        let pad = &plant.pad_contact(r.id()).force_n;
        let Some(s) = self.sensing.as_deref_mut() else {
            plant.read_state(r.id(), &mut self.q, &mut self.qd);
            self.task.axes.force_on_axes(pad, &mut self.force);
            return;
        };
        plant.read_state(r.id(), &mut s.truth.q, &mut s.truth.qd);
        self.task.axes.force_on_axes(pad, &mut s.truth.force);
        s.sensors
            .measure(&s.truth, applied, &self.kernels, &mut s.reading);
        self.q.copy_from_slice(&s.reading.q);
        self.qd.copy_from_slice(&s.reading.qd);
        self.force.copy_from_slice(&s.reading.force);
        for (which, (m, t)) in [
            (0, (&s.reading.q, &s.truth.q)),
            (1, (&s.reading.qd, &s.truth.qd)),
        ] {
            for (a, b) in m.iter().zip(t.iter()) {
                s.error_sq[which] += (a - b) * (a - b);
                s.error_n[which] += 1;
            }
        }
        let linear = self.task.axes.rows().iter().map(|&row| row < 3);
        for ((a, b), lin) in s.reading.force.iter().zip(&s.truth.force).zip(linear) {
            if lin {
                s.error_sq[2] += (a - b) * (a - b);
                s.error_n[2] += 1;
            }
        }
    }

    /// The controller model at what was read: kernels, task position and
    /// velocity (and acceleration, when the sensors estimate it), and the
    /// task-space dynamics when `with_task_dynamics`.
    pub(super) fn update_model(
        &mut self,
        r: &SimRobotModel,
        with_task_dynamics: bool,
    ) -> Result<(), KernelError> {
        dynamics::compute_all(&r.info.model, &mut self.kernels, &self.q, &self.qd)?;
        if with_task_dynamics {
            self.task.compute(&self.kernels)?;
        }
        self.task_from_kinematics();
        if let Some(qdd) = self.sensing.as_ref().and_then(|s| s.sensors.acceleration()) {
            // Xddot = J qdd + Jdot qd on the task rows.
            self.xdd.resize(self.x.len(), 0.0);
            for (o, &row) in self.xdd.iter_mut().zip(self.task.axes.rows()) {
                *o = self.kernels.jdot_qdot[row]
                    + (0..qdd.len())
                        .map(|k| self.kernels.jacobian[(row, k)] * qdd[k])
                        .sum::<f64>();
            }
        }
        Ok(())
    }

    /// Reads the state between control updates: under ideal sensing the
    /// joint state and the end effector's pose and task position and
    /// velocity (kinematics only: the dynamics kept are those of the last
    /// control update); with sensors only the true state (the readings
    /// are taken at the updates).
    pub(super) fn sense(&mut self, r: &SimRobotModel, plant: &Plant) -> Result<(), KernelError> {
        if let Some(s) = self.sensing.as_deref_mut() {
            plant.read_state(r.id(), &mut s.truth.q, &mut s.truth.qd);
            return Ok(());
        }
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

    /// The controller's view of this robot (`r` is its model): what a
    /// controller reads of it at an update.
    pub fn view<'a>(&'a self, r: &'a SimRobotModel) -> RobotState<'a> {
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
            xdd: (!self.xdd.is_empty()).then_some(self.xdd.as_slice()),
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
    /// place).
    pub commands: Vec<Vec<f64>>,
    /// The torques the joints received at the last step: the commands
    /// through the actuators, clamped to the URDF's effort limits.
    pub applied: Vec<Vec<f64>>,
    /// Every robot's actuators (None: ideal, the command is applied).
    pub(super) actuators: Vec<Option<Actuators>>,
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
