//! The recording as an observer: it registers every series at the start
//! of a run, writes the step's scalars (and at the pose rate the poses,
//! the sponge and the contact arrows) after every step, and finishes the
//! file at the end. Paths come from [`layout`].

use super::{
    BatchId, BatchKind, PoseId, RecordError, RecordTarget, Recorder, SeriesId, ViewerLink, layout,
    world,
};
use crate::control::{MasterEnd, Role};
use crate::sim::{ObserveError, Observer, SimData, SimModel};
use nalgebra::Vector3;
use std::path::PathBuf;

/// A run's recording.
pub struct RecordingObserver {
    rec: Recorder,
    ids: Series,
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
    /// What the sensors read beside the truth (robots whose sensors are
    /// not exact).
    sensed: Option<SensedSeries>,
    /// The commands before the actuators (actuators that are not ideal).
    tau_commanded: Option<SeriesId>,
}

/// A sensed robot's true and measured signals.
struct SensedSeries {
    q_measured: SeriesId,
    qd: SeriesId,
    qd_measured: SeriesId,
    force: SeriesId,
    force_measured: SeriesId,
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
    channel_energy: SeriesId,
    /// F_L, the environment's force on the locked system (the force
    /// tracking's other side, against F_h).
    f_env: SeriesId,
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
    /// The force sent to an external device (clamped, zero when safe) and
    /// whether the link is safe (1) or live (0).
    device: Option<[SeriesId; 2]>,
}

impl RecordingObserver {
    /// Creates the file (under a temporary name until [`Self::finish`]),
    /// logs the static geometry and the blueprint, registers every series.
    pub fn create(
        target: &RecordTarget,
        model: &SimModel,
        data: &SimData,
    ) -> Result<Self, RecordError> {
        let mut rec = start_recording(target, model, data)?;
        let ids = register_series(&mut rec, model, data)?;
        log_run_info(&rec, model, data)?;
        Ok(Self { rec, ids })
    }

    /// Logs the run's summary as the static entity [`layout::SUMMARY`], so
    /// that a recording carries its own results (tools that read it need
    /// nothing else).
    pub fn log_summary(&self, summary: &crate::metrics::Summary) -> Result<(), RecordError> {
        let json = serde_json::to_string_pretty(summary)
            .map_err(|e| RecordError::Summary(e.to_string()))?;
        self.rec.log_static_text(
            layout::SUMMARY,
            &format!("# Run summary\n\n```json\n{json}\n```\n"),
        )
    }

    /// What became of the live stream to a viewer.
    pub fn viewer(&self) -> &ViewerLink {
        &self.rec.viewer
    }

    /// Finishes the file; its final path (None when only a viewer
    /// watched), and why the stream to the viewer failed, if it did.
    pub fn finish(mut self) -> Result<(Option<PathBuf>, Option<String>), RecordError> {
        let path = self.rec.finish_mut()?;
        Ok((path, self.rec.viewer_error.take()))
    }
}

impl RecordingObserver {
    /// Records the step just taken ([`Observer::step`] with the
    /// recording's own error).
    pub fn record_step(&mut self, model: &SimModel, data: &SimData) -> Result<(), RecordError> {
        let step = data.step - 1;
        let t = step as f64 * model.dt_s();
        let every = |n: Option<u64>| n.is_some_and(|n| step.is_multiple_of(n));
        let rows = Rows {
            figure_signals: step.is_multiple_of(model.record.figure_every),
            other_signals: step.is_multiple_of(model.record.signal_every),
            poses: every(model.record.pose_every),
            springs: every(model.record.spring_every),
        };
        record_step(&mut self.rec, &self.ids, model, data, step, t, rows)
    }
}

impl Observer for RecordingObserver {
    fn step(&mut self, model: &SimModel, data: &SimData) -> Result<(), ObserveError> {
        self.record_step(model, data)
            .map_err(|e| ObserveError(Box::new(e)))
    }
}

/// The static [`layout::RUN_INFO`]: scene, controller and the robots'
/// roles in scene order, for the tools that read a recording (a crashed
/// run's file too, which has no summary).
fn log_run_info(rec: &Recorder, model: &SimModel, data: &SimData) -> Result<(), RecordError> {
    let mut robots: Vec<serde_json::Value> = model
        .robots
        .iter()
        .map(|r| {
            let role = match r.role() {
                Role::Master => "master",
                Role::Slave => "slave",
                Role::Device => "device",
            };
            serde_json::json!({ "name": r.name(), "role": role })
        })
        .collect();
    if let Some(crate::device::DeviceRole::Master { name, .. }) =
        model.device.as_ref().map(|d| &d.role)
    {
        robots.push(serde_json::json!({ "name": name, "role": "device" }));
    }
    let info = serde_json::json!({
        "scene": model.scene.display().to_string(),
        "controller": data.controller.name(),
        "robots": robots,
        // When the errors' steady state starts (the figures' second panel).
        "settle_s": model.metrics.settle_s,
    });
    let json =
        serde_json::to_string_pretty(&info).map_err(|e| RecordError::Summary(e.to_string()))?;
    rec.log_static_text(
        layout::RUN_INFO,
        &format!("# Run\n\n```json\n{json}\n```\n"),
    )?;
    // On disk before the first step: a crashed run's file still says what it was.
    rec.stream().flush_blocking().map_err(|e| {
        rec.write_error()
            .unwrap_or_else(|| RecordError::Summary(format!("flushing the run description: {e}")))
    })
}

fn start_recording(
    target: &RecordTarget,
    model: &SimModel,
    data: &SimData,
) -> Result<Recorder, RecordError> {
    let rec = Recorder::open("coteleop", target)?;
    for r in &model.robots {
        world::log_robot_geometry(
            &rec,
            r.name(),
            &r.model,
            r.role() == Role::Master,
            r.extra_pad,
        )?;
    }
    for o in &data.plant.objects {
        world::log_object_shape(&rec, &o.name, &o.size_m)?;
    }
    if model.plant.ground {
        world::log_ground(&rec)?;
    }
    if let Some(sim) = &data.plant.sponge {
        world::log_sponge_style(&rec, sim.model.node_radius_m)?;
    }
    for r in model.robots_of(Role::Slave) {
        world::log_arrow_style(&rec, r.name())?;
    }
    let figures = match (&model.task, data.signals()) {
        (Some(task), Some(_)) => {
            let slaves: Vec<String> = task
                .slaves
                .iter()
                .map(|&i| model.robot(i).name().to_string())
                .collect();
            world::figure_views(
                &task.master_name,
                matches!(task.master, MasterEnd::Device { .. }),
                model.device.is_some(),
                &slaves,
            )
        }
        _ => Vec::new(),
    };
    world::send_blueprint(&rec, figures)?;
    Ok(rec)
}

fn register_series(
    rec: &mut Recorder,
    model: &SimModel,
    data: &SimData,
) -> Result<Series, RecordError> {
    let mut robots = Vec::with_capacity(model.robots.len());
    for r in &model.robots {
        let joints: Vec<&str> = r.model.joints.iter().map(|j| j.name.as_str()).collect();
        robots.push(RobotSeries {
            links: r
                .model
                .links
                .iter()
                .map(|l| rec.pose_series(layout::link(r.name(), &l.name)))
                .collect(),
            q: rec.series(layout::joint_q(r.name()), &joints)?,
            tau: rec.series(layout::joint_tau(r.name()), &joints)?,
            ee: rec.series(layout::ee_position(r.name()), &["x", "y", "z"])?,
            grasp: (r.role() == Role::Slave && data.plant.sponge.is_some())
                .then(|| rec.series(layout::grasp_force(r.name()), &["force_n"]))
                .transpose()?,
            arrows: (r.role() == Role::Slave)
                .then(|| rec.batch_series(layout::contact_arrows(r.name()), BatchKind::Arrows)),
            sensed: if r.sensors.is_ideal() {
                None
            } else {
                let axes: Vec<&str> = r.axes().rows().iter().map(|&row| AXIS_NAMES[row]).collect();
                Some(SensedSeries {
                    q_measured: rec.series(layout::joint_q_measured(r.name()), &joints)?,
                    qd: rec.series(layout::joint_qd(r.name()), &joints)?,
                    qd_measured: rec.series(layout::joint_qd_measured(r.name()), &joints)?,
                    force: rec.series(layout::pad_force(r.name()), &axes)?,
                    force_measured: rec.series(layout::pad_force_measured(r.name()), &axes)?,
                })
            },
            tau_commanded: (!r.actuators.is_ideal())
                .then(|| rec.series(layout::joint_tau_commanded(r.name()), &joints))
                .transpose()?,
        });
    }
    let sponge = data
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
    let objects = data
        .plant
        .objects
        .iter()
        .map(|o| rec.pose_series(layout::object(&o.name)))
        .collect();
    let sponge_nodes = data.plant.sponge.as_ref().map(|sim| {
        (
            rec.batch_series(layout::SPONGE_NODES, BatchKind::Points),
            rec.batch_series(layout::SPONGE_SPRINGS, BatchKind::Strips),
            sim.model.spring_paths(),
        )
    });
    let teleop = match (&model.task, data.signals()) {
        (Some(task), Some(_)) => {
            // The loop's axes (a device master has no robot model).
            let axes: Vec<&str> = task.axes.rows().iter().map(|&r| AXIS_NAMES[r]).collect();
            let mut per_axis =
                |group: &str, name: &str| rec.series(layout::teleop(group, name), &axes);
            let (f_h, x_m, x_l, x_d) = (
                per_axis("operator", "force_n")?,
                per_axis("master", "x_m")?,
                per_axis("locked", "x_l")?,
                per_axis("locked", "x_d")?,
            );
            let f_env = per_axis(layout::CONTACT, "f_env_n")?;
            let (x_l_received, e_l, e_m, s_l) = (
                per_axis("master", "x_l_received")?,
                per_axis("errors", "locked")?,
                per_axis("errors", "master")?,
                per_axis("control", "s_locked")?,
            );
            let names: Vec<&str> = model.robots.iter().map(|r| r.name()).collect();
            let pairs = task.pair_names(&names);
            let mut per_pair = |group: &str, name: &str| -> Result<Vec<SeriesId>, RecordError> {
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
                channel_energy: rec.series(layout::CHANNEL_ENERGY, &["channel_energy_j"])?,
                f_env,
            })
        }
        _ => None,
    };
    let device = match &model.device {
        Some(d) => {
            let names: Vec<String> = (0..d.axes).map(|a| format!("f{a}")).collect();
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            Some([
                rec.series(layout::DEVICE_FORCE, &names)?,
                rec.series(layout::DEVICE_SAFE, &["safe"])?,
            ])
        }
        None => None,
    };
    Ok(Series {
        teleop,
        robots,
        objects,
        sponge,
        sponge_nodes,
        device,
    })
}

/// Which groups have a row at a step.
#[derive(Clone, Copy)]
struct Rows {
    /// The signals the figures draw.
    figure_signals: bool,
    /// The signals no figure draws.
    other_signals: bool,
    /// Link poses, sponge nodes, contact arrows.
    poses: bool,
    /// Spring polylines (only at pose rows).
    springs: bool,
}

fn record_step(
    rec: &mut Recorder,
    ids: &Series,
    model: &SimModel,
    data: &SimData,
    step: u64,
    t: f64,
    rows: Rows,
) -> Result<(), RecordError> {
    rec.begin_scalars(t)?;
    // The figures' signals are those `crate::app::plot::figures` draws.
    let (figures, others) = (rows.figure_signals, rows.other_signals);
    for (i, (r, s)) in data.robots.iter().zip(&ids.robots).enumerate() {
        if figures {
            rec.scalars(s.tau, &data.applied[i]);
            if let Some(g) = s.grasp {
                rec.scalars(
                    g,
                    &[data
                        .plant
                        .pad_contact(crate::control::RobotId::from_index(i))
                        .sponge_force_n
                        .norm()],
                );
            }
        }
        if others {
            rec.scalars(s.q, r.true_q());
            match (&s.sensed, r.measured_and_true_force()) {
                (Some(m), Some((measured, truth))) => {
                    // The true end effector, from the plant's body.
                    let rm = &model.robots[i];
                    let pose = data
                        .plant
                        .link_pose(rm.id(), &rm.model.links[rm.model.ee_link]);
                    rec.scalars(s.ee, pose.translation.vector.as_slice());
                    rec.scalars(m.q_measured, &r.q);
                    rec.scalars(m.qd, r.true_qd());
                    rec.scalars(m.qd_measured, &r.qd);
                    rec.scalars(m.force, truth);
                    rec.scalars(m.force_measured, measured);
                }
                _ => rec.scalars(s.ee, r.kernels.world_from_ee.translation.vector.as_slice()),
            }
        }
        if let (Some(id), true) = (s.tau_commanded, figures) {
            rec.scalars(id, &data.commands[i]);
        }
    }
    if let (Some([force, safe]), Some(input), true) = (ids.device, &data.device, others) {
        rec.scalars(force, &data.device_force_n);
        rec.scalars(safe, &[f64::from(u8::from(input.safe))]);
    }
    if let (Some(sig), Some(ts)) = (data.signals(), &ids.teleop) {
        // Pair signals: the pairs' axes one after the other.
        let m = sig.x_m.len();
        let per_pair = |rec: &mut Recorder, ids: &[SeriesId], values: &[f64]| {
            for (&id, v) in ids.iter().zip(values.chunks(m)) {
                rec.scalars(id, v);
            }
        };
        if figures {
            rec.scalars(ts.f_h, &data.operator_force_n);
            rec.scalars(ts.x_m, &sig.x_m);
            rec.scalars(ts.x_l, &sig.x_l);
            rec.scalars(ts.x_d, &sig.x_d);
            rec.scalars(ts.e_l, &sig.e_l);
            rec.scalars(ts.delays[0], &[sig.delay_forward_s]);
            rec.scalars(ts.delays[1], &[sig.delay_backward_s]);
            per_pair(rec, &ts.x_s, &sig.x_s);
            per_pair(rec, &ts.x_s_desired, &sig.x_s_desired);
            per_pair(rec, &ts.e_s, &sig.e_s);
        }
        if others {
            per_pair(rec, &ts.s_s, &sig.s_s);
            rec.scalars(ts.x_l_received, &sig.x_l_received);
            rec.scalars(ts.e_m, &sig.e_m);
            rec.scalars(ts.s_l, &sig.s_l);
            rec.scalars(ts.channel_energy, &[sig.channel_energy_j]);
            rec.scalars(ts.f_env, &sig.f_l);
        }
    }
    // The sponge's shape after this step, computed once by the metrics.
    if let (Some(o), Some(sp)) = (&data.sponge_shape, &ids.sponge) {
        if figures {
            rec.scalars(sp[0], &[o.compression_m]);
        }
        if others {
            rec.scalars(sp[1], &[o.elastic_energy_j]);
            rec.scalars(sp[2], o.centroid_m.as_slice());
        }
    }
    if !rows.poses {
        return Ok(());
    }
    rec.set_time(step, t);
    rec.begin_poses(step, t)?;
    for (r, s) in model.robots.iter().zip(&ids.robots) {
        for (link, &id) in r.model.links.iter().zip(&s.links) {
            rec.pose(id, &data.plant.link_pose(r.id(), link));
        }
        if let Some(id) = s.arrows {
            let pad = data.plant.pad_contact(r.id());
            let f = pad.force_n * world::ARROW_M_PER_N;
            match pad.point.filter(|_| f.norm() > 0.0) {
                Some(p) => rec.batch(
                    id,
                    [[p.x as f32, p.y as f32, p.z as f32]],
                    [[f.x as f32, f.y as f32, f.z as f32]],
                ),
                None => rec.batch(id, [], []),
            }
        }
    }
    for (o, &id) in data.plant.objects.iter().zip(&ids.objects) {
        rec.pose(id, &data.plant.body_pose(o.body));
    }
    if let (Some(sim), Some((nodes, springs, paths))) = (&data.plant.sponge, &ids.sponge_nodes) {
        let p = |v: &Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
        rec.batch(*nodes, sim.state.pos.iter().map(p), []);
        if rows.springs {
            let pos = &sim.state.pos;
            rec.strips(
                *springs,
                paths.iter().flatten().map(|&v| p(&pos[v])),
                paths.iter().map(Vec::len),
            );
        }
    }
    Ok(())
}
