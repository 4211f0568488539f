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

use super::ensure_len;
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
    pub x_m: &'a [f64],
    /// Xdot_m.
    pub xd_m: &'a [f64],
    /// X_L(t - T_b), received.
    pub x_l_delayed: &'a [f64],
    /// Xdot_L(t - T_b), received.
    pub xd_l_delayed: &'a [f64],
    /// Tbar_b, the bound on |dT_b/dt|.
    pub rate_bound: f64,
}

/// Output of the master law.
#[derive(Debug, Clone, PartialEq, Default)]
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
    let mut out = MasterOutput::default();
    master_force_into(gains, input, &mut out, &mut DVector::zeros(0));
    out
}

/// [`master_force`] into `out`, with `acc` an n-vector of scratch: no
/// allocation once the buffers are sized.
pub fn master_force_into(
    gains: &MasterGains,
    input: &MasterInput<'_>,
    out: &mut MasterOutput,
    acc: &mut DVector<f64>,
) {
    let n = input.x_m.len();
    for v in [
        &mut out.force,
        &mut out.error,
        &mut out.sync_velocity,
        &mut *acc,
    ] {
        ensure_len(v, n);
    }
    let (lam, tb) = (&gains.lambda, input.rate_bound);
    // acc = -lambda (Xdot_m - (1 - Tbar) Xdot_L(t - T_b)) + Tbar psi_m.
    for r in 0..n {
        let e = input.x_m[r] - input.x_l_delayed[r];
        let xl = input.xd_l_delayed[r];
        out.error[r] = e;
        out.sync_velocity[r] = input.xd_m[r] + lam[r] * e;
        let psi = lam[r] * (1.0 + xl.signum()) * xl;
        acc[r] = -lam[r] * (input.xd_m[r] - xl * (1.0 - tb)) + psi * tb;
    }
    // U_m = M acc + C (-lambda e) + G - K_m Xdot_mr.
    out.force.copy_from(input.gravity);
    out.force.gemv(1.0, input.inertia, acc, 1.0);
    for r in 0..n {
        for c in 0..n {
            out.force[r] -= input.coriolis[(r, c)] * lam[c] * out.error[c];
        }
        out.force[r] -= gains.k_m[r] * out.sync_velocity[r];
    }
}
