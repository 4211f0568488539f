//! The six teleoperation kinds (`hosmc`, `smc`, `pd`, `p_plus_d`, `wave`,
//! `tdpa`) and the tables they read under `[control]`: the shared
//! `cooperative`, `master` and `differentiator` tables and each law's
//! gains. Vectors have one value per task axis (a single value is used
//! for all). Each kind compiles to the same loop
//! ([`crate::control::teleop`]) with its locked law and coupling.

use super::{ControllerKind, KindContext, Table};
use crate::control::ControllerModel;
use crate::control::NullSpaceHold;
use crate::control::cooperative::CooperativeParams;
use crate::control::differentiator::DifferentiatorDiscretization;
use crate::control::master::MasterGains;
use crate::control::subsystem::{HosmcDiscretization, SubsystemLaw};
use crate::control::teleop::{CouplingModel, TdpaParams, TeleopConfig, TeleopModel, WaveParams};
use crate::field::{FieldError, FieldErrors};
use crate::scene::compile::LoopEndsError;
use crate::scene::one_or_many;
use nalgebra::DVector;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// `[control.cooperative]`: what every teleoperation controller shares.
/// Vectors have one value per task axis (a single value is used for all).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CooperativeSpec {
    /// lambda_L of the locked sliding surface (eq. 29), 1/s.
    #[serde(default = "default_lambda_l", deserialize_with = "one_or_many")]
    pub lambda_l: Vec<f64>,
    /// lambda_S of the shape sliding surface (eq. 35), 1/s.
    #[serde(default = "default_lambda_s", deserialize_with = "one_or_many")]
    pub lambda_s: Vec<f64>,
    /// Constant X_S^d (eq. 61): X_1 - X_2, X_2 - X_3, ... stacked, m.
    /// Default: the initial shape.
    #[serde(default)]
    pub x_s_desired: Option<Vec<f64>>,
    /// A time profile of X_S^d instead: rows `[t_s, values...]` joined
    /// smoothly (C1) and held after the last.
    #[serde(default)]
    pub x_s_waypoints: Option<Vec<Vec<f64>>>,
    /// Workspace offset: the locked system follows X_m(t - T_f) + offset
    /// and the master follows X_L(t - T_b) - offset, m (default zeros).
    #[serde(default)]
    pub workspace_offset_m: Option<Vec<f64>>,
    /// Engage the master where the grasp is: the workspace offset is
    /// X_L(0) - X_m(0), measured at the first step (instead of
    /// `workspace_offset_m`).
    #[serde(default)]
    pub align_workspaces: bool,
    /// Rate of the self-motion control of redundant arms, 1/s: in the null
    /// space the torque (I - J^T Jbar^T)(g + M (-(r/2)^2 (q - q0) - r qd))
    /// holds the initial posture q0 critically damped (scaled by the joint
    /// inertia, so it is stable at the step for light joints such as a tool
    /// roll) and carries the gravity the task force leaves out.
    #[serde(default = "default_null_damping")]
    pub null_space_rate_per_s: f64,
    /// What the self-motion of a redundant arm holds: `"posture"` (q0,
    /// the default) or `"orientation"` (the end effector's first
    /// orientation, at the same rate, with a hundredth of the posture pull
    /// left for the joints the orientation does not fix): for a position
    /// task on a 6- or 7-DOF arm, whose tool would otherwise turn as the
    /// task moves it.
    #[serde(default)]
    pub null_space_hold: NullSpaceHold,
}

fn default_lambda_l() -> Vec<f64> {
    vec![15.0, 10.0]
}
fn default_lambda_s() -> Vec<f64> {
    vec![20.0]
}
fn default_null_damping() -> f64 {
    20.0
}

impl Default for CooperativeSpec {
    fn default() -> Self {
        Self {
            lambda_l: default_lambda_l(),
            lambda_s: default_lambda_s(),
            x_s_desired: None,
            x_s_waypoints: None,
            workspace_offset_m: None,
            align_workspaces: false,
            null_space_rate_per_s: default_null_damping(),
            null_space_hold: NullSpaceHold::default(),
        }
    }
}

/// `[control.master]` (eq. 17, 22).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MasterSpec {
    /// lambda, 1/s.
    #[serde(default = "default_master_lambda", deserialize_with = "one_or_many")]
    pub lambda: Vec<f64>,
    /// K_m, N s/m.
    #[serde(default = "default_k_m", deserialize_with = "one_or_many")]
    pub k_m: Vec<f64>,
    /// Tbar_b, the bound on |dT_b/dt| the master law uses (default: the
    /// backward delay model's own bound).
    #[serde(default)]
    pub delay_rate_bound: Option<f64>,
}

fn default_master_lambda() -> Vec<f64> {
    vec![1.0]
}
fn default_k_m() -> Vec<f64> {
    vec![2.0]
}

impl Default for MasterSpec {
    fn default() -> Self {
        Self {
            lambda: default_master_lambda(),
            k_m: default_k_m(),
            delay_rate_bound: None,
        }
    }
}

/// `[control.smc]`: switching gains of the locked and shape systems, N
/// (the sign acts on the force itself).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SmcSpec {
    /// k_L.
    #[serde(default = "default_smc_k", deserialize_with = "one_or_many")]
    pub k_l: Vec<f64>,
    /// k_S.
    #[serde(default = "default_smc_k", deserialize_with = "one_or_many")]
    pub k_s: Vec<f64>,
}

fn default_smc_k() -> Vec<f64> {
    vec![5.0]
}

impl Default for SmcSpec {
    fn default() -> Self {
        Self {
            k_l: default_smc_k(),
            k_s: default_smc_k(),
        }
    }
}

fn default_k_l() -> Vec<f64> {
    vec![600.0]
}
fn default_k_s() -> Vec<f64> {
    vec![300.0]
}

/// `control.hosmc.discretization`: how the switching rate k sign(s) is
/// stepped from one control update to the next.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HosmcDiscretizationSpec {
    /// Backward Euler of the set-valued sign (chattering-free).
    #[default]
    Implicit,
    /// Forward Euler of sign(s) (chatters at haptic rates).
    Explicit,
    /// Forward Euler of sat(s / boundary_layer_m_s2).
    BoundaryLayer,
}

/// `[control.hosmc]`: switching gains of the locked and shape systems
/// (N/s: the sign acts on dT/dt) and their discretization.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct HosmcSpec {
    /// k_L.
    #[serde(default = "default_k_l", deserialize_with = "one_or_many")]
    pub k_l: Vec<f64>,
    /// k_S.
    #[serde(default = "default_k_s", deserialize_with = "one_or_many")]
    pub k_s: Vec<f64>,
    /// Default implicit.
    #[serde(default)]
    pub discretization: HosmcDiscretizationSpec,
    /// Width of the boundary layer on s, m/s^2 (`boundary_layer` only).
    #[serde(default)]
    pub boundary_layer_m_s2: Option<f64>,
}

impl Default for HosmcSpec {
    fn default() -> Self {
        Self {
            k_l: default_k_l(),
            k_s: default_k_s(),
            discretization: HosmcDiscretizationSpec::default(),
            boundary_layer_m_s2: None,
        }
    }
}

/// `control.differentiator.discretization`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DifferentiatorDiscretizationSpec {
    /// Backward Euler (chattering-free).
    #[default]
    Implicit,
    /// Forward Euler.
    Explicit,
}

/// `[control.pd]`: T_L = G_L - kp_l e_L - kd_l e_L' - ki_l int e_L,
/// T_S = G_S - kp_s e_S - kd_s e_S'.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CoopPdSpec {
    /// N/m.
    #[serde(default = "default_pd_kp", deserialize_with = "one_or_many")]
    pub kp_l: Vec<f64>,
    /// N s/m.
    #[serde(default = "default_pd_kd", deserialize_with = "one_or_many")]
    pub kd_l: Vec<f64>,
    /// N/(m s).
    #[serde(default, deserialize_with = "one_or_many")]
    pub ki_l: Vec<f64>,
    /// N/m.
    #[serde(default = "default_pd_kp", deserialize_with = "one_or_many")]
    pub kp_s: Vec<f64>,
    /// N s/m.
    #[serde(default = "default_pd_kd", deserialize_with = "one_or_many")]
    pub kd_s: Vec<f64>,
}

fn default_pd_kp() -> Vec<f64> {
    vec![400.0]
}
fn default_pd_kd() -> Vec<f64> {
    vec![40.0]
}

impl Default for CoopPdSpec {
    fn default() -> Self {
        Self {
            kp_l: default_pd_kp(),
            kd_l: default_pd_kd(),
            ki_l: Vec::new(),
            kp_s: default_pd_kp(),
            kd_s: default_pd_kd(),
        }
    }
}

/// `[control.p_plus_d]`: the P+d scheme of Nuño, Basañez, Ortega and
/// Spong ("Position tracking for non-linear teleoperators with variable
/// time delay", IJRR 28(7), 2009), master to locked system:
/// U_m = G_m - K (X_m - X_L(t - T_b)) - B_m Xdot_m and
/// U_L = G_L - K (X_L - X_d) - B_L Xdot_L, X_d = X_m(t - T_f) + offset;
/// the shape system under PD with gravity, as in `pd`.
///
/// Their condition for delays bounded by Tbar_f and Tbar_b (any rate of
/// change) is 4 B_m B_L > (Tbar_f^2 + Tbar_b^2) K^2, per axis here; a scene
/// that breaks it is refused unless `enforce_delay_condition = false`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PPlusDSpec {
    /// K, the coupling stiffness on both sides, N/m.
    #[serde(default = "default_p_plus_d_k", deserialize_with = "one_or_many")]
    pub k: Vec<f64>,
    /// B_m, the master's damping, N s/m.
    #[serde(default = "default_p_plus_d_b_m", deserialize_with = "one_or_many")]
    pub b_m: Vec<f64>,
    /// B_L, the locked system's damping, N s/m.
    #[serde(default = "default_p_plus_d_b_l", deserialize_with = "one_or_many")]
    pub b_l: Vec<f64>,
    /// Shape PD, N/m.
    #[serde(default = "default_pd_kp", deserialize_with = "one_or_many")]
    pub kp_s: Vec<f64>,
    /// Shape PD, N s/m.
    #[serde(default = "default_pd_kd", deserialize_with = "one_or_many")]
    pub kd_s: Vec<f64>,
    /// Refuse gains that break the delay condition (default true).
    #[serde(default = "default_true")]
    pub enforce_delay_condition: bool,
}

fn default_true() -> bool {
    true
}
fn default_p_plus_d_k() -> Vec<f64> {
    vec![400.0]
}
/// With K = 400 N/m and the paper's delays (Tbar up to 0.4 s each way),
/// B_m B_L must exceed 0.08 * 400^2 = 12800 (N s/m)^2: a light master
/// damping and a heavy locked one, 40 * 400 = 16000.
fn default_p_plus_d_b_m() -> Vec<f64> {
    vec![40.0]
}
fn default_p_plus_d_b_l() -> Vec<f64> {
    vec![400.0]
}

impl Default for PPlusDSpec {
    fn default() -> Self {
        Self {
            k: default_p_plus_d_k(),
            b_m: default_p_plus_d_b_m(),
            b_l: default_p_plus_d_b_l(),
            kp_s: default_pd_kp(),
            kd_s: default_pd_kd(),
            enforce_delay_condition: true,
        }
    }
}

/// `[control.wave]`: wave variables (Niemeyer and Slotine, "Stable
/// adaptive teleoperation", IEEE J. Oceanic Engineering 16(1), 1991) with
/// the time-varying-delay gain sqrt(1 - dT/dt) of Lozano, Chopra and Spong
/// ("Passivation of force reflecting bilateral teleoperators with time
/// varying delay", Mechatronics 2002), master to locked system; the
/// locked system tracks the wave command with a local PD, the shape
/// system holds under PD with gravity.
///
/// Tuning: b sets the feel (a large b is stiff and heavy, a small one soft
/// and light); matching it to the slave's local damping, b = B_s, removes
/// the wave reflections at the slave (Niemeyer and Slotine, IJRR 2004),
/// which is the default.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WaveSpec {
    /// b, the wave impedance, N s/m (default: `b_s`, matched).
    #[serde(default, deserialize_with = "one_or_many")]
    pub b: Vec<f64>,
    /// K_s, the locked system's stiffness to the wave command, N/m.
    #[serde(default = "default_p_plus_d_k", deserialize_with = "one_or_many")]
    pub k_s: Vec<f64>,
    /// B_s, its damping, N s/m.
    #[serde(default = "default_wave_b_s", deserialize_with = "one_or_many")]
    pub b_s: Vec<f64>,
    /// Shape PD, N/m.
    #[serde(default = "default_pd_kp", deserialize_with = "one_or_many")]
    pub kp_s: Vec<f64>,
    /// Shape PD, N s/m.
    #[serde(default = "default_pd_kd", deserialize_with = "one_or_many")]
    pub kd_s: Vec<f64>,
    /// Scale every received wave by sqrt(1 - dT/dt) (default true; false
    /// is the plain scheme, not passive under time-varying delay).
    #[serde(default = "default_true")]
    pub rate_gain: bool,
}

fn default_wave_b_s() -> Vec<f64> {
    vec![40.0]
}

impl Default for WaveSpec {
    fn default() -> Self {
        Self {
            b: Vec::new(),
            k_s: default_p_plus_d_k(),
            b_s: default_wave_b_s(),
            kp_s: default_pd_kp(),
            kd_s: default_pd_kd(),
            rate_gain: true,
        }
    }
}

/// `[control.tdpa]`: position-position coupling, U_m = G_m - K (X_m -
/// X_L(t - T_b)) - B_m Xdot_m and T_L = G_L - K (X_L - X_d) - B_L Xdot_L,
/// with a passivity observer and controller on each coupling force (Ryu,
/// Artigas and Preusche, "A passive bilateral control scheme for a
/// teleoperator with time-varying communication delay", Mechatronics
/// 20(7), 2010; Hannaford and Ryu 2002). The observers need no bound on the
/// delay or its rate and tolerate lost packets (the energies only grow, so
/// a held value is a safe one).
///
/// Tuning: K and the damping set the transparency, not the stability; the
/// energy threshold trades a little activity of the channel (up to that
/// many joules beyond the received input) for fewer damping bursts; 0 is
/// strictly passive.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TdpaSpec {
    /// K, the coupling stiffness on both sides, N/m.
    #[serde(default = "default_p_plus_d_k", deserialize_with = "one_or_many")]
    pub k: Vec<f64>,
    /// B_m, the master's local damping, N s/m.
    #[serde(default = "default_tdpa_b_m", deserialize_with = "one_or_many")]
    pub b_m: Vec<f64>,
    /// B_L, the locked system's local damping, N s/m.
    #[serde(default = "default_p_plus_d_b_m", deserialize_with = "one_or_many")]
    pub b_l: Vec<f64>,
    /// Shape PD, N/m.
    #[serde(default = "default_pd_kp", deserialize_with = "one_or_many")]
    pub kp_s: Vec<f64>,
    /// Shape PD, N s/m.
    #[serde(default = "default_pd_kd", deserialize_with = "one_or_many")]
    pub kd_s: Vec<f64>,
    /// Output energy allowed beyond the other side's input, J.
    #[serde(default)]
    pub energy_threshold_j: f64,
}

fn default_tdpa_b_m() -> Vec<f64> {
    vec![4.0]
}

impl Default for TdpaSpec {
    fn default() -> Self {
        Self {
            k: default_p_plus_d_k(),
            b_m: default_tdpa_b_m(),
            b_l: default_p_plus_d_b_m(),
            kp_s: default_pd_kp(),
            kd_s: default_pd_kd(),
            energy_threshold_j: 0.0,
        }
    }
}

/// `[control.differentiator]`: Lipschitz constants L of Levant's
/// differentiators (bounds on the highest derivative of the signal).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DifferentiatorSpec {
    /// Order 2 on the received X_m(t - T_f): bound on its third
    /// derivative, m/s^3.
    #[serde(default = "default_desired_lipschitz")]
    pub desired_lipschitz: f64,
    /// Order 1 on the slaves' Xdot_L and Xdot_S: bound on their third
    /// derivative, m/s^3.
    #[serde(default = "default_slave_lipschitz")]
    pub slave_lipschitz: f64,
    /// Discretization of both differentiators (default implicit).
    #[serde(default)]
    pub discretization: DifferentiatorDiscretizationSpec,
}

fn default_desired_lipschitz() -> f64 {
    10.0
}
fn default_slave_lipschitz() -> f64 {
    10000.0
}

impl Default for DifferentiatorSpec {
    fn default() -> Self {
        Self {
            desired_lipschitz: default_desired_lipschitz(),
            slave_lipschitz: default_slave_lipschitz(),
            discretization: DifferentiatorDiscretizationSpec::default(),
        }
    }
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
                    ctx.control.channel.forward.max_delay(),
                    ctx.control.channel.backward.max_delay(),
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

/// A subsystem law without its lambda (the cooperative table gives it),
/// or, for the locked system, a coupling that drives it itself.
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
    /// Wave variables at both ends: the waves drive the locked system.
    Wave(WaveParams),
    /// TDPA at both ends: the coupling force drives the locked system.
    Tdpa(TdpaParams),
}

impl Law {
    /// The tracking law with its lambda; None when the coupling drives
    /// the system.
    fn tracking(&self, lambda: DVector<f64>) -> Option<SubsystemLaw> {
        match self {
            Law::Hosmc { k, discretization } => Some(SubsystemLaw::Hosmc {
                lambda,
                k: k.clone(),
                discretization: *discretization,
            }),
            Law::Smc { k } => Some(SubsystemLaw::Smc {
                lambda,
                k: k.clone(),
            }),
            Law::Pd { kp, kd, ki } => Some(SubsystemLaw::Pd {
                kp: kp.clone(),
                kd: kd.clone(),
                ki: ki.clone(),
            }),
            Law::PPlusD { k, b_l, .. } => Some(SubsystemLaw::PPlusD {
                kp: k.clone(),
                b: b_l.clone(),
            }),
            Law::Wave(_) | Law::Tdpa(_) => None,
        }
    }

    /// The coupling a locked law comes with: the scheme's own, else the
    /// paper's synchronization control.
    fn coupling(&self, gains: MasterGains, rate_bound: f64) -> CouplingModel {
        match self {
            Law::PPlusD { k, b_m, .. } => CouplingModel::PPlusD {
                k: k.clone(),
                b_m: b_m.clone(),
            },
            Law::Wave(p) => CouplingModel::Wave(p.clone()),
            Law::Tdpa(p) => CouplingModel::Tdpa(p.clone()),
            Law::Hosmc { .. } | Law::Smc { .. } | Law::Pd { .. } => {
                CouplingModel::Synchronization { gains, rate_bound }
            }
        }
    }
}

/// The laws of the locked (m axes) and shape (k axes) systems from the
/// kind's table.
type LawsOf = fn(&KindContext<'_>, usize, usize) -> Result<(Law, Law), FieldErrors>;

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
/// axes (the scene's cooperative task), the shared tables and the kind's
/// laws; every error found.
fn compile(ctx: &KindContext<'_>, laws: LawsOf) -> Result<Box<dyn ControllerModel>, FieldErrors> {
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
    let c = &ctx.control;
    if let Err(e) = crate::scene::compile::loop_ends(c.robots, c.device) {
        errors.add(match e {
            LoopEndsError::Count { masters, slaves } => ctx.error(
                "kind",
                format!(
                    "\"{kind}\" needs exactly one master (simulated or a device) and at least two slaves; the scene has {masters} master(s) and {slaves} slave(s)"
                ),
            ),
            LoopEndsError::Axes(field) => field,
        });
        return Err(errors);
    }
    // The task's own errors (X_S^d, the offset) are reported where it is
    // compiled.
    let Some(task) = c.task else {
        return Err(errors);
    };
    let (m, k) = (task.task_dim(), task.shape_dim());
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
        None => Some(c.channel.backward.rate_bound()),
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
        Some(master_rate_bound),
        Some(lambda),
        Some(k_m),
        true,
    ) = (
        lambda_l,
        lambda_s,
        laws,
        master_rate_bound,
        lambda,
        k_m,
        errors.is_empty(),
    )
    else {
        return Err(errors);
    };
    let Some(shape_law) = shape.tracking(lambda_s) else {
        unreachable!("every kind's shape law tracks X_S^d")
    };
    let config = TeleopConfig {
        name: kind.to_string(),
        cooperative: CooperativeParams {
            locked: locked.tracking(lambda_l),
            shape: shape_law,
            shape_target: task.shape_target.clone(),
            desired_lipschitz: diff.desired_lipschitz,
            slave_lipschitz: diff.slave_lipschitz,
            discretization: match diff.discretization {
                DifferentiatorDiscretizationSpec::Implicit => {
                    DifferentiatorDiscretization::Implicit
                }
                DifferentiatorDiscretizationSpec::Explicit => {
                    DifferentiatorDiscretization::Explicit
                }
            },
        },
        coupling: locked.coupling(MasterGains { lambda, k_m }, master_rate_bound),
        null_space_rate_per_s: coop.null_space_rate_per_s,
        null_space_hold: coop.null_space_hold,
    };
    match TeleopModel::new(config, task, c.channel, c.control_dt_s) {
        Ok(model) => Ok(Box::new(Arc::new(model))),
        Err(e) => {
            errors.add(ctx.error("differentiator", e.to_string()));
            Err(errors)
        }
    }
}
