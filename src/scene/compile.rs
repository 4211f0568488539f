//! The compile stage: a loaded scene becomes a [`SimModel`], the constant
//! part of a simulation (robot models, task axes, collision shapes, the
//! sponge's lattice, the channel's delay models, the operator, the
//! controller's model with its gains and targets). Every value is checked
//! here, once, and every error found is reported, each at its place in the
//! scene. Nothing after this stage reads the scene.

use super::kinds::{self as registry, CooperativeSpec, KindContext};
use crate::channel::{ChannelModel, DelayModel};
use crate::control::trajectory::Waypoints;
use crate::control::{
    ControlContext, CooperativeTask, GraspGeometry, MasterEnd, RobotId, RobotInfo, Role,
    WorkspaceOffset,
};
use crate::device::{DeviceModel, DeviceRole};
use crate::field::{FieldError, FieldErrors};
use crate::metrics::RippleSpec;
use crate::metrics::ripple::{DEFAULT_CUTOFF_HZ, DEFAULT_WINDOW_S};
use crate::model::{
    MassPerturbation, RobotModel, TaskAxes, TaskSpace, dynamics, pose_from_xyz_rpy,
};
use crate::operator::{ForceProfile, Operator, read_force_trace};
use crate::plant::robot::RobotShapes;
use crate::plant::sponge::{SpongeModel, SpongeParams};
use crate::plant::{Plant, PlantConfig};
use crate::scene::{
    LoadedScene, OperatorKind, RecordSpec, RobotSpec, SceneErrors, UncertaintyKind,
};
use crate::seed::Direction;
use crate::sim::{
    MAX_STEPS, MetricsModel, ObjectModel, OperatorModel, RecordLevel, RecordModel, SimModel,
    SimRobotModel,
};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

/// `[record]`'s rates checked against the level and the physics rate.
fn record_model(spec: &RecordSpec, dt_s: f64, errors: &mut FieldErrors) -> Option<RecordModel> {
    let physics_hz = 1.0 / dt_s;
    let level_name = match spec.level {
        RecordLevel::Signals => "signals",
        RecordLevel::Figures => "figures",
        RecordLevel::Full => "full",
    };
    let mut ok = true;
    let mut steps = |field: &str, given: Option<f64>, default: Option<f64>| -> Option<u64> {
        let rate = match (given, default) {
            (Some(_), None) => {
                let what = if matches!(field, "signal_rate_hz" | "figure_rate_hz") {
                    "records every signal every step; remove it, or set record.level = \"figures\""
                } else {
                    "records no motion in 3D; remove it, or set record.level = \"figures\" or \"full\""
                };
                errors.push(
                    format!("record.{field}"),
                    format!("level \"{level_name}\" {what}"),
                );
                ok = false;
                return None;
            }
            (Some(r), _) | (None, Some(r)) => r,
            (None, None) => return None,
        };
        if !(rate.is_finite() && rate > 0.0 && rate <= physics_hz * (1.0 + 1e-9)) {
            errors.push(
                format!("record.{field}"),
                format!(
                    "must be above 0 and at most the physics rate, {physics_hz} Hz (1 / sim.dt_s), got {rate}"
                ),
            );
            ok = false;
            return None;
        }
        Some(((physics_hz / rate).round() as u64).max(1))
    };
    let (figure, signal, pose, spring) = match spec.level {
        RecordLevel::Signals => (None, None, None, None),
        RecordLevel::Figures => (Some(physics_hz), Some(100.0), Some(30.0), Some(10.0)),
        RecordLevel::Full => (None, None, Some(100.0), spec.pose_rate_hz.or(Some(100.0))),
    };
    let figure_every = steps("figure_rate_hz", spec.figure_rate_hz, figure).unwrap_or(1);
    let signal_every = steps("signal_rate_hz", spec.signal_rate_hz, signal).unwrap_or(1);
    // Rates above the physics' are refused above; the defaults are capped.
    let cap = |r: Option<f64>| r.map(|r: f64| r.min(physics_hz));
    let pose_every = steps("pose_rate_hz", spec.pose_rate_hz, cap(pose));
    let spring_every = steps("spring_rate_hz", spec.spring_rate_hz, cap(spring))
        .zip(pose_every)
        .map(|(s, p)| (s as f64 / p as f64).round().max(1.0) as u64 * p);
    ok.then_some(RecordModel {
        level: spec.level,
        figure_every,
        signal_every,
        pose_every,
        spring_every,
    })
}

/// Compiles a loaded scene, checking every value; the errors, all of them,
/// name their place in the scene file (or the `--set` that gave them).
pub fn compile(loaded: &LoadedScene) -> Result<SimModel, SceneErrors> {
    let mut errors = FieldErrors::default();
    let model = compile_into(loaded, &mut errors);
    match model {
        Some(m) if errors.is_empty() => Ok(m),
        _ => Err(loaded.locate_all(errors)),
    }
}

fn compile_into(loaded: &LoadedScene, errors: &mut FieldErrors) -> Option<SimModel> {
    let sc = &loaded.scene;
    let duration_s = sc.sim.duration_s;
    let duration_ok = duration_s.is_finite() && duration_s > 0.0;
    if !duration_ok {
        errors.push("sim.duration_s", format!("must be > 0 s, got {duration_s}"));
    }
    let gravity = Vector3::from(sc.sim.gravity);
    let plant = PlantConfig {
        dt_s: sc.sim.dt_s,
        substeps: sc.sim.substeps,
        gravity,
        ground: sc.sim.ground,
    };
    let plant_ok = errors.take("", plant.check()).is_some();
    if plant_ok && duration_ok && duration_s / plant.dt_s > MAX_STEPS as f64 {
        errors.push(
            "sim.duration_s",
            format!(
                "{duration_s} s at sim.dt_s = {} s is {:.3e} steps; at most {MAX_STEPS:e} (about {} days at 1 kHz); shorten the run",
                plant.dt_s,
                duration_s / plant.dt_s,
                MAX_STEPS / 86_400_000
            ),
        );
    }
    let record = record_model(&sc.record, plant.dt_s, errors);
    let mut warnings = Vec::new();

    // Robots.
    if sc.robots.is_empty() {
        errors.push(
            "robots",
            "the scene has no robot; add a [robots.<name>] table",
        );
    }
    let mut robots = Vec::with_capacity(sc.robots.len());
    let mut robots_ok = true;
    let mut device_masters = Vec::new();
    for (name, spec) in &sc.robots {
        if spec.role == Role::Device {
            match compile_device_robot(name, spec, errors) {
                Some(axes) => device_masters.push((name.clone(), axes)),
                None => robots_ok = false,
            }
            continue;
        }
        let found = errors.0.len();
        match compile_robot(
            loaded,
            RobotId(robots.len()),
            name,
            spec,
            gravity,
            &mut warnings,
            errors,
        ) {
            Some(r) if errors.0.len() == found => robots.push(r),
            _ => robots_ok = false,
        }
    }
    if let Some(u) = &sc.uncertainty {
        for name in u.robots.iter().flatten() {
            if !sc.robots.contains_key(name) {
                errors.push("uncertainty.robots", format!("no robot named '{name}'"));
            }
        }
    }

    // Sponge and objects.
    let mut sponge = None;
    if let Some(sp) = &sc.sponge {
        let pose_ok = errors.position("sponge.xyz", &sp.xyz) & errors.finite("sponge.rpy", &sp.rpy);
        let params = SpongeParams {
            size_m: Vector3::from(sp.size_m),
            resolution: sp.resolution,
            mass_kg: sp.mass_kg,
            stiffness_n_per_m: sp.stiffness_n_per_m,
            damping_n_s_per_m: sp.damping_n_s_per_m,
            friction: sp.friction,
            grasp_axis: sp.grasp_axis.index(),
            node_radius_m: sp.node_radius_m,
            contact_stiffness_n_per_m: sp.contact_stiffness_n_per_m,
            world_from_sponge: pose_from_xyz_rpy(&sp.xyz, &sp.rpy),
        };
        if let Some(model) = errors.take("sponge", SpongeModel::new(params))
            && pose_ok
            && (!plant_ok
                || errors
                    .take("", Plant::sponge_substeps(&model, plant.dt_s))
                    .is_some())
        {
            sponge = Some(model);
        }
    }
    let mut objects = Vec::with_capacity(sc.objects.len());
    for (name, o) in &sc.objects {
        let field = format!("objects.{name}");
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let mut ok = errors.position(&format!("{field}.xyz"), &o.xyz)
            & errors.finite(&format!("{field}.rpy"), &o.rpy);
        use crate::plant::sponge::{MAX_SIZE_M, MIN_SIZE_M};
        if !o
            .size_m
            .iter()
            .all(|s| s.is_finite() && *s > MIN_SIZE_M && *s <= MAX_SIZE_M)
        {
            errors.push(
                format!("{field}.size_m"),
                format!("must be three lengths above {MIN_SIZE_M:e} m and at most {MAX_SIZE_M} m, got {:?}", o.size_m),
            );
            ok = false;
        }
        if !positive(o.mass_kg) {
            errors.push(
                format!("{field}.mass_kg"),
                format!("must be > 0 kg, got {}", o.mass_kg),
            );
            ok = false;
        }
        if !(o.friction.is_finite() && o.friction >= 0.0) {
            errors.push(format!("{field}.friction"), "must be >= 0");
            ok = false;
        }
        if ok {
            objects.push(ObjectModel {
                name: name.clone(),
                size_m: Vector3::from(o.size_m),
                mass_kg: o.mass_kg,
                pose: pose_from_xyz_rpy(&o.xyz, &o.rpy),
                friction: o.friction,
                fixed: o.fixed,
            });
        }
    }

    // Rates and metrics.
    let control_every = if duration_ok && plant_ok {
        errors.take("control.rate_hz", control_every(loaded))
    } else {
        None
    };
    let ripple = if plant_ok {
        ripple_spec(loaded, errors, &mut warnings)
    } else {
        None
    };

    // Channel, device and operator.
    let channel = compile_channel(loaded, errors);
    let masters: Vec<&SimRobotModel> = robots.iter().filter(|r| r.role() == Role::Master).collect();
    let device = compile_device(sc, &device_masters, &masters, errors);
    let operator = match &sc.operator {
        None => None,
        Some(_) if !device_masters.is_empty() => {
            errors.push(
                "operator",
                "the master is a device in a person's hand (role = \"device\"), whose force the simulation does not model: remove [operator]",
            );
            None
        }
        Some(op) if robots_ok => match masters.as_slice() {
            [master] => compile_operator(loaded, op, master, errors),
            _ => {
                errors.push(
                    "operator",
                    format!(
                        "the operator's hand pushes on the master; the scene has {} robots with role = \"master\", it needs exactly one",
                        masters.len()
                    ),
                );
                None
            }
        },
        Some(_) => None,
    };

    // The controller.
    let kind = match registry::find(&sc.control.kind) {
        Some(k) => Some(k),
        None => {
            errors.push(
                "control.kind",
                format!(
                    "unknown controller \"{}\"; the kinds are {}",
                    sc.control.kind,
                    registry::names()
                ),
            );
            None
        }
    };
    let before_tables = errors.0.len();
    for (name, value) in &sc.control.tables {
        let field = format!("control.{name}");
        match registry::KINDS
            .iter()
            .flat_map(|k| k.tables)
            .find(|t| t.name == name)
        {
            Some(table) => (table.check)(&field, value.clone(), errors),
            None => errors.push(
                field,
                format!(
                    "unknown key; [control] has kind, rate_hz and the controllers' tables: {}",
                    control_tables()
                ),
            ),
        }
    }
    // The kind's own checks need sound robots and tables.
    let tables_ok = errors.0.len() == before_tables;
    // A bad channel or rate does not hide the controller's own errors: it
    // is checked with defaults in their place.
    let (Some(kind), true, true) = (kind, robots_ok, tables_ok) else {
        return None;
    };
    if let Some(DeviceRole::Master { name, .. }) = device.as_ref().map(|d| &d.role)
        && !kind.tables.iter().any(|t| t.name == "master")
    {
        errors.push(
            "control.kind",
            format!(
                "\"{}\" has no master law for the device '{name}' to feel; use a teleoperation kind (hosmc, smc, pd)",
                kind.name
            ),
        );
        return None;
    }
    // Sensors and actuators need the control period.
    if let Some(every) = control_every {
        for r in robots.iter_mut() {
            let spec = &sc.robots[r.name()];
            let inputs = super::sensors::SensorInputs {
                name: &r.info.name,
                role: r.info.role,
                scene_sensors: &sc.sensors,
                scene_actuators: &sc.actuators,
                robot_sensors: spec.sensors.as_ref(),
                robot_actuators: spec.actuators.as_ref(),
                model: &r.model,
                q0: &r.info.q0,
                dt_s: plant.dt_s,
                control_dt_s: every as f64 * plant.dt_s,
            };
            if let Some((s, a)) = super::sensors::compile(&inputs, errors) {
                r.sensors = s;
                r.actuators = a;
            }
        }
    }
    let infos: Vec<&RobotInfo> = robots.iter().map(|r| &r.info).collect();
    let task = compile_task(
        &sc.control.tables,
        &infos,
        device.as_ref(),
        sponge.as_ref(),
        errors,
    );
    let fallback_channel = ChannelModel::default();
    let ctx = KindContext {
        kind,
        tables: &sc.control.tables,
        control: ControlContext {
            robots: &infos,
            control_dt_s: control_every.unwrap_or(1) as f64 * plant.dt_s,
            settle_s: sc.metrics.settle_s,
            channel: channel.as_ref().unwrap_or(&fallback_channel),
            task: task.as_ref(),
            device: device.as_ref(),
        },
    };
    let controller = match (kind.compile)(&ctx) {
        Ok(c) => c,
        Err(e) => {
            errors.0.extend(e.0);
            return None;
        }
    };
    let (Some(channel), Some(control_every), true) = (channel, control_every, duration_ok) else {
        return None;
    };
    let sponge_weight_n = sponge
        .as_ref()
        .map_or(0.0, |s| s.mass_kg() * gravity.norm());
    Some(SimModel {
        scene: loaded.path.clone(),
        seed: sc.sim.seed,
        sensors_profile: sc.sensors.profile.unwrap_or_default(),
        plant,
        total_steps: (duration_s / plant.dt_s).round() as u64,
        control_every,
        record: record?,
        robots,
        sponge,
        objects,
        channel,
        operator,
        device,
        task,
        controller,
        metrics: MetricsModel {
            settle_s: sc.metrics.settle_s,
            grasp_settle_s: sc.metrics.grasp_settle_s,
            ripple,
            sponge_weight_n,
        },
        warnings,
    })
}

/// Why a scene's robots make no cooperative loop.
pub(crate) enum LoopEndsError {
    /// Not exactly one master (a robot or the device) and two slaves.
    Count {
        /// Masters, simulated or a device.
        masters: usize,
        /// Slaves.
        slaves: usize,
    },
    /// A slave's task axes differ from the master's in number.
    Axes(FieldError),
}

/// The ends of a cooperative loop among the compiled robots.
pub(crate) struct LoopEnds<'a> {
    pub(crate) master: MasterEnd,
    pub(crate) master_name: String,
    pub(crate) slaves: Vec<&'a RobotInfo>,
}

/// One master (a simulated robot or the device) and at least two slaves
/// on as many task axes as the master, or why not.
pub(crate) fn loop_ends<'a>(
    robots: &[&'a RobotInfo],
    device: Option<&DeviceModel>,
) -> Result<LoopEnds<'a>, LoopEndsError> {
    let masters: Vec<&RobotInfo> = robots
        .iter()
        .copied()
        .filter(|r| r.role == Role::Master)
        .collect();
    let slaves: Vec<&RobotInfo> = robots
        .iter()
        .copied()
        .filter(|r| r.role == Role::Slave)
        .collect();
    // A device master is not a simulated robot: it comes with the link.
    let device_master = device.and_then(|d| match &d.role {
        DeviceRole::Master { name, inertia_kg } => Some((name.as_str(), inertia_kg.as_slice())),
        DeviceRole::Force => None,
    });
    let count = masters.len() + usize::from(device_master.is_some());
    if count != 1 || slaves.len() < 2 {
        return Err(LoopEndsError::Count {
            masters: count,
            slaves: slaves.len(),
        });
    }
    let (master, master_name, m) = match (masters.as_slice(), device_master) {
        ([master], None) => (
            MasterEnd::Robot(master.id),
            master.name.clone(),
            master.axes.len(),
        ),
        (_, Some((name, inertia))) => (
            MasterEnd::Device {
                inertia_kg: inertia.to_vec(),
            },
            name.to_string(),
            inertia.len(),
        ),
        _ => unreachable!("counted above"),
    };
    if let Some(r) = slaves.iter().find(|r| r.axes.len() != m) {
        return Err(LoopEndsError::Axes(FieldError::new(
            format!("robots.{}.task_axes", r.name),
            format!(
                "has {} axes but the master '{master_name}' has {m}; master and slaves must share the task axes",
                r.axes.len(),
            ),
        )));
    }
    Ok(LoopEnds {
        master,
        master_name,
        slaves,
    })
}

/// The scene's cooperative task: its ends, X_S^d(t) and the workspace
/// offset from `[control.cooperative]`, the sponge's geometry. None when
/// the robots make no loop (no error: a scene of other controllers), or
/// when the table's values are wrong (errors named).
fn compile_task(
    tables: &std::collections::BTreeMap<String, toml::Value>,
    robots: &[&RobotInfo],
    device: Option<&DeviceModel>,
    sponge: Option<&SpongeModel>,
    errors: &mut FieldErrors,
) -> Option<CooperativeTask> {
    let ends = loop_ends(robots, device).ok()?;
    let coop: CooperativeSpec = match tables.get("cooperative") {
        // Its schema errors are the table check's.
        Some(v) => v.clone().try_into().ok()?,
        None => CooperativeSpec::default(),
    };
    let axes = ends.slaves[0].axes.clone();
    let m = axes.len();
    let k = m * (ends.slaves.len() - 1);
    let field = |f: &str| format!("control.cooperative.{f}");
    let initial_shape: Vec<f64> = ends
        .slaves
        .windows(2)
        .flat_map(|w| (0..m).map(move |a| w[0].x0[a] - w[1].x0[a]))
        .collect();
    let shape_target = match (&coop.x_s_desired, &coop.x_s_waypoints) {
        (Some(_), Some(_)) => {
            errors.push(
                field("x_s_waypoints"),
                "give x_s_desired or x_s_waypoints, not both",
            );
            None
        }
        (Some(v), None) if v.len() != k || v.iter().any(|x| !x.is_finite()) => {
            errors.push(
                field("x_s_desired"),
                format!(
                    "needs {k} finite values (X_1 - X_2, ... stacked, {m} per pair of slaves), got {}",
                    v.len()
                ),
            );
            None
        }
        (Some(v), None) => Some(Waypoints::hold(v)),
        (None, Some(rows)) => match Waypoints::new(rows, k) {
            Ok(w) => Some(w),
            Err(e) => {
                errors.push(field("x_s_waypoints"), e.to_string());
                None
            }
        },
        (None, None) => Some(Waypoints::hold(&initial_shape)),
    };
    let offset = match (&coop.workspace_offset_m, coop.align_workspaces) {
        (Some(_), true) => {
            errors.push(
                field("align_workspaces"),
                "give workspace_offset_m or align_workspaces = true, not both",
            );
            None
        }
        (None, true) => Some(WorkspaceOffset::Aligned),
        (None, false) => Some(WorkspaceOffset::Fixed(vec![0.0; m])),
        (Some(v), false) if v.len() == m && v.iter().all(|x| x.is_finite()) => {
            Some(WorkspaceOffset::Fixed(v.clone()))
        }
        (Some(v), false) => {
            errors.push(
                field("workspace_offset_m"),
                format!(
                    "needs {m} finite values (one per task axis), got {}",
                    v.len()
                ),
            );
            None
        }
    };
    let grasp = sponge.map(|s| {
        let p = &s.params;
        let axis = p.world_from_sponge.rotation * Vector3::ith(p.grasp_axis, 1.0);
        let c = p.world_from_sponge.translation.vector;
        GraspGeometry {
            size_m: [p.size_m.x, p.size_m.y, p.size_m.z],
            grasp_axis: [axis.x, axis.y, axis.z],
            grasp_width_m: p.size_m[p.grasp_axis],
            centre_m: [c.x, c.y, c.z],
            mass_kg: p.mass_kg,
            stiffness_n_per_m: p.stiffness_n_per_m,
        }
    });
    Some(CooperativeTask {
        master: ends.master,
        master_name: ends.master_name,
        slaves: ends.slaves.iter().map(|r| r.id).collect(),
        axes,
        shape_target: shape_target?,
        initial_shape,
        workspace_offset: offset?,
        grasp,
    })
}

/// A robot with `role = "device"`: only its task axes (their count); it
/// has no arm to load.
fn compile_device_robot(name: &str, spec: &RobotSpec, errors: &mut FieldErrors) -> Option<usize> {
    let field = |f: &str| format!("robots.{name}.{f}");
    let mut ok = true;
    let simulated_only = [
        ("urdf", spec.urdf.is_some()),
        ("q0", spec.q0.is_some()),
        ("pad", spec.pad.is_some()),
        ("ee_link", spec.ee_link.is_some()),
    ];
    for (key, given) in simulated_only {
        if given {
            errors.push(
                field(key),
                format!(
                    "robot '{name}' is an external device (role = \"device\"), not a simulated arm: remove {key}"
                ),
            );
            ok = false;
        }
    }
    let axes = match TaskAxes::parse(&spec.task_axes) {
        Ok(a) => Some(a.len()),
        Err(e) => {
            errors.push(field("task_axes"), e.to_string());
            None
        }
    };
    axes.filter(|_| ok)
}

/// `[device]`: the link of a device master or of a force device.
fn compile_device(
    sc: &crate::scene::Scene,
    device_masters: &[(String, usize)],
    masters: &[&SimRobotModel],
    errors: &mut FieldErrors,
) -> Option<DeviceModel> {
    let force_input = sc
        .operator
        .as_ref()
        .is_some_and(|op| op.kind == OperatorKind::Device);
    let role = match (device_masters, force_input) {
        ([], false) => {
            if sc.device.is_some() {
                errors.push(
                    "device",
                    "nothing reads this link: give the master role = \"device\", or set [operator] kind = \"device\", or remove [device]",
                );
            }
            return None;
        }
        ([(name, axes)], false) => {
            if !masters.is_empty() {
                errors.push(
                    format!("robots.{name}.role"),
                    "the scene has a simulated master too; the loop has one master: remove one",
                );
                return None;
            }
            (
                DeviceRole::Master {
                    name: name.clone(),
                    inertia_kg: Vec::new(),
                },
                *axes,
            )
        }
        ([_, _, ..], _) => {
            errors.push(
                "robots",
                format!(
                    "{} robots have role = \"device\"; the loop has one master",
                    device_masters.len()
                ),
            );
            return None;
        }
        (_, true) => {
            if !device_masters.is_empty() {
                errors.push(
                    "operator.kind",
                    "the master is already the device; a force device drives a simulated master",
                );
                return None;
            }
            let [master] = masters else {
                // compile_operator names the missing master.
                return None;
            };
            (DeviceRole::Force, master.axes().len())
        }
    };
    let Some(spec) = &sc.device else {
        errors.push(
            "device",
            "missing: an external device needs the [device] table (bind = \"127.0.0.1:47001\" at least)",
        );
        return None;
    };
    DeviceModel::compile(spec, role.0, role.1, errors)
}

/// Every table a kind reads, for the unknown-key message.
fn control_tables() -> String {
    let mut names: Vec<&str> = registry::KINDS
        .iter()
        .flat_map(|k| k.tables)
        .map(|t| t.name)
        .collect();
    names.sort_unstable();
    names.dedup();
    names.join(", ")
}

fn compile_robot(
    loaded: &LoadedScene,
    id: RobotId,
    name: &str,
    spec: &RobotSpec,
    gravity: Vector3<f64>,
    warnings: &mut Vec<String>,
    errors: &mut FieldErrors,
) -> Option<SimRobotModel> {
    let field = |f: &str| format!("robots.{name}.{f}");
    let Some(urdf) = &spec.urdf else {
        errors.push(
            field("urdf"),
            format!(
                "missing: robot '{name}' is simulated and needs its URDF file (only a role = \"device\" master has none)"
            ),
        );
        return None;
    };
    let urdf = loaded.resolve(&field("urdf"), urdf);
    if !urdf.is_file() {
        errors.push(
            field("urdf"),
            format!(
                "robot '{name}': URDF file '{}' not found; set it to an existing file",
                urdf.display()
            ),
        );
        return None;
    }
    let mut model = match RobotModel::from_urdf_file(&urdf, spec.ee_link.as_deref()) {
        Ok(m) => m,
        Err(e) => {
            errors.push(field("urdf"), format!("robot '{name}': {e}"));
            return None;
        }
    };
    let pose_ok = errors.position(&field("base_xyz"), &spec.base_xyz)
        & errors.finite(&field("base_rpy"), &spec.base_rpy);
    model.set_base_pose(pose_from_xyz_rpy(&spec.base_xyz, &spec.base_rpy));
    model.set_gravity(gravity);
    let n = model.dof();
    let mut q0_ok = true;
    let ik = match (&spec.q0, &spec.ee_start) {
        (Some(_), Some(_)) => {
            errors.push(
                field("ee_start"),
                "give q0 or ee_start, not both (ee_start solves for q0)",
            );
            q0_ok = false;
            None
        }
        (None, Some(es)) if pose_ok => match solve_ee_start(&model, es, spec.q_hint.as_deref()) {
            Ok(s) => Some(s),
            Err((key, message)) => {
                errors.push(field(key), format!("robot '{name}': {message}"));
                q0_ok = false;
                None
            }
        },
        _ => None,
    };
    if spec.q_hint.is_some() && spec.ee_start.is_none() {
        errors.push(
            field("q_hint"),
            "is read only with ee_start; remove it or add ee_start",
        );
    }
    let q0 = match (&ik, &spec.q0) {
        (Some(s), _) => s.q.clone(),
        (None, Some(q)) => q.clone(),
        (None, None) => vec![0.0; n],
    };
    if q0.len() != n {
        errors.push(
            field("q0"),
            format!(
                "has {} values but '{}' has {n} joints ({})",
                q0.len(),
                urdf.display(),
                model.joint_names().join(", ")
            ),
        );
        q0_ok = false;
    } else if !errors.finite(&field("q0"), &q0) {
        q0_ok = false;
    } else if q0_ok {
        // Starting beyond a limit, the plant's limit constraint throws the
        // arm within a few steps (seen on Kinova's URDF, whose limits
        // exclude the zero posture).
        for (k, (q, j)) in q0.iter().zip(&model.joints).enumerate() {
            if *q < j.limits.lower || *q > j.limits.upper {
                errors.push(
                    field("q0"),
                    format!(
                        "q0[{k}] = {q}{} is outside the limits [{}, {}] of joint '{}' in '{}'; start inside them",
                        if spec.q0.is_none() && ik.is_none() {
                            " (q0 defaults to zeros)"
                        } else {
                            ""
                        },
                        j.limits.lower,
                        j.limits.upper,
                        j.name,
                        urdf.display()
                    ),
                );
                q0_ok = false;
            }
        }
    }
    let task = TaskAxes::parse(&spec.task_axes)
        .and_then(|axes| TaskSpace::new(&model, axes))
        .map_err(|e| FieldError::new(field("task_axes"), e.to_string()));
    let task = errors.take("", task);
    let extra_pad = match &spec.pad {
        Some(p) => {
            use crate::plant::sponge::{MAX_SIZE_M, MIN_SIZE_M};
            let ok = p
                .size_m
                .iter()
                .all(|s| s.is_finite() && *s > MIN_SIZE_M && *s <= MAX_SIZE_M);
            if !ok {
                errors.push(
                    field("pad.size_m"),
                    format!("must be three lengths above {MIN_SIZE_M:e} m and at most {MAX_SIZE_M} m, got {:?}", p.size_m),
                );
            }
            let pose_ok = errors.position(&field("pad.xyz"), &p.xyz)
                & errors.finite(&field("pad.rpy"), &p.rpy);
            if !(ok && pose_ok) {
                return None;
            }
            // The pad faces its given axis, else the approach's.
            let approach = spec
                .ee_start
                .as_ref()
                .filter(|e| e.approach.is_some())
                .map(|e| e.approach_axis.clone());
            let facing = match (&p.facing, approach) {
                (Some(f), _) => Some((f.clone(), "pad.facing")),
                (None, Some(a)) if p.rpy == [0.0; 3] => Some((a, "ee_start.approach_axis")),
                _ => None,
            };
            let mut pose = pose_from_xyz_rpy(&p.xyz, &p.rpy);
            if let Some((name, key)) = facing {
                if p.facing.is_some() && p.rpy != [0.0; 3] {
                    errors.push(field("pad.facing"), "give pad.facing or pad.rpy, not both");
                    return None;
                }
                let Some(axis) = crate::model::ik::axis_by_name(&name) else {
                    errors.push(
                        field(key),
                        format!("'{name}' is not an axis; give x, y, z, -x, -y or -z"),
                    );
                    return None;
                };
                // The box's x (its thickness) along the axis.
                let rotation = UnitQuaternion::rotation_between(&Vector3::x(), &axis)
                    .unwrap_or_else(|| {
                        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
                    });
                pose = Isometry3::from_parts(pose.translation, rotation);
            }
            Some((Vector3::from(p.size_m), pose))
        }
        None => None,
    };
    if !(spec.friction.is_finite() && spec.friction >= 0.0) {
        errors.push(field("friction"), "must be >= 0");
    }
    let ctrl_model = errors.take("", controller_model(loaded, name, spec.role, &model));
    let (Some(task), Some(ctrl_model), true, true) = (task, ctrl_model, q0_ok, pose_ok) else {
        return None;
    };
    let mut contact_links = Vec::new();
    for l in spec.contact_links.iter().flatten() {
        match model.link_index(l) {
            Some(li) => contact_links.push(li),
            None => {
                let known: Vec<&str> = model.links.iter().map(|l| l.name.as_str()).collect();
                errors.push(
                    field("contact_links"),
                    format!(
                        "'{l}' is not a link of '{}' (links: {})",
                        urdf.display(),
                        known.join(", ")
                    ),
                );
                return None;
            }
        }
    }
    let shapes =
        match RobotShapes::load(&model, name, spec.role == Role::Slave, extra_pad, warnings) {
            Ok(s) => s.with_contact_links(&contact_links),
            Err(e) => {
                errors.push(
                    field("urdf"),
                    format!("robot '{name}' ('{}'): {e}", urdf.display()),
                );
                return None;
            }
        };
    for w in model.warnings.iter() {
        warnings.push(format!("robot '{name}' ({}): {w}", urdf.display()));
    }
    let mut data = ctrl_model.make_data();
    if let Err(e) = dynamics::compute_all(&ctrl_model, &mut data, &q0, &vec![0.0; n]) {
        errors.push(field("q0"), e.to_string());
        return None;
    }
    let mut x0 = vec![0.0; task.axes.len()];
    task.axes.position(&data.world_from_ee, &mut x0);
    Some(SimRobotModel {
        info: RobotInfo {
            id,
            name: name.to_string(),
            role: spec.role,
            model: ctrl_model,
            q0,
            x0,
            axes: task.axes.clone(),
        },
        urdf,
        model,
        ik,
        extra_pad,
        friction: spec.friction,
        shapes,
        sensors: crate::sensing::SensorModel::ideal(n),
        actuators: crate::actuation::ActuatorModel::ideal(),
        task,
    })
}

/// `ee_start` solved for q0 (the kinematics the controllers use are the
/// URDF's: an uncertain mass changes no frame). Errors name the key.
fn solve_ee_start(
    model: &RobotModel,
    es: &crate::scene::EeStartSpec,
    q_hint: Option<&[f64]>,
) -> Result<crate::model::ik::IkSolution, (&'static str, String)> {
    use crate::model::ik::{IkOptions, IkTarget, solve};
    if !es.xyz.iter().all(|x| x.abs() <= crate::field::MAX_WORLD_M) {
        return Err((
            "ee_start.xyz",
            format!(
                "must lie within {} m of the origin",
                crate::field::MAX_WORLD_M
            ),
        ));
    }
    let target = IkTarget::toward(
        Vector3::from(es.xyz),
        es.approach.map(Vector3::from),
        &es.approach_axis,
        es.up.map(Vector3::from),
    )
    .map_err(|e| ("ee_start", e.to_string()))?;
    let opts = IkOptions {
        q_hint: q_hint.map(<[f64]>::to_vec),
        ..Default::default()
    };
    solve(model, &target, &opts).map_err(|e| ("ee_start", e.to_string()))
}

/// The model the controllers of robot `name` use: the URDF's, or with
/// perturbed masses when `[uncertainty]` selects the robot (default: every
/// slave).
fn controller_model(
    loaded: &LoadedScene,
    name: &str,
    role: Role,
    model: &RobotModel,
) -> Result<RobotModel, FieldError> {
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
    let (field, perturbation) = match u.kind {
        UncertaintyKind::Scale => (
            "uncertainty.factor",
            MassPerturbation::Scale {
                factor: u.factor.ok_or_else(|| {
                    FieldError::new(
                        "uncertainty.factor",
                        "kind = \"scale\" needs a factor (e.g. 1.5)",
                    )
                })?,
                links: Vec::new(),
            },
        ),
        UncertaintyKind::Random => (
            "uncertainty.fraction",
            MassPerturbation::Random {
                fraction: u.fraction.ok_or_else(|| {
                    FieldError::new(
                        "uncertainty.fraction",
                        "kind = \"random\" needs a fraction (e.g. 0.5 for +-50 %)",
                    )
                })?,
                seed: crate::seed::robot_perturbation(loaded.scene.sim.seed, name),
                links: Vec::new(),
            },
        ),
    };
    model
        .perturbed(&perturbation)
        .map(|(m, _)| m)
        .map_err(|e| match e {
            // The scene field says what to fix; the URDF is not at fault.
            crate::model::ModelError::BadPerturbation { message, .. } => {
                FieldError::new(field, message)
            }
            other => FieldError::new(field, other.to_string()),
        })
}

/// Physics steps per control update: `control.rate_hz` must divide the
/// physics rate 1 / `sim.dt_s` (default: every step).
fn control_every(loaded: &LoadedScene) -> Result<u64, FieldError> {
    let sc = &loaded.scene;
    let Some(rate) = sc.control.rate_hz else {
        return Ok(1);
    };
    let dt = sc.sim.dt_s;
    let err = |msg: String| FieldError::new("", msg);
    if !(rate.is_finite() && rate > 0.0) {
        return Err(err(format!("must be > 0 Hz, got {rate}")));
    }
    let ratio = 1.0 / (rate * dt);
    let every = ratio.round();
    if every < 1.0 || (ratio - every).abs() > 1e-6 * ratio {
        let physics_hz = 1.0 / dt;
        return Err(err(format!(
            "{rate} Hz is not the physics rate ({physics_hz} Hz, sim.dt_s = {dt} s) divided by a whole number; use {physics_hz} / n Hz, e.g. {}",
            physics_hz / every.max(1.0)
        )));
    }
    let steps = (sc.sim.duration_s / dt).round().max(1.0);
    if every > steps {
        return Err(err(format!(
            "{rate} Hz updates the controllers less than once in the run ({} s); use at least {} Hz",
            sc.sim.duration_s,
            1.0 / sc.sim.duration_s
        )));
    }
    Ok(every as u64)
}

/// Ripple settings. Settings a scene gives must fit its step; when the
/// defaults do not (a coarse step), the run has no ripple measures and a
/// warning says so.
fn ripple_spec(
    loaded: &LoadedScene,
    errors: &mut FieldErrors,
    warnings: &mut Vec<String>,
) -> Option<RippleSpec> {
    let sc = &loaded.scene;
    let m = &sc.metrics;
    let spec = RippleSpec {
        dt_s: sc.sim.dt_s,
        cutoff_hz: m.ripple_cutoff_hz.unwrap_or(DEFAULT_CUTOFF_HZ),
        window_s: m.ripple_window_s.unwrap_or(DEFAULT_WINDOW_S),
        start_s: m.settle_s,
        end_s: sc.sim.duration_s,
    };
    match spec.check() {
        Ok(()) => Some(spec),
        Err((setting, message)) => {
            let field = match setting {
                "window" => "metrics.ripple_window_s",
                _ => "metrics.ripple_cutoff_hz",
            };
            if m.ripple_cutoff_hz.is_some() || m.ripple_window_s.is_some() {
                errors.push(field, message);
            } else {
                warnings.push(format!(
                    "no ripple measures: with sim.dt_s = {} s the default {field} {message}; set metrics.ripple_cutoff_hz and metrics.ripple_window_s",
                    sc.sim.dt_s
                ));
            }
            None
        }
    }
}

/// Both directions' delay models.
fn compile_channel(loaded: &LoadedScene, errors: &mut FieldErrors) -> Option<ChannelModel> {
    let sc = &loaded.scene;
    let mut model = |spec, field: &str, direction| {
        errors.take(
            "",
            DelayModel::from_spec(
                spec,
                field,
                loaded.base_dir(&format!("{field}.file")),
                sc.sim.duration_s,
                crate::seed::channel(sc.sim.seed, direction),
            ),
        )
    };
    let forward = model(&sc.channel.forward, "channel.forward", Direction::Forward);
    let backward = model(
        &sc.channel.backward,
        "channel.backward",
        Direction::Backward,
    );
    let (forward, backward) = (forward?, backward?);
    // A line keeps the samples of its largest delay or of the run, the
    // shorter; beyond the cap that is memory no run can use.
    let dt = sc.sim.dt_s;
    for (field, m) in [
        ("channel.forward", &forward),
        ("channel.backward", &backward),
    ] {
        let span_s = m.max_delay().min(sc.sim.duration_s);
        let samples = span_s / dt;
        if !(samples.is_finite() && samples < crate::channel::MAX_SAMPLES as f64) {
            errors.push(
                field,
                format!(
                    "delays up to {} s over a {} s run keep {samples:.3e} samples at dt = {dt} s, above the cap of {:.0e}: shorten the delay or the run",
                    m.max_delay(),
                    sc.sim.duration_s,
                    crate::channel::MAX_SAMPLES as f64
                ),
            );
            return None;
        }
    }
    Some(ChannelModel {
        forward,
        backward,
        horizon_s: sc.sim.duration_s,
    })
}

fn compile_operator(
    loaded: &LoadedScene,
    op: &crate::scene::OperatorSpec,
    master: &SimRobotModel,
    errors: &mut FieldErrors,
) -> Option<OperatorModel> {
    let m = master.axes().len();
    let from_device = op.kind == OperatorKind::Device;
    if from_device {
        let scripted = [
            ("force", op.force.is_some()),
            ("trace", op.trace.is_some()),
            ("damping_n_s_per_m", op.damping_n_s_per_m.is_some()),
            ("stiffness_n_per_m", op.stiffness_n_per_m.is_some()),
        ];
        let mut ok = true;
        for (key, given) in scripted {
            if given {
                errors.push(
                    format!("operator.{key}"),
                    "kind = \"device\" takes F_h as the device measures it: remove this scripted part",
                );
                ok = false;
            }
        }
        if !ok {
            return None;
        }
    }
    let profile = match (&op.force, &op.trace) {
        (Some(_), Some(_)) => {
            errors.push(
                "operator.trace",
                "give operator.force or operator.trace, not both",
            );
            return None;
        }
        (Some(terms), None) => ForceProfile::Terms(terms.clone()),
        (None, Some(p)) => {
            let path = loaded.resolve("operator.trace", p);
            match read_force_trace(&path, m) {
                Ok(p) => p,
                Err(e) => {
                    errors.push("operator.trace", e.to_string());
                    return None;
                }
            }
        }
        (None, None) => ForceProfile::Terms(vec![Vec::new(); m]),
    };
    let zeros = || vec![0.0; m];
    let hand = Operator::new(
        profile,
        op.damping_n_s_per_m.clone().unwrap_or_else(zeros),
        op.stiffness_n_per_m.clone().unwrap_or_else(zeros),
        master.info.x0.clone(),
        "operator",
    );
    errors.take("", hand).map(|hand| OperatorModel {
        robot: master.id(),
        hand,
        from_device,
    })
}
