//! Higher-order sliding mode control of the locked and the shape systems
//! (paper eq. 29-40, read as `docs/controllers.md` does): the rate law as
//! the paper states it. The running controller is its integrated form in
//! [`super::subsystem`]; this module is the oracle that
//! `tests/suite/hosmc_runtime_form.rs` checks it against.
//!
//! For a decomposed system M Xddot + C Xdot + G = T + F (eq. 27 or 28) and a
//! desired trajectory X_d (X_m(t - T_f) as received for the locked system,
//! X_S^d for the shape system), with e = X - X_d and the second-order
//! sliding variable s = e'' + 2 lambda e' + lambda^2 e (eq. 29, 35), the
//! control's *rate*
//!
//! ```text
//! Tdot = M (X_d''' - 2 lambda e'' - lambda^2 e') + (C + C^T) Xddot + Cdot Xdot
//!      + C (X_d'' - 2 lambda e' - lambda^2 e) + Gdot - Fdot - k sign(s)
//! ```
//!
//! makes the closed loop exactly M s' + C s + k sign(s) = 0 (eq. 34, 40 with
//! no uncertainty), using Mdot = C + C^T. T is the integral of Tdot, so the
//! force is continuous: the sign acts on its derivative, which is what
//! removes the chattering of first-order sliding mode. The printed eq. 33
//! writes the M term one derivative lower. When X_d is differentiated on
//! the receiving side (X_m(t - T_f(t)) as a function of the receiver's
//! time), the delay-rate terms of eq. 30-33 are inside its derivatives.

use nalgebra::{DMatrix, DVector};

/// Gains (diagonal matrices as vectors).
#[derive(Debug, Clone, PartialEq)]
pub struct HosmcGains {
    /// lambda_L or lambda_S, 1/s.
    pub lambda: DVector<f64>,
    /// k_L or k_S (eq. 33, 39).
    pub k: DVector<f64>,
}

/// The decomposed system and its errors at one instant.
#[derive(Debug, Clone, Copy)]
pub struct HosmcInput<'a> {
    /// M (M_L or M_S).
    pub inertia: &'a DMatrix<f64>,
    /// C (C_L or C_S).
    pub coriolis: &'a DMatrix<f64>,
    /// dC/dt.
    pub coriolis_dot: &'a DMatrix<f64>,
    /// dG/dt.
    pub gravity_dot: &'a DVector<f64>,
    /// dF/dt of the measured environment force.
    pub force_dot: &'a DVector<f64>,
    /// Xdot.
    pub xd: &'a DVector<f64>,
    /// Xddot.
    pub xdd: &'a DVector<f64>,
    /// e, e', e''.
    pub e: [&'a DVector<f64>; 3],
    /// X_d''.
    pub desired_acc: &'a DVector<f64>,
    /// X_d'''.
    pub desired_jerk: &'a DVector<f64>,
}

/// Tdot and the sliding variable s.
pub fn hosmc_rate(gains: &HosmcGains, i: &HosmcInput<'_>) -> (DVector<f64>, DVector<f64>) {
    let lam = &gains.lambda;
    let lam2 = lam.component_mul(lam);
    let [e, e1, e2] = i.e;
    let s = e2 + (lam * 2.0).component_mul(e1) + lam2.component_mul(e);
    let sign = s.map(f64::signum);
    let t_dot = i.inertia
        * (i.desired_jerk - (lam * 2.0).component_mul(e2) - lam2.component_mul(e1))
        + (i.coriolis + i.coriolis.transpose()) * i.xdd
        + i.coriolis_dot * i.xd
        + i.coriolis * (i.desired_acc - (lam * 2.0).component_mul(e1) - lam2.component_mul(e))
        + i.gravity_dot
        - i.force_dot
        - gains.k.component_mul(&sign);
    (t_dot, s)
}
