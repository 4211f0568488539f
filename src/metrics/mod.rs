//! What a run is judged by: grasp (held, dropped, forces), penetration,
//! torque clamping, timing. Definitions (also in the README):
//!
//! - *grasped* at a step: every slave's pad feels a sponge force above
//!   [`TOUCH_FORCE_N`];
//! - *held* at a step: grasped while the ground carries less than half the
//!   sponge's weight (the grasp holds it against gravity), from
//!   `metrics.grasp_settle_s` after the grasp first closes until it first
//!   opens;
//! - *grasp force* at a step: the smallest over slaves of the sponge force on
//!   the pad along the sponge's grasp axis; its mean and min are over the
//!   held steps;
//! - *dropped*: after the first grasp, no slave pad touches the sponge for
//!   [`RELEASE_GRACE_S`] while the sponge does not rest on the ground
//!   (the ground carries less than half its weight);
//! - *pad offset*: distance from the sponge centroid to the midpoint of the
//!   slaves' end effectors, max over the held steps.
//! - *ripple* of every applied joint torque and of the sponge force on each
//!   slave's pad: its content above `metrics.ripple_cutoff_hz` after
//!   `metrics.settle_s` (see [`ripple`]).

pub mod checks;
mod force_tracking;
mod posture;
pub mod ripple;

pub use force_tracking::ForceTracking;
pub use posture::PostureDrift;
pub use ripple::{RippleMeter, RippleMeters, RippleSpec, RippleStats};

use crate::plant::PadContact;
use crate::plant::sponge::SpongeShape;
use nalgebra::Vector3;
use serde::Serialize;
use std::collections::BTreeMap;

/// A pad "touches" the sponge above this force, N.
pub const TOUCH_FORCE_N: f64 = 0.01;
/// A joint whose torque RMS is below this fraction of its robot's largest
/// carries next to nothing: its ripple ratio is left out of
/// `slave_torque_ripple_ratio_max` (it stays in `torque_ripple`).
pub const NEGLIGIBLE_RMS: f64 = 1e-3;
/// A joint that carries at least this fraction of its robot's largest
/// torque RMS counts in `slave_torque_ripple_ratio_loaded_max`.
pub const LOADED_RMS: f64 = 0.01;
/// A grasp counts as opened after this long without any pad contact, s.
pub const RELEASE_GRACE_S: f64 = 0.05;

/// Running grasp metrics.
#[derive(Debug, Clone)]
pub struct GraspMetrics {
    grasp_settle_s: f64,
    first_grasp_s: Option<f64>,
    open_since_s: Option<f64>,
    released_s: Option<f64>,
    dropped_s: Option<f64>,
    force_sum: f64,
    force_min: f64,
    offset_max_m: f64,
    max_penetration_m: f64,
    weight_n: f64,
    held_steps: u64,
}

impl GraspMetrics {
    /// For a sponge of weight `weight_n`.
    pub fn new(grasp_settle_s: f64, weight_n: f64) -> Self {
        Self {
            grasp_settle_s,
            first_grasp_s: None,
            open_since_s: None,
            released_s: None,
            dropped_s: None,
            force_sum: 0.0,
            force_min: f64::INFINITY,
            offset_max_m: 0.0,
            max_penetration_m: 0.0,
            weight_n,
            held_steps: 0,
        }
    }

    /// After a step at time `t_s`: the slaves' pad contacts and end-effector
    /// positions, the sponge, and the ground's force on it.
    pub fn update(
        &mut self,
        t_s: f64,
        pads: &[&PadContact],
        ee: &[Vector3<f64>],
        sponge: &SpongeShape,
        ground_force_n: &Vector3<f64>,
    ) {
        for p in pads {
            self.max_penetration_m = self.max_penetration_m.max(p.max_penetration_m);
        }
        let touching = |p: &&PadContact| p.sponge_force_n.norm() > TOUCH_FORCE_N;
        let grasped = !pads.is_empty() && pads.iter().all(touching);
        let any_touch = pads.iter().any(touching);
        if grasped && self.first_grasp_s.is_none() {
            self.first_grasp_s = Some(t_s);
        }
        let Some(t0) = self.first_grasp_s else { return };
        if any_touch {
            self.open_since_s = None;
        } else {
            let since = *self.open_since_s.get_or_insert(t_s);
            if t_s - since >= RELEASE_GRACE_S && self.released_s.is_none() {
                self.released_s = Some(since);
            }
            if t_s - since >= RELEASE_GRACE_S
                && self.dropped_s.is_none()
                && ground_force_n.z < 0.5 * self.weight_n
            {
                self.dropped_s = Some(t_s);
            }
        }
        let off_ground = ground_force_n.z < 0.5 * self.weight_n;
        if grasped && off_ground && self.released_s.is_none() && t_s >= t0 + self.grasp_settle_s {
            self.held_steps += 1;
            let f = pads
                .iter()
                .map(|p| p.sponge_force_n.dot(&sponge.grasp_axis_world).abs())
                .fold(f64::INFINITY, f64::min);
            self.force_sum += f;
            self.force_min = self.force_min.min(f);
            let mid = ee.iter().sum::<Vector3<f64>>() / ee.len() as f64;
            self.offset_max_m = self.offset_max_m.max((sponge.centroid_m - mid).norm());
        }
    }

    /// Fills the grasp part of a summary.
    pub fn write(&self, s: &mut Summary) {
        s.sponge_dropped = self.dropped_s.is_some();
        s.sponge_dropped_at_s = self.dropped_s;
        s.grasp_start_s = self.first_grasp_s;
        s.grasp_release_s = self.released_s;
        s.max_penetration_m = self.max_penetration_m;
        if self.held_steps > 0 {
            s.grasp_force_mean_n = self.force_sum / self.held_steps as f64;
            s.grasp_force_min_n = self.force_min;
        }
        s.sponge_pad_offset_max_m = self.offset_max_m;
        s.held_steps = self.held_steps;
    }
}

/// The summary of a run (`--summary PATH` writes it as JSON).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Summary {
    /// Scene file.
    pub scene: String,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time of the step loop, s.
    pub wall_time_s: f64,
    /// sim_time_s / wall_time_s.
    pub real_time_factor: f64,
    /// Steps simulated.
    pub steps: u64,
    /// See the module docs.
    pub sponge_dropped: bool,
    /// When the drop was detected, s.
    pub sponge_dropped_at_s: Option<f64>,
    /// When the grasp first closed, s.
    pub grasp_start_s: Option<f64>,
    /// When the grasp first opened, s.
    pub grasp_release_s: Option<f64>,
    /// Deepest penetration of any slave pad into anything, m.
    pub max_penetration_m: f64,
    /// Mean grasp force over the held steps, N (0 if never held).
    pub grasp_force_mean_n: f64,
    /// Minimum grasp force over the held steps, N (0 if never held).
    pub grasp_force_min_n: f64,
    /// Steps in which the grasp held the sponge off the ground.
    pub held_steps: u64,
    /// Max distance of the sponge centroid from the pads' midpoint, m.
    pub sponge_pad_offset_max_m: f64,
    /// Sponge centroid at the end, m (zeros without a sponge).
    pub sponge_centroid_final_m: [f64; 3],
    /// Sponge compression along its grasp axis at the end, m.
    pub sponge_compression_final_m: f64,
    /// Sponge lattice substeps per step.
    pub sponge_substeps: usize,
    /// Steps in which each robot had a joint command clamped, by robot.
    pub clamped_steps: std::collections::BTreeMap<String, u64>,
    /// The largest angle each slave's end effector turned from its first
    /// orientation over the run, deg.
    pub ee_rotation_drift_max_deg: std::collections::BTreeMap<String, f64>,
    /// The inverse-kinematics solution of each robot placed by `ee_start`.
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub ee_start: std::collections::BTreeMap<String, crate::model::ik::IkSolution>,
    /// The controller's name: a built-in `control.kind`, or what a custom
    /// controller's `Controller::name` returns.
    pub controller: String,
    /// RMS of |X_L - X_d| after `metrics.settle_s`, X_d = X_m(t - T_f) as
    /// received (plus the workspace offset), m; teleoperation runs only.
    pub locked_error_rms_m: Option<f64>,
    /// Max of |X_L - X_d| after settle, m.
    pub locked_error_max_m: Option<f64>,
    /// RMS of |X_S - X_S^d| after settle, m.
    pub shape_error_rms_m: Option<f64>,
    /// |X_S - X_S^d| at the end, m.
    pub shape_error_final_m: Option<f64>,
    /// RMS of |X_m - X_L(t - T_b)| (minus the offset) after settle, m.
    pub master_error_rms_m: Option<f64>,
    /// The largest energy the channel had generated at any time, J: the
    /// running integral of each side's control force (less its gravity
    /// compensation) times its velocity, at the master and at the locked
    /// system. Passive: at most 0 (it starts at 0).
    pub channel_energy_max_j: Option<f64>,
    /// That integral at the end of the run, J.
    pub channel_energy_final_j: Option<f64>,
    /// Steps in which the sponge touched a fixed object (the environment).
    pub contact_steps: u64,
    /// Over those steps, the RMS of |F_h + F_L|, N: the operator's force
    /// against the environment's force on the locked system (transparent:
    /// F_h = -F_L).
    pub force_tracking_rms_n: Option<f64>,
    /// Over those steps with a push (|F_h| > 1 mN), the mean of
    /// |F_L| / |F_h| (1: the operator feels the environment at scale).
    pub force_ratio_mean: Option<f64>,
    /// Mean over the controlled joints of (total variation of the joint
    /// torque per second) / (its RMS), after settle, 1/s. For a torque
    /// c + A sin(2 pi f t) this is 4 A f / RMS: frequency times relative
    /// amplitude, so it is not an amplitude (a ripple that shrinks while its
    /// frequency grows keeps it); `torque_ripple` measures amplitude.
    pub torque_chatter_index: Option<f64>,
    /// Ripple of each applied (clamped) joint torque after settle, by
    /// robot, in URDF joint order; N m (N for prismatic joints).
    pub torque_ripple: BTreeMap<String, Vec<JointRipple>>,
    /// Ripple of the sponge force on each slave's pad (its magnitude, as
    /// recorded) after settle, by slave, N.
    pub grasp_force_ripple: BTreeMap<String, RippleStats>,
    /// Largest `ripple_ratio` over the slaves' joints, leaving out joints
    /// whose torque RMS is below [`NEGLIGIBLE_RMS`] of the largest joint's
    /// of the same robot.
    pub slave_torque_ripple_ratio_max: Option<f64>,
    /// Largest `ripple_ratio` over the slaves' joints that carry at least
    /// [`LOADED_RMS`] (1 %) of the largest joint's torque RMS of the same
    /// robot: the smoothness of the joints that do the work.
    pub slave_torque_ripple_ratio_loaded_max: Option<f64>,
    /// Largest `ripple_p2p` over the slaves' grasp forces, N.
    pub grasp_force_ripple_p2p_max_n: Option<f64>,
    /// The Rerun viewer's URL the run streamed to live (`--connect`).
    pub viewer: Option<String>,
    /// What the external device's link saw (`[device]` scenes).
    pub device: Option<crate::device::DeviceReport>,
    /// Paced runs (`--realtime`): steps that ended after their wall-clock
    /// due time.
    pub realtime_late_steps: Option<u64>,
    /// Paced runs: the largest lateness of a step, ms.
    pub realtime_max_lateness_ms: Option<f64>,
    /// Paced runs: the 99th percentile of a step's compute time (the
    /// recording included, the sleep not), us.
    pub realtime_step_p99_us: Option<f64>,
    /// RMS over the run of |tau| (the joint-torque vector), by robot, N m.
    pub control_effort_rms: std::collections::BTreeMap<String, f64>,
    /// The recording written, if any.
    pub rrd: Option<String>,
    /// Non-fatal findings (missing meshes, ...).
    pub warnings: Vec<String>,
    /// The scene's `[sensors] profile` (`ideal`: the controllers read the
    /// plant's exact state).
    pub sensors_profile: String,
    /// Per robot whose sensors are not exact: the RMS of its readings
    /// minus its true state over the control updates.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub sensing_error: BTreeMap<String, SensingErrors>,
    /// Measures a library user's observers or controller add, by name.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub extra: BTreeMap<String, f64>,
}

/// How far a robot's readings were from its true state over a run: RMS
/// over the control updates and the joints (or the force axes).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct SensingErrors {
    /// Measured minus true joint position, rad or m.
    pub q_rms: f64,
    /// Measured (or estimated) minus true joint velocity, rad/s or m/s.
    pub qd_rms: f64,
    /// Measured minus true pad force, N, on the force axes.
    pub force_rms_n: f64,
}

/// Running tracking, chattering and effort metrics of a teleoperation run.
#[derive(Debug, Clone)]
pub struct TeleopMetrics {
    settle_s: f64,
    locked: ErrorStats,
    shape: ErrorStats,
    master: ErrorStats,
    shape_final_m: f64,
    /// Per robot, per joint: previous torque, total variation, sum of squares.
    joints: Vec<Vec<JointStats>>,
    effort_sq: Vec<f64>,
    effort_steps: u64,
    chatter_steps: u64,
    channel_energy_max_j: f64,
    channel_energy_final_j: f64,
}

#[derive(Debug, Clone, Default)]
struct ErrorStats {
    sum_sq: f64,
    max: f64,
    count: u64,
}

impl ErrorStats {
    fn add(&mut self, e: f64) {
        self.sum_sq += e * e;
        self.max = self.max.max(e);
        self.count += 1;
    }
    fn rms(&self) -> Option<f64> {
        (self.count > 0).then(|| (self.sum_sq / self.count as f64).sqrt())
    }
}

#[derive(Debug, Clone, Default)]
struct JointStats {
    previous: Option<f64>,
    variation: f64,
    sum_sq: f64,
}

/// The errors of one teleoperation step, m.
#[derive(Debug, Clone, Copy)]
pub struct TeleopErrors {
    /// |X_L - X_d|.
    pub locked_m: f64,
    /// |X_S - X_S^d|.
    pub shape_m: f64,
    /// |X_m - X_L(t - T_b)| (offset removed).
    pub master_m: f64,
    /// The energy the channel has generated so far, J (whole run, no
    /// settling: passivity holds from the start or not at all).
    pub channel_energy_j: f64,
}

impl TeleopMetrics {
    /// For robots with these joint counts; errors and chattering count
    /// from `settle_s` on.
    pub fn new(settle_s: f64, dofs: &[usize]) -> Self {
        Self {
            settle_s,
            locked: ErrorStats::default(),
            shape: ErrorStats::default(),
            master: ErrorStats::default(),
            shape_final_m: 0.0,
            joints: dofs
                .iter()
                .map(|&n| vec![JointStats::default(); n])
                .collect(),
            effort_sq: vec![0.0; dofs.len()],
            effort_steps: 0,
            chatter_steps: 0,
            channel_energy_max_j: 0.0,
            channel_energy_final_j: 0.0,
        }
    }

    /// Whether no step was measured (the run's controller published no
    /// loop signals).
    pub fn is_empty(&self) -> bool {
        self.effort_steps == 0
    }

    /// After the controllers ran at time `t_s`: the errors and every
    /// robot's commanded (clamped) torques.
    pub fn update(&mut self, t_s: f64, errors: &TeleopErrors, torques: &[Vec<f64>]) {
        self.effort_steps += 1;
        for (sq, tau) in self.effort_sq.iter_mut().zip(torques) {
            *sq += tau.iter().map(|x| x * x).sum::<f64>();
        }
        self.shape_final_m = errors.shape_m;
        self.channel_energy_final_j = errors.channel_energy_j;
        self.channel_energy_max_j = self.channel_energy_max_j.max(errors.channel_energy_j);
        if t_s < self.settle_s {
            return;
        }
        self.locked.add(errors.locked_m);
        self.shape.add(errors.shape_m);
        self.master.add(errors.master_m);
        self.chatter_steps += 1;
        for (stats, tau) in self.joints.iter_mut().zip(torques) {
            for (j, &x) in stats.iter_mut().zip(tau) {
                if let Some(p) = j.previous {
                    j.variation += (x - p).abs();
                }
                j.previous = Some(x);
                j.sum_sq += x * x;
            }
        }
    }

    /// Fills the teleoperation part of a summary; `robots` names the
    /// robots in the order of `dofs`, `dt_s` is the step.
    pub fn write(&self, s: &mut Summary, robots: &[String], dt_s: f64) {
        s.locked_error_rms_m = self.locked.rms();
        s.locked_error_max_m = (self.locked.count > 0).then_some(self.locked.max);
        s.shape_error_rms_m = self.shape.rms();
        s.shape_error_final_m = (self.effort_steps > 0).then_some(self.shape_final_m);
        s.master_error_rms_m = self.master.rms();
        s.channel_energy_max_j = (self.effort_steps > 0).then_some(self.channel_energy_max_j);
        s.channel_energy_final_j = (self.effort_steps > 0).then_some(self.channel_energy_final_j);
        let duration = self.chatter_steps as f64 * dt_s;
        let mut indices = Vec::new();
        for stats in &self.joints {
            for j in stats {
                let rms = (j.sum_sq / self.chatter_steps.max(1) as f64).sqrt();
                // Joints that carry no torque have no chattering to measure.
                if self.chatter_steps > 1 && rms > 1e-9 {
                    indices.push(j.variation / duration / rms);
                }
            }
        }
        s.torque_chatter_index =
            (!indices.is_empty()).then(|| indices.iter().sum::<f64>() / indices.len() as f64);
        for (name, sq) in robots.iter().zip(&self.effort_sq) {
            s.control_effort_rms
                .insert(name.clone(), (sq / self.effort_steps.max(1) as f64).sqrt());
        }
    }
}

/// The ripple of one joint's torque.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct JointRipple {
    /// URDF joint name.
    pub joint: String,
    /// The measures.
    #[serde(flatten)]
    pub stats: RippleStats,
}

/// Ripple meters of a run: every robot's joint torques, every slave's
/// grasp force.
#[derive(Debug, Clone)]
pub struct RippleMetrics {
    /// Robot name, whether it is a slave, its joints and their meters.
    torques: Vec<(String, bool, Vec<String>, Vec<RippleMeter>)>,
    /// Slave name and the meter of its grasp force (with a sponge only).
    grasp: Vec<(String, RippleMeter)>,
}

/// A robot as the ripple metrics see it.
#[derive(Debug, Clone, Copy)]
pub struct RippleRobot<'a> {
    /// Scene name.
    pub name: &'a str,
    /// Whether it is a slave (its grasp force is measured if there is a sponge).
    pub slave: bool,
    /// URDF joint names.
    pub joints: &'a [&'a str],
}

impl RippleMetrics {
    /// Meters for these robots; grasp forces only `with_sponge`; none at
    /// all without a `spec` (or with one [`RippleSpec::check`] refuses).
    pub fn new(spec: Option<RippleSpec>, robots: &[RippleRobot<'_>], with_sponge: bool) -> Self {
        let Some(meters) = spec.and_then(|s| RippleMeters::new(s).ok()) else {
            return Self {
                torques: Vec::new(),
                grasp: Vec::new(),
            };
        };
        Self {
            torques: robots
                .iter()
                .map(|r| {
                    (
                        r.name.to_string(),
                        r.slave,
                        r.joints.iter().map(|j| j.to_string()).collect(),
                        r.joints.iter().map(|_| meters.meter()).collect(),
                    )
                })
                .collect(),
            grasp: robots
                .iter()
                .filter(|r| r.slave && with_sponge)
                .map(|r| (r.name.to_string(), meters.meter()))
                .collect(),
        }
    }

    /// One step: every robot's applied torques (scene order) and the
    /// slaves' grasp-force magnitudes (slave order), N.
    pub fn update(&mut self, torques: &[Vec<f64>], grasp_forces_n: impl Iterator<Item = f64>) {
        for ((_, _, _, meters), tau) in self.torques.iter_mut().zip(torques) {
            for (m, &x) in meters.iter_mut().zip(tau) {
                m.push(x);
            }
        }
        for ((_, m), f) in self.grasp.iter_mut().zip(grasp_forces_n) {
            m.push(f);
        }
    }

    /// Fills the ripple part of a summary.
    pub fn write(&self, s: &mut Summary) {
        let mut slave_ratio: Option<f64> = None;
        let mut loaded_ratio: Option<f64> = None;
        for (name, slave, joints, meters) in &self.torques {
            let rows: Vec<JointRipple> = joints
                .iter()
                .zip(meters)
                .filter_map(|(j, m)| {
                    m.stats().map(|stats| JointRipple {
                        joint: j.clone(),
                        stats,
                    })
                })
                .collect();
            if *slave {
                // A joint that carries next to no torque (a vertical roll
                // axis) has a ratio of noise over nothing: not counted.
                let largest = rows.iter().map(|r| r.stats.rms).fold(0.0, f64::max);
                for r in rows
                    .iter()
                    .filter(|r| r.stats.rms >= NEGLIGIBLE_RMS * largest)
                {
                    if let Some(x) = r.stats.ripple_ratio {
                        slave_ratio = Some(slave_ratio.map_or(x, |y| y.max(x)));
                        if r.stats.rms >= LOADED_RMS * largest {
                            loaded_ratio = Some(loaded_ratio.map_or(x, |y| y.max(x)));
                        }
                    }
                }
            }
            if !rows.is_empty() {
                s.torque_ripple.insert(name.clone(), rows);
            }
        }
        s.slave_torque_ripple_ratio_max = slave_ratio;
        s.slave_torque_ripple_ratio_loaded_max = loaded_ratio;
        for (name, m) in &self.grasp {
            if let Some(stats) = m.stats() {
                let p = stats.ripple_p2p;
                s.grasp_force_ripple_p2p_max_n =
                    Some(s.grasp_force_ripple_p2p_max_n.map_or(p, |y| y.max(p)));
                s.grasp_force_ripple.insert(name.clone(), stats);
            }
        }
    }
}
