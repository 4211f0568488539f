//! The step loop: build a simulation from a scene, then per step
//! observe -> model -> control -> actuate -> step plant -> metrics and record.

use crate::control::pd::{SimpleController, SimpleLaw};
use crate::control::trajectory::Waypoints;
use crate::control::{ControlInput, ControlOutput, Controller, RobotState};
use crate::metrics::ripple::{DEFAULT_CUTOFF_HZ, DEFAULT_WINDOW_S};
use crate::metrics::{GraspMetrics, RippleMetrics, RippleRobot, RippleSpec, Summary};
use crate::model::MassPerturbation;
use crate::model::{RobotData, RobotModel, TaskAxes, TaskSpace, dynamics};
use crate::plant::robot::RobotBuild;
use crate::plant::sponge::{SpongeModel, SpongeParams};
use crate::plant::{Plant, PlantConfig, PlantError};
use crate::record::{BatchId, BatchKind, PoseId, RecordError, Recorder, SeriesId, layout, world};
use crate::scene::{ControlKind, LoadedScene, Role, SceneError, TargetSpace, UncertaintyKind};
use crate::teleop::Teleop;
use crate::timing::PhaseTimes;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Why a run could not start or finish.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The scene is invalid.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A robot's URDF could not be used.
    #[error("robot '{robot}' ({file}): {message}")]
    Robot {
        /// Scene name of the robot.
        robot: String,
        /// URDF path.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The physics world could not be built.
    #[error("{file}: {source}")]
    Plant {
        /// Scene path.
        file: PathBuf,
        /// Plant error.
        source: PlantError,
    },
    /// The recording failed.
    #[error(transparent)]
    Record(#[from] RecordError),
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
}

/// One robot of the simulation: true model for the plant, the controller's
/// model, and per-step state.
pub struct SimRobot {
    /// Scene name.
    pub name: String,
    /// Master or slave.
    pub role: Role,
    /// The model built from the URDF (the plant is built from it too).
    pub model: RobotModel,
    /// The model the controllers use (may differ from the plant).
    pub ctrl_model: RobotModel,
    /// Kernel data of `ctrl_model`.
    pub data: RobotData,
    /// Task-space quantities of `ctrl_model`.
    pub task: TaskSpace,
    /// Extra pad on the end effector (size, pose in the link frame).
    pub extra_pad: Option<(Vector3<f64>, Isometry3<f64>)>,
    /// Joint positions.
    pub q: Vec<f64>,
    /// Initial joint positions (the posture redundant arms hold).
    pub q0: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// Joint torques commanded (clamped by the plant).
    pub tau: Vec<f64>,
    /// Task position.
    pub x: Vec<f64>,
    /// Task velocity.
    pub xd: Vec<f64>,
}

impl SimRobot {
    /// Reads robot `i`'s joint state from the plant and updates its
    /// controller model: kernels, task position and velocity, and the
    /// task-space dynamics when `with_task_dynamics`.
    fn observe(
        &mut self,
        plant: &Plant,
        i: usize,
        with_task_dynamics: bool,
    ) -> Result<(), crate::model::KernelError> {
        plant.read_state(i, &mut self.q, &mut self.qd);
        dynamics::compute_all(&self.ctrl_model, &mut self.data, &self.q, &self.qd)?;
        if with_task_dynamics {
            self.task.compute(&self.data)?;
        }
        self.task_from_kinematics();
        Ok(())
    }

    /// Reads robot `i`'s joint state and its end effector's pose and task
    /// position and velocity (kinematics only: the dynamics kept are those
    /// of the last control update).
    fn sense(&mut self, plant: &Plant, i: usize) -> Result<(), crate::model::KernelError> {
        plant.read_state(i, &mut self.q, &mut self.qd);
        crate::model::kinematics::jacobian(&self.ctrl_model, &mut self.data, &self.q)?;
        self.task_from_kinematics();
        Ok(())
    }

    /// X and Xdot = J qdot on the task axes from the current kinematics.
    fn task_from_kinematics(&mut self) {
        self.task
            .axes
            .position(&self.data.world_from_ee, &mut self.x);
        for (o, &row) in self.xd.iter_mut().zip(self.task.axes.rows()) {
            *o = (0..self.qd.len())
                .map(|k| self.data.jacobian[(row, k)] * self.qd[k])
                .sum();
        }
    }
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
    /// Measure the time of each phase of the step into
    /// [`Simulation::timings`].
    pub profile: bool,
}

/// Series of one robot in the recording.
struct RobotSeries {
    links: Vec<PoseId>,
    /// Joint positions and torques (an instance per joint).
    q: SeriesId,
    tau: SeriesId,
    /// End-effector position (x, y, z).
    ee: SeriesId,
    grasp: Option<SeriesId>,
    arrows: Option<BatchId>,
}

/// Series of the teleoperation loop (the paper's figures): an instance per
/// task axis; the pair signals one series per adjacent slave pair.
struct TeleopSeries {
    f_h: SeriesId,
    x_m: SeriesId,
    x_l: SeriesId,
    x_d: SeriesId,
    x_l_received: SeriesId,
    x_s: Vec<SeriesId>,
    x_s_desired: Vec<SeriesId>,
    e_l: SeriesId,
    e_s: Vec<SeriesId>,
    e_m: SeriesId,
    s_l: SeriesId,
    s_s: Vec<SeriesId>,
    delays: [SeriesId; 2],
}

const AXIS_NAMES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];

/// Every scalar series of a run, registered once.
struct Series {
    teleop: Option<TeleopSeries>,
    robots: Vec<RobotSeries>,
    objects: Vec<PoseId>,
    /// Compression, elastic energy, centroid.
    sponge: Option<[SeriesId; 3]>,
    /// Sponge nodes, spring polylines and the node path of each polyline.
    sponge_nodes: Option<(BatchId, BatchId, Vec<Vec<usize>>)>,
}

/// A built simulation, ready to run.
pub struct Simulation {
    /// The scene.
    pub loaded: LoadedScene,
    /// Robots, scene (name) order.
    pub robots: Vec<SimRobot>,
    /// The physics world.
    pub plant: Plant,
    /// Steps to simulate.
    pub total_steps: u64,
    metrics: GraspMetrics,
    ripple: RippleMetrics,
    /// Physics steps per control update (`control.rate_hz`).
    control_every: u64,
    taus: Vec<Vec<f64>>,
    /// The sponge's shape after the last step (metrics and recording share it).
    last_shape: Option<crate::plant::sponge::SpongeShape>,
    /// Whether the last run was stopped by the interrupt flag.
    pub interrupted: bool,
    /// The controller of every robot (the scene's `control.kind`, or one
    /// installed with [`Simulation::set_controller`]).
    controller: Box<dyn Controller>,
    /// What the controller asked the plant to push on each end effector.
    end_effector_forces: Vec<Option<Vector3<f64>>>,
    /// Whether each robot's kernels succeeded at the last control update.
    observed: Vec<bool>,
    /// Measured task-space environment force per robot (scratch).
    forces: Vec<Vec<f64>>,
    /// Time per phase of the last profiled run.
    pub timings: PhaseTimes,
    profile: bool,
}

/// The model the controllers of robot `name` use: the URDF's, or with
/// perturbed masses when `[uncertainty]` selects the robot (default: every
/// slave).
fn controller_model(
    loaded: &LoadedScene,
    name: &str,
    role: Role,
    model: &RobotModel,
) -> Result<RobotModel, RunError> {
    let Some(u) = &loaded.scene.uncertainty else {
        return Ok(model.clone());
    };
    let selected = match &u.robots {
        Some(list) => list.iter().any(|r| r == name),
        None => role == Role::Slave,
    };
    if !selected {
        return Ok(model.clone());
    }
    let verr = |field: &str, msg: String| RunError::Scene(loaded.value_error(field, msg));
    let perturbation = match u.kind {
        UncertaintyKind::Scale => MassPerturbation::Scale {
            factor: u.factor.ok_or_else(|| {
                verr(
                    "uncertainty.factor",
                    "kind = \"scale\" needs a factor (e.g. 1.5)".into(),
                )
            })?,
            links: Vec::new(),
        },
        UncertaintyKind::Random => MassPerturbation::Random {
            fraction: u.fraction.ok_or_else(|| {
                verr(
                    "uncertainty.fraction",
                    "kind = \"random\" needs a fraction (e.g. 0.5 for +-50 %)".into(),
                )
            })?,
            seed: crate::seed::robot_perturbation(loaded.scene.sim.seed, name),
            links: Vec::new(),
        },
    };
    let field = match u.kind {
        UncertaintyKind::Scale => "uncertainty.factor",
        UncertaintyKind::Random => "uncertainty.fraction",
    };
    model
        .perturbed(&perturbation)
        .map(|(m, _)| m)
        .map_err(|e| match e {
            // The scene field says what to fix; the URDF is not at fault.
            crate::model::ModelError::BadPerturbation { message, .. } => verr(field, message),
            other => verr(field, other.to_string()),
        })
}

fn iso(xyz: &[f64; 3], rpy: &[f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Physics steps per control update: `control.rate_hz` must divide the
/// physics rate 1 / `sim.dt_s` (default: every step).
fn control_every(loaded: &LoadedScene) -> Result<u64, RunError> {
    let sc = &loaded.scene;
    let Some(rate) = sc.control.rate_hz else {
        return Ok(1);
    };
    let dt = sc.sim.dt_s;
    let verr = |msg: String| RunError::Scene(loaded.value_error("control.rate_hz", msg));
    if !(rate.is_finite() && rate > 0.0) {
        return Err(verr(format!("must be > 0 Hz, got {rate}")));
    }
    let ratio = 1.0 / (rate * dt);
    let every = ratio.round();
    if every < 1.0 || (ratio - every).abs() > 1e-6 * ratio {
        let physics_hz = 1.0 / dt;
        return Err(verr(format!(
            "{rate} Hz is not the physics rate ({physics_hz} Hz, sim.dt_s = {dt} s) divided by a whole number; use {physics_hz} / n Hz, e.g. {}",
            physics_hz / every.max(1.0)
        )));
    }
    let steps = (sc.sim.duration_s / dt).round().max(1.0);
    if every > steps {
        return Err(verr(format!(
            "{rate} Hz updates the controllers less than once in the run ({} s); use at least {} Hz",
            sc.sim.duration_s,
            1.0 / sc.sim.duration_s
        )));
    }
    Ok(every as u64)
}

/// Ripple meters of every robot's joints and every slave's grasp force.
/// Settings a scene gives must fit its step; when the defaults do not (a
/// coarse step), the run has no ripple measures and a warning says so.
fn ripple_metrics(
    loaded: &LoadedScene,
    robots: &[SimRobot],
    with_sponge: bool,
    warnings: &mut Vec<String>,
) -> Result<RippleMetrics, RunError> {
    let sc = &loaded.scene;
    let m = &sc.metrics;
    let spec = RippleSpec {
        dt_s: sc.sim.dt_s,
        cutoff_hz: m.ripple_cutoff_hz.unwrap_or(DEFAULT_CUTOFF_HZ),
        window_s: m.ripple_window_s.unwrap_or(DEFAULT_WINDOW_S),
        start_s: m.settle_s,
    };
    let spec = match spec.check() {
        Ok(()) => Some(spec),
        Err((setting, message)) => {
            let field = match setting {
                "window" => "metrics.ripple_window_s",
                _ => "metrics.ripple_cutoff_hz",
            };
            if m.ripple_cutoff_hz.is_some() || m.ripple_window_s.is_some() {
                return Err(RunError::Scene(loaded.value_error(field, message)));
            }
            warnings.push(format!(
                "no ripple measures: with sim.dt_s = {} s the default {field} {message}; set metrics.ripple_cutoff_hz and metrics.ripple_window_s",
                sc.sim.dt_s
            ));
            None
        }
    };
    let names: Vec<Vec<&str>> = robots.iter().map(|r| r.model.joint_names()).collect();
    let views: Vec<RippleRobot<'_>> = robots
        .iter()
        .zip(&names)
        .map(|(r, joints)| RippleRobot {
            name: &r.name,
            slave: r.role == Role::Slave,
            joints,
        })
        .collect();
    Ok(RippleMetrics::new(spec, &views, with_sponge))
}

impl Simulation {
    /// Loads the scene file at `path` with `--set`-style overrides
    /// (`KEY=VALUE`, TOML values) and builds it.
    ///
    /// ```
    /// use coteleop::runner::{RunOptions, Simulation};
    ///
    /// let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/paper_sim.toml");
    /// let mut sim = Simulation::from_scene_file(scene, &["sim.duration_s=0.2"]).unwrap();
    /// // Step by hand: observe and control, read or replace the commands,
    /// // then apply and integrate.
    /// for step in 0..sim.total_steps {
    ///     sim.step_control(step).unwrap();
    ///     let slave1_shoulder = sim.commands()[1][0];
    ///     assert!(slave1_shoulder.is_finite());
    ///     sim.step_apply(step).unwrap();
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
        Self::build(crate::scene::load(path.as_ref(), &overrides)?)
    }

    /// Builds robots, plant, sponge and objects from a scene, validating
    /// every value.
    pub fn build(loaded: LoadedScene) -> Result<Self, RunError> {
        let sc = &loaded.scene;
        let verr = |field: &str, msg: String| RunError::Scene(loaded.value_error(field, msg));
        if !(sc.sim.duration_s.is_finite() && sc.sim.duration_s > 0.0) {
            return Err(verr(
                "sim.duration_s",
                format!("must be > 0 s, got {}", sc.sim.duration_s),
            ));
        }
        if !finite(&sc.sim.gravity) {
            return Err(verr("sim.gravity", "must be three finite numbers".into()));
        }
        if sc.robots.is_empty() {
            return Err(verr(
                "robots",
                "the scene has no robot; add a [robots.<name>] table".into(),
            ));
        }
        if !(sc.record.pose_rate_hz.is_finite() && sc.record.pose_rate_hz > 0.0) {
            return Err(verr(
                "record.pose_rate_hz",
                format!("must be > 0, got {}", sc.record.pose_rate_hz),
            ));
        }
        let gravity = Vector3::from(sc.sim.gravity);
        let mut plant = Plant::new(PlantConfig {
            dt_s: sc.sim.dt_s,
            substeps: sc.sim.substeps,
            gravity,
            ground: sc.sim.ground,
        })
        .map_err(|source| RunError::Plant {
            file: loaded.path.clone(),
            source,
        })?;
        let mut robots = Vec::new();
        let mut targets = Vec::new();
        for (name, spec) in &sc.robots {
            let field = |f: &str| format!("robots.{name}.{f}");
            let urdf = loaded.resolve(&field("urdf"), &spec.urdf);
            let robot_err = |message: String| RunError::Robot {
                robot: name.clone(),
                file: urdf.clone(),
                message,
            };
            if !urdf.is_file() {
                return Err(robot_err(format!(
                    "URDF file not found (set {} to an existing file)",
                    field("urdf")
                )));
            }
            let mut model = RobotModel::from_urdf_file(&urdf, spec.ee_link.as_deref())
                .map_err(|e| robot_err(e.to_string()))?;
            if !finite(&spec.base_xyz) || !finite(&spec.base_rpy) {
                return Err(verr(
                    &field("base_xyz"),
                    "base_xyz and base_rpy must be finite".into(),
                ));
            }
            model.set_base_pose(iso(&spec.base_xyz, &spec.base_rpy));
            model.set_gravity(gravity);
            let n = model.dof();
            let q0 = spec.q0.clone().unwrap_or_else(|| vec![0.0; n]);
            if q0.len() != n || !finite(&q0) {
                return Err(verr(
                    &field("q0"),
                    format!(
                        "has {} values but '{}' has {n} joints ({})",
                        q0.len(),
                        urdf.display(),
                        model.joint_names().join(", ")
                    ),
                ));
            }
            // Starting beyond a limit, the plant's limit constraint throws the
            // arm within a few steps (seen on Kinova's URDF, whose limits
            // exclude the zero posture).
            for (k, (q, j)) in q0.iter().zip(&model.joints).enumerate() {
                if *q < j.limits.lower || *q > j.limits.upper {
                    return Err(verr(
                        &field("q0"),
                        format!(
                            "q0[{k}] = {q}{} is outside the limits [{}, {}] of joint '{}' in '{}'; start inside them",
                            if spec.q0.is_none() {
                                " (q0 defaults to zeros)"
                            } else {
                                ""
                            },
                            j.limits.lower,
                            j.limits.upper,
                            j.name,
                            urdf.display()
                        ),
                    ));
                }
            }
            let axes = TaskAxes::parse(&spec.task_axes)
                .map_err(|e| verr(&field("task_axes"), e.to_string()))?;
            let task = TaskSpace::new(&model, axes)
                .map_err(|e| verr(&field("task_axes"), e.to_string()))?;
            let extra_pad = match &spec.pad {
                Some(p) => {
                    if !p.size.iter().all(|s| s.is_finite() && *s > 0.0) {
                        return Err(verr(
                            &field("pad.size"),
                            "must be three positive lengths".into(),
                        ));
                    }
                    Some((Vector3::from(p.size), iso(&p.xyz, &p.rpy)))
                }
                None => None,
            };
            if !(spec.friction.is_finite() && spec.friction >= 0.0) {
                return Err(verr(&field("friction"), "must be >= 0".into()));
            }
            plant
                .add_robot(RobotBuild {
                    name,
                    model: &model,
                    q0: &q0,
                    touches_world: spec.role == Role::Slave,
                    extra_pad,
                    friction: spec.friction,
                })
                .map_err(|source| RunError::Plant {
                    file: loaded.path.clone(),
                    source,
                })?;
            for w in model.warnings.iter() {
                plant
                    .warnings
                    .push(format!("robot '{name}' ({}): {w}", urdf.display()));
            }
            let ctrl_model = controller_model(&loaded, name, spec.role, &model)?;
            let mut data = ctrl_model.make_data();
            dynamics::compute_all(&ctrl_model, &mut data, &q0, &vec![0.0; n])
                .map_err(|e| robot_err(e.to_string()))?;
            let k = task.axes.len();
            let mut x0 = vec![0.0; k];
            task.axes.position(&data.world_from_ee, &mut x0);
            let (target, dim) = match sc.control.kind {
                ControlKind::JointPd => (Waypoints::hold(&q0), n),
                _ => (Waypoints::hold(&x0), k),
            };
            let target = match sc.control.targets.get(name) {
                Some(_) if sc.control.kind.is_teleoperation() => {
                    return Err(verr(
                        &format!("control.targets.{name}"),
                        format!(
                            "control.kind = \"{}\" moves the slaves after the master, not after targets; remove the target or use task_pd/joint_pd",
                            sc.control.kind.name()
                        ),
                    ));
                }
                Some(t) => {
                    let (wanted, kind) = match sc.control.kind {
                        ControlKind::JointPd => (TargetSpace::Joint, "joint_pd"),
                        ControlKind::TaskPd => (TargetSpace::Task, "task_pd"),
                        ControlKind::None => (t.space, "none"),
                        _ => unreachable!("teleoperation kinds refuse targets above"),
                    };
                    let word = |s: TargetSpace| {
                        if s == TargetSpace::Joint {
                            "joint"
                        } else {
                            "task"
                        }
                    };
                    if t.space != wanted {
                        return Err(verr(
                            &format!("control.targets.{name}.space"),
                            format!(
                                "is \"{}\" but control.kind = \"{kind}\" follows \"{}\" targets; give {} waypoints or change control.kind",
                                word(t.space),
                                word(wanted),
                                word(wanted)
                            ),
                        ));
                    }
                    Waypoints::new(&t.waypoints, dim)
                        .map_err(|m| verr(&format!("control.targets.{name}.waypoints"), m))?
                }
                None => target,
            };
            targets.push(target);
            robots.push(SimRobot {
                name: name.clone(),
                role: spec.role,
                model,
                ctrl_model,
                data,
                task,
                extra_pad,
                q: q0.clone(),
                q0,
                qd: vec![0.0; n],
                tau: vec![0.0; n],
                x: x0,
                xd: vec![0.0; k],
            });
        }
        for name in sc.control.targets.keys() {
            if !sc.robots.contains_key(name) {
                return Err(verr(
                    &format!("control.targets.{name}"),
                    format!("no robot named '{name}'"),
                ));
            }
        }
        let mut weight = 0.0;
        if let Some(sp) = &sc.sponge {
            let axis = sp.grasp_axis.index();
            if !finite(&sp.xyz) || !finite(&sp.rpy) {
                return Err(verr("sponge.xyz", "xyz and rpy must be finite".into()));
            }
            let model = SpongeModel::new(SpongeParams {
                size_m: Vector3::from(sp.size),
                resolution: sp.resolution,
                mass_kg: sp.mass,
                stiffness_n_per_m: sp.stiffness,
                damping_n_s_per_m: sp.damping,
                friction: sp.friction,
                grasp_axis: axis,
                node_radius_m: sp.node_radius,
                contact_stiffness_n_per_m: sp.contact_stiffness,
                world_from_sponge: iso(&sp.xyz, &sp.rpy),
            })
            .map_err(|e| match e {
                crate::plant::sponge::SpongeError::BadParameter { field, message } => {
                    verr(&format!("sponge.{field}"), message)
                }
            })?;
            weight = model.mass_kg() * gravity.norm();
            plant.set_sponge(model).map_err(|source| RunError::Plant {
                file: loaded.path.clone(),
                source,
            })?;
        }
        for (name, o) in &sc.objects {
            if !finite(&o.xyz) || !finite(&o.rpy) {
                return Err(verr(
                    &format!("objects.{name}.xyz"),
                    "xyz and rpy must be finite".into(),
                ));
            }
            plant
                .add_box(
                    name,
                    Vector3::from(o.size),
                    o.mass,
                    iso(&o.xyz, &o.rpy),
                    o.friction,
                )
                .map_err(|source| RunError::Plant {
                    file: loaded.path.clone(),
                    source,
                })?;
        }
        if let Some(u) = &sc.uncertainty {
            for name in u.robots.iter().flatten() {
                if !sc.robots.contains_key(name) {
                    return Err(verr(
                        "uncertainty.robots",
                        format!("no robot named '{name}'"),
                    ));
                }
            }
        }
        let control_every = control_every(&loaded)?;
        let with_sponge = plant.sponge.is_some();
        let ripple = ripple_metrics(&loaded, &robots, with_sponge, &mut plant.warnings)?;
        let controller: Box<dyn Controller> = if sc.control.kind.is_teleoperation() {
            let names: Vec<String> = robots.iter().map(|r| r.name.clone()).collect();
            let roles: Vec<Role> = robots.iter().map(|r| r.role).collect();
            let dims: Vec<usize> = robots.iter().map(|r| r.task.axes.len()).collect();
            let x0: Vec<Vec<f64>> = robots.iter().map(|r| r.x.clone()).collect();
            let dofs: Vec<usize> = robots.iter().map(|r| r.q.len()).collect();
            Box::new(Teleop::build(
                &loaded,
                &names,
                &roles,
                &dims,
                &x0,
                &dofs,
                control_every as f64 * sc.sim.dt_s,
            )?)
        } else {
            let c = &sc.control;
            let law = match c.kind {
                ControlKind::JointPd => SimpleLaw::JointPd {
                    kp: c.joint_pd.kp,
                    kd: c.joint_pd.kd,
                },
                ControlKind::TaskPd => SimpleLaw::TaskPd {
                    kp: c.task_pd.kp,
                    kd: c.task_pd.kd,
                },
                _ => SimpleLaw::None,
            };
            Box::new(SimpleController::new(c.kind.name(), law, targets))
        };
        let total_steps = (sc.sim.duration_s / sc.sim.dt_s).round() as u64;
        let metrics = GraspMetrics::new(sc.metrics.grasp_settle_s, weight);
        let taus = robots.iter().map(|r| r.tau.clone()).collect();
        Ok(Self {
            loaded,
            robots,
            plant,
            total_steps,
            metrics,
            ripple,
            control_every,
            taus,
            last_shape: None,
            interrupted: false,
            controller,
            end_effector_forces: Vec::new(),
            observed: Vec::new(),
            forces: Vec::new(),
            timings: PhaseTimes::default(),
            profile: false,
        })
    }

    /// Runs every step; writes the recording if asked.
    pub fn run(&mut self, opts: &RunOptions) -> Result<Summary, RunError> {
        let mut recorder = match &opts.rrd {
            Some(p) => Some(self.start_recording(p)?),
            None => None,
        };
        let series = match recorder.as_mut() {
            Some(rec) => Some(self.register_series(rec)?),
            None => None,
        };
        self.profile = opts.profile;
        self.plant.profile = opts.profile;
        self.plant.sponge_s = 0.0;
        self.plant.rapier_s = 0.0;
        self.timings = PhaseTimes::default();
        if let Some(tp) = self.teleop_mut() {
            tp.profile = opts.profile;
            tp.channel_s = 0.0;
        }
        let dt = self.plant.config.dt_s;
        let pose_every =
            ((1.0 / (self.loaded.scene.record.pose_rate_hz * dt)).round() as u64).max(1);
        let bar = opts.progress.then(|| {
            let b = indicatif::ProgressBar::new(self.total_steps);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {percent:>3}% sim {msg} eta {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b
        });
        let wall = std::time::Instant::now();
        let mut failure = None;
        let mut step = 0;
        while step < self.total_steps {
            if opts
                .interrupt
                .as_ref()
                .is_some_and(|f| f.load(Ordering::Relaxed))
            {
                self.interrupted = true;
                break;
            }
            let t = step as f64 * dt;
            if let Err(e) = self.advance(step) {
                failure = Some(e);
                break;
            }
            if let (Some(rec), Some(ids)) = (recorder.as_mut(), series.as_ref()) {
                let t0 = self.profile.then(std::time::Instant::now);
                self.record_step(rec, ids, step, t, step % pose_every == 0)?;
                if let Some(t0) = t0 {
                    self.timings.record_s += t0.elapsed().as_secs_f64();
                }
            }
            step += 1;
            if let Some(b) = &bar
                && step % 100 == 0
            {
                b.set_position(step);
                b.set_message(format!("{:.1}/{:.1} s", t, self.total_steps as f64 * dt));
            }
        }
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        let t_finish = std::time::Instant::now();
        let rrd = match recorder {
            Some(r) => Some(r.finish()?),
            None => None,
        };
        let wall_s = wall.elapsed().as_secs_f64();
        if self.profile {
            // Finishing the file (the last batches, compression) is recording.
            self.timings.record_s += t_finish.elapsed().as_secs_f64();
            self.timings.sponge_s = self.plant.sponge_s;
            self.timings.rapier_s = self.plant.rapier_s;
            self.timings.channel_s = self.teleop().map_or(0.0, |tp| tp.channel_s);
            self.timings.control_s -= self.timings.channel_s;
            self.timings.steps = step;
        }
        let summary = self.summary(step, wall_s, rrd.as_ref());
        match failure {
            Some(source) => Err(RunError::Diverged {
                source,
                summary: Box::new(summary),
                rrd,
            }),
            None => Ok(summary),
        }
    }

    /// Simulates step `step` (time step * dt -> (step + 1) * dt): observe,
    /// control, actuate, step the plant, update the metrics. After it, each
    /// robot's `q`, `qd`, `x`, `xd` are the state read at the start of the
    /// step and `tau` the torques the plant applied (computed from that
    /// state at a control update, held from an earlier one otherwise). It is
    /// [`Simulation::step_control`] then [`Simulation::step_apply`].
    pub fn advance(&mut self, step: u64) -> Result<(), StepError> {
        self.step_control(step)?;
        self.step_apply(step)
    }

    /// The first half of step `step`: reads the plant and, at a control
    /// update, runs the controllers (between updates the commands are
    /// held). The commands are then in [`Simulation::commands`]; a caller
    /// may read or replace them ([`Simulation::commands_mut`]) before
    /// [`Simulation::step_apply`].
    pub fn step_control(&mut self, step: u64) -> Result<(), StepError> {
        let t = step as f64 * self.plant.config.dt_s;
        if step.is_multiple_of(self.control_every) {
            self.observe_and_control(t)
                .map_err(|message| StepError::Control { time_s: t, message })?;
        } else {
            // Between control updates the torques are held; the state is
            // still read for the metrics and the recording.
            self.sense()
                .map_err(|message| StepError::Control { time_s: t, message })?;
        }
        Ok(())
    }

    /// The joint commands of every robot (scene order; a value per joint in
    /// URDF order, N m or N): what the controllers computed in the last
    /// [`Simulation::step_control`], or held since their last update.
    pub fn commands(&self) -> &[Vec<f64>] {
        &self.taus
    }

    /// The commands, to replace between [`Simulation::step_control`] and
    /// [`Simulation::step_apply`]; a replacement is held like the
    /// controllers' own until their next update.
    pub fn commands_mut(&mut self) -> &mut [Vec<f64>] {
        &mut self.taus
    }

    /// The second half of step `step`: applies the commands (clamped to the
    /// URDF's effort limits), integrates the plant over one step and updates
    /// the metrics.
    pub fn step_apply(&mut self, step: u64) -> Result<(), StepError> {
        let dt = self.plant.config.dt_s;
        let t = step as f64 * dt;
        self.plant.step(&mut self.taus)?;
        for (tau, r) in self.taus.iter().zip(self.robots.iter_mut()) {
            r.tau.copy_from_slice(tau);
        }
        let mut lap = crate::timing::Lap::start();
        self.controller.after_step(t, &self.taus);
        let plant = &self.plant;
        self.ripple.update(
            &self.taus,
            self.robots
                .iter()
                .enumerate()
                .filter(|(_, r)| r.role == Role::Slave)
                .map(|(i, _)| plant.pad_contact(i).sponge_force_n.norm()),
        );
        self.update_metrics(t + dt);
        if self.profile {
            self.timings.metrics_s += lap.lap();
        }
        Ok(())
    }

    /// End-effector positions of the slaves now, and the sponge's shape.
    pub fn grasp_geometry(&self) -> (Vec<Vector3<f64>>, Option<crate::plant::sponge::SpongeShape>) {
        let ee = self
            .slave_indices()
            .iter()
            .map(|&i| self.ee_position(i))
            .collect();
        (
            ee,
            self.plant
                .sponge
                .as_ref()
                .map(|s| s.state.observe_shape(&s.model)),
        )
    }

    /// Reads every robot's joint state and end-effector pose and velocity
    /// (kinematics only), for a step without a control update.
    fn sense(&mut self) -> Result<(), String> {
        let mut lap = crate::timing::Lap::start();
        for (i, r) in self.robots.iter_mut().enumerate() {
            r.sense(&self.plant, i)
                .map_err(|e| format!("robot '{}': {e}", r.name))?;
        }
        if self.profile {
            self.timings.model_s += lap.lap();
        }
        Ok(())
    }

    /// Reads the plant, updates every controller model (with the
    /// task-space dynamics when the controller needs them) and runs the
    /// controller: torques into `self.taus`, end-effector forces onto the
    /// plant.
    fn observe_and_control(&mut self, t: f64) -> Result<(), String> {
        let dt = self.control_every as f64 * self.plant.config.dt_s;
        let with_task_dynamics = self.controller.needs_task_dynamics();
        let mut lap = crate::timing::Lap::start();
        let n = self.robots.len();
        self.forces.resize(n, Vec::new());
        // Without task dynamics a robot whose kernels fail (a diverging
        // state) gets zero torque for the control period and the plant's
        // divergence check reports it; with them it is the controller's
        // error.
        self.observed.clear();
        for (i, r) in self.robots.iter_mut().enumerate() {
            match r.observe(&self.plant, i, with_task_dynamics) {
                Ok(()) => self.observed.push(true),
                Err(e) if with_task_dynamics => return Err(format!("robot '{}': {e}", r.name)),
                Err(_) => self.observed.push(false),
            }
            r.task
                .axes
                .force_on_axes(&self.plant.pad_contact(i).force_n, &mut self.forces[i]);
        }
        if self.profile {
            self.timings.model_s += lap.lap();
        }
        let states: Vec<RobotState<'_>> = self
            .robots
            .iter()
            .zip(&self.forces)
            .zip(&self.observed)
            .map(|((r, f), &observed)| RobotState {
                name: &r.name,
                observed,
                role: r.role,
                model: &r.ctrl_model,
                data: &r.data,
                task: &r.task,
                q: &r.q,
                qd: &r.qd,
                q0: &r.q0,
                x: &r.x,
                xd: &r.xd,
                force: f,
            })
            .collect();
        self.end_effector_forces.resize(n, None);
        self.controller
            .control(
                &ControlInput {
                    t_s: t,
                    dt_s: dt,
                    robots: &states,
                },
                &mut ControlOutput {
                    torques: &mut self.taus,
                    end_effector_forces_n: &mut self.end_effector_forces,
                },
            )
            .map_err(|e| e.to_string())?;
        for (tau, _) in self
            .taus
            .iter_mut()
            .zip(&self.observed)
            .filter(|(_, ok)| !**ok)
        {
            tau.iter_mut().for_each(|x| *x = 0.0);
        }
        self.apply_end_effector_forces();
        if self.profile {
            // Includes the channel, taken out when the run ends.
            self.timings.control_s += lap.lap();
        }
        Ok(())
    }

    /// The controller's end-effector forces onto the plant (`None`: none).
    fn apply_end_effector_forces(&mut self) {
        for (i, f) in self.end_effector_forces.iter().enumerate() {
            let r = &self.robots[i];
            let link = &r.model.links[r.model.ee_link];
            self.plant.set_external_force(i, link, Vector3::zeros(), *f);
        }
    }

    /// The teleoperation loop, when it is the controller.
    pub fn teleop(&self) -> Option<&Teleop> {
        (self.controller.as_ref() as &dyn std::any::Any).downcast_ref::<Teleop>()
    }

    fn teleop_mut(&mut self) -> Option<&mut Teleop> {
        (self.controller.as_mut() as &mut dyn std::any::Any).downcast_mut::<Teleop>()
    }

    /// Replaces the controller of every robot (before the run, or between
    /// steps: the new one starts at the next control update, with no
    /// end-effector force left from the old one).
    pub fn set_controller(&mut self, controller: Box<dyn Controller>) {
        self.controller = controller;
        self.end_effector_forces.iter_mut().for_each(|f| *f = None);
        self.apply_end_effector_forces();
    }

    /// The controller.
    pub fn controller(&self) -> &dyn Controller {
        self.controller.as_ref()
    }

    fn slave_indices(&self) -> Vec<usize> {
        (0..self.robots.len())
            .filter(|&i| self.robots[i].role == Role::Slave)
            .collect()
    }

    /// End-effector position of robot `i` in the plant now (from its body pose).
    fn ee_position(&self, i: usize) -> Vector3<f64> {
        let r = &self.robots[i];
        self.plant
            .link_pose(i, &r.model.links[r.model.ee_link])
            .translation
            .vector
    }

    fn update_metrics(&mut self, t: f64) {
        let Some(obs) = self
            .plant
            .sponge
            .as_ref()
            .map(|s| s.state.observe_shape(&s.model))
        else {
            return;
        };
        let slaves = self.slave_indices();
        let pads: Vec<_> = slaves.iter().map(|&i| self.plant.pad_contact(i)).collect();
        let ee: Vec<_> = slaves.iter().map(|&i| self.ee_position(i)).collect();
        let ground = self
            .plant
            .sponge
            .as_ref()
            .map(|s| s.state.ground_force_n)
            .unwrap_or_default();
        self.metrics.update(t, &pads, &ee, &obs, &ground);
        self.last_shape = Some(obs);
    }

    /// The summary after `steps` steps and `wall_s` seconds.
    pub fn summary(&self, steps: u64, wall_s: f64, rrd: Option<&PathBuf>) -> Summary {
        let sim_time_s = steps as f64 * self.plant.config.dt_s;
        let mut s = Summary {
            scene: self.loaded.path.display().to_string(),
            sim_time_s,
            wall_time_s: wall_s,
            real_time_factor: if wall_s > 0.0 {
                sim_time_s / wall_s
            } else {
                0.0
            },
            steps,
            rrd: rrd.map(|p| p.display().to_string()),
            warnings: self.plant.warnings.clone(),
            ..Default::default()
        };
        self.metrics.write(&mut s);
        self.ripple.write(&mut s);
        s.controller = self.controller.name().to_string();
        let names: Vec<String> = self.robots.iter().map(|r| r.name.clone()).collect();
        self.controller
            .summarize(&mut s, &names, self.plant.config.dt_s);
        if let Some(sim) = &self.plant.sponge {
            let obs = sim.state.observe(&sim.model);
            s.sponge_centroid_final_m = [obs.centroid_m.x, obs.centroid_m.y, obs.centroid_m.z];
            s.sponge_compression_final_m = obs.compression_m;
            s.sponge_substeps = sim.substeps;
        }
        for (r, pr) in self.robots.iter().zip(&self.plant.robots) {
            s.clamped_steps.insert(
                r.name.clone(),
                pr.clamp_counts.iter().copied().max().unwrap_or(0),
            );
        }
        s
    }

    fn start_recording(&self, path: &std::path::Path) -> Result<Recorder, RunError> {
        let rec = Recorder::create("coteleop", path)?;
        for r in &self.robots {
            world::log_robot_geometry(
                &rec,
                &r.name,
                &r.model,
                r.role == Role::Master,
                r.extra_pad,
            )?;
        }
        for o in &self.plant.objects {
            world::log_object_shape(&rec, &o.name, &o.size_m)?;
        }
        if self.plant.config.ground {
            world::log_ground(&rec)?;
        }
        if let Some(sim) = &self.plant.sponge {
            world::log_sponge_style(&rec, sim.model.node_radius_m)?;
        }
        for r in self.robots.iter().filter(|r| r.role == Role::Slave) {
            world::log_arrow_style(&rec, &r.name)?;
        }
        let figures = match self.teleop() {
            Some(tp) => {
                let slaves: Vec<String> = tp
                    .slaves
                    .iter()
                    .map(|&i| self.robots[i].name.clone())
                    .collect();
                world::figure_views(&self.robots[tp.master].name, &slaves)
            }
            None => Vec::new(),
        };
        world::send_blueprint(&rec, figures)?;
        Ok(rec)
    }

    fn register_series(&self, rec: &mut Recorder) -> Result<Series, RecordError> {
        let mut robots = Vec::with_capacity(self.robots.len());
        for r in &self.robots {
            let joints: Vec<&str> = r.model.joints.iter().map(|j| j.name.as_str()).collect();
            robots.push(RobotSeries {
                links: r
                    .model
                    .links
                    .iter()
                    .map(|l| rec.pose_series(layout::link(&r.name, &l.name)))
                    .collect(),
                q: rec.series(layout::joint_q(&r.name), &joints)?,
                tau: rec.series(layout::joint_tau(&r.name), &joints)?,
                ee: rec.series(layout::ee_position(&r.name), &["x", "y", "z"])?,
                grasp: (r.role == Role::Slave && self.plant.sponge.is_some())
                    .then(|| rec.series(layout::grasp_force(&r.name), &["force_n"]))
                    .transpose()?,
                arrows: (r.role == Role::Slave)
                    .then(|| rec.batch_series(layout::contact_arrows(&r.name), BatchKind::Arrows)),
            });
        }
        let sponge = self
            .plant
            .sponge
            .is_some()
            .then(|| -> Result<_, RecordError> {
                Ok([
                    rec.series(layout::SPONGE_COMPRESSION, &["compression_m"])?,
                    rec.series(layout::SPONGE_ELASTIC_ENERGY, &["elastic_energy_j"])?,
                    rec.series(layout::SPONGE_CENTROID, &["x", "y", "z"])?,
                ])
            })
            .transpose()?;
        let objects = self
            .plant
            .objects
            .iter()
            .map(|o| rec.pose_series(layout::object(&o.name)))
            .collect();
        let sponge_nodes = self.plant.sponge.as_ref().map(|sim| {
            (
                rec.batch_series(layout::SPONGE_NODES, BatchKind::Points),
                rec.batch_series(layout::SPONGE_SPRINGS, BatchKind::Strips),
                sim.model.spring_paths(),
            )
        });
        let teleop = match self.teleop() {
            None => None,
            Some(tp) => {
                let axes: Vec<&str> = self.robots[tp.master]
                    .task
                    .axes
                    .rows()
                    .iter()
                    .map(|&r| AXIS_NAMES[r])
                    .collect();
                let mut per_axis =
                    |group: &str, name: &str| rec.series(layout::teleop(group, name), &axes);
                let (f_h, x_m, x_l, x_d) = (
                    per_axis("operator", "force_n")?,
                    per_axis("master", "x_m")?,
                    per_axis("locked", "x_l")?,
                    per_axis("locked", "x_d")?,
                );
                let (x_l_received, e_l, e_m, s_l) = (
                    per_axis("master", "x_l_received")?,
                    per_axis("errors", "locked")?,
                    per_axis("errors", "master")?,
                    per_axis("control", "s_locked")?,
                );
                let pairs: Vec<String> = tp
                    .slaves
                    .windows(2)
                    .map(|w| format!("{}-{}", self.robots[w[0]].name, self.robots[w[1]].name))
                    .collect();
                let mut per_pair =
                    |group: &str, name: &str| -> Result<Vec<SeriesId>, RecordError> {
                        pairs
                            .iter()
                            .map(|p| rec.series(layout::teleop_pair(group, name, p), &axes))
                            .collect()
                    };
                Some(TeleopSeries {
                    f_h,
                    x_m,
                    x_l,
                    x_d,
                    x_l_received,
                    x_s: per_pair("shape", "x_s")?,
                    x_s_desired: per_pair("shape", "x_s_desired")?,
                    e_l,
                    e_s: per_pair("errors", "shape")?,
                    e_m,
                    s_l,
                    s_s: per_pair("control", "s_shape")?,
                    delays: [
                        rec.series(layout::DELAY_FORWARD, &["forward_delay_s"])?,
                        rec.series(layout::DELAY_BACKWARD, &["backward_delay_s"])?,
                    ],
                })
            }
        };
        Ok(Series {
            teleop,
            robots,
            objects,
            sponge,
            sponge_nodes,
        })
    }

    fn record_step(
        &self,
        rec: &mut Recorder,
        ids: &Series,
        step: u64,
        t: f64,
        poses: bool,
    ) -> Result<(), RunError> {
        rec.begin_scalars(step, t)?;
        for (i, (r, s)) in self.robots.iter().zip(&ids.robots).enumerate() {
            rec.scalars(s.q, &r.q);
            rec.scalars(s.tau, &r.tau);
            rec.scalars(s.ee, r.data.world_from_ee.translation.vector.as_slice());
            if let Some(g) = s.grasp {
                rec.scalars(g, &[self.plant.pad_contact(i).sponge_force_n.norm()]);
            }
        }
        if let (Some(tp), Some(ts)) = (self.teleop(), &ids.teleop) {
            let c = &tp.cooperative.signals;
            let sig = &tp.signals;
            let (s_l, s_s) = tp.cooperative.surfaces();
            rec.scalars(ts.f_h, &sig.f_h);
            rec.scalars(ts.x_m, &sig.x_m);
            rec.scalars(ts.x_l, c.x_l.as_slice());
            rec.scalars(ts.x_d, c.x_d.as_slice());
            rec.scalars(ts.x_l_received, &sig.x_l_received);
            rec.scalars(ts.e_l, c.e_l.as_slice());
            rec.scalars(ts.e_m, &sig.e_m);
            rec.scalars(ts.s_l, s_l.as_slice());
            // Pair signals: the pairs' axes one after the other.
            let m = sig.x_m.len();
            let mut per_pair = |ids: &[SeriesId], values: &[f64]| {
                for (&id, v) in ids.iter().zip(values.chunks(m)) {
                    rec.scalars(id, v);
                }
            };
            per_pair(&ts.x_s, c.x_s.as_slice());
            per_pair(&ts.x_s_desired, c.x_s_desired.as_slice());
            per_pair(&ts.e_s, c.e_s.as_slice());
            per_pair(&ts.s_s, s_s.as_slice());
            rec.scalars(ts.delays[0], &[sig.delay_forward_s]);
            rec.scalars(ts.delays[1], &[sig.delay_backward_s]);
        }
        // The sponge's shape after this step, computed once by the metrics.
        if let (Some(o), Some(sp)) = (&self.last_shape, &ids.sponge) {
            rec.scalars(sp[0], &[o.compression_m]);
            rec.scalars(sp[1], &[o.elastic_energy_j]);
            rec.scalars(sp[2], o.centroid_m.as_slice());
        }
        if !poses {
            return Ok(());
        }
        rec.set_time(step, t);
        rec.begin_poses(step, t)?;
        for (i, (r, s)) in self.robots.iter().zip(&ids.robots).enumerate() {
            for (link, &id) in r.model.links.iter().zip(&s.links) {
                rec.pose(id, &self.plant.link_pose(i, link));
            }
            if let Some(id) = s.arrows {
                let pad = self.plant.pad_contact(i);
                let f = pad.force_n * world::ARROW_M_PER_N;
                match pad.points.last().filter(|_| f.norm() > 0.0) {
                    Some(p) => rec.batch(
                        id,
                        [[p.x as f32, p.y as f32, p.z as f32]],
                        [[f.x as f32, f.y as f32, f.z as f32]],
                    ),
                    None => rec.batch(id, [], []),
                }
            }
        }
        for (o, &id) in self.plant.objects.iter().zip(&ids.objects) {
            rec.pose(id, &self.plant.body_pose(o.body));
        }
        if let (Some(sim), Some((nodes, springs, paths))) = (&self.plant.sponge, &ids.sponge_nodes)
        {
            let p = |v: &Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
            rec.batch(*nodes, sim.state.pos.iter().map(p), []);
            let pos = &sim.state.pos;
            rec.strips(
                *springs,
                paths.iter().flatten().map(|&v| p(&pos[v])),
                paths.iter().map(Vec::len),
            );
        }
        Ok(())
    }
}
