//! The simulation: a compiled [`SimModel`], the [`SimData`] that changes,
//! and the step in two halves. [`Simulation::step_control`] reads the
//! plant into every robot's controller model and, at a control update,
//! runs the scene's channel, the controller and the operator's hand;
//! [`Simulation::step_apply`] applies the commands, integrates the plant
//! and lets the observers (the metrics, a user's own) watch. A caller can
//! read or replace the commands in between.

use super::channel_stage::ChannelStage;
use super::data::{SimData, SimRobotData};
use super::measure::MetricsObserver;
use super::model::{SimModel, SimRobotModel};
use super::observer::{ObserveError, Observer};
use crate::actuation::Actuators;
use crate::control::{
    ControlError, ControlInput, ControlOutput, Controller, RobotId, RobotState, Role, recycle,
};
use crate::device::DeviceInput;
use crate::metrics::Summary;
use crate::plant::robot::RobotBuild;
use crate::plant::sponge::SpongeShape;
use crate::plant::{Plant, PlantError};
use crate::timing::PhaseTimes;
use nalgebra::Vector3;
use std::path::{Path, PathBuf};

/// Why a simulation could not be built from a compiled model.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// The physics world could not be built.
    #[error("{file}: {source}")]
    Plant {
        /// Scene path.
        file: PathBuf,
        /// Plant error.
        source: PlantError,
    },
    /// The controller could not start on the initial state.
    #[error("{file}: the controller cannot start: {source}")]
    Init {
        /// Scene path.
        file: PathBuf,
        /// Why.
        source: ControlError,
    },
}

/// Why a step could not be completed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StepError {
    /// The physics diverged.
    #[error(transparent)]
    Plant(#[from] PlantError),
    /// A controller cannot go on (a singular configuration, for example).
    #[error("controller failed at t = {time_s:.4} s: {source}")]
    Control {
        /// Simulation time, s.
        time_s: f64,
        /// What failed.
        source: ControlError,
    },
    /// An observer failed (the recording could not be written...).
    #[error(transparent)]
    Observe(#[from] ObserveError),
}

/// A handle to an observer added with [`Simulation::add_observer`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObserverId(usize);

/// The deepest a robot may start inside the sponge, an object or another
/// robot without a warning, m.
pub const START_OVERLAP_TOLERANCE_M: f64 = 1e-3;

/// Closer than this, a saturated robot's link is reported as resting on
/// what it touches at the end of a run, m.
pub const TOUCH_GAP_M: f64 = 1e-3;

/// A simulation: its model, its data, and the observers that watch it.
pub struct Simulation {
    model: SimModel,
    data: SimData,
    metrics: MetricsObserver,
    observers: Vec<Option<Box<dyn Observer>>>,
    /// Whether the phases of the steps are timed now.
    timed: bool,
}

impl Simulation {
    /// The simulation of a compiled model at t = 0: the plant built, every
    /// robot observed, the scene's controller instantiated and initialized.
    pub fn new(mut model: SimModel) -> Result<Self, SimError> {
        let plant_err = |source| SimError::Plant {
            file: model.scene.clone(),
            source,
        };
        let mut plant = Plant::new(model.plant).map_err(plant_err)?;
        for r in &model.robots {
            plant
                .add_robot(RobotBuild {
                    name: r.name(),
                    model: &r.model,
                    q0: &r.info.q0,
                    shapes: &r.shapes,
                    friction: r.friction,
                })
                .map_err(plant_err)?;
        }
        if let Some(s) = &model.sponge {
            plant.set_sponge(s.clone()).map_err(plant_err)?;
        }
        for o in &model.objects {
            plant
                .add_box(&o.name, o.size_m, o.mass_kg, o.pose, o.friction, o.fixed)
                .map_err(plant_err)?;
        }
        // A start inside something runs, but measures nothing it should.
        for overlap in plant.interpenetrations(START_OVERLAP_TOLERANCE_M) {
            model.warnings.push(format!(
                "at the start, {overlap}: move the robot's base or its start (q0, ee_start) so that it starts outside"
            ));
        }
        let n = model.robots.len();
        let sponge_shape = plant
            .sponge
            .as_ref()
            .map(|s| s.state.observe_shape(&s.model));
        let zeros: Vec<Vec<f64>> = model
            .robots
            .iter()
            .map(|r| vec![0.0; r.info.q0.len()])
            .collect();
        let control_dt_s = model.control_dt_s();
        let data = SimData {
            step: 0,
            robots: model
                .robots
                .iter()
                .map(|r| {
                    let seed = crate::seed::sensors(model.seed, r.name());
                    SimRobotData::new(r, control_dt_s, seed)
                })
                .collect(),
            commands: zeros.clone(),
            applied: zeros,
            actuators: model
                .robots
                .iter()
                .map(|r| {
                    (!r.actuators.is_ideal())
                        .then(|| Actuators::new(&r.actuators, r.info.q0.len(), model.dt_s()))
                })
                .collect(),
            end_effector_forces_n: vec![None; n],
            // Zeros on the master's axes when no hand pushes it (a device
            // master's hand is not measured).
            operator_force_n: vec![
                0.0;
                model
                    .robots_of(Role::Master)
                    .next()
                    .map(|r| r.info.x0.len())
                    .or(model.device.as_ref().map(|d| d.axes))
                    .unwrap_or(0)
            ],
            device: model.device.as_ref().map(|d| DeviceInput::zeros(d.axes)),
            device_force_n: vec![0.0; model.device.as_ref().map_or(0, |d| d.axes)],
            plant,
            controller: model.controller.instantiate(),
            channel: None,
            sponge_shape,
            states: Vec::with_capacity(n),
            timers: PhaseTimes::default(),
        };
        let metrics = MetricsObserver::new(&model);
        let mut sim = Self {
            model,
            data,
            metrics,
            observers: Vec::new(),
            timed: false,
        };
        sim.init_controller().map_err(|source| SimError::Init {
            file: sim.model.scene.clone(),
            source,
        })?;
        Ok(sim)
    }

    /// Observes every robot now and initializes the controller on that
    /// state (and the scene's channel, when the controller reads it).
    pub(crate) fn init_controller(&mut self) -> Result<(), ControlError> {
        let with_task_dynamics = self.data.controller.needs_task_dynamics();
        let failed = self.observe_robots(with_task_dynamics);
        if let Some(e) = failed.filter(|_| with_task_dynamics) {
            return Err(e);
        }
        self.data.channel = match &self.model.task {
            Some(task) if self.data.controller.reads_channel() => {
                let d = &self.data;
                Some(ChannelStage::new(
                    &self.model,
                    task,
                    &robots_and_device(&d.robots, &d.device),
                ))
            }
            _ => None,
        };
        let (t_s, dt_s) = (self.data.time_s(&self.model), self.model.control_dt_s());
        let d = &mut self.data;
        let channel = d.channel.as_ref().map(|c| &c.samples);
        with_robot_states(&self.model, &d.robots, &mut d.states, |robots| {
            d.controller.init(&ControlInput {
                t_s,
                dt_s,
                robots,
                device: d.device.as_ref(),
                task: self.model.task.as_ref(),
                channel,
            })
        })
    }

    /// The constant model.
    pub fn model(&self) -> &SimModel {
        &self.model
    }

    /// The state.
    pub fn data(&self) -> &SimData {
        &self.data
    }

    /// The external device's values for the coming update (a device
    /// link's caller writes them between steps; None without a device).
    pub fn device_input_mut(&mut self) -> Option<&mut DeviceInput> {
        self.data.device.as_mut()
    }

    /// The force the master law asks a device to render, N, and the loop's
    /// X_L(t - T_b), Xdot_L(t - T_b) as the master received them at the
    /// last update (zeros under a controller that publishes no signals).
    pub fn device_reply(&mut self) -> (&mut [f64], &[f64], &[f64]) {
        let d = &mut self.data;
        let m = d.device_force_n.len();
        match d.controller.signals() {
            Some(s) if s.x_l_received.len() == m => {
                (&mut d.device_force_n, &s.x_l_received, &s.xd_l_received)
            }
            _ => (&mut d.device_force_n, &ZEROS[..m], &ZEROS[..m]),
        }
    }

    /// Time the phases of the coming steps (a profiled run), from zero.
    pub fn set_profiling(&mut self, on: bool) {
        self.timed = on;
        let d = &mut self.data;
        d.plant.profile = on;
        d.plant.sponge_s = 0.0;
        d.plant.rapier_s = 0.0;
        d.timers = PhaseTimes::default();
        d.controller.set_profiling(on);
    }

    /// Whether the phases of the steps are timed.
    pub fn is_profiling(&self) -> bool {
        self.timed
    }

    /// Adds to the time the recording took, s (a profiled run's record phase).
    pub fn add_record_time(&mut self, seconds: f64) {
        self.data.timers.record_s += seconds;
    }

    /// Whether every step of the run is done.
    pub fn is_finished(&self) -> bool {
        self.data.step >= self.model.total_steps
    }

    /// One whole step: [`Simulation::step_control`] then
    /// [`Simulation::step_apply`]. After it, each robot's `q`, `qd`, `x`,
    /// `xd` are the state read at the start of the step and the commands
    /// the torques the plant applied.
    pub fn step(&mut self) -> Result<(), StepError> {
        self.step_control()?;
        self.step_apply()
    }

    /// Every remaining step, then the summary (no recording: the session
    /// layer's [`crate::session::run`] adds it, the device and pacing).
    pub fn run_to_end(&mut self) -> Result<Summary, StepError> {
        let wall = std::time::Instant::now();
        while !self.is_finished() {
            self.step()?;
        }
        Ok(self.summary(wall.elapsed().as_secs_f64(), None))
    }

    /// The first half of a step: reads the plant and, at a control update,
    /// runs the scene's channel, the controller and the operator's hand
    /// (between updates the commands are held). The commands are then in
    /// [`Simulation::commands`]; a caller may read or replace them
    /// ([`Simulation::commands_mut`]) before [`Simulation::step_apply`].
    pub fn step_control(&mut self) -> Result<(), StepError> {
        let t = self.data.time_s(&self.model);
        let result = if self.data.step.is_multiple_of(self.model.control_every) {
            self.observe_and_control(t)
        } else {
            // Between control updates the torques are held; the state is
            // still read for the metrics and the recording.
            self.sense()
        };
        result.map_err(|source| StepError::Control { time_s: t, source })
    }

    /// The joint commands of every robot (`commands()[id.index()]`, a value
    /// per joint in URDF order, N m or N): what the controller computed in
    /// the last [`Simulation::step_control`], or held since its last update.
    pub fn commands(&self) -> &[Vec<f64>] {
        &self.data.commands
    }

    /// The torques the joints received at the last [`Simulation::step_apply`]:
    /// the commands through the actuators, clamped to the URDF's effort
    /// limits.
    pub fn applied(&self) -> &[Vec<f64>] {
        &self.data.applied
    }

    /// The commands, to replace between [`Simulation::step_control`] and
    /// [`Simulation::step_apply`]; a replacement is held like the
    /// controller's own until its next update.
    pub fn commands_mut(&mut self) -> &mut [Vec<f64>] {
        &mut self.data.commands
    }

    /// The second half of a step: the commands through the actuators,
    /// clamped to the URDF's effort limits, act on the plant over one step;
    /// the controller, the metrics and the observers see the result.
    pub fn step_apply(&mut self) -> Result<(), StepError> {
        let t = self.data.time_s(&self.model);
        let mut lap = crate::timing::Lap::start();
        let d = &mut self.data;
        for (((cmd, out), act), r) in d
            .commands
            .iter()
            .zip(d.applied.iter_mut())
            .zip(d.actuators.iter_mut())
            .zip(&d.robots)
        {
            match act {
                None => out.copy_from_slice(cmd),
                Some(a) => a.apply(cmd, &r.kernels, out),
            }
        }
        if self.timed {
            d.timers.actuation_s += lap.lap();
        }
        d.plant.step(&mut d.applied)?;
        let mut lap = crate::timing::Lap::start();
        d.controller.after_step(t, &d.applied);
        d.sponge_shape = d
            .plant
            .sponge
            .as_ref()
            .map(|s| s.state.observe_shape(&s.model));
        d.step += 1;
        self.metrics.step(&self.model, &self.data)?;
        for o in self.observers.iter_mut().flatten() {
            o.step(&self.model, &self.data)?;
        }
        if self.timed {
            self.data.timers.metrics_s += lap.lap();
        }
        Ok(())
    }

    /// Adds an observer: it watches every following step and adds its
    /// measures to the summary.
    pub fn add_observer(&mut self, observer: Box<dyn Observer>) -> ObserverId {
        self.observers.push(Some(observer));
        ObserverId(self.observers.len() - 1)
    }

    /// An observer added with [`Self::add_observer`], read in place as its
    /// own type; `None` if the id was removed or is of another type.
    pub fn observer<O: Observer>(&self, id: ObserverId) -> Option<&O> {
        let o: &dyn Observer = self.observers.get(id.0)?.as_deref()?;
        (o as &dyn std::any::Any).downcast_ref::<O>()
    }

    /// Takes an observer back; it watches no more steps.
    pub fn remove_observer(&mut self, id: ObserverId) -> Option<Box<dyn Observer>> {
        self.observers.get_mut(id.0).and_then(Option::take)
    }

    /// End-effector positions of the slaves now, and the sponge's shape.
    pub fn grasp_geometry(&self) -> (Vec<Vector3<f64>>, Option<SpongeShape>) {
        let ee = self
            .model
            .robots_of(Role::Slave)
            .map(|r| ee_position(r, &self.data.plant))
            .collect();
        (ee, self.data.sponge_shape.clone())
    }

    /// Reads every robot's joint state and end-effector pose and velocity
    /// (kinematics only), for a step without a control update.
    fn sense(&mut self) -> Result<(), ControlError> {
        let mut lap = crate::timing::Lap::start();
        let d = &mut self.data;
        for (r, s) in self.model.robots.iter().zip(d.robots.iter_mut()) {
            s.sense(r, &d.plant)
                .map_err(|source| ControlError::Kernel {
                    robot: r.name().to_string(),
                    source,
                })?;
        }
        if self.timed {
            self.data.timers.model_s += lap.lap();
        }
        Ok(())
    }

    /// Observes every robot (through its sensors); the first failure, if
    /// any (the robots that failed are marked so).
    fn observe_robots(&mut self, with_task_dynamics: bool) -> Option<ControlError> {
        let d = &mut self.data;
        let mut failed = None;
        let mut lap = crate::timing::Lap::start();
        for ((r, s), applied) in self
            .model
            .robots
            .iter()
            .zip(d.robots.iter_mut())
            .zip(&d.applied)
        {
            s.read(r, &d.plant, applied);
        }
        if self.timed {
            d.timers.sensing_s += lap.lap();
        }
        for (r, s) in self.model.robots.iter().zip(d.robots.iter_mut()) {
            match s.update_model(r, with_task_dynamics) {
                Ok(()) => s.observed = true,
                Err(source) => {
                    s.observed = false;
                    failed.get_or_insert_with(|| ControlError::Kernel {
                        robot: r.name().to_string(),
                        source,
                    });
                }
            }
        }
        if self.timed {
            d.timers.model_s += lap.lap();
        }
        failed
    }

    /// Reads the plant, updates every controller model (with the
    /// task-space dynamics when the controller needs them), runs the
    /// scene's channel, the controller and the operator's hand: torques
    /// into the commands, end-effector forces onto the plant.
    fn observe_and_control(&mut self, t: f64) -> Result<(), ControlError> {
        let dt = self.model.control_dt_s();
        let with_task_dynamics = self.data.controller.needs_task_dynamics();
        let mut lap = crate::timing::Lap::start();
        // Without task dynamics a robot whose kernels fail (a diverging
        // state) gets zero torque for the control period and the plant's
        // divergence check reports it; with them it is the controller's
        // error.
        if let Some(e) = self.observe_robots(with_task_dynamics)
            && with_task_dynamics
        {
            return Err(e);
        }
        // The sensing and model phases were timed by observe_robots.
        lap.lap();
        let d = &mut self.data;
        if let (Some(stage), Some(task)) = (d.channel.as_mut(), &self.model.task) {
            stage.update(t, task, &robots_and_device(&d.robots, &d.device));
            if self.timed {
                d.timers.channel_s += lap.lap();
            }
        }
        let channel = d.channel.as_ref().map(|c| &c.samples);
        with_robot_states(&self.model, &d.robots, &mut d.states, |robots| {
            d.controller.control(
                &ControlInput {
                    t_s: t,
                    dt_s: dt,
                    robots,
                    device: d.device.as_ref(),
                    task: self.model.task.as_ref(),
                    channel,
                },
                &mut ControlOutput {
                    torques: &mut d.commands,
                    end_effector_forces_n: &mut d.end_effector_forces_n,
                    device_force_n: &mut d.device_force_n,
                },
            )
        })?;
        for (tau, s) in d.commands.iter_mut().zip(&d.robots) {
            if !s.observed {
                tau.iter_mut().for_each(|x| *x = 0.0);
            }
        }
        // The operator's hand: a plant input on the master's end effector.
        let mut hand = None;
        if let Some(op) = &self.model.operator {
            let s = &d.robots[op.robot.index()];
            match (&d.device, op.from_device) {
                (Some(dev), true) => d.operator_force_n.copy_from_slice(&dev.force_n),
                _ => op.hand.force(t, &s.x, &s.xd, &mut d.operator_force_n),
            }
            hand = Some((op.robot, s.task.axes.world_force(&d.operator_force_n)));
        }
        apply_end_effector_forces(&self.model, d, hand);
        if self.timed {
            // Includes the controller's own delay lines, taken out when
            // the phases are read.
            self.data.timers.control_s += lap.lap();
        }
        Ok(())
    }

    /// Replaces the controller of every robot (before the run, or between
    /// steps): it is initialized on the state now and runs from the next
    /// control update, with no end-effector force left from the old one.
    pub fn set_controller(&mut self, controller: Box<dyn Controller>) -> Result<(), ControlError> {
        self.data.controller = controller;
        self.data
            .end_effector_forces_n
            .iter_mut()
            .for_each(|f| *f = None);
        apply_end_effector_forces(&self.model, &mut self.data, None);
        self.init_controller()
    }

    /// The controller.
    pub fn controller(&self) -> &dyn Controller {
        self.data.controller.as_ref()
    }

    /// The controller as its own type `C`, when it is one (a controller
    /// the caller installed, read back).
    pub fn controller_as<C: Controller>(&self) -> Option<&C> {
        (self.data.controller.as_ref() as &dyn std::any::Any).downcast_ref::<C>()
    }

    /// The summary of the steps done so far, taking `wall_s` seconds.
    pub fn summary(&self, wall_s: f64, rrd: Option<&Path>) -> Summary {
        let steps = self.data.step;
        let sim_time_s = steps as f64 * self.model.dt_s();
        let mut s = Summary {
            scene: self.model.scene.display().to_string(),
            sim_time_s,
            wall_time_s: wall_s,
            real_time_factor: if wall_s > 0.0 {
                sim_time_s / wall_s
            } else {
                0.0
            },
            steps,
            rrd: rrd.map(|p| p.display().to_string()),
            warnings: self.model.warnings.clone(),
            ..Default::default()
        };
        let names: Vec<String> = self
            .model
            .robots
            .iter()
            .map(|r| r.name().to_string())
            .collect();
        self.metrics.write(&mut s, &names, self.model.dt_s());
        s.controller = self.data.controller.name().to_string();
        self.data
            .controller
            .summarize(&mut s, &names, self.model.dt_s());
        for o in self.observers.iter().flatten() {
            o.summarize(&mut s);
        }
        if let Some(sim) = &self.data.plant.sponge {
            let obs = sim.state.observe(&sim.model);
            s.sponge_centroid_final_m = [obs.centroid_m.x, obs.centroid_m.y, obs.centroid_m.z];
            s.sponge_compression_final_m = obs.compression_m;
            s.sponge_substeps = sim.substeps;
        }
        s.sensors_profile = self.model.sensors_profile.name().to_string();
        for (r, d) in self.model.robots.iter().zip(&self.data.robots) {
            if let Some(e) = d.sensing_errors() {
                s.sensing_error.insert(r.name().to_string(), e);
            }
        }
        for (r, pr) in self.model.robots.iter().zip(&self.data.plant.robots) {
            s.clamped_steps.insert(
                r.name().to_string(),
                pr.clamp_counts.iter().copied().max().unwrap_or(0),
            );
            if let Some(ik) = &r.ik {
                s.ee_start.insert(r.name().to_string(), ik.clone());
            }
        }
        let grasp_width_m = self
            .model
            .task
            .as_ref()
            .and_then(|t| t.grasp.as_ref())
            .map(|g| g.grasp_width_m);
        // What a saturated arm's links rest on at the end.
        let touching = crate::metrics::checks::saturated_robots(&s)
            .filter_map(|name| {
                let id = self.model.robot_id(name)?;
                Some((name.to_string(), self.data.plant.touching(id, TOUCH_GAP_M)))
            })
            .collect();
        let checks = crate::metrics::checks::run_warnings(&s, grasp_width_m, &touching);
        s.warnings.extend(checks);
        s
    }
}

/// Zeros for a device reply under a controller without loop signals.
static ZEROS: [f64; crate::device::protocol::MAX_AXES] = [0.0; crate::device::protocol::MAX_AXES];

/// The robots' states and the device input, for the channel stage.
fn robots_and_device<'a>(
    robots: &'a [SimRobotData],
    device: &'a Option<DeviceInput>,
) -> super::channel_stage::Ends<'a> {
    super::channel_stage::Ends { robots, device }
}

/// Calls `f` with the controller's view of every robot, built in `buffer`
/// (kept empty between calls, so no update allocates).
fn with_robot_states<R>(
    model: &SimModel,
    robots: &[SimRobotData],
    buffer: &mut Vec<RobotState<'static>>,
    f: impl FnOnce(&[RobotState<'_>]) -> R,
) -> R {
    let mut states = recycle(std::mem::take(buffer));
    states.extend(model.robots.iter().zip(robots).map(|(r, s)| s.view(r)));
    let r = f(&states);
    *buffer = recycle(states);
    r
}

/// The controller's end-effector forces, plus the operator's hand on its
/// robot, onto the plant (`None`: none).
fn apply_end_effector_forces(
    model: &SimModel,
    d: &mut SimData,
    hand: Option<(RobotId, Vector3<f64>)>,
) {
    for (r, f) in model.robots.iter().zip(&d.end_effector_forces_n) {
        let f = match hand {
            Some((id, h)) if id == r.id() => Some(f.map_or(h, |c| c + h)),
            _ => *f,
        };
        let link = &r.model.links[r.model.ee_link];
        d.plant
            .set_external_force(r.id(), link, Vector3::zeros(), f);
    }
}

/// End-effector position of robot `r` in the plant now (from its body pose).
pub(crate) fn ee_position(r: &SimRobotModel, plant: &Plant) -> Vector3<f64> {
    plant
        .link_pose(r.id(), &r.model.links[r.model.ee_link])
        .translation
        .vector
}
