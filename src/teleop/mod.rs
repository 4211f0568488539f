//! One step of the paper's teleoperation loop (Fig. 2) on top of the
//! robots' controller models: the master sends X_m forward with delay
//! T_f(t); the slaves decompose their dynamics and send (X_L, Xdot_L) back
//! with delay T_b(t); the master runs eq. 16-22 on what it receives, the
//! slaves run their locked and shape laws on X_m(t - T_f); every task force
//! reaches the joints as tau = J^T U (plus null-space damping on redundant
//! arms); the operator's hand pushes on the master's end effector.

mod tables;

pub use tables::*;

use crate::channel::{Channel, ChannelModel};
use crate::compile::{RobotId, SimRobotModel};
use crate::control::cooperative::{Cooperative, CooperativeParams, SlaveState};
use crate::control::differentiator::DifferentiatorDiscretization;
use crate::control::ensure_len;
use crate::control::master::{MasterGains, MasterInput, MasterOutput, master_force_into};
use crate::control::registry::{ControlContext, ControllerKind, ControllerModel, Table};
use crate::control::subsystem::{HosmcDiscretization, SubsystemLaw};
use crate::control::trajectory::Waypoints;
use crate::control::{ControlError, ControlInput, ControlOutput, Controller, RobotState, recycle};
use crate::device::{DeviceInput, DeviceRole};
use crate::field::{FieldError, FieldErrors};
use crate::metrics::{Summary, TeleopErrors, TeleopMetrics};
use crate::scene::Role;
use nalgebra::{DMatrix, DVector};

/// Signals of the last step, for the recording.
#[derive(Debug, Clone, Default)]
pub struct TeleopSignals {
    /// X_m, m.
    pub x_m: Vec<f64>,
    /// X_L(t - T_b) as the master receives it, offset removed, m.
    pub x_l_received: Vec<f64>,
    /// Xdot_L(t - T_b) as the master receives it, m/s.
    pub xd_l_received: Vec<f64>,
    /// e_m = X_m - X_L(t - T_b).
    pub e_m: Vec<f64>,
    /// T_f(t), s.
    pub delay_forward_s: f64,
    /// T_b(t), s.
    pub delay_backward_s: f64,
    /// The energy the channel has put into the master and the locked
    /// system so far, J (passive: never above zero).
    pub channel_energy_j: f64,
}

/// The teleoperation loop of a scene: the channel, the master's law and the
/// slaves' cooperative law, wired as in the paper's Fig. 2. The operator's
/// hand is a plant input of the simulation, not part of the loop.
pub struct Teleop {
    model: std::sync::Arc<TeleopModel>,
    channel: Channel,
    /// The slaves' controller.
    pub cooperative: Cooperative,
    offset: DVector<f64>,
    /// Signals of the last step.
    pub signals: TeleopSignals,
    /// Tracking, chattering and effort.
    pub metrics: TeleopMetrics,
    backward_buf: Vec<f64>,
    /// Buffers of one step, reused.
    work: StepWork,
    /// Measure the delay lines' time into `channel_s`.
    pub profile: bool,
    /// Seconds in the delay lines (when profiling).
    pub channel_s: f64,
    /// See [`TeleopSignals::channel_energy_j`].
    channel_energy_j: f64,
    wave: WaveState,
    tdpa: TdpaState,
}

/// The constant part of the loop, compiled from the scene.
pub struct TeleopModel {
    kind_name: &'static str,
    master: MasterSide,
    master_name: String,
    slaves: Vec<RobotId>,
    channel: ChannelModel,
    /// The slaves' controller in its initial state (its settings checked).
    cooperative: Cooperative,
    master_gains: MasterGains,
    master_rate_bound: f64,
    master_law: MasterLaw,
    /// Fixed workspace offset, or measured at the first update.
    offset: WorkspaceOffset,
    null_space_rate: f64,
    null_space_hold: tables::NullSpaceHold,
    settle_s: f64,
    dofs: Vec<usize>,
    control_dt_s: f64,
}

/// The master side's law.
#[derive(Debug, Clone)]
enum MasterLaw {
    /// The paper's synchronization control (eq. 21-22).
    Synchronization,
    /// P+d: U_m = G_m - K (X_m - X_L(t - T_b)) - B_m Xdot_m.
    PPlusD { k: DVector<f64>, b: DVector<f64> },
    /// Wave variables at both ends (the slave side too).
    Wave(WaveParams),
    /// Position-position coupling under the time-domain passivity
    /// approach, at both ends.
    Tdpa(TdpaParams),
}

/// The TDPA scheme's settings.
#[derive(Debug, Clone)]
struct TdpaParams {
    /// K, the coupling stiffness on both sides, N/m.
    k: DVector<f64>,
    /// Local damping of the master and of the locked system, N s/m.
    b_m: DVector<f64>,
    b_l: DVector<f64>,
    /// Output energy allowed beyond the other side's input, J.
    threshold_j: f64,
}

/// One port's passivity observer and controller.
#[derive(Debug, Clone, Default)]
pub struct PassivityPort {
    /// Energy the coupling force has taken from the robot, J.
    pub input_j: f64,
    /// Energy it has given the robot, J.
    pub output_j: f64,
    /// Energy the passivity controller has dissipated, J.
    pub dissipated_j: f64,
    /// Updates at which it acted.
    pub active_updates: u64,
}

impl PassivityPort {
    /// Observes the power of the coupling force `force` on a robot moving
    /// at `velocity` over `dt_s` and, if the output would exceed
    /// `allowed_output_j`, damps the force so that it ends exactly there.
    pub fn observe_and_limit(
        &mut self,
        force: &mut [f64],
        velocity: &[f64],
        allowed_output_j: f64,
        dt_s: f64,
    ) {
        let power: f64 = force.iter().zip(velocity).map(|(f, v)| f * v).sum();
        if power > 0.0 {
            let room_j = (allowed_output_j - self.output_j).max(0.0);
            let v2: f64 = velocity.iter().map(|v| v * v).sum();
            if power * dt_s > room_j && v2 > 0.0 {
                // F' = F - alpha v with F' . v dt = room.
                let alpha = (power - room_j / dt_s) / v2;
                for (f, v) in force.iter_mut().zip(velocity) {
                    *f -= alpha * v;
                }
                self.dissipated_j += power * dt_s - room_j;
                self.active_updates += 1;
                self.output_j += room_j;
                return;
            }
            self.output_j += power * dt_s;
        } else {
            self.input_j -= power * dt_s;
        }
    }
}

/// The TDPA scheme's state and buffers.
#[derive(Debug, Clone, Default)]
struct TdpaState {
    master: PassivityPort,
    slave: PassivityPort,
    coupling_m: Vec<f64>,
    coupling_s: Vec<f64>,
    force_s: Vec<f64>,
    /// X_m + offset, then the master's input energy.
    sent_forward: Vec<f64>,
    /// X_L - offset, Xdot_L, then the slave's input energy.
    sent_back: Vec<f64>,
    x_d: Vec<f64>,
    x_l_received: Vec<f64>,
    xd_l_received: Vec<f64>,
}

/// The wave scheme's settings.
#[derive(Debug, Clone)]
struct WaveParams {
    /// b, the wave impedance, N s/m.
    b: DVector<f64>,
    /// The slave side's PD on the wave command, N/m and N s/m.
    k_s: DVector<f64>,
    b_s: DVector<f64>,
    /// Scale received waves by sqrt(1 - dT/dt).
    rate_gain: bool,
}

/// The wave scheme's state and buffers (empty for the other schemes).
#[derive(Debug, Clone, Default)]
struct WaveState {
    /// X_sd, the slave side's integrated command, m (starts at X_L(0)).
    x_sd: Vec<f64>,
    x_sd_now: Vec<f64>,
    xd_sd: Vec<f64>,
    u_m: Vec<f64>,
    force_s: Vec<f64>,
    /// v_s, then X_L - offset (for the master's error and display).
    sent_back: Vec<f64>,
    x_l_received: Vec<f64>,
    zeros: Vec<f64>,
}

/// Where the master is.
#[derive(Debug, Clone)]
enum MasterSide {
    /// A simulated arm.
    Robot(RobotId),
    /// An external device (its state arrives in `ControlInput::device`):
    /// its apparent inertia, and no Coriolis or gravity (its driver
    /// compensates its own).
    Device {
        inertia: DMatrix<f64>,
        coriolis: DMatrix<f64>,
        gravity: DVector<f64>,
    },
}

#[derive(Debug, Clone)]
enum WorkspaceOffset {
    Fixed(DVector<f64>),
    /// X_L(0) - X_m(0), measured at the first update.
    Aligned,
}

impl ControllerModel for std::sync::Arc<TeleopModel> {
    fn instantiate(&self) -> Box<dyn Controller> {
        Box::new(Teleop::new(self.clone()))
    }
}

/// The master's side of one update: a simulated arm's task-space model
/// and state, or a device's.
struct MasterState<'a> {
    robot: Option<&'a RobotState<'a>>,
    inertia: &'a DMatrix<f64>,
    coriolis: &'a DMatrix<f64>,
    gravity: &'a DVector<f64>,
    x: &'a [f64],
    xd: &'a [f64],
}

/// The master's view at an update: the simulated arm's, or the device's
/// (an error when the master is a device and there is no device input).
fn master_state<'a>(
    side: &'a MasterSide,
    robots: &'a [RobotState<'a>],
    device: Option<&'a DeviceInput>,
) -> Result<MasterState<'a>, String> {
    match (side, device) {
        (MasterSide::Robot(id), _) => {
            let r = &robots[id.index()];
            Ok(MasterState {
                robot: Some(r),
                inertia: &r.task.inertia,
                coriolis: &r.task.coriolis,
                gravity: &r.task.gravity,
                x: r.x,
                xd: r.xd,
            })
        }
        (
            MasterSide::Device {
                inertia,
                coriolis,
                gravity,
            },
            Some(d),
        ) => Ok(MasterState {
            robot: None,
            inertia,
            coriolis,
            gravity,
            x: &d.x_m,
            xd: &d.xd_m,
        }),
        (MasterSide::Device { .. }, None) => {
            Err("the master is a device, and the run has no device input".into())
        }
    }
}

/// Per-step vectors of [`Teleop::control`], kept to reuse their buffers.
#[derive(Debug, Clone, Default)]
struct StepWork {
    /// X_m + offset, sent forward.
    x_m_sent: Vec<f64>,
    master: MasterOutput,
    scratch: DVector<f64>,
    /// One per robot.
    null_space: Vec<NullSpaceWork>,
    /// The slaves' views (empty between updates).
    views: Vec<SlaveState<'static>>,
}

/// A vector of `m` gains from a scene list: one value for every axis, or
/// exactly `m`.
fn gains(v: &[f64], m: usize, positive: bool) -> Result<DVector<f64>, FieldError> {
    let out = match v.len() {
        1 => DVector::from_element(m, v[0]),
        n if n == m => DVector::from_column_slice(v),
        n => {
            return Err(FieldError::new(
                "",
                format!("has {n} values; give one (for every axis) or {m} (one per axis)"),
            ));
        }
    };
    if out
        .iter()
        .any(|x| !x.is_finite() || *x < 0.0 || (positive && *x == 0.0))
    {
        return Err(FieldError::new(
            "",
            format!(
                "must be {} numbers, got {v:?}",
                if positive { "positive" } else { "non-negative" }
            ),
        ));
    }
    Ok(out)
}

/// tau = J^T U + (I - J^T Jbar^T) tau_0 with
/// tau_0 = g + M (-(r/2)^2 (q - q0) - r qd): the task force through the
/// Jacobian transpose and, on redundant arms, a self-motion controller that
/// does not disturb the task (Jbar is the dynamically consistent inverse,
/// so the null-space torque produces no task acceleration). tau_0 carries
/// the part of gravity the task force G_x = Jbar^T g leaves out and holds
/// the posture q0 critically damped at rate r (1/s); scaling by M keeps it
/// stable at the step on light and heavy joints alike. Holding the
/// orientation instead, tau_0 adds J_w^T K e_R (K = (r/2)^2 times the
/// tool's rotational inertia, e_R the rotation vector from the end
/// effector's orientation to its first) and keeps a hundredth of the
/// posture pull.
pub fn task_to_joint(
    robot: &RobotState<'_>,
    u: &DVector<f64>,
    rate_per_s: f64,
    hold: tables::NullSpaceHold,
    tau: &mut [f64],
    work: &mut NullSpaceWork,
) {
    let j = &robot.task.jacobian;
    let n = tau.len();
    // tau = J^T U, written in place.
    nalgebra::DVectorViewMut::from_slice(tau, n).gemv_tr(1.0, j, u, 0.0);
    if n > j.nrows() {
        let m = j.nrows();
        let w = work;
        ensure_len(&mut w.acc, n);
        ensure_len(&mut w.t0, n);
        ensure_len(&mut w.task, m);
        ensure_len(&mut w.correction, n);
        if w.jacobian_t.shape() != (n, m) {
            w.jacobian_t = DMatrix::zeros(n, m);
            w.inverse_t = DMatrix::zeros(m, n);
        }
        let k = 0.25 * rate_per_s * rate_per_s;
        let orientation = hold == tables::NullSpaceHold::Orientation;
        // Holding the orientation, a posture pull of any strength fights it
        // on a 6-DOF arm (the heavy shoulder outweighs the tool): a
        // hundredth keeps a 7th joint from wandering.
        let k_posture = if orientation { 0.01 * k } else { k };
        for i in 0..n {
            w.acc[i] = -k_posture * (robot.q[i] - robot.q0[i]) - rate_per_s * robot.qd[i];
        }
        // t0 = M acc + g.
        w.t0.gemv(1.0, &robot.data.mass_matrix, &w.acc, 0.0);
        w.t0 += &robot.data.gravity;
        if orientation {
            // A torque J_w^T K e_R, not an acceleration: projected, it turns
            // the tool through J_w N M^-1 J_w^T, positive semi-definite (an
            // M-scaled acceleration is not). K = k Lambda_w, the tool's
            // rotational inertia (J_w D^-1 J_w^T)^-1 with D the diagonal of
            // M, so the tool turns back at about k whatever the arm's size.
            let now = robot.data.world_from_ee.rotation;
            let first = *w.rotation0.get_or_insert(now);
            let e = (first * now.inverse()).scaled_axis();
            let jac = &robot.data.jacobian;
            let column = |i: usize| nalgebra::Vector3::new(jac[(3, i)], jac[(4, i)], jac[(5, i)]);
            let mut mobility = nalgebra::Matrix3::zeros();
            for i in 0..n {
                let c = column(i);
                mobility += c * c.transpose() / robot.data.mass_matrix[(i, i)];
            }
            let eps = 1e-6 * mobility.trace().max(f64::MIN_POSITIVE);
            if let Some(inertia) = (mobility + nalgebra::Matrix3::identity() * eps).try_inverse() {
                let f = inertia * e * k;
                for i in 0..n {
                    w.t0[i] += column(i).dot(&f);
                }
            }
        }
        // (I - J^T Jbar^T) tau_0, through the same products as the
        // transposes written out.
        robot.task.jacobian_inverse.transpose_to(&mut w.inverse_t);
        w.task.gemv(1.0, &w.inverse_t, &w.t0, 0.0);
        j.transpose_to(&mut w.jacobian_t);
        w.correction.gemv(1.0, &w.jacobian_t, &w.task, 0.0);
        for i in 0..n {
            tau[i] += w.t0[i] - w.correction[i];
        }
    }
}

impl NullSpaceWork {
    /// Buffers whose held orientation (`NullSpaceHold::Orientation`) is
    /// `first` instead of the end effector's at the first call.
    pub fn holding(first: nalgebra::UnitQuaternion<f64>) -> Self {
        Self {
            rotation0: Some(first),
            ..Default::default()
        }
    }
}

/// Buffers of [`task_to_joint`], sized at the first call on a redundant arm.
#[derive(Debug, Clone, Default)]
pub struct NullSpaceWork {
    /// The end effector's orientation at the first call (held by
    /// `NullSpaceHold::Orientation`).
    rotation0: Option<nalgebra::UnitQuaternion<f64>>,
    acc: DVector<f64>,
    t0: DVector<f64>,
    task: DVector<f64>,
    correction: DVector<f64>,
    jacobian_t: DMatrix<f64>,
    inverse_t: DMatrix<f64>,
}

/// `control.kind = "hosmc"`: the paper's controller.
pub const HOSMC: ControllerKind = ControllerKind {
    name: "hosmc",
    summary: "the paper: master synchronization (eq. 16-22), passive decomposition (eq. 6-15, 26) and higher-order sliding mode on the locked and shape systems (eq. 29-40)",
    tables: &[
        SHARED_TABLES[0],
        SHARED_TABLES[1],
        SHARED_TABLES[2],
        Table::of::<HosmcSpec>("hosmc"),
    ],
    compile: |ctx| {
        compile(ctx, |ctx, m, k| {
            let h: HosmcSpec = ctx.table("hosmc")?;
            let mut errors = FieldErrors::default();
            let kl = errors.take("control.hosmc.k_l", gains(&h.k_l, m, false));
            let ks = errors.take("control.hosmc.k_s", gains(&h.k_s, k, false));
            let discretization = errors.take(
                "control.hosmc.boundary_layer_m_s2",
                hosmc_discretization(&h),
            );
            let (Some(kl), Some(ks), Some(discretization)) = (kl, ks, discretization) else {
                return Err(errors);
            };
            Ok((
                Law::Hosmc {
                    k: kl,
                    discretization,
                },
                Law::Hosmc {
                    k: ks,
                    discretization,
                },
            ))
        })
    },
};

/// `control.kind = "smc"`: first-order sliding mode, same loop.
pub const SMC: ControllerKind = ControllerKind {
    name: "smc",
    summary: "first-order sliding mode on s = e' + lambda e (eq. 24), the sign on the force itself; same decomposition and master",
    tables: &[
        SHARED_TABLES[0],
        SHARED_TABLES[1],
        SHARED_TABLES[2],
        Table::of::<SmcSpec>("smc"),
    ],
    compile: |ctx| {
        compile(ctx, |ctx, m, k| {
            let g: SmcSpec = ctx.table("smc")?;
            let mut errors = FieldErrors::default();
            let kl = errors.take("control.smc.k_l", gains(&g.k_l, m, false));
            let ks = errors.take("control.smc.k_s", gains(&g.k_s, k, false));
            let (Some(kl), Some(ks)) = (kl, ks) else {
                return Err(errors);
            };
            Ok((Law::Smc { k: kl }, Law::Smc { k: ks }))
        })
    },
};

/// `control.kind = "pd"`: the passive-decomposition PD baseline.
pub const PD: ControllerKind = ControllerKind {
    name: "pd",
    summary: "PD on the shape and PID on the locked system with the model's gravity (the passive-decomposition controllers of the paper's refs. 7, 10-12); same decomposition and master",
    tables: &[
        SHARED_TABLES[0],
        SHARED_TABLES[1],
        SHARED_TABLES[2],
        Table::of::<CoopPdSpec>("pd"),
    ],
    compile: |ctx| {
        compile(ctx, |ctx, m, k| {
            let pd: CoopPdSpec = ctx.table("pd")?;
            let ki = if pd.ki_l.is_empty() {
                vec![0.0]
            } else {
                pd.ki_l.clone()
            };
            let mut errors = FieldErrors::default();
            let kp_l = errors.take("control.pd.kp_l", gains(&pd.kp_l, m, false));
            let kd_l = errors.take("control.pd.kd_l", gains(&pd.kd_l, m, false));
            let ki_l = errors.take("control.pd.ki_l", gains(&ki, m, false));
            let kp_s = errors.take("control.pd.kp_s", gains(&pd.kp_s, k, false));
            let kd_s = errors.take("control.pd.kd_s", gains(&pd.kd_s, k, false));
            let (Some(kp_l), Some(kd_l), Some(ki_l), Some(kp_s), Some(kd_s)) =
                (kp_l, kd_l, ki_l, kp_s, kd_s)
            else {
                return Err(errors);
            };
            Ok((
                Law::Pd {
                    kp: kp_l,
                    kd: kd_l,
                    ki: ki_l,
                },
                Law::Pd {
                    kp: kp_s,
                    kd: kd_s,
                    ki: DVector::zeros(k),
                },
            ))
        })
    },
};

/// `control.kind = "p_plus_d"`: the classic P+d scheme, same decomposition.
pub const P_PLUS_D: ControllerKind = ControllerKind {
    name: "p_plus_d",
    summary: "P+d (Nuño, Basañez, Ortega, Spong 2009): P on the delayed position error plus local damping at both ends of the channel, master to locked system; PD on the shape system",
    tables: &[
        SHARED_TABLES[0],
        SHARED_TABLES[1],
        SHARED_TABLES[2],
        Table::of::<PPlusDSpec>("p_plus_d"),
    ],
    compile: |ctx| {
        compile(ctx, |ctx, m, k| {
            let spec: PPlusDSpec = ctx.table("p_plus_d")?;
            let mut errors = FieldErrors::default();
            let kc = errors.take("control.p_plus_d.k", gains(&spec.k, m, false));
            let b_m = errors.take("control.p_plus_d.b_m", gains(&spec.b_m, m, false));
            let b_l = errors.take("control.p_plus_d.b_l", gains(&spec.b_l, m, false));
            let kp_s = errors.take("control.p_plus_d.kp_s", gains(&spec.kp_s, k, false));
            let kd_s = errors.take("control.p_plus_d.kd_s", gains(&spec.kd_s, k, false));
            let (Some(kc), Some(b_m), Some(b_l), Some(kp_s), Some(kd_s)) =
                (kc, b_m, b_l, kp_s, kd_s)
            else {
                return Err(errors);
            };
            if spec.enforce_delay_condition {
                let (tf, tb) = (
                    ctx.channel.forward.max_delay(),
                    ctx.channel.backward.max_delay(),
                );
                for a in 0..m {
                    if let Some(need) = p_plus_d_damping_shortfall(kc[a], b_m[a], b_l[a], tf, tb) {
                        errors.add(ctx.error(
                            "p_plus_d.b_l",
                            format!(
                                "axis {a}: P+d needs 4 B_m B_L > (Tbar_f^2 + Tbar_b^2) K^2 for delays up to {tf} s and {tb} s; with K = {} N/m, B_m B_L = {} is below {need}: raise b_m or b_l, lower k, or set enforce_delay_condition = false to run it anyway",
                                kc[a],
                                b_m[a] * b_l[a]
                            ),
                        ));
                    }
                }
                if !errors.is_empty() {
                    return Err(errors);
                }
            }
            Ok((
                Law::PPlusD { k: kc, b_l, b_m },
                Law::Pd {
                    kp: kp_s,
                    kd: kd_s,
                    ki: DVector::zeros(k),
                },
            ))
        })
    },
};

/// `control.kind = "wave"`: wave variables with the sqrt(1 - dT/dt) gain.
pub const WAVE: ControllerKind = ControllerKind {
    name: "wave",
    summary: "wave variables (Niemeyer and Slotine 1991) with the sqrt(1 - dT/dt) gain of Lozano, Chopra and Spong (2002) for time-varying delay, master to locked system; PD on the shape system",
    tables: &[
        SHARED_TABLES[0],
        SHARED_TABLES[1],
        SHARED_TABLES[2],
        Table::of::<WaveSpec>("wave"),
    ],
    compile: |ctx| {
        compile(ctx, |ctx, m, k| {
            let spec: WaveSpec = ctx.table("wave")?;
            let mut errors = FieldErrors::default();
            let b_s = errors.take("control.wave.b_s", gains(&spec.b_s, m, true));
            let b = if spec.b.is_empty() {
                b_s.clone()
            } else {
                errors.take("control.wave.b", gains(&spec.b, m, true))
            };
            let k_s = errors.take("control.wave.k_s", gains(&spec.k_s, m, false));
            let kp_s = errors.take("control.wave.kp_s", gains(&spec.kp_s, k, false));
            let kd_s = errors.take("control.wave.kd_s", gains(&spec.kd_s, k, false));
            let (Some(b), Some(b_s), Some(k_s), Some(kp_s), Some(kd_s)) = (b, b_s, k_s, kp_s, kd_s)
            else {
                return Err(errors);
            };
            Ok((
                Law::Wave(WaveParams {
                    b,
                    k_s,
                    b_s,
                    rate_gain: spec.rate_gain,
                }),
                Law::Pd {
                    kp: kp_s,
                    kd: kd_s,
                    ki: DVector::zeros(k),
                },
            ))
        })
    },
};

/// `control.kind = "tdpa"`: position-position coupling under the
/// time-domain passivity approach.
pub const TDPA: ControllerKind = ControllerKind {
    name: "tdpa",
    summary: "position-position coupling under the time-domain passivity approach (Hannaford and Ryu 2002; Ryu, Artigas and Preusche 2010): passivity observers and controllers at both ends, energies sent with the positions; PD on the shape system",
    tables: &[
        SHARED_TABLES[0],
        SHARED_TABLES[1],
        SHARED_TABLES[2],
        Table::of::<TdpaSpec>("tdpa"),
    ],
    compile: |ctx| {
        compile(ctx, |ctx, m, k| {
            let spec: TdpaSpec = ctx.table("tdpa")?;
            let mut errors = FieldErrors::default();
            let kc = errors.take("control.tdpa.k", gains(&spec.k, m, false));
            let b_m = errors.take("control.tdpa.b_m", gains(&spec.b_m, m, false));
            let b_l = errors.take("control.tdpa.b_l", gains(&spec.b_l, m, false));
            let kp_s = errors.take("control.tdpa.kp_s", gains(&spec.kp_s, k, false));
            let kd_s = errors.take("control.tdpa.kd_s", gains(&spec.kd_s, k, false));
            if !(spec.energy_threshold_j.is_finite() && spec.energy_threshold_j >= 0.0) {
                errors.add(ctx.error(
                    "tdpa.energy_threshold_j",
                    format!("must be >= 0 J, got {}", spec.energy_threshold_j),
                ));
            }
            let (Some(kc), Some(b_m), Some(b_l), Some(kp_s), Some(kd_s), true) =
                (kc, b_m, b_l, kp_s, kd_s, errors.is_empty())
            else {
                return Err(errors);
            };
            Ok((
                Law::Tdpa(TdpaParams {
                    k: kc,
                    b_m,
                    b_l,
                    threshold_j: spec.energy_threshold_j,
                }),
                Law::Pd {
                    kp: kp_s,
                    kd: kd_s,
                    ki: DVector::zeros(k),
                },
            ))
        })
    },
};

/// The P+d condition 4 B_m B_L > (Tbar_f^2 + Tbar_b^2) K^2 (Nuño et al.
/// 2009): None when it holds, else the product B_m B_L must exceed.
pub fn p_plus_d_damping_shortfall(
    k: f64,
    b_m: f64,
    b_l: f64,
    max_forward_s: f64,
    max_backward_s: f64,
) -> Option<f64> {
    let need = 0.25 * (max_forward_s.powi(2) + max_backward_s.powi(2)) * k * k;
    (b_m * b_l <= need && k > 0.0).then_some(need)
}

/// The tables every teleoperation kind reads.
const SHARED_TABLES: [Table; 3] = [
    Table::of::<CooperativeSpec>("cooperative"),
    Table::of::<MasterSpec>("master"),
    Table::of::<DifferentiatorSpec>("differentiator"),
];

/// A subsystem law without its lambda (the cooperative table gives it).
enum Law {
    Hosmc {
        k: DVector<f64>,
        discretization: HosmcDiscretization,
    },
    Smc {
        k: DVector<f64>,
    },
    Pd {
        kp: DVector<f64>,
        kd: DVector<f64>,
        ki: DVector<f64>,
    },
    /// P+d on the locked system; the scheme's master side with it.
    PPlusD {
        k: DVector<f64>,
        b_l: DVector<f64>,
        b_m: DVector<f64>,
    },
    /// Wave variables at both ends (the locked law is not used).
    Wave(WaveParams),
    /// TDPA at both ends (the locked law is not used).
    Tdpa(TdpaParams),
}

impl Law {
    fn with_lambda(self, lambda: DVector<f64>) -> SubsystemLaw {
        match self {
            Law::Hosmc { k, discretization } => SubsystemLaw::Hosmc {
                lambda,
                k,
                discretization,
            },
            Law::Smc { k } => SubsystemLaw::Smc { lambda, k },
            Law::Pd { kp, kd, ki } => SubsystemLaw::Pd { kp, kd, ki },
            Law::PPlusD { k, b_l, .. } => SubsystemLaw::PPlusD { kp: k, b: b_l },
            // Its locked force comes from the waves; this law only sizes
            // the controller.
            Law::Wave(p) => SubsystemLaw::PPlusD {
                kp: p.k_s,
                b: p.b_s,
            },
            Law::Tdpa(p) => SubsystemLaw::PPlusD { kp: p.k, b: p.b_l },
        }
    }
}

/// The laws of the locked (m axes) and shape (k axes) systems from the
/// kind's table.
type LawsOf = fn(&ControlContext<'_>, usize, usize) -> Result<(Law, Law), FieldErrors>;

fn hosmc_discretization(h: &HosmcSpec) -> Result<HosmcDiscretization, FieldError> {
    let err = |m: String| FieldError::new("", m);
    match (h.discretization, h.boundary_layer_m_s2) {
        (HosmcDiscretizationSpec::Implicit, None) => Ok(HosmcDiscretization::Implicit),
        (HosmcDiscretizationSpec::Explicit, None) => Ok(HosmcDiscretization::Explicit),
        (HosmcDiscretizationSpec::BoundaryLayer, Some(w)) if w.is_finite() && w > 0.0 => {
            Ok(HosmcDiscretization::BoundaryLayer { width_m_s2: w })
        }
        (HosmcDiscretizationSpec::BoundaryLayer, Some(w)) => Err(err(format!(
            "must be a width > 0 on s, m/s^2 (e.g. 20), got {w}"
        ))),
        (HosmcDiscretizationSpec::BoundaryLayer, None) => Err(err(
            "discretization = \"boundary_layer\" needs the layer's width on s, m/s^2 (e.g. 20)"
                .into(),
        )),
        (_, Some(_)) => Err(err(
            "is used by discretization = \"boundary_layer\" only; remove it or set that discretization"
                .into(),
        )),
    }
}

/// The loop's model: one master and at least two slaves on the same task
/// axes, the shared tables and the kind's laws; every error found.
fn compile(
    ctx: &ControlContext<'_>,
    laws: LawsOf,
) -> Result<Box<dyn ControllerModel>, FieldErrors> {
    let kind = ctx.kind.name;
    let mut errors = FieldErrors::default();
    if let Some(toml::Value::Table(targets)) = ctx.tables.get("targets") {
        for name in targets.keys() {
            errors.add(ctx.error(
                &format!("targets.{name}"),
                format!(
                    "control.kind = \"{kind}\" moves the slaves after the master, not after targets; remove the target or use task_pd/joint_pd"
                ),
            ));
        }
    }
    let masters: Vec<&SimRobotModel> = ctx
        .robots
        .iter()
        .filter(|r| r.role == Role::Master)
        .collect();
    let slaves: Vec<&SimRobotModel> = ctx
        .robots
        .iter()
        .filter(|r| r.role == Role::Slave)
        .collect();
    // A device master is not a simulated robot: it comes with the link.
    let device_master = ctx.device.and_then(|d| match &d.role {
        DeviceRole::Master { name, inertia_kg } => Some((name.as_str(), inertia_kg.as_slice())),
        DeviceRole::Force => None,
    });
    let master_count = masters.len() + usize::from(device_master.is_some());
    if master_count != 1 || slaves.len() < 2 {
        errors.add(ctx.error(
            "kind",
            format!(
                "\"{kind}\" needs exactly one master (simulated or a device) and at least two slaves; the scene has {master_count} master(s) and {} slave(s)",
                slaves.len()
            ),
        ));
        return Err(errors);
    }
    let (master, master_name, m) = match (masters.as_slice(), device_master) {
        ([master], None) => (
            MasterSide::Robot(master.id),
            master.name.clone(),
            master.axes().len(),
        ),
        ([], Some((name, inertia))) => (
            MasterSide::Device {
                inertia: DMatrix::from_diagonal(&DVector::from_column_slice(inertia)),
                coriolis: DMatrix::zeros(inertia.len(), inertia.len()),
                gravity: DVector::zeros(inertia.len()),
            },
            name.to_string(),
            inertia.len(),
        ),
        _ => unreachable!("counted above"),
    };
    for r in &slaves {
        if r.axes().len() != m {
            errors.push(
                format!("robots.{}.task_axes", r.name),
                format!(
                    "has {} axes but the master '{master_name}' has {m}; master and slaves must share the task axes",
                    r.axes().len(),
                ),
            );
        }
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    let k = m * (slaves.len() - 1);
    let coop: CooperativeSpec = ctx.table("cooperative")?;
    let master_spec: MasterSpec = ctx.table("master")?;
    let diff: DifferentiatorSpec = ctx.table("differentiator")?;
    let lambda_l = errors.take(
        "control.cooperative.lambda_l",
        gains(&coop.lambda_l, m, true),
    );
    let lambda_s = errors.take(
        "control.cooperative.lambda_s",
        gains(&coop.lambda_s, k, true),
    );
    let laws = match laws(ctx, m, k) {
        Ok(l) => Some(l),
        Err(e) => {
            errors.0.extend(e.0);
            None
        }
    };
    let initial_shape: Vec<f64> = slaves
        .windows(2)
        .flat_map(|w| (0..m).map(move |a| w[0].x0[a] - w[1].x0[a]))
        .collect();
    let shape_target = match (&coop.x_s_desired, &coop.x_s_waypoints) {
        (Some(_), Some(_)) => {
            errors.add(ctx.error(
                "cooperative.x_s_waypoints",
                "give x_s_desired or x_s_waypoints, not both",
            ));
            None
        }
        (Some(v), None) if v.len() != k || v.iter().any(|x| !x.is_finite()) => {
            errors.add(ctx.error(
                "cooperative.x_s_desired",
                format!(
                    "needs {k} finite values (X_1 - X_2, ... stacked, {m} per pair of slaves), got {}",
                    v.len()
                ),
            ));
            None
        }
        (Some(v), None) => Some(Waypoints::hold(v)),
        (None, Some(rows)) => match Waypoints::new(rows, k) {
            Ok(w) => Some(w),
            Err(e) => {
                errors.add(ctx.error("cooperative.x_s_waypoints", e));
                None
            }
        },
        (None, None) => Some(Waypoints::hold(&initial_shape)),
    };
    let offset = match (&coop.workspace_offset_m, coop.align_workspaces) {
        (Some(_), true) => {
            errors.add(ctx.error(
                "cooperative.align_workspaces",
                "give workspace_offset_m or align_workspaces = true, not both",
            ));
            None
        }
        (None, true) => Some(WorkspaceOffset::Aligned),
        (None, false) => Some(WorkspaceOffset::Fixed(DVector::zeros(m))),
        (Some(v), false) if v.len() == m && v.iter().all(|x| x.is_finite()) => {
            Some(WorkspaceOffset::Fixed(DVector::from_column_slice(v)))
        }
        (Some(v), false) => {
            errors.add(ctx.error(
                "cooperative.workspace_offset_m",
                format!(
                    "needs {m} finite values (one per task axis), got {}",
                    v.len()
                ),
            ));
            None
        }
    };
    if !(coop.null_space_rate_per_s.is_finite() && coop.null_space_rate_per_s >= 0.0) {
        errors.add(ctx.error("cooperative.null_space_rate_per_s", "must be >= 0"));
    }
    for (field, v) in [
        ("differentiator.desired_lipschitz", diff.desired_lipschitz),
        ("differentiator.slave_lipschitz", diff.slave_lipschitz),
    ] {
        if !(v.is_finite() && v > 0.0) {
            errors.add(ctx.error(field, format!("must be > 0, got {v}")));
        }
    }
    let master_rate_bound = match master_spec.delay_rate_bound {
        None => Some(ctx.channel.backward.rate_bound()),
        Some(b) if b.is_finite() && (0.0..1.0).contains(&b) => Some(b),
        Some(b) => {
            errors.add(ctx.error(
                "master.delay_rate_bound",
                format!("must be in [0, 1) (the theory needs |dT_b/dt| < 1), got {b}"),
            ));
            None
        }
    };
    let lambda = errors.take("control.master.lambda", gains(&master_spec.lambda, m, true));
    let k_m = errors.take("control.master.k_m", gains(&master_spec.k_m, m, false));
    let (
        Some(lambda_l),
        Some(lambda_s),
        Some((locked, shape)),
        Some(shape_target),
        Some(offset),
        Some(master_rate_bound),
        Some(lambda),
        Some(k_m),
        true,
    ) = (
        lambda_l,
        lambda_s,
        laws,
        shape_target,
        offset,
        master_rate_bound,
        lambda,
        k_m,
        errors.is_empty(),
    )
    else {
        return Err(errors);
    };
    let master_law = match &locked {
        Law::PPlusD { k, b_m, .. } => MasterLaw::PPlusD {
            k: k.clone(),
            b: b_m.clone(),
        },
        Law::Wave(p) => MasterLaw::Wave(p.clone()),
        Law::Tdpa(p) => MasterLaw::Tdpa(p.clone()),
        _ => MasterLaw::Synchronization,
    };
    let params = CooperativeParams {
        locked: locked.with_lambda(lambda_l),
        shape: shape.with_lambda(lambda_s),
        shape_target,
        desired_lipschitz: diff.desired_lipschitz,
        slave_lipschitz: diff.slave_lipschitz,
        discretization: match diff.discretization {
            DifferentiatorDiscretizationSpec::Implicit => DifferentiatorDiscretization::Implicit,
            DifferentiatorDiscretizationSpec::Explicit => DifferentiatorDiscretization::Explicit,
        },
    };
    let cooperative = match Cooperative::new(params, m, slaves.len()) {
        Ok(c) => c,
        Err(e) => {
            errors.add(ctx.error("differentiator", e));
            return Err(errors);
        }
    };
    Ok(Box::new(std::sync::Arc::new(TeleopModel {
        kind_name: ctx.kind.name,
        master,
        master_name,
        slaves: slaves.iter().map(|r| r.id).collect(),
        channel: ctx.channel.clone(),
        cooperative,
        master_gains: MasterGains { lambda, k_m },
        master_rate_bound,
        master_law,
        offset,
        null_space_rate: coop.null_space_rate_per_s,
        null_space_hold: coop.null_space_hold,
        settle_s: ctx.settle_s,
        dofs: ctx.robots.iter().map(|r| r.q0.len()).collect(),
        control_dt_s: ctx.control_dt_s,
    })))
}

impl Teleop {
    /// The loop in its initial state.
    pub fn new(model: std::sync::Arc<TeleopModel>) -> Self {
        let m = model.master_gains.lambda.len();
        Self {
            cooperative: model.cooperative.clone(),
            // TDPA sends each side's input energy with its position.
            channel: {
                let energy = usize::from(matches!(model.master_law, MasterLaw::Tdpa(_)));
                Channel::new(
                    &model.channel,
                    m + energy,
                    2 * m + energy,
                    model.control_dt_s,
                )
            },
            offset: match &model.offset {
                WorkspaceOffset::Fixed(v) => v.clone(),
                WorkspaceOffset::Aligned => DVector::zeros(m),
            },
            signals: TeleopSignals {
                x_m: vec![0.0; m],
                x_l_received: vec![0.0; m],
                xd_l_received: vec![0.0; m],
                e_m: vec![0.0; m],
                ..Default::default()
            },
            metrics: TeleopMetrics::new(model.settle_s, &model.dofs),
            backward_buf: vec![0.0; 2 * m],
            work: StepWork::default(),
            profile: false,
            channel_s: 0.0,
            channel_energy_j: 0.0,
            wave: WaveState {
                x_sd: vec![0.0; m],
                x_sd_now: vec![0.0; m],
                xd_sd: vec![0.0; m],
                u_m: vec![0.0; m],
                force_s: vec![0.0; m],
                sent_back: vec![0.0; 2 * m],
                x_l_received: vec![0.0; m],
                zeros: vec![0.0; m],
            },
            tdpa: TdpaState {
                coupling_m: vec![0.0; m],
                coupling_s: vec![0.0; m],
                force_s: vec![0.0; m],
                sent_forward: vec![0.0; m + 1],
                sent_back: vec![0.0; 2 * m + 1],
                x_d: vec![0.0; m],
                x_l_received: vec![0.0; m],
                xd_l_received: vec![0.0; m],
                ..Default::default()
            },
            model,
        }
    }

    /// Task dimension.
    pub fn task_dim(&self) -> usize {
        self.offset.len()
    }

    /// The master, when it is a simulated robot (None for a device).
    pub fn master(&self) -> Option<RobotId> {
        match self.model.master {
            MasterSide::Robot(id) => Some(id),
            MasterSide::Device { .. } => None,
        }
    }

    /// The master's scene name (a robot's or the device's).
    pub fn master_name(&self) -> &str {
        &self.model.master_name
    }

    /// The slaves, in scene order (X_S = X_1 - X_2, ...).
    pub fn slaves(&self) -> &[RobotId] {
        &self.model.slaves
    }

    /// What each side sends now: (X_L - offset, Xdot_L) back from the
    /// slaves, X_m + offset forward from the master.
    fn fill_outgoing(&mut self, x_m: &[f64]) {
        let m = self.task_dim();
        let sig = &self.cooperative.signals;
        for a in 0..m {
            self.backward_buf[a] = sig.x_l[a] - self.offset[a];
            self.backward_buf[m + a] = sig.xd_l[a];
        }
        let sent = &mut self.work.x_m_sent;
        sent.clear();
        sent.extend((0..m).map(|a| x_m[a] + self.offset[a]));
    }

    /// The slaves' task-space states, into a buffer kept across updates.
    fn slave_views<'a>(
        slaves: &[RobotId],
        robots: &[RobotState<'a>],
        buffer: Vec<SlaveState<'static>>,
    ) -> Vec<SlaveState<'a>> {
        let mut views = recycle(buffer);
        views.extend(slaves.iter().map(|&id| {
            let r = &robots[id.index()];
            SlaveState {
                inertia: &r.task.inertia,
                coriolis: &r.task.coriolis,
                gravity: &r.task.gravity,
                x: r.x,
                xd: r.xd,
                force: r.force,
            }
        }));
        views
    }

    /// The loop's state at the first update: X_L(0), the workspace offset
    /// when it is measured, and what each receiver holds before the first
    /// sample arrives (the other side's initial value, as a real receiver
    /// holds its last known value).
    pub fn init(
        &mut self,
        robots: &[RobotState<'_>],
        device: Option<&DeviceInput>,
    ) -> Result<(), String> {
        let m = self.task_dim();
        let views = Self::slave_views(
            &self.model.slaves,
            robots,
            std::mem::take(&mut self.work.views),
        );
        let init = self.cooperative.init(&views);
        self.work.views = recycle(views);
        init.map_err(|e| e.to_string())?;
        let shared = std::sync::Arc::clone(&self.model);
        let x_m = master_state(&shared.master, robots, device)?.x;
        if matches!(self.model.offset, WorkspaceOffset::Aligned) {
            let x_l = &self.cooperative.signals.x_l;
            for a in 0..m {
                self.offset[a] = x_l[a] - x_m[a];
            }
        }
        self.fill_outgoing(x_m);
        if matches!(self.model.master_law, MasterLaw::Tdpa(_)) {
            // Each side holds the other's initial position, and no energy.
            let x_l = &self.cooperative.signals.x_l;
            let ts = &mut self.tdpa;
            for a in 0..m {
                ts.sent_forward[a] = x_m[a] + self.offset[a];
                ts.sent_back[a] = x_l[a] - self.offset[a];
                ts.sent_back[m + a] = 0.0;
            }
            self.channel
                .forward
                .hold_until_first_arrival(&ts.sent_forward);
            self.channel
                .backward
                .hold_until_first_arrival(&ts.sent_back);
        } else if matches!(self.model.master_law, MasterLaw::Wave(_)) {
            // At rest no wave travels; X_sd starts at the grasp.
            let x_l = &self.cooperative.signals.x_l;
            let ws = &mut self.wave;
            for a in 0..m {
                ws.x_sd[a] = x_l[a];
                ws.sent_back[a] = 0.0;
                ws.sent_back[m + a] = x_l[a] - self.offset[a];
            }
            self.channel
                .backward
                .hold_until_first_arrival(&ws.sent_back);
            self.channel.forward.hold_until_first_arrival(&ws.zeros);
        } else {
            self.channel
                .backward
                .hold_until_first_arrival(&self.backward_buf);
            self.channel
                .forward
                .hold_until_first_arrival(&self.work.x_m_sent);
        }
        Ok(())
    }

    /// Runs the loop at time `t_s` (after [`Teleop::init`]): fills `taus`
    /// (one per robot, robots not in the loop untouched).
    pub fn step(
        &mut self,
        t_s: f64,
        dt_s: f64,
        robots: &[RobotState<'_>],
        device: Option<&DeviceInput>,
        taus: &mut [Vec<f64>],
        device_force_n: &mut [f64],
    ) -> Result<(), String> {
        let m = self.task_dim();
        // Slaves: decompose; they send (X_L, Xdot_L) back, the master X_m
        // forward.
        let views = Self::slave_views(
            &self.model.slaves,
            robots,
            std::mem::take(&mut self.work.views),
        );
        let observed = self.cooperative.observe(&views, dt_s).map(|_| ());
        self.work.views = recycle(views);
        observed.map_err(|e| e.to_string())?;
        // A handle of the model (an atomic increment), so the master's view
        // may borrow it while the loop's state changes.
        let shared = std::sync::Arc::clone(&self.model);
        let master = master_state(&shared.master, robots, device)?;
        self.fill_outgoing(master.x);
        let w = &mut self.work;
        let t0 = self.profile.then(std::time::Instant::now);
        let (x_d, x_l_delayed, xd_l_delayed): (&[f64], &[f64], &[f64]) = match &shared.master_law {
            MasterLaw::Wave(p) => {
                // Waves (Niemeyer and Slotine): the master sends
                // u_m = sqrt(2b) Xdot_m + v_m and feels F_m = b Xdot_m +
                // sqrt(2b) v_m; the slave side turns the received u_s into
                // the command Xdot_sd against its local PD force F_s and
                // returns v_s = sqrt(2/b) F_s - u_s. Each received wave is
                // scaled by sqrt(1 - dT/dt) (Lozano, Chopra and Spong), so
                // the channel stores what it does not deliver.
                let ws = &mut self.wave;
                let gain = |rate: f64| {
                    if p.rate_gain {
                        (1.0 - rate).max(0.0).sqrt()
                    } else {
                        1.0
                    }
                };
                let g_b = gain(self.channel.backward.model().rate_at(t_s));
                let received = self.channel.backward.receive(t_s);
                ws.x_l_received.copy_from_slice(&received[m..2 * m]);
                let out = &mut w.master;
                for v in [&mut out.force, &mut out.error, &mut out.sync_velocity] {
                    ensure_len(v, m);
                }
                for a in 0..m {
                    let (b, r) = (p.b[a], (2.0 * p.b[a]).sqrt());
                    let v_m = g_b * received[a];
                    ws.u_m[a] = r * master.xd[a] + v_m;
                    // The network pushes the master with -F_m.
                    out.force[a] = master.gravity[a] - (b * master.xd[a] + r * v_m);
                    out.error[a] = master.x[a] - ws.x_l_received[a];
                    out.sync_velocity[a] = master.xd[a];
                }
                self.channel.forward.send(t_s, &ws.u_m);
                let g_f = gain(self.channel.forward.model().rate_at(t_s));
                let u_s = self.channel.forward.receive(t_s);
                let c = &self.cooperative.signals;
                for a in 0..m {
                    let (b, r) = (p.b[a], (2.0 * p.b[a]).sqrt());
                    let u = g_f * u_s[a];
                    // F_s = B_s (Xdot_sd - Xdot_L) + K_s (X_sd - X_L) with
                    // Xdot_sd = (sqrt(2b) u - F_s) / b, solved for F_s.
                    let f = (p.b_s[a] * (r * u / b - c.xd_l[a])
                        + p.k_s[a] * (ws.x_sd[a] - c.x_l[a]))
                        * b
                        / (b + p.b_s[a]);
                    ws.force_s[a] = f;
                    ws.xd_sd[a] = (r * u - f) / b;
                    ws.sent_back[a] = (2.0 / b).sqrt() * f - u;
                    ws.sent_back[m + a] = c.x_l[a] - self.offset[a];
                }
                self.channel.backward.send(t_s, &ws.sent_back);
                self.cooperative
                    .set_network_force(Some(ws.force_s.as_slice()));
                // The slaves track X_sd; it moves with the command after.
                ws.x_sd_now.copy_from_slice(&ws.x_sd);
                for a in 0..m {
                    ws.x_sd[a] += ws.xd_sd[a] * dt_s;
                }
                (&ws.x_sd_now, &ws.x_l_received, &ws.zeros)
            }
            MasterLaw::Tdpa(p) => {
                // Position-position coupling with the time-domain
                // passivity approach: each side observes the energy its
                // coupling force takes from its robot (input) and gives to
                // it (output), sends its input energy along with its
                // position, and lets its output exceed the other side's
                // received input by at most the threshold: beyond, a
                // passivity controller (a variable damper) dissipates the
                // excess (Ryu, Artigas and Preusche 2010).
                let ts = &mut self.tdpa;
                let from_slave = self.channel.backward.receive(t_s);
                ts.x_l_received.copy_from_slice(&from_slave[..m]);
                ts.xd_l_received.copy_from_slice(&from_slave[m..2 * m]);
                let slave_input_j = from_slave[2 * m];
                let from_master = self.channel.forward.receive(t_s);
                ts.x_d.copy_from_slice(&from_master[..m]);
                let master_input_j = from_master[m];
                let out = &mut w.master;
                for v in [&mut out.force, &mut out.error, &mut out.sync_velocity] {
                    ensure_len(v, m);
                }
                for a in 0..m {
                    out.error[a] = master.x[a] - ts.x_l_received[a];
                    out.sync_velocity[a] = master.xd[a];
                    ts.coupling_m[a] = -p.k[a] * out.error[a];
                }
                ts.master.observe_and_limit(
                    &mut ts.coupling_m,
                    master.xd,
                    slave_input_j + p.threshold_j,
                    dt_s,
                );
                for a in 0..m {
                    out.force[a] = master.gravity[a] + ts.coupling_m[a] - p.b_m[a] * master.xd[a];
                }
                let c = &self.cooperative.signals;
                for a in 0..m {
                    ts.coupling_s[a] = -p.k[a] * (c.x_l[a] - ts.x_d[a]);
                }
                ts.slave.observe_and_limit(
                    &mut ts.coupling_s,
                    c.xd_l.as_slice(),
                    master_input_j + p.threshold_j,
                    dt_s,
                );
                for a in 0..m {
                    ts.force_s[a] = ts.coupling_s[a] - p.b_l[a] * c.xd_l[a];
                    ts.sent_forward[a] = master.x[a] + self.offset[a];
                    ts.sent_back[a] = c.x_l[a] - self.offset[a];
                    ts.sent_back[m + a] = c.xd_l[a];
                }
                ts.sent_forward[m] = ts.master.input_j;
                ts.sent_back[2 * m] = ts.slave.input_j;
                self.channel.forward.send(t_s, &ts.sent_forward);
                self.channel.backward.send(t_s, &ts.sent_back);
                self.cooperative
                    .set_network_force(Some(ts.force_s.as_slice()));
                (&ts.x_d, &ts.x_l_received, &ts.xd_l_received)
            }
            _ => {
                self.channel.backward.send(t_s, &self.backward_buf);
                self.channel.forward.send(t_s, &w.x_m_sent);
                // Slaves get X_d = X_m(t - T_f) + offset, the master
                // X_L(t - T_b) and Xdot_L(t - T_b).
                let x_d = self.channel.forward.receive(t_s);
                let received = self.channel.backward.receive(t_s);
                let (x_l_delayed, xd_l_delayed) = received.split_at(m);
                (x_d, x_l_delayed, xd_l_delayed)
            }
        };
        if let Some(t0) = t0 {
            self.channel_s += t0.elapsed().as_secs_f64();
        }

        let model = &self.model;
        let u = self.cooperative.control(t_s, x_d, dt_s);
        w.null_space.resize_with(robots.len(), Default::default);
        for (&id, ui) in model.slaves.iter().zip(u) {
            let i = id.index();
            task_to_joint(
                &robots[i],
                ui,
                model.null_space_rate,
                model.null_space_hold,
                &mut taus[i],
                &mut w.null_space[i],
            );
        }

        // Master: eq. 21-22, or the scheme's own master side.
        let out = &mut w.master;
        match &model.master_law {
            MasterLaw::Synchronization => master_force_into(
                &model.master_gains,
                &MasterInput {
                    inertia: master.inertia,
                    coriolis: master.coriolis,
                    gravity: master.gravity,
                    x_m: master.x,
                    xd_m: master.xd,
                    x_l_delayed,
                    xd_l_delayed,
                    rate_bound: model.master_rate_bound,
                },
                out,
                &mut w.scratch,
            ),
            // Computed with the waves, or the passivity controller, above.
            MasterLaw::Wave(_) | MasterLaw::Tdpa(_) => {}
            MasterLaw::PPlusD { k, b } => {
                for v in [&mut out.force, &mut out.error, &mut out.sync_velocity] {
                    ensure_len(v, m);
                }
                for a in 0..m {
                    out.error[a] = master.x[a] - x_l_delayed[a];
                    out.sync_velocity[a] = master.xd[a];
                    out.force[a] = master.gravity[a] - k[a] * out.error[a] - b[a] * master.xd[a];
                }
            }
        }
        // The channel's power into the two ports it drives (the master and
        // the locked system), each side's control force less its gravity
        // compensation: the passivity observer's flow.
        let master_power_w: f64 = (0..m)
            .map(|a| (out.force[a] - master.gravity[a]) * master.xd[a])
            .sum();
        self.channel_energy_j += (master_power_w + self.cooperative.signals.locked_power_w) * dt_s;
        self.signals.channel_energy_j = self.channel_energy_j;
        if let Some(r) = master.robot {
            let i = r.id.index();
            task_to_joint(
                r,
                &out.force,
                model.null_space_rate,
                model.null_space_hold,
                &mut taus[i],
                &mut w.null_space[i],
            );
        }
        // A device master renders U_m itself; a force device shows the
        // simulated master's.
        if device_force_n.len() == m {
            device_force_n.copy_from_slice(out.force.as_slice());
        }

        let sig = &mut self.signals;
        sig.x_m.copy_from_slice(master.x);
        sig.x_l_received.copy_from_slice(x_l_delayed);
        sig.xd_l_received.copy_from_slice(xd_l_delayed);
        sig.e_m.copy_from_slice(out.error.as_slice());
        sig.delay_forward_s = self.channel.forward.model().delay_at(t_s);
        sig.delay_backward_s = self.channel.backward.model().delay_at(t_s);
        Ok(())
    }

    /// After the plant step: metrics of the step at `t_s` with the torques
    /// as the plant applied them.
    pub fn update_metrics(&mut self, t_s: f64, taus: &[Vec<f64>]) {
        let c = &self.cooperative.signals;
        let errors = TeleopErrors {
            locked_m: c.e_l.norm(),
            shape_m: c.e_s.norm(),
            master_m: self.signals.e_m.iter().map(|x| x * x).sum::<f64>().sqrt(),
            channel_energy_j: self.channel_energy_j,
        };
        self.metrics.update(t_s, &errors, taus);
    }
}

impl Controller for Teleop {
    fn name(&self) -> &str {
        self.model.kind_name
    }

    fn init(&mut self, input: &ControlInput<'_>) -> Result<(), ControlError> {
        Teleop::init(self, input.robots, input.device).map_err(ControlError::Failed)
    }

    fn control(
        &mut self,
        input: &ControlInput<'_>,
        output: &mut ControlOutput<'_>,
    ) -> Result<(), ControlError> {
        self.step(
            input.t_s,
            input.dt_s,
            input.robots,
            input.device,
            output.torques,
            output.device_force_n,
        )
        .map_err(ControlError::Failed)
    }

    fn after_step(&mut self, t_s: f64, applied: &[Vec<f64>]) {
        self.update_metrics(t_s, applied);
    }

    fn summarize(&self, summary: &mut Summary, robots: &[String], dt_s: f64) {
        self.metrics.write(summary, robots, dt_s);
    }
}
