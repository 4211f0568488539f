//! Master synchronization control (paper eq. 16-22): the master tracks the
//! locked system's position received over the backward channel,
//! X_L(t - T_b), through the synchronization signal
//! Xdot_mr = Xdot_m + lambda e_m, e_m = X_m - X_L(t - T_b) (eq. 16-17).
//!
//! ```text
//! U_m = M_m (-lambda (Xdot_m - (1 - Tbar_b) Xdot_L(t - T_b)))
//!     + C_m (-lambda e_m) + G_m - K_m Xdot_mr + M_m Tbar_b psi_m      (eq. 21-22)
//! psi_m = lambda (1 + sign(Xdot_L(t - T_b))) Xdot_L(t - T_b), elementwise
//! ```
//!
//! which makes the closed loop eq. 23:
//! M_m Xddot_mr + C_m Xdot_mr = -K_m Xdot_mr + F_h + M_m Tbar_b psi_m
//! - M_m lambda Xdot_L(t - T_b) (Tbar_b - Tdot_b).
//!
//! The printed eq. 23 drops the lambda of the last term (substituting eq. 21
//! into eq. 19 with eq. 18 gives it), and eq. 48 picks psi_m to dominate that
//! term; with the lambda restored, psi_m carries it too.

use nalgebra::{DMatrix, DVector};

/// Gains of the master controller (diagonal matrices as vectors).
#[derive(Debug, Clone, PartialEq)]
pub struct MasterGains {
    /// lambda (eq. 17), 1/s.
    pub lambda: DVector<f64>,
    /// K_m (eq. 22), N s/m.
    pub k_m: DVector<f64>,
}

/// What the master controller reads at one instant.
#[derive(Debug, Clone, Copy)]
pub struct MasterInput<'a> {
    /// Task inertia M_m.
    pub inertia: &'a DMatrix<f64>,
    /// Task Coriolis C_m.
    pub coriolis: &'a DMatrix<f64>,
    /// Task gravity G_m.
    pub gravity: &'a DVector<f64>,
    /// X_m.
    pub x_m: &'a DVector<f64>,
    /// Xdot_m.
    pub xd_m: &'a DVector<f64>,
    /// X_L(t - T_b), received.
    pub x_l_delayed: &'a DVector<f64>,
    /// Xdot_L(t - T_b), received.
    pub xd_l_delayed: &'a DVector<f64>,
    /// Tbar_b, the bound on |dT_b/dt|.
    pub rate_bound: f64,
}

/// Output of the master law.
#[derive(Debug, Clone, PartialEq)]
pub struct MasterOutput {
    /// U_m, the task force on the master (tau_m = J_m^T U_m).
    pub force: DVector<f64>,
    /// e_m = X_m - X_L(t - T_b).
    pub error: DVector<f64>,
    /// Xdot_mr.
    pub sync_velocity: DVector<f64>,
}

/// Eq. 21-22.
pub fn master_force(gains: &MasterGains, input: &MasterInput<'_>) -> MasterOutput {
    let lam = &gains.lambda;
    let e = input.x_m - input.x_l_delayed;
    let xd_mr = input.xd_m + lam.component_mul(&e);
    let tb = input.rate_bound;
    let inner = -lam.component_mul(&(input.xd_m - input.xd_l_delayed * (1.0 - tb)));
    let psi = lam.component_mul(&input.xd_l_delayed.map(|v| (1.0 + v.signum()) * v));
    let force = input.inertia * (inner + psi * tb)
        + input.coriolis * (-lam.component_mul(&e))
        + input.gravity
        - gains.k_m.component_mul(&xd_mr);
    MasterOutput {
        force,
        error: e,
        sync_velocity: xd_mr,
    }
}
