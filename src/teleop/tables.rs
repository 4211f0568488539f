//! The tables the teleoperation kinds read under `[control]`: the shared
//! `cooperative`, `master` and `differentiator` tables and each law's gains.
//! Vectors have one value per task axis (a single value is used for all).

use crate::scene::one_or_many;
use serde::{Deserialize, Serialize};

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

/// What the self-motion of a redundant arm holds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum NullSpaceHold {
    /// The initial joint positions q0.
    #[default]
    Posture,
    /// The end effector's initial orientation (and weakly q0).
    Orientation,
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
