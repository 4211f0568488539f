//! The simulation: a compiled [`SimModel`], the [`SimData`] that changes,
//! and the step in two halves. [`Simulation::step_control`] reads the
//! plant into every robot's controller model and, at a control update,
//! runs the controller and the operator's hand; [`Simulation::step_apply`]
//! applies the commands, integrates the plant and lets the observers
//! (metrics, recording) watch. A caller can read or replace the commands in
//! between.

use crate::compile::{RobotId, SimModel, SimRobotModel, compile};
use crate::control::{ControlError, ControlInput, ControlOutput, Controller, RobotState, recycle};
use crate::device::{DeviceError, DeviceInput, DeviceLink};
use crate::metrics::Summary;
use crate::model::{RobotData, TaskSpace, dynamics};
use crate::observe::{MetricsObserver, ObserveError, Observer, Profile, ProfileObserver};
use crate::plant::robot::RobotBuild;
use crate::plant::{Plant, PlantError};
use crate::record::observer::RecordingObserver;
use crate::record::{RecordError, RecordTarget, VIEWER_CONNECT_TIMEOUT, ViewerLink};
use crate::scene::{LoadedScene, SceneErrors};
use crate::teleop::Teleop;
use crate::timing::PhaseTimes;
use nalgebra::Vector3;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Why a run could not start or finish.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The scene is invalid: every error found, each at its place.
    #[error(transparent)]
    Scene(#[from] SceneErrors),
    /// A robot's URDF could not be used (outside a scene: a scene's URDF
    /// errors are scene errors).
    #[error("robot '{robot}' ({file}): {message}")]
    Robot {
        /// Name of the robot.
        robot: String,
        /// URDF path.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The physics world could not be built from a compiled scene.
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
    /// The recording failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The external device's link failed.
    #[error(transparent)]
    Device(#[from] DeviceError),
    /// An observer failed.
    #[error(transparent)]
    Observe(#[from] ObserveError),
    /// A signal stopped a run whose caller needs it whole (a benchmark's
    /// row): nothing of it is reported.
    #[error("stopped by a signal before the run finished")]
    Interrupted,
    /// The simulation diverged (or a controller met a state it cannot
    /// handle); the summary and recording cover the run up to the last good
    /// step.
    #[error("{source}; the recording up to that point is {}", rrd.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "not written (--no-record)".into()))]
    Diverged {
        /// What diverged, when.
        source: StepError,
        /// Summary of the run up to the divergence.
        summary: Box<Summary>,
        /// The recording, if any.
        rrd: Option<PathBuf>,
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
    #[error("controller failed at t = {time_s:.4} s: {message}")]
    Control {
        /// Simulation time, s.
        time_s: f64,
        /// What failed, naming the robot.
        message: String,
    },
    /// An observer failed (the recording could not be written...).
    #[error(transparent)]
    Observe(#[from] ObserveError),
}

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
    fn new(r: &SimRobotModel) -> Self {
        let (n, k) = (r.q0.len(), r.x0.len());
        Self {
            q: r.q0.clone(),
            qd: vec![0.0; n],
            x: r.x0.clone(),
            xd: vec![0.0; k],
            kernels: r.ctrl_model.make_data(),
            task: r.task.clone(),
            force: vec![0.0; k],
            observed: false,
        }
    }

    /// Reads the joint state from the plant and updates the controller
    /// model: kernels, task position and velocity, and the task-space
    /// dynamics when `with_task_dynamics`.
    fn observe(
        &mut self,
        r: &SimRobotModel,
        plant: &Plant,
        with_task_dynamics: bool,
    ) -> Result<(), crate::model::KernelError> {
        plant.read_state(r.id.index(), &mut self.q, &mut self.qd);
        dynamics::compute_all(&r.ctrl_model, &mut self.kernels, &self.q, &self.qd)?;
        if with_task_dynamics {
            self.task.compute(&self.kernels)?;
        }
        self.task_from_kinematics();
        Ok(())
    }

    /// Reads the joint state and the end effector's pose and task position
    /// and velocity (kinematics only: the dynamics kept are those of the
    /// last control update).
    fn sense(&mut self, r: &SimRobotModel, plant: &Plant) -> Result<(), crate::model::KernelError> {
        plant.read_state(r.id.index(), &mut self.q, &mut self.qd);
        crate::model::kinematics::jacobian(&r.ctrl_model, &mut self.kernels, &self.q)?;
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
}

/// Everything of a simulation that changes.
pub struct SimData {
    /// Steps done; the time is `step * dt`.
    pub step: u64,
    /// Robots, scene order: `robots[id.index()]`.
    pub robots: Vec<SimRobotData>,
    /// Joint commands of every robot (a value per joint, N m or N): what
    /// the controller computed at the last update (or a caller put in their
    /// place); after [`Simulation::step_apply`], as the plant applied them
    /// (clamped to the URDF's effort limits).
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
    /// The sponge's shape after the last step (at rest before the first).
    pub sponge_shape: Option<crate::plant::sponge::SpongeShape>,
    /// Views of the robots handed to the controller (empty between updates).
    states: Vec<RobotState<'static>>,
    /// The simulation's own phase timers of a profiled run (see
    /// [`SimData::phase_times`]).
    timers: PhaseTimes,
}

impl SimData {
    /// The time of the next step's start, s.
    pub fn time_s(&self, model: &SimModel) -> f64 {
        self.step as f64 * model.dt_s()
    }

    /// Seconds spent so far in each phase of the steps of a profiled run
    /// (zero when the run is not profiled): the simulation's own timers,
    /// the plant's (rapier, sponge) and the channel's.
    pub fn phase_times(&self) -> PhaseTimes {
        let channel_s = self.teleop().map_or(0.0, |tp| tp.channel_s);
        PhaseTimes {
            channel_s,
            // The channel is timed inside the controller's update.
            control_s: self.timers.control_s - channel_s,
            rapier_s: self.plant.rapier_s,
            sponge_s: self.plant.sponge_s,
            ..self.timers
        }
    }

    /// The robot of `id`.
    pub fn robot(&self, id: RobotId) -> &SimRobotData {
        &self.robots[id.index()]
    }

    /// The teleoperation loop, when it is the controller.
    pub fn teleop(&self) -> Option<&Teleop> {
        teleop_of(self.controller.as_ref())
    }

    fn teleop_mut(&mut self) -> Option<&mut Teleop> {
        (self.controller.as_mut() as &mut dyn std::any::Any).downcast_mut::<Teleop>()
    }
}

/// The teleoperation loop, when `controller` is one.
fn teleop_of(controller: &dyn Controller) -> Option<&Teleop> {
    (controller as &dyn std::any::Any).downcast_ref::<Teleop>()
}

/// Options of a run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Where to write the recording (`None`: no recording).
    pub rrd: Option<PathBuf>,
    /// Show a progress bar.
    pub progress: bool,
    /// Set asynchronously (Ctrl-C) to stop the run early, cleanly.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Time each phase of the step and each step, into
    /// [`Simulation::profile`].
    pub profile: bool,
    /// Pace the run to the wall clock: 1.0 is real time, 0.5 half speed.
    pub realtime: Option<f64>,
    /// Stream the recording live to the Rerun viewer at this gRPC URL
    /// (beside the file when `rrd` is set too).
    pub viewer: Option<String>,
    /// Run a scene with an external device (`[device]`): open its link,
    /// wait for it, keep to the wall clock. Off, such a scene is refused
    /// (a check, a benchmark or a study has no device to wait for).
    pub live_device: bool,
}

/// A simulation: its model, its data, and the observers that watch it.
pub struct Simulation {
    model: SimModel,
    data: SimData,
    metrics: MetricsObserver,
    /// Whether the last run was stopped by the interrupt flag.
    pub interrupted: bool,
    /// The profile of the last run made with [`RunOptions::profile`].
    pub profile: Option<Profile>,
    /// Whether the phases of the steps are timed now.
    timed: bool,
}

impl Simulation {
    /// Loads the scene file at `path` with `--set`-style overrides
    /// (`KEY=VALUE`, TOML values), compiles it and builds the simulation.
    ///
    /// ```
    /// use coteleop::runner::{RunOptions, Simulation};
    ///
    /// let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/paper_sim.toml");
    /// let mut sim = Simulation::from_scene_file(scene, &["sim.duration_s=0.2"]).unwrap();
    /// let slave1 = sim.model().robot_id("slave1").unwrap();
    /// // Step by hand: observe and control, read or replace the commands,
    /// // then apply and integrate.
    /// while !sim.is_finished() {
    ///     sim.step_control().unwrap();
    ///     let shoulder_n_m = sim.commands()[slave1.index()][0];
    ///     assert!(shoulder_n_m.is_finite());
    ///     sim.step_apply().unwrap();
    /// }
    /// // Or run it all (no recording unless `rrd` is set).
    /// let mut sim = Simulation::from_scene_file(scene, &["sim.duration_s=0.2"]).unwrap();
    /// let summary = sim.run(&RunOptions::default()).unwrap();
    /// assert_eq!(summary.steps, 200);
    /// assert_eq!(summary.controller, "hosmc");
    /// ```
    pub fn from_scene_file(
        path: impl AsRef<std::path::Path>,
        overrides: &[&str],
    ) -> Result<Self, RunError> {
        let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        Self::from_loaded(&crate::scene::load(path.as_ref(), &overrides)?)
    }

    /// Compiles a loaded scene and builds the simulation.
    pub fn from_loaded(loaded: &LoadedScene) -> Result<Self, RunError> {
        Self::new(compile(loaded)?)
    }

    /// The simulation of a compiled model at t = 0: the plant built, every
    /// robot observed, the scene's controller instantiated and initialized.
    pub fn new(model: SimModel) -> Result<Self, RunError> {
        let plant_err = |source| RunError::Plant {
            file: model.scene.clone(),
            source,
        };
        let mut plant = Plant::new(model.plant).map_err(plant_err)?;
        for r in &model.robots {
            plant
                .add_robot(RobotBuild {
                    name: &r.name,
                    model: &r.model,
                    q0: &r.q0,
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
        let n = model.robots.len();
        let sponge_shape = plant
            .sponge
            .as_ref()
            .map(|s| s.state.observe_shape(&s.model));
        let data = SimData {
            step: 0,
            robots: model.robots.iter().map(SimRobotData::new).collect(),
            commands: model.robots.iter().map(|r| vec![0.0; r.q0.len()]).collect(),
            end_effector_forces_n: vec![None; n],
            // Zeros on the master's axes when no hand pushes it (a device
            // master's hand is not measured).
            operator_force_n: vec![
                0.0;
                model
                    .robots_of(crate::scene::Role::Master)
                    .next()
                    .map(|r| r.x0.len())
                    .or(model.device.as_ref().map(|d| d.axes))
                    .unwrap_or(0)
            ],
            device: model.device.as_ref().map(|d| DeviceInput::zeros(d.axes)),
            device_force_n: vec![0.0; model.device.as_ref().map_or(0, |d| d.axes)],
            plant,
            controller: model.controller.instantiate(),
            sponge_shape,
            states: Vec::with_capacity(n),
            timers: PhaseTimes::default(),
        };
        let metrics = MetricsObserver::new(&model);
        let mut sim = Self {
            model,
            data,
            metrics,
            interrupted: false,
            profile: None,
            timed: false,
        };
        sim.init_controller().map_err(|source| RunError::Init {
            file: sim.model.scene.clone(),
            source,
        })?;
        Ok(sim)
    }

    /// Observes every robot now and initializes the controller on that state.
    fn init_controller(&mut self) -> Result<(), ControlError> {
        let with_task_dynamics = self.data.controller.needs_task_dynamics();
        let failed = self.observe_robots(with_task_dynamics);
        if let Some(message) = failed.filter(|_| with_task_dynamics) {
            return Err(ControlError::Failed(message));
        }
        let (t_s, dt_s) = (self.data.time_s(&self.model), self.model.control_dt_s());
        let d = &mut self.data;
        with_robot_states(&self.model, &d.robots, &mut d.states, |robots| {
            d.controller.init(&ControlInput {
                t_s,
                dt_s,
                robots,
                device: d.device.as_ref(),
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

    /// The first half of a step: reads the plant and, at a control update,
    /// runs the controller and the operator's hand (between updates the
    /// commands are held). The commands are then in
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
        result.map_err(|message| StepError::Control { time_s: t, message })
    }

    /// The joint commands of every robot (`commands()[id.index()]`, a value
    /// per joint in URDF order, N m or N): what the controller computed in
    /// the last [`Simulation::step_control`], or held since its last update.
    pub fn commands(&self) -> &[Vec<f64>] {
        &self.data.commands
    }

    /// The commands, to replace between [`Simulation::step_control`] and
    /// [`Simulation::step_apply`]; a replacement is held like the
    /// controller's own until its next update.
    pub fn commands_mut(&mut self) -> &mut [Vec<f64>] {
        &mut self.data.commands
    }

    /// The second half of a step: applies the commands (clamped to the
    /// URDF's effort limits), integrates the plant over one step, and lets
    /// the controller and the metrics see the result.
    pub fn step_apply(&mut self) -> Result<(), StepError> {
        let t = self.data.time_s(&self.model);
        let d = &mut self.data;
        d.plant.step(&mut d.commands)?;
        let mut lap = crate::timing::Lap::start();
        d.controller.after_step(t, &d.commands);
        d.sponge_shape = d
            .plant
            .sponge
            .as_ref()
            .map(|s| s.state.observe_shape(&s.model));
        d.step += 1;
        self.metrics.step(&self.model, &self.data)?;
        if self.timed {
            self.data.timers.metrics_s += lap.lap();
        }
        Ok(())
    }

    /// End-effector positions of the slaves now, and the sponge's shape.
    pub fn grasp_geometry(&self) -> (Vec<Vector3<f64>>, Option<crate::plant::sponge::SpongeShape>) {
        let ee = self
            .model
            .robots_of(crate::scene::Role::Slave)
            .map(|r| ee_position(r, &self.data.plant))
            .collect();
        (ee, self.data.sponge_shape.clone())
    }

    /// Reads every robot's joint state and end-effector pose and velocity
    /// (kinematics only), for a step without a control update.
    fn sense(&mut self) -> Result<(), String> {
        let mut lap = crate::timing::Lap::start();
        let d = &mut self.data;
        for (r, s) in self.model.robots.iter().zip(d.robots.iter_mut()) {
            s.sense(r, &d.plant)
                .map_err(|e| format!("robot '{}': {e}", r.name))?;
        }
        if self.timed {
            self.data.timers.model_s += lap.lap();
        }
        Ok(())
    }

    /// Observes every robot; the first failure's message, if any (the
    /// robots that failed are marked so).
    fn observe_robots(&mut self, with_task_dynamics: bool) -> Option<String> {
        let d = &mut self.data;
        let mut failed = None;
        for (r, s) in self.model.robots.iter().zip(d.robots.iter_mut()) {
            match s.observe(r, &d.plant, with_task_dynamics) {
                Ok(()) => s.observed = true,
                Err(e) => {
                    s.observed = false;
                    failed.get_or_insert_with(|| format!("robot '{}': {e}", r.name));
                }
            }
            s.task
                .axes
                .force_on_axes(&d.plant.pad_contact(r.id.index()).force_n, &mut s.force);
        }
        failed
    }

    /// Reads the plant, updates every controller model (with the
    /// task-space dynamics when the controller needs them), runs the
    /// controller and the operator's hand: torques into the commands,
    /// end-effector forces onto the plant.
    fn observe_and_control(&mut self, t: f64) -> Result<(), String> {
        let dt = self.model.control_dt_s();
        let with_task_dynamics = self.data.controller.needs_task_dynamics();
        let mut lap = crate::timing::Lap::start();
        // Without task dynamics a robot whose kernels fail (a diverging
        // state) gets zero torque for the control period and the plant's
        // divergence check reports it; with them it is the controller's
        // error.
        if let Some(message) = self.observe_robots(with_task_dynamics)
            && with_task_dynamics
        {
            return Err(message);
        }
        if self.timed {
            self.data.timers.model_s += lap.lap();
        }
        let d = &mut self.data;
        with_robot_states(&self.model, &d.robots, &mut d.states, |robots| {
            d.controller.control(
                &ControlInput {
                    t_s: t,
                    dt_s: dt,
                    robots,
                    device: d.device.as_ref(),
                },
                &mut ControlOutput {
                    torques: &mut d.commands,
                    end_effector_forces_n: &mut d.end_effector_forces_n,
                    device_force_n: &mut d.device_force_n,
                },
            )
        })
        .map_err(|e| e.to_string())?;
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
            // Includes the channel, taken out when the run ends.
            self.data.timers.control_s += lap.lap();
        }
        Ok(())
    }

    /// The teleoperation loop, when it is the controller.
    pub fn teleop(&self) -> Option<&Teleop> {
        self.data.teleop()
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

    /// Runs every remaining step; writes the recording if asked.
    pub fn run(&mut self, opts: &RunOptions) -> Result<Summary, RunError> {
        // The device first: the run's clock starts at its first record.
        let mut link = match &self.model.device {
            Some(d) if !opts.live_device => {
                return Err(RunError::Device(DeviceError::NotLive { bind: d.bind }));
            }
            Some(_) => Some(self.connect_device(opts.interrupt.as_ref())?),
            None => None,
        };
        let target = RecordTarget {
            file: opts.rrd.clone(),
            viewer_url: opts.viewer.clone(),
        };
        let mut run_warnings = Vec::new();
        let mut recorder = if target.is_some() {
            let rec = RecordingObserver::create(&target, &self.model, &self.data)?;
            if let (ViewerLink::Unreachable(url), Some(file)) = (rec.viewer(), &opts.rrd) {
                let w = format!(
                    "no Rerun viewer answered at {url} within {} s; the run goes on writing {}",
                    VIEWER_CONNECT_TIMEOUT.as_secs_f64(),
                    file.display()
                );
                eprintln!("warning: {w}");
                run_warnings.push(w);
            }
            Some(rec)
        } else {
            None
        };
        let streamed_to = recorder.as_ref().and_then(|r| match r.viewer() {
            ViewerLink::Connected(url) => Some(url.clone()),
            _ => None,
        });
        self.timed = opts.profile;
        let mut profiler = opts.profile.then(ProfileObserver::new);
        let d = &mut self.data;
        d.plant.profile = opts.profile;
        d.plant.sponge_s = 0.0;
        d.plant.rapier_s = 0.0;
        d.timers = PhaseTimes::default();
        if let Some(tp) = d.teleop_mut() {
            tp.profile = opts.profile;
            tp.channel_s = 0.0;
        }
        let dt = self.model.dt_s();
        let total = self.model.total_steps;
        let bar = opts.progress.then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {percent:>3}% sim {msg} eta {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b
        });
        let wall = std::time::Instant::now();
        let first = self.data.step;
        let mut failure = None;
        // A device runs on the wall clock, whatever was asked.
        let realtime = if link.is_some() {
            Some(1.0)
        } else {
            opts.realtime
        };
        let mut pacer = realtime.map(|f| crate::timing::Pacer::new(dt / f));
        let mut slaves_x = Vec::new();
        while !self.is_finished() {
            if opts
                .interrupt
                .as_ref()
                .is_some_and(|f| f.load(Ordering::Relaxed))
            {
                self.interrupted = true;
                break;
            }
            let stepped = match link.as_mut() {
                Some(l) => self.step_with_device(l, &mut slaves_x),
                None => self.step(),
            };
            if let Err(e) = stepped {
                failure = Some(e);
                break;
            }
            if let Some(rec) = recorder.as_mut() {
                let t0 = self.timed.then(std::time::Instant::now);
                rec.step(&self.model, &self.data)?;
                if let Some(t0) = t0 {
                    self.data.timers.record_s += t0.elapsed().as_secs_f64();
                }
            }
            if let Some(p) = profiler.as_mut() {
                p.step(&self.model, &self.data)?;
            }
            if let Some(p) = pacer.as_mut() {
                p.after_step();
            }
            let step = self.data.step;
            if let Some(b) = &bar
                && step.is_multiple_of(100)
            {
                b.set_position(step);
                let late = pacer.as_ref().map_or(String::new(), |p| {
                    format!(
                        ", {:+.1} ms vs the clock, {} late steps",
                        p.lateness_now_s() * 1e3,
                        p.late_steps()
                    )
                });
                b.set_message(format!(
                    "{:.1}/{:.1} s{late}",
                    (step - 1) as f64 * dt,
                    total as f64 * dt
                ));
            }
        }
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        let t_finish = std::time::Instant::now();
        if let Some(rec) = &recorder {
            // The summary as of the last step (its wall time leaves out
            // finishing the file).
            rec.log_summary(&self.summary(wall.elapsed().as_secs_f64(), opts.rrd.as_ref()))?;
        }
        let rrd = match recorder {
            Some(r) => {
                let (rrd, viewer_error) = r.finish()?;
                run_warnings.extend(viewer_error);
                rrd
            }
            None => None,
        };
        let wall_s = wall.elapsed().as_secs_f64();
        let steps = self.data.step - first;
        if let Some(p) = profiler {
            // Finishing the file (the last batches, compression) is recording.
            self.data.timers.record_s += t_finish.elapsed().as_secs_f64();
            self.profile = Some(p.finish(&self.data, steps));
        }
        self.timed = false;
        let mut summary = self.summary(wall_s, rrd.as_ref());
        summary.viewer = streamed_to;
        summary.device = link.map(|l| l.report().clone());
        summary.warnings.extend(run_warnings);
        if let Some(p) = &pacer {
            summary.realtime_late_steps = Some(p.late_steps());
            summary.realtime_max_lateness_ms = Some(p.max_lateness_s() * 1e3);
            summary.realtime_step_p99_us = p.step_us().quantile_us(0.99);
        }
        match failure {
            Some(source) => Err(RunError::Diverged {
                source,
                summary: Box::new(summary),
                rrd,
            }),
            None => Ok(summary),
        }
    }

    /// Opens the scene's device link and waits for the device's first
    /// record; the controller starts again on it (a device master's first
    /// X_m sets the workspace offset).
    fn connect_device(
        &mut self,
        interrupt: Option<&Arc<AtomicBool>>,
    ) -> Result<DeviceLink, RunError> {
        let Some(dm) = &self.model.device else {
            unreachable!("called with a device")
        };
        let mut link = DeviceLink::open(dm)?;
        eprintln!(
            "device: waiting up to {} s for the first datagram on {}",
            dm.wait_s, dm.bind
        );
        let input = self
            .data
            .device
            .as_mut()
            .expect("a device scene has a device input");
        link.wait_first(input, interrupt)?;
        if self.data.step == 0 {
            self.init_controller().map_err(|source| RunError::Init {
                file: self.model.scene.clone(),
                source,
            })?;
        }
        Ok(link)
    }

    /// One step with the device in the loop: at a control update, take its
    /// newest record before the controller runs and send the reply after.
    /// `slaves_x` is the reply's buffer, kept across steps.
    pub fn step_with_device(
        &mut self,
        link: &mut DeviceLink,
        slaves_x: &mut Vec<f64>,
    ) -> Result<(), StepError> {
        let update = self.data.step.is_multiple_of(self.model.control_every);
        if update && let Some(input) = self.data.device.as_mut() {
            link.poll(std::time::Instant::now(), input);
        }
        self.step_control()?;
        if update {
            let t = self.data.time_s(&self.model);
            slaves_x.clear();
            for r in self.model.robots_of(crate::scene::Role::Slave) {
                slaves_x.extend_from_slice(&self.data.robots[r.id.index()].x);
            }
            let d = &mut self.data;
            let m = d.device_force_n.len();
            // The loop's received X_L and Xdot_L; zeros under a controller
            // without one.
            let zeros = [0.0; crate::device::protocol::MAX_AXES];
            let (x_l, xd_l) = match teleop_of(d.controller.as_ref()).map(|tp| &tp.signals) {
                Some(s) if s.x_l_received.len() == m => {
                    (s.x_l_received.as_slice(), s.xd_l_received.as_slice())
                }
                _ => (&zeros[..m], &zeros[..m]),
            };
            link.reply(t, &mut d.device_force_n, x_l, xd_l, slaves_x);
        }
        self.step_apply()
    }

    /// The summary of the steps done so far, taking `wall_s` seconds.
    pub fn summary(&self, wall_s: f64, rrd: Option<&PathBuf>) -> Summary {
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
        self.metrics.write(&mut s);
        s.controller = self.data.controller.name().to_string();
        let names: Vec<String> = self.model.robots.iter().map(|r| r.name.clone()).collect();
        self.data
            .controller
            .summarize(&mut s, &names, self.model.dt_s());
        if let Some(sim) = &self.data.plant.sponge {
            let obs = sim.state.observe(&sim.model);
            s.sponge_centroid_final_m = [obs.centroid_m.x, obs.centroid_m.y, obs.centroid_m.z];
            s.sponge_compression_final_m = obs.compression_m;
            s.sponge_substeps = sim.substeps;
        }
        for (r, pr) in self.model.robots.iter().zip(&self.data.plant.robots) {
            s.clamped_steps.insert(
                r.name.clone(),
                pr.clamp_counts.iter().copied().max().unwrap_or(0),
            );
            if let Some(ik) = &r.ik {
                s.ee_start.insert(r.name.clone(), ik.clone());
            }
        }
        s
    }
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
    states.extend(model.robots.iter().zip(robots).map(|(r, s)| RobotState {
        id: r.id,
        name: &r.name,
        observed: s.observed,
        role: r.role,
        model: &r.ctrl_model,
        data: &s.kernels,
        task: &s.task,
        q: &s.q,
        qd: &s.qd,
        q0: &r.q0,
        x: &s.x,
        xd: &s.xd,
        force: &s.force,
    }));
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
            Some((id, h)) if id == r.id => Some(f.map_or(h, |c| c + h)),
            _ => *f,
        };
        let link = &r.model.links[r.model.ee_link];
        d.plant
            .set_external_force(r.id.index(), link, Vector3::zeros(), f);
    }
}

/// End-effector position of robot `r` in the plant now (from its body pose).
pub(crate) fn ee_position(r: &SimRobotModel, plant: &Plant) -> Vector3<f64> {
    plant
        .link_pose(r.id.index(), &r.model.links[r.model.ee_link])
        .translation
        .vector
}
